"""Goals that cannot be reached are said to be, and fields that go nowhere are given up.

``hqp_controller.blocked.occupying`` names the obstacle that keeps tool0 from its goal (inside it,
or nearer its surface than the avoidance rows let tool0 come); ``Controller.step`` reports it as
``blocked_by`` at once. ``FieldTask``'s ``stall_time`` gives up a field that holds tool0 without
bringing it closer to its goal. The scene cases run sweep scenes of ``hqp-dmp sweep`` (real sim,
controller and DMP generator in lockstep, fixed seeds) that failed silently before.
"""

from hqp_controller.blocked import BlockedMonitor, occupying
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import UR10Model
from hqp_controller.targets import Goal
from hqp_controller.tasks.base import TickState
from hqp_controller.tasks.field import FieldTask, STALL_PROGRESS
import numpy as np
import pytest

Q = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
DT = 0.01


def test_occupying_names_the_obstacle_nearest_a_goal_too_close_to_reach() -> None:
    goal = np.array([0.5, 0.2, 0.4])
    inside = Ellipsoid(center=goal + [0.05, 0.0, 0.0], semi_axes=np.array([0.2, 0.1, 0.15]),
                       name='scenario/inside')
    near = Ellipsoid.sphere(goal + [0.0, 0.0, -0.15], 0.1, name='scenario/near')
    far = Ellipsoid.sphere(goal + [0.0, 0.5, 0.0], 0.1, name='scenario/far')
    # ``near``'s surface is 5 cm from the goal: closer than 5.7 cm, out of reach.
    assert occupying(goal, ObstacleSet([far, near]), 0.057) == 'scenario/near'
    assert occupying(goal, ObstacleSet([far, near, inside]), 0.057) == 'scenario/inside'
    assert occupying(goal, ObstacleSet([far, near]), 0.04) == ''
    # The tracker's margin is kept clear too.
    padded = Ellipsoid(center=goal + [0.0, 0.0, -0.15], semi_axes=np.full(3, 0.1),
                       name='scenario/near', margin=0.02)
    assert occupying(goal, ObstacleSet([padded]), 0.04) == 'scenario/near'
    assert occupying(goal, ObstacleSet([far]), 0.057) == ''
    assert occupying(goal, ObstacleSet(), 0.057) == ''
    assert occupying(goal, ObstacleSet([inside]), 0.0) == ''


def test_the_goal_clearance_is_what_the_avoidance_rows_keep_of_tool0() -> None:
    # table_4_4_smooth: wrist_3's capsule (4.7 cm) ends at tool0, plus the 2 cm safety distance,
    # less the monitor's 1 cm tolerance; table_4_3 has no avoidance rows: nothing is occupied.
    assert Controller('table_4_4_smooth').goal_clearance == pytest.approx(0.057)
    assert Controller('table_4_3').goal_clearance <= 0.0


def test_an_occupied_goal_blocks_at_once_and_the_block_ends_when_it_leaves() -> None:
    monitor = BlockedMonitor(window=10)
    goal = np.array([1.0, 0.0, 0.0])
    moving = [np.array([0.01 * k, 0.0, 0.0]) for k in range(40)]
    # Approaching steadily, yet blocked from the first tick: the goal cannot be reached.
    assert all(monitor.update(p, goal, [], (), 'scenario/3') == 'scenario/3'
               for p in moving[:20])
    # The obstacle leaves: the arm, still approaching, is judged afresh and not blocked.
    assert not any(monitor.update(p, goal, [], (), '') for p in moving[20:])
    # At the goal nothing blocks, occupied or not (an obstacle that arrives after the arm).
    assert monitor.update(goal, goal, [], (), 'scenario/3') == ''


def test_a_stream_that_brings_tool0_no_closer_is_given_up_until_it_gets_closer() -> None:
    robot = UR10Model()
    tool = robot.tool_position(Q)
    sphere = Ellipsoid.sphere(tool + [0.18, 0.0, 0.0], 0.1, name='scenario/s')
    goal = tool + [0.5, 0.05, 0.0]

    def rows(task: FieldTask, q: np.ndarray, t: float, aim: np.ndarray = goal) -> bool:
        """Whether ``task`` acts at ``q`` and time ``t``, attracted to ``aim``."""
        task.rows(TickState(robot, robot.forward(q), np.zeros(6), Goal(aim), [sphere], t, DT,
                            0.2, aim))
        return task.active

    stalling = FieldTask(kind='stream', gain=0.05, danger_distance=0.1, stall_time=0.5)
    kept = FieldTask(kind='stream', gain=0.05, danger_distance=0.1)
    times = np.arange(0.0, 1.0, DT)
    # tool0 held still (the rows above pin it): the stream acts for 0.5 s, then gives up.
    active = [rows(stalling, Q, t) for t in times]
    assert all(active[:50]) and not any(active[51:])
    assert all(rows(kept, Q, t) for t in times)
    # Moved closer to the goal by the levels below, it acts again.
    closer = Q.copy()
    for _ in range(100):
        offset = goal - robot.tool_position(closer)
        if np.linalg.norm(offset) < 0.5 - 2 * STALL_PROGRESS - 0.01:
            break
        closer = closer + np.linalg.pinv(robot.tool_jacobian(closer)) @ (0.2 * offset)
    distance = np.linalg.norm(goal - robot.tool_position(closer))
    assert distance < np.linalg.norm(goal - tool) - STALL_PROGRESS
    assert rows(FieldTask(kind='stream', gain=0.05, danger_distance=0.1), closer, 1.0)
    assert rows(stalling, closer, 1.0)
    # A new goal re-arms it too.
    again = FieldTask(kind='stream', gain=0.05, danger_distance=0.1, stall_time=0.5)
    assert not any([rows(again, Q, t) for t in times][51:])
    assert rows(again, Q, 1.0, goal + [0.0, 0.1, 0.0])
    with pytest.raises(ValueError, match='stall_time'):
        FieldTask(kind='stream', stall_time=-1.0)


