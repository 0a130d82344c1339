"""Detours and the seen-coming rule on the UR5, the UR3 and the Panda, not only on the UR10.

Real Pinocchio kinematics, the real planner (``hqp_controller.detour_planner``) and the
controller's own default stack: every shipped arm gets its ``detour`` section; the free space
the planner searches holds every capsule of the arm (the UR5's and UR3's upper arms in three);
a detour waits for the block, then follows its path within the arm's own speed limits and the
planner's margins to the goal (the arm integrated exactly); and sweep scenes drawn for each arm
have every moving obstacle seen coming by that arm's braking rows. (A frozen Panda sweep scene
run in lockstep, blocked without the detour and reached with it, is in test_detour.py.)
"""

from hqp_controller.controller import Controller
from hqp_controller.detour import Detour, DetourConfig, FOLLOWING, PLANNING
from hqp_controller.free_space import FreeSpace
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_controller.stack_presets import load_stack
from hqp_dmp import scenes
from hqp_dmp.goal_margins import capsule_arm
from hqp_dmp.scene_model import SceneObstacle
from hqp_dmp.seen_coming import seen_coming
import numpy as np
import pytest

DT = 0.01
ARMS = ('ur5', 'ur3', 'panda')


@pytest.fixture(scope='module', params=ARMS)
def robot(request: pytest.FixtureRequest) -> RobotModel:
    return RobotModel(request.param)


def test_every_arm_runs_the_default_stack_with_its_detour() -> None:
    for name in ARMS:
        controller = Controller('table_4_4_smooth', robot=name)
        assert controller.detour is not None and controller.robot.description.name
        assert controller.detour.robot.dof == controller.robot.dof
        # The detour follows at the arm's own speed limits, not the UR10's.
        config = DetourConfig.from_mapping(load_stack('table_4_4_smooth').detour)
        np.testing.assert_allclose(controller.detour._speeds,
                                   config.speed * controller.robot.qd_max)
        # The URs' forearm and wrist 2 hulls are never 1.5 cm apart: their paths keep 1.3 cm.
        expected = config.self_margin if name == 'panda' else 0.013
        assert controller.detour.self_margin == expected


@pytest.mark.parametrize('name', ['ur5', 'ur3'])
def test_no_joint_moves_the_shoulder_housing_nearer_the_pedestal(name: str) -> None:
    """The pair has no row, so a detour's wider environment margin does not hold every posture."""
    model = RobotModel(name)
    assert ('pedestal', 'upper_arm_housing') in model.description.environment_excluded
    space = FreeSpace(model, [], environment_margin=0.04, self_margin=0.0)
    rng = np.random.default_rng(3)
    samples = rng.uniform(np.maximum(model.q_min, -3.0), np.minimum(model.q_max, 3.0),
                          size=(200, model.dof))
    free = [space.clearances(q).environment >= 0.0 for q in samples]
    # Before the exclusion no UR5 posture was free (the housing 1.8 cm inside the margin).
    assert np.mean(free) > 0.3


def _point_segment(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    axis = end - start
    length2 = float(axis @ axis)
    t = 0.0 if length2 == 0.0 else min(max(float(axis @ (point - start)) / length2, 0.0), 1.0)
    return float(np.linalg.norm(point - (start + t * axis)))


def test_the_free_space_holds_every_capsule_of_the_arm(robot: RobotModel) -> None:
    """Its obstacle clearance is the least over tool0 and every capsule, split links included."""
    rng = np.random.default_rng(5)
    margin = 0.05
    pieces = [s.name for s in robot.segments]
    if robot.description.name.startswith('ur'):
        assert pieces[:3] == ['upper_arm_housing', 'upper_arm_housing_2', 'upper_arm']
    for _ in range(20):
        q = rng.uniform(np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0))
        kinematics = robot.forward(q)
        piece = int(rng.integers(1, len(kinematics.capsule_starts)))
        # A sphere beside one capsule, chosen at random: the split pieces too.
        start, end = kinematics.capsule_starts[piece], kinematics.capsule_ends[piece]
        center = 0.5 * (start + end) + rng.normal(scale=0.1, size=3)
        sphere = Ellipsoid.sphere(center, 0.05)
        radii = np.concatenate(([0.0], kinematics.segment_radii))
        expected = min(_point_segment(center, s, e) - r
                       for s, e, r in zip(kinematics.capsule_starts, kinematics.capsule_ends,
                                          radii)) - 0.05 - margin
        space = FreeSpace(robot, [sphere], obstacle_margin=margin)
        assert space.clearances(q).obstacles == pytest.approx(expected, abs=1e-9)


