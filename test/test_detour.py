"""Detours: the stack's section, the joint-space reference, and following a planned path.

Real Pinocchio kinematics and the real planner (``hqp_controller.detour_planner``); the arm is
integrated exactly (q follows the reference) or held still, to check what the follower does
with each.
"""

import json
import os

from diagnostic_msgs.msg import DiagnosticStatus
from hqp_controller.controller import Controller
from hqp_controller.detour import Detour, DetourConfig, FOLLOWING, PLANNING
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_controller.stack_presets import load_stack, preset_path
from hqp_controller.targets import Goal, JointTarget, Target
from hqp_controller.tasks.base import TickState
from hqp_controller.tasks.field import FieldTask
from hqp_controller.tasks.reference import joint_tracking, ReferenceTask
from hqp_dmp.sweep import run_scene
from hqp_dmp_ros.controller_status import status_level
import numpy as np
import pytest
import yaml

DATA = os.path.join(os.path.dirname(__file__), 'data')
DT = 0.01
#: The UR10's rest posture and a goal in front of it, with a sphere between them.
Q_START = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
TOOL = RobotModel().forward(Q_START).tool_position


def test_default_stack_plans_detours_and_the_thesis_presets_do_not():
    assert load_stack('table_4_4_smooth').detour is not None
    for preset in ('table_4_3', 'table_4_4'):
        assert load_stack(preset).detour is None
    config = DetourConfig.from_mapping(load_stack('table_4_4_smooth').detour)
    assert 0.0 < config.speed <= 1.0 and config.obstacle_margin > 0.02


@pytest.mark.parametrize('mapping', [
    {'speed': 0.0}, {'speed': 1.5}, {'ramp': -1}, {'after': 0.0}, {'attempts': 0},
    {'checks_per_tick': 2.5}, {'obstacle_margin': -0.01}, {'after': True}, {'after': 'soon'},
    {'unknown': 1},
])
def test_bad_detour_sections_are_refused(mapping):
    with pytest.raises(ValueError, match='detour'):
        DetourConfig.from_mapping(mapping)


def test_joint_tracking_rows_are_eq_3_4_in_joint_space():
    q = np.linspace(-1.0, 1.0, 6)
    target = JointTarget(q + 0.1, np.full(6, 0.2))
    rows = joint_tracking(q, target, 2.0)
    np.testing.assert_array_equal(rows.A, np.eye(6))
    np.testing.assert_allclose(rows.lower, 0.2 + 2.0 * 0.1)
    np.testing.assert_array_equal(rows.lower, rows.upper)
    with pytest.raises(ValueError, match='7 joints'):
        joint_tracking(q, JointTarget(np.zeros(7), np.zeros(7)), 2.0)
    with pytest.raises(ValueError, match='finite'):
        JointTarget([0.0, np.nan], [0.0, 0.0])


def _state(robot, q, target, obstacles=()):
    return TickState(robot, robot.forward(q), np.zeros(robot.dof), target, list(obstacles), 0.0,
                     DT, 0.2, None)


def test_a_joint_target_replaces_the_tool_rows_and_rests_the_fields():
    robot = RobotModel()
    tool = robot.forward(Q_START).tool_position
    sphere = Ellipsoid.sphere(tool + [0.12, 0.0, 0.0], 0.1)
    joint = JointTarget(Q_START + 0.05, np.zeros(6))
    reference = ReferenceTask()
    assert reference.rows(_state(robot, Q_START, joint)).A.shape == (6, 6)
    assert reference.rows(_state(robot, Q_START, Target(tool))).A.shape == (3, 6)
    stream = FieldTask(kind='stream', danger_distance=0.3)
    stream.rows(_state(robot, Q_START, Goal(tool + [0.4, 0.0, 0.0]), [sphere]))
    assert stream.active
    rows = stream.rows(_state(robot, Q_START, joint, [sphere]))
    assert not stream.active and np.all(np.isinf(rows.lower))


def _blocked_detour(robot, obstacles, goal, **config):
    """Return a detour fed 'blocked' until it plans, its first reference and the time."""
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=200, **config), robot)
    t = 0.0
    for _ in range(2000):
        reference = detour.reference(Q_START, TOOL, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        if reference is not None or (detour.status != PLANNING and t > 0.6):
            return detour, reference, t
    raise AssertionError('the detour neither planned nor gave up')


def _scene():
    robot = RobotModel()
    tool = robot.forward(Q_START).tool_position
    goal = robot.forward(Q_START + [0.9, 0.3, -0.4, 0.0, 0.0, 0.0]).tool_position
    middle = 0.5 * (tool + goal) + [0.0, 0.0, 0.05]
    return robot, [Ellipsoid.sphere(middle, 0.1)], goal


def test_a_detour_waits_for_the_block_then_follows_the_plan_within_the_speed_limits():
    robot, obstacles, goal = _scene()
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=200), robot)
    for k in range(49):
        assert detour.reference(Q_START, TOOL, goal, obstacles, 'scenario/0', k * DT, DT) is None
    assert detour.status == ''
    detour, reference, t = _blocked_detour(robot, obstacles, goal)
    assert reference is not None and detour.status == FOLLOWING and detour.planned == 1
    limit = detour.config.speed * robot.qd_max * DT + 1e-12
    q, previous = Q_START.copy(), Q_START.copy()
    for _ in range(5000):
        assert np.all(np.abs(reference.q - previous) <= limit)
        np.testing.assert_allclose(reference.qd * DT, reference.q - previous, atol=1e-12)
        previous = q = reference.q.copy()
        reference = detour.reference(q, TOOL, goal, obstacles, '', t, DT)
        t += DT
        if reference is None:
            break
    assert detour.status == '' and detour.failed == 0
    assert np.linalg.norm(robot.forward(q).tool_position - goal) < 0.01


