"""Following a detour in time: corners, an arm pushed about while planning, a held path.

The classes of seed 59's misses (bench/results/goals_s7.md): a zig-zag path followed at a
fifth of its speed (the arm lagging at every corner), planning started over whenever a blocked
arm was pushed about, and a detour held by an obstacle that the status called "following".
Real Pinocchio kinematics and the real planner; the arm follows the reference exactly, or is
held still.
"""

import json
import os

from diagnostic_msgs.msg import DiagnosticStatus
from hqp_controller.blocked import NO_PROGRESS
from hqp_controller.detour import Detour, DetourConfig, FOLLOWING, PLANNING
from hqp_controller.detour_path import TimedPath
from hqp_controller.detour_progress import DetourProgress
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_controller.targets import Goal, JointTarget
from hqp_controller.tasks.base import TickState
from hqp_controller.tasks.field import FieldTask
from hqp_dmp.sweep import run_scene
from hqp_dmp_ros.controller_status import status_level
import numpy as np
import pytest

DATA = os.path.join(os.path.dirname(__file__), 'data')
DT = 0.01
Q_START = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])


def _follow(path: TimedPath, deceleration: float) -> np.ndarray:
    """Run the follower's rate law on ``path``; the reference (T, n) rad at each tick."""
    tau = rate = 0.0
    points = [path.point(0.0)]
    for _ in range(100000):
        if tau >= path.total:
            return np.array(points)
        rate = min(1.0, rate + deceleration * DT, path.rate_limit(tau, deceleration))
        tau = min(path.total, tau + rate * DT)
        points.append(path.point(tau))
    raise AssertionError('the path was not followed to its end')


def test_corners_are_taken_at_a_velocity_step_the_arm_follows_within_the_lag():
    robot = RobotModel()
    # A zig-zag of reversals at the shoulder and elbow, as RRT steps make them.
    path = np.array([Q_START + [0.3 * (k % 2), -0.3 * (k % 2), 0.2 * k, 0, 0, 0]
                     for k in range(8)])
    lag = 0.05
    timed = TimedPath(path, robot.qd_max, robot.qdd_max, lag)
    assert len(timed.corner_rates) == 6 and np.all(timed.corner_rates < 1.0)
    reference = _follow(timed, 0.8)
    velocity = np.diff(reference, axis=0) / DT
    steps = np.abs(np.diff(velocity, axis=0))
    # Within a tick's ramp, each step is one the acceleration bound absorbs within the lag.
    allowed = np.sqrt(2.0 * robot.qdd_max * lag) + 0.8 * robot.qd_max * DT + 1e-9
    assert np.all(steps <= allowed)
    assert np.all(np.abs(velocity) <= robot.qd_max + 1e-9)
    np.testing.assert_allclose(reference[-1], path[-1])
    # Without the corner rates, the same path at full rate steps by up to 2 qd_max at once.
    straight = TimedPath(path[[0, -1]], robot.qd_max, robot.qdd_max, lag)
    assert straight.corner_rates.size == 0 and straight.rate_limit(0.0, 0.8) > 0.0


def test_a_repeated_waypoint_is_no_stop():
    robot = RobotModel()
    path = np.array([Q_START, Q_START, Q_START + 0.5, Q_START + 0.5, Q_START + 1.0])
    timed = TimedPath(path, robot.qd_max, robot.qdd_max, 0.05)
    assert len(timed.path) == 3
    # Two collinear segments: a corner without a velocity step, taken at full rate.
    np.testing.assert_allclose(timed.corner_rates, [1.0])


def test_a_path_that_does_not_get_on_is_blocked_by_what_held_it():
    progress = DetourProgress(100, DT)
    tau = 0.0
    for _ in range(200):
        tau += 0.9 * DT
        assert progress.update(tau, ('scenario/1',), ()) == ''
    blocked = ''
    for _ in range(150):
        tau += 0.05 * DT
        blocked = progress.update(tau, ('scenario/1', 'scenario/1'), ('joint_limits',))
    assert blocked == 'scenario/1'
    # Held at 0.3 of the speed: still blocked (hysteresis), at 0.5 released.
    for _ in range(150):
        tau += 0.3 * DT
        assert progress.update(tau, (), ()) == 'scenario/1'
    for _ in range(150):
        tau += 0.5 * DT
        blocked = progress.update(tau, (), ())
    assert blocked == ''
    for _ in range(150):
        blocked = progress.update(tau, (), ())
    assert blocked == NO_PROGRESS
    with pytest.raises(ValueError):
        DetourProgress(1, DT)


def _scene():
    robot = RobotModel()
    tool = robot.forward(Q_START).tool_position
    goal = robot.forward(Q_START + [0.9, 0.3, -0.4, 0.0, 0.0, 0.0]).tool_position
    middle = 0.5 * (tool + goal) + [0.0, 0.0, 0.05]
    return robot, tool, [Ellipsoid.sphere(middle, 0.1)], goal