def _blocked_scene(robot: RobotModel, seed: int) -> tuple:
    """Draw a free start and goal near the rest posture, a sphere across the straight path."""
    rng = np.random.default_rng(seed)
    rest = np.array(robot.description.rest)
    for _ in range(500):
        q_start = rest + rng.uniform(-0.8, 0.8, robot.dof)
        q_goal = q_start + rng.uniform(-1.0, 1.0, robot.dof)
        middle = robot.forward(0.5 * (q_start + q_goal))
        piece = int(rng.integers(len(middle.capsule_starts)))
        point = 0.5 * (middle.capsule_starts[piece] + middle.capsule_ends[piece])
        obstacles = [Ellipsoid.sphere(point, 0.1)]
        # The controller's own self margin (1 cm): the UR5's and UR3's forearm and wrist 2
        # hulls are never more than 1.6 cm apart, so few postures keep the planner's 1.5 cm.
        space = FreeSpace(robot, obstacles, self_margin=0.01)
        if (space.free(q_start) and space.free(q_goal)
                and not space.segment_free(q_start, q_goal)):
            return q_start, robot.forward(q_goal).tool_position, obstacles
    raise AssertionError('no blocked scene drawn')


@pytest.mark.parametrize('seed', [1, 2])
def test_a_detour_takes_the_blocked_arm_to_the_goal(robot: RobotModel, seed: int) -> None:
    q_start, goal, obstacles = _blocked_scene(robot, seed)
    tool = robot.forward(q_start).tool_position
    config = DetourConfig.from_mapping({**load_stack('table_4_4_smooth').detour,
                                        'checks_per_tick': 200})
    detour = Detour(config, robot)
    reference, t = None, 0.0
    for _ in range(3000):
        reference = detour.reference(q_start, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        if reference is not None:
            break
        # Nothing is planned before the arm has been blocked for ``after`` s.
        assert t > config.after - 1e-9 or detour.status == ''
    assert reference is not None and detour.status == FOLLOWING and detour.planned == 1
    limit = config.speed * robot.qd_max * DT + 1e-12
    # The reference stays on the plan's segments: the planner's margins (less nothing).
    space = FreeSpace(robot, obstacles, obstacle_margin=config.obstacle_margin,
                      environment_margin=config.environment_margin,
                      self_margin=detour.self_margin)
    q, previous = q_start.copy(), q_start.copy()
    for _ in range(10000):
        assert np.all(np.abs(reference.q - previous) <= limit)
        assert space.clearance(reference.q) >= -1e-9
        previous = q = reference.q.copy()
        reference = detour.reference(q, robot.forward(q).tool_position, goal, obstacles, '', t,
                                     DT)
        t += DT
        if reference is None:
            break
    assert detour.status == '' and detour.failed == 0
    assert np.linalg.norm(robot.forward(q).tool_position - goal) < 0.01
    assert detour.status != PLANNING


def _flying_at_tool(robot: str, q: np.ndarray, gap: float, speed: float) -> SceneObstacle:
    """Return a 0.1 m sphere ``gap`` m beyond tool0 (away from the base) flying at it."""
    tool = capsule_arm(robot).model.forward(q).capsule_starts[0]
    away = tool / np.linalg.norm(tool)
    return SceneObstacle(center=tuple(tool + away * (0.1 + gap)), semi_axes=(0.1,) * 3,
                         velocity=tuple(-speed * away))


@pytest.mark.parametrize('name', ARMS)
def test_the_seen_coming_rule_uses_the_arm_of_the_scene(name: str) -> None:
    q = np.array(RobotModel(name).description.initial)
    # Far back on its line a fast sphere is seen coming; close by, not.
    assert seen_coming(q, _flying_at_tool(name, q, 1.5, 0.5), '', name)
    assert not seen_coming(q, _flying_at_tool(name, q, 0.15, 0.5), '', name)
    # The same place, not moving: the static rule's, not this one's.
    near = _flying_at_tool(name, q, 0.15, 0.5)
    assert seen_coming(q, SceneObstacle(center=near.center, semi_axes=near.semi_axes), '',
                       name)


@pytest.mark.parametrize('name', ('ur5', 'panda'))
def test_scenes_drawn_for_an_arm_have_its_moving_obstacles_seen_coming(name: str) -> None:
    workspace = scenes.Workspace(name)
    drawn = [scenes.generate_scene(13, i, 12.0, '', workspace) for i in range(4)]
    assert all(len(scene.initial_q) == RobotModel(name).dof for scene in drawn)
    moving = [(scene, o) for scene in drawn for o in scene.obstacles if o.moving]
    assert len(moving) >= 2
    assert all(seen_coming(scene.initial_q, o, '', name) for scene, o in moving)