def test_an_arm_creeping_along_an_obstacle_to_a_local_minimum_is_blocked_by_it() -> None:
    monitor = BlockedMonitor(window=100)
    goal = np.array([1.0, 0.0, 0.0])
    t = np.arange(600) * 0.01
    # Sliding along the sphere's surface towards its point nearest the goal, 0.3 m short of it:
    # it keeps getting closer (and moving) every window, ever more slowly.
    creeping = [monitor.update(goal - [0.3 + 0.4 * np.exp(-0.7 * s), 0.0, 0.0], goal,
                               ['scenario/s']) for s in t]
    assert creeping[-1] == 'scenario/s'
    first = creeping.index('scenario/s')
    assert 200 <= first and all(b == 'scenario/s' for b in creeping[first:])
    # The same approach held by the rows, converging on the goal itself, is arriving.
    monitor.reset()
    assert not any(monitor.update(goal - [0.7 * np.exp(-0.7 * s), 0.0, 0.0], goal,
                                  ['scenario/s']) for s in t)
    # And a creep with nothing holding it (a slowing free approach) is left to the other tests.
    monitor.reset()
    assert not any(monitor.update(goal - [0.3 + 0.4 * np.exp(-0.7 * s), 0.0, 0.0], goal, [])
                   for s in t[:300])


@pytest.fixture(scope='module')
def sweep_rows() -> dict:
    """Two scenes of ``hqp-dmp sweep --seed 0`` (12 s), run in lockstep on the default stack."""
    from hqp_dmp import sweep
    return {index: sweep.sweep_one(0, index, 12.0, '') for index in (0, 5)}


def test_sweep_scene_with_the_goal_inside_an_ellipsoid_says_blocked_by_it(sweep_rows) -> None:
    # sweep_0_0000: the goal inside obstacle_0 (an ellipsoid, published as scenario/0); the arm
    # slid along its surface, creeping closer, and the status said "attracting" to the end.
    row = sweep_rows[0]
    assert row['goal_inside'] and not row['goal_free']
    assert not row['success'] and row['blocked_reported'] and not row['stuck']
    assert row['status_message'].startswith('blocked by obstacle scenario/0')
    assert row['summary']['blocked_by'] == ['scenario/0']
    assert row['contact_steps'] == 0


def test_sweep_scene_whose_stream_circled_an_obstacle_cluster_reaches_its_goal(sweep_rows):
    # sweep_0_0005 (tracking, 4 ellipsoids, 2 moving): the stream kept tool0 circling between
    # 0.7 and 1.1 m from the goal for the whole run; given up after 1 s without progress
    # (stall_time), the tracking level takes tool0 to the goal.
    row = sweep_rows[5]
    assert row['label'] == 'avoidable, goal free'
    assert row['success'] and row['goal_error_m'] < 0.01
    assert row['contact_steps'] == 0 and row['min_clearance_m'] > 0.0


def test_an_arm_pushed_away_from_its_goal_by_an_obstacle_is_blocked_by_it() -> None:
    # A moving obstacle drives tool0 back from 0.2 m to 0.5 m at 0.1 m/s (its rows active), then
    # leaves: the arm is moving all along, yet blocked while pushed, and released on the way
    # back once 1 cm closer than the farthest it was pushed.
    monitor = BlockedMonitor(window=100)
    goal = np.array([1.0, 0.0, 0.0])
    out = [monitor.update(goal - [0.2 + 0.1 * s, 0.0, 0.0], goal, ['scenario/3'])
           for s in np.arange(300) * 0.01]
    # Blocked from the first full window (1 s, 10 cm farther) on.
    assert not any(out[:99]) and all(b == 'scenario/3' for b in out[99:])
    back = [monitor.update(goal - [0.5 - 0.1 * s, 0.0, 0.0], goal, [])
            for s in np.arange(1, 40) * 0.01]
    assert back[:5] == ['scenario/3'] * 5 and back.index('') <= 11 and not any(back[11:])
    # Pushed back with no rows active (the arm's own detour) is left to the other tests.
    monitor.reset()
    assert not any(monitor.update(goal - [0.2 + 0.1 * s, 0.0, 0.0], goal, [])
                   for s in np.arange(300) * 0.01)