def _planning(detour, robot, tool, obstacles, goal):
    """Feed 'blocked' at rest until the detour plans; the time."""
    t = 0.0
    while detour.status != PLANNING:
        assert detour.reference(Q_START, tool, goal, obstacles, 'scenario/0', t, DT) is None
        t += DT
        assert t < 2.0
    return t


def test_planning_goes_on_while_the_blocked_arm_is_pushed_about_and_starts_where_it_is():
    robot, tool, obstacles, goal = _scene()
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=5), robot)
    t = _planning(detour, robot, tool, obstacles, goal)
    pushed = Q_START + [0.0, 0.0, 0.0, 0.4, 0.0, 0.0]
    reference = None
    for _ in range(5000):
        reference = detour.reference(pushed, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        if detour.status != PLANNING:
            break
    assert detour.status == FOLLOWING and detour.planned == 1 and reference is not None
    # The path starts from where the arm was pushed to.
    assert np.max(np.abs(reference.q - pushed)) < 0.05


def _ticks_to_plan(robot, tool, obstacles, goal):
    """Ticks of planning the arm held at ``Q_START`` takes to follow (the planner is seeded)."""
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=50), robot)
    t = _planning(detour, robot, tool, obstacles, goal)
    for ticks in range(1, 5000):
        detour.reference(Q_START, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        if detour.status != PLANNING:
            assert detour.status == FOLLOWING
            return ticks
    raise AssertionError('no plan')


def _swung_when_found(robot, tool, obstacles, goal, ticks, swung):
    """Return a detour whose arm is at ``swung`` on the tick its plan is found, and the time."""
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=50), robot)
    t = _planning(detour, robot, tool, obstacles, goal)
    for tick in range(1, ticks + 1):
        q = swung if tick == ticks else Q_START
        assert detour.reference(q, tool, goal, obstacles, 'scenario/0', t, DT) is None
        t += DT
    return detour, t


def test_a_plan_the_swinging_arm_cannot_join_is_kept_until_it_swings_back():
    # Seed 71 scene 431: a blocked arm's wrist swung to and fro by 0.3-0.5 rad; each plan
    # found while it was far out of the start was dropped at once, seven in 8 s.
    robot, tool, obstacles, goal = _scene()
    swung = Q_START + [-0.6, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Where tool0 passes on the way back from the swing: the straight way there is not free.
    between = robot.forward(Q_START + [-0.3, 0.0, 0.0, 0.0, 0.0, 0.0]).tool_position
    obstacles = obstacles + [Ellipsoid.sphere(between, 0.06)]
    ticks = _ticks_to_plan(robot, tool, obstacles, goal)
    detour, t = _swung_when_found(robot, tool, obstacles, goal, ticks, swung)
    for _ in range(20):
        assert detour.reference(swung, tool, goal, obstacles, 'scenario/0', t, DT) is None
        t += DT
    assert detour.status == PLANNING and detour.planned == 1
    reference = detour.reference(Q_START, tool, goal, obstacles, 'scenario/0', t, DT)
    assert detour.status == FOLLOWING and detour.planned == 1 and reference is not None
    # Kept for ``after`` (0.5 s) only: an arm that stays out is planned for again, uncounted.
    detour, t = _swung_when_found(robot, tool, obstacles, goal, ticks, swung)
    for _ in range(49):
        detour.reference(swung, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
    assert detour.status == PLANNING
    detour.reference(swung, tool, goal, obstacles, 'scenario/0', t, DT)
    assert detour.status == '' and detour.planned == 0 and detour.failed == 0


def test_an_arm_that_gets_going_on_its_own_ends_the_planning_uncounted():
    robot, tool, obstacles, goal = _scene()
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=5), robot)
    t = _planning(detour, robot, tool, obstacles, goal)
    moved = Q_START + [0.0, 0.0, 0.0, 0.4, 0.0, 0.0]
    assert detour.reference(moved, tool, goal, obstacles, '', t, DT) is None
    assert detour.status == '' and detour.planned == 0