def _swinging_detour(amplitude: float, period: float, drift: float) -> Detour:
    """Return a detour fed 'blocked' for 3 s while wrist 3 swings (rad, s) and drifts (rad/s)."""
    robot, obstacles, goal = _scene()
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=200), robot)
    for k in range(300):
        t = k * DT
        q = Q_START.copy()
        q[5] += amplitude * np.cos(2.0 * np.pi * t / period) + drift * t
        detour.reference(q, TOOL, goal, obstacles, 'joint_limits', t, DT)
        if detour.planned:
            break
    return detour


def test_an_arm_swinging_in_place_is_at_rest_and_one_drifting_away_is_not():
    # Seed 62 Panda scene 4: held by the joint limits 18 cm short of its goal, the wrist swung
    # at its acceleration bounds (+-0.19 rad, 0.5 s period) for 12 s, never planned for.
    assert _swinging_detour(0.25, 0.5, 0.0).planned == 1
    assert _swinging_detour(0.0, 0.5, 1.0).planned == 0
    assert _swinging_detour(0.25, 0.5, 1.0).planned == 0


def test_a_held_arm_gives_the_detour_up_and_attempts_run_out():
    robot, obstacles, goal = _scene()
    detour, reference, t = _blocked_detour(robot, obstacles, goal, attempts=1, stall_time=0.5)
    assert detour.status == FOLLOWING
    for _ in range(500):
        reference = detour.reference(Q_START, TOOL, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        if detour.status != FOLLOWING:
            break
    assert detour.failed == 1 and reference is None
    for _ in range(200):
        assert detour.reference(Q_START, TOOL, goal, obstacles, 'scenario/0', t, DT) is None
        t += DT
    assert detour.planned == 1
    # A new goal starts its attempts over.
    moved = goal + [0.0, 0.05, 0.0]
    for _ in range(300):
        detour.reference(Q_START, TOOL, moved, obstacles, 'scenario/0', t, DT)
        t += DT
    assert detour.planned == 2


def test_an_occupied_goal_plans_nothing_and_the_status_says_the_detour():
    robot, obstacles, goal = _scene()
    controller = Controller('table_4_4_smooth')
    inside = [Ellipsoid.sphere(goal, 0.15)]
    q = Q_START.copy()
    for k in range(300):
        output = controller.step(q, Goal(goal), inside, k * DT)
        q = q + output.command * DT
    assert output.diagnostics['blocked_by']
    assert output.diagnostics['detour'] == '' and output.diagnostics['detours_planned'] == 0
    counters = {'other_command_publishers': 0, 'other_joint_state_publishers': 0}
    level, message = status_level(True, 'ok', 'goal', False,
                                  {'blocked_by': 'scenario/0', 'detour': 'planning'}, counters,
                                  '/cmd')
    assert level == DiagnosticStatus.WARN and 'planning a detour' in message
    level, message = status_level(True, 'ok', 'goal', False, {'detour': 'following'}, counters,
                                  '/cmd')
    assert level == DiagnosticStatus.OK and 'detour' in message


#: Frozen lockstep scenes (test/data) the default stack alone leaves blocked: the file and the
#: sim seconds it runs. sweep_29_0006 (UR10, a class-A miss of bench/results/sweep_goals.md: the
#: arm rests with a link held by a static obstacle while tool0 is free); the Panda's
#: sweep_53_0012 (``prepare_scene(53, 12, robot='panda')``, 18 s: tracking round three moving
#: obstacles, it rests 0.37 m short without detours).
FROZEN_SCENES = {'ur10_29_0006': ('detour_scene_29_0006.json', 16.0),
                 'panda_53_0012': ('detour_scene_panda_53_0012.json', None)}


def _run_frozen_scene(scene: str, stack: str) -> dict:
    """Run the frozen ``scene`` in lockstep (MuJoCo, the three nodes) with ``stack``.

    Frozen in test/data, so a change of the scene generator does not change it.
    """
    name, seconds = FROZEN_SCENES[scene]
    with open(os.path.join(DATA, name), encoding='utf-8') as stream:
        job = json.load(stream)
    job['scenario']['stack'] = stack
    if seconds is not None:
        job['scenario']['duration'] = seconds
    return run_scene(job)


@pytest.mark.parametrize('scene', sorted(FROZEN_SCENES))
def test_a_detour_gets_the_arm_out_of_the_local_minimum_the_stack_alone_stays_in(scene, tmp_path):
    with open(preset_path('table_4_4_smooth'), encoding='utf-8') as stream:
        config = yaml.safe_load(stream)
    del config['detour']
    plain = tmp_path / 'plain.yaml'
    plain.write_text(yaml.safe_dump(config))
    stuck = _run_frozen_scene(scene, str(plain))
    assert not stuck['success'] and stuck['goal_error_m'] > 0.1 and stuck['blocked_reported']
    assert stuck['summary']['detours_planned'] == 0
    arrived = _run_frozen_scene(scene, 'table_4_4_smooth')
    assert arrived['success'] and arrived['summary']['detours_planned'] >= 1
    assert arrived['contact_steps'] == 0 and arrived['min_clearance_m'] > 0.0