def test_a_held_detour_is_reported_blocked_by_the_obstacle_holding_it():
    robot, tool, obstacles, goal = _scene()
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=200, stall_time=5.0), robot)
    t = 0.0
    while detour.status != FOLLOWING:
        detour.reference(Q_START, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        assert t < 5.0
    reports = []
    for _ in range(300):
        detour.reference(Q_START, tool, goal, obstacles, '', t, DT)
        reports.append(detour.note(('scenario/0',), ()))
        t += DT
    assert detour.status == FOLLOWING and reports[0] == '' and reports[-1] == 'scenario/0'
    # Not following: nothing to report.
    detour.reset()
    assert detour.note(('scenario/0',), ()) == ''


def test_the_status_of_a_held_detour_is_a_warn_naming_the_obstacle():
    counters = {'other_command_publishers': 0, 'other_joint_state_publishers': 0}
    level, message = status_level(True, 'ok', 'attracting to /goal', False,
                                  {'blocked_by': 'scenario/2', 'detour': FOLLOWING}, counters,
                                  '/cmd')
    assert level == DiagnosticStatus.WARN
    assert message.startswith('blocked by obstacle scenario/2') and 'detour' in message


def test_a_zigzag_detour_of_a_frozen_sweep_scene_is_followed_in_time():
    """Seed 59's scene 310 (frozen in test/data), lockstep with the default stack, 18 s.

    Its detour (planned at 6.5 s, 36 segments of RRT steps) was followed at a fifth of the path
    speed, the arm lagging at every corner, and was still under way at the end, 0.30 m short.
    Taken at corner rates the arm follows, on a path with corners cut, it arrives.
    """
    with open(os.path.join(DATA, 'detour_scene_59_0310.json'), encoding='utf-8') as stream:
        job = json.load(stream)
    row = run_scene(job)
    assert row['summary']['detours_planned'] >= 1
    assert row['success'] and row['goal_error_m'] < 0.01
    assert row['contact_steps'] == 0 and row['min_clearance_m'] > 0.0


def _arm_step(q, qd, reference, robot, gain=2.0):
    """Step the arm under the joint tracking law (Eq. 3.4 in joint space) within qdd_max.

    Returns the next (q, qd): qd moves towards qd_t + gain (q_t - q) by at most qdd_max dt.
    """
    wanted = reference.qd + gain * (reference.q - q)
    qd = qd + np.clip(wanted - qd, -robot.qdd_max * DT, robot.qdd_max * DT)
    return q + qd * DT, qd


def test_an_arm_carried_past_the_start_of_its_path_closes_in_and_follows_it():
    """Seed 67's scenes 163 and 278: an arm moving as its path starts is not given up.

    The arm, "at rest" within ``still``, had a wrist at 1.7-1.8 rad/s when its path started;
    its stop overshot the start by 0.4 rad, the reference waited (lag > ``lag``), and the path
    was given up after ``stall_time`` while the arm was closing in on it, though nothing held
    it (here 2.5 rad/s: the recovery takes longer than ``stall_time`` with margin). Its place
    along the path (path time less its lag) rises
    as it closes in: getting on, not stalled, and the path is followed to its end.
    """
    robot, tool, obstacles, goal = _scene()
    detour = Detour(DetourConfig(after=0.5, checks_per_tick=200), robot)
    t = 0.0
    reference = None
    while detour.status != FOLLOWING:
        reference = detour.reference(Q_START, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        assert t < 5.0
    q, qd = Q_START.copy(), np.array([0.0, 0.0, 0.0, 2.5, 0.0, 0.0])
    farthest, reports = 0.0, []
    for _ in range(1000):
        q, qd = _arm_step(q, qd, reference, robot)
        t += DT
        reference = detour.reference(q, robot.forward(q).tool_position, goal, obstacles, '',
                                     t, DT)
        reports.append(detour.note((), ()))
        if reference is None:
            break
        farthest = max(farthest, float(np.max(np.abs(q - reference.q))))
    assert farthest > detour.config.lag + 0.4
    assert detour.failed == 0 and detour.status == ''
    assert np.linalg.norm(robot.forward(q).tool_position - goal) < 0.01
    # An arm held where it is still stalls the path (test_detour.py: attempts run out).


def test_a_joint_target_rests_a_fading_field_at_once():
    """Seed 67's scene 278: a field fading out must not carry the arm off its detour.

    A stream field (``onset`` 0.5 s) active when a detour started faded out over half a second
    above the joint tracking, carrying the arm 0.9 rad off its path.
    """
    robot = RobotModel()
    kinematics = robot.forward(Q_START)
    tool = kinematics.tool_position
    sphere = Ellipsoid.sphere(tool + [0.12, 0.0, 0.0], 0.1)
    stream = FieldTask(kind='stream', danger_distance=0.3, onset=0.5)
    goal = Goal(tool + [0.4, 0.0, 0.0])
    for k in range(60):
        rows = stream.rows(TickState(robot, kinematics, np.zeros(6), goal, [sphere], k * DT,
                                     DT, 1.0, goal.position))
    assert stream.active and np.all(np.isfinite(rows.lower))
    joint = JointTarget(Q_START, np.zeros(6))
    rows = stream.rows(TickState(robot, kinematics, np.zeros(6), joint, [sphere], 0.6, DT, 1.0,
                                 goal.position))
    assert not stream.active and np.all(np.isinf(rows.lower)) and np.all(np.isinf(rows.upper))
