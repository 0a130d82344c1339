"""Blocked reports: the goal not approached while an avoidance row binds, in the core and the node.

The core (``hqp_controller.blocked`` inside ``Controller.step``) names the obstacle whose rows hold
the arm; the controller node turns it into a WARN ``blocked by obstacle <ns/id>`` in
``/hqp/status`` and one log line when it starts.
"""

import math
import os
import subprocess
import sys
from typing import List

from diagnostic_msgs.msg import DiagnosticStatus
from hqp_controller.blocked import BlockedMonitor, JOINT_LIMITS, NO_PROGRESS
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Goal
import numpy as np
import pytest
from ros_graph import logged_warnings, RosGraph, User
from ur10_sim_bridge.sim import UR10Sim
from visualization_msgs.msg import Marker, MarkerArray

# config/scenarios/goal_on_obstacle.yaml: tool0 at (0.5, 0.5, -0.5), the goal inside a sphere.
Q_START = [0.5539, -0.1407, 1.5553, -2.0419, -1.589, 0.0]
GOAL = np.array([-0.5, 0.5, 0.5])
SPHERE = Ellipsoid.sphere(GOAL, 0.15, name='scenario/sphere_on_goal')


def run_core(stack: str, obstacles: List[Ellipsoid], seconds: float) -> List[dict]:
    """Close the loop Controller -> UR10Sim (kinematic) in process; diagnostics per tick."""
    controller = Controller(stack)
    sim = UR10Sim(mode='kinematic', q0=Q_START)
    sim.set_obstacles(obstacles)
    diagnostics = []
    for _ in range(int(seconds * 100)):
        t, q, _ = sim.state()
        output = controller.step(q, Goal(GOAL), obstacles, t, goal=GOAL)
        sim.set_command(output.command)
        sim.step(0.01)
        diagnostics.append(output.diagnostics)
    return diagnostics


def test_a_goal_inside_an_obstacle_is_reported_blocked_by_it() -> None:
    diagnostics = run_core('goal_attractor', [SPHERE], 8.0)
    blocked = [d['blocked_by'] for d in diagnostics]
    assert blocked[-1] == 'scenario/sphere_on_goal'
    # No tool0 can arrive at a goal inside the sphere: said from the first tick on, while the
    # arm still moves towards it, and without flicker once it rests on the surface.
    assert all(b == 'scenario/sphere_on_goal' for b in blocked)
    assert diagnostics[-1]['goal_distance'] > 0.15


def test_the_same_motion_without_the_obstacle_is_never_blocked() -> None:
    diagnostics = run_core('goal_attractor', [], 8.0)
    assert not any(d['blocked_by'] for d in diagnostics)
    assert diagnostics[-1]['goal_distance'] < 0.01


def test_an_obstacle_passed_on_the_way_is_not_a_block() -> None:
    # The sphere is beside the straight path: rows bind while the arm goes by, but it moves.
    beside = Ellipsoid.sphere([0.0, 0.75, 0.0], 0.12, name='scenario/beside')
    diagnostics = run_core('goal_attractor', [beside], 8.0)
    assert any(d['active_collision_avoidance'] for d in diagnostics)
    assert not any(d['blocked_by'] for d in diagnostics)


def test_monitor_needs_no_progress_and_no_motion_and_names_the_cause() -> None:
    monitor = BlockedMonitor(window=10, min_progress=0.01, tolerance=0.01)
    goal = np.array([1.0, 0.0, 0.0])
    still = np.zeros(3)
    # Stopped far from the goal with no row binding and no limit: a silent local minimum is
    # reported too, after a full window and not before.
    results = [monitor.update(still, goal, []) for _ in range(30)]
    assert not any(results[:9]) and set(results[9:]) == {NO_PROGRESS}
    # Rows bind in fewer than half of the ticks, a joint limit in most: the limit is named.
    monitor.reset()
    results = [monitor.update(still, goal, ['a/1'] if k % 3 == 0 else [],
                              [JOINT_LIMITS] if k % 3 else []) for k in range(30)]
    assert results[-1] == JOINT_LIMITS
    # Rows bind most of the time: blocked by the most frequent source.
    monitor.reset()
    results = [monitor.update(still, goal, ['a/1', 'a/1', 'b/2'] if k % 4 else ['b/2'])
               for k in range(30)]
    assert results[-1] == 'b/2'
    # Moving (going around the obstacle) releases it, without getting closer.
    assert monitor.update(still + [0.0, 0.02, 0.0], goal, ['b/2']) == ''
    # A moving arm that binds rows is not blocked either, for ``patience`` windows; moving
    # on without ever coming closer it is (circling), until it beats its best distance.
    monitor.reset()
    results = [monitor.update([0.0, 0.002 * k, 0.0], goal, ['a/1']) for k in range(60)]
    assert not any(results[:40]) and set(results[40:]) == {NO_PROGRESS}
    assert monitor.update([0.5, 0.0, 0.0], goal, ['a/1']) == ''
    # An arm converging at 1 / window is arriving, however little it covers near the goal.
    monitor.reset()
    assert not any(monitor.update(goal - [0.05 * math.exp(-0.1 * k), 0.0, 0.0], goal, [])
                   for k in range(400))
    # Within the tolerance of the goal nothing blocks.
    monitor.reset()
    assert not any(monitor.update(goal - [0.005, 0.0, 0.0], goal, ['a/1']) for _ in range(30))
    with pytest.raises(ValueError, match='window'):
        BlockedMonitor(window=1)
    with pytest.raises(ValueError, match='patience'):
        BlockedMonitor(patience=0)


def test_an_arm_creeping_too_slowly_to_arrive_while_held_is_blocked() -> None:
    monitor = BlockedMonitor(window=10, min_progress=0.01, tolerance=0.01, arrival=30)
    goal = np.array([1.0, 0.0, 0.0])
    # 1.8 cm closer a window (more than ``min_progress``: it progresses and moves), 1 m away,
    # a row holding it: 55 windows to go at that rate, more than 30.
    # Judged on two windows (a steady creep is not speeding up), so from the 21st tick on.
    creep = [monitor.update([0.002 * k, 0.0, 0.0], goal, ['a/1']) for k in range(40)]
    assert not any(creep[:20]) and set(creep[20:]) == {'a/1'}
    # Picking up speed (5.4 cm a window: 17 windows to go) releases it once a window shows it,
    # and it stays released.
    fast = [monitor.update([0.08 + 0.006 * k, 0.0, 0.0], goal, ['a/1']) for k in range(1, 40)]
    assert fast[0] == 'a/1' and not any(fast[10:])
    # The same creep with no row or limit holding it is not blocked: nothing says it is held.
    monitor.reset()
    assert not any(monitor.update([0.002 * k, 0.0, 0.0], goal, []) for k in range(60))
    # Fast enough to arrive within ``arrival`` windows: not blocked, rows or not.
    monitor.reset()
    assert not any(monitor.update([0.006 * k, 0.0, 0.0], goal, ['a/1']) for k in range(60))
    # A minimum-jerk movement of 10 windows to a goal 2 m away covers 0.9 % of its path (1.7
    # cm) in its first window, 55 windows to go at that rate, held by rows all along: speeding
    # up, then fast, so never creeping.
    monitor.reset()
    tau = np.arange(101) / 100.0
    path = 2.0 * (10.0 * tau ** 3 - 15.0 * tau ** 4 + 6.0 * tau ** 5)
    assert not any(monitor.update([s, 0.0, 0.0], 2.0 * goal, ['a/1']) for s in path)
    # ``arrival`` = inf turns the test off.
    monitor = BlockedMonitor(window=10, arrival=math.inf)
    assert not any(monitor.update([0.002 * k, 0.0, 0.0], goal, ['a/1']) for k in range(60))
    with pytest.raises(ValueError, match='arrival'):
        BlockedMonitor(arrival=1.0)


def test_a_new_goal_starts_the_window_over() -> None:
    monitor = BlockedMonitor(window=10)
    for _ in range(20):
        monitor.update(np.zeros(3), [1.0, 0.0, 0.0], ['a/1'])
    assert monitor.blocked_by == 'a/1'
    assert monitor.update(np.zeros(3), [0.0, 1.0, 0.0], ['a/1']) == ''
    assert not any(monitor.update(np.zeros(3), [0.0, 1.0, 0.0], ['a/1']) for _ in range(8))


def _send(user: User) -> None:
    """Publish the sphere (unstamped) and the goal on it."""
    marker = Marker(action=Marker.ADD, type=Marker.SPHERE, ns='scenario', id=3)
    marker.header.frame_id = 'base_link'
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = GOAL.tolist()
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = 0.3
    user.obstacle_pub.publish(MarkerArray(markers=[marker]))
    user.send_goal(GOAL)


def test_the_node_says_blocked_by_obstacle_in_its_status_and_logs_it_once() -> None:
    graph = RosGraph()
    try:
        sim = graph.sim(initial_q=Q_START, lockstep=True)
        controller = graph.controller(mode='attractor', stack='goal_attractor')
        user = graph.user(sim_time=False, name='blocked_user')
        logged = logged_warnings(controller)
        assert graph.spin_until(lambda: bool(user.status), 30.0)
        _send(user)
        assert graph.spin_until(lambda: controller.obstacles_held == 1 and sim.sim_time > 0.0,
                                30.0)
        _send(user)

        def blocked() -> bool:
            return bool(user.status) and user.status[-1].message.startswith(
                'blocked by obstacle scenario/3')

        assert graph.spin_until(lambda: blocked() and sim.sim_time > 6.0, 240.0)
        last = user.status[-1]
        assert last.level == DiagnosticStatus.WARN
        values = {kv.key: kv.value for kv in last.values}
        assert values['blocked_by'] == 'scenario/3'
        assert float(values['goal_distance']) > 0.15
        # It was said once in the log, not every tick.
        assert sum(m.startswith('blocked by obstacle scenario/3') for m in logged) == 1
        assert sum(user.contacts) == 0
        # The goal is inside the sphere: from the goal on, no status said the arm was simply
        # on its way to it (each one attracting to the goal said blocked, as a WARN).
        on_the_way = [s for s in user.status if 'attracting' in s.message]
        assert on_the_way and all(s.level == DiagnosticStatus.WARN
                                  and s.message.startswith('blocked by obstacle scenario/3')
                                  for s in on_the_way)
        assert not math.isnan(float(values['goal_distance']))
    finally:
        graph.close()


def test_a_tie_between_blockers_names_the_same_one_in_every_process() -> None:
    """The blocker named (``/hqp/status``) does not depend on the process's string hashing."""
    code = ('from hqp_controller.blocked import most_frequent; '
            "print(most_frequent([('scenario/2', 'environment/pedestal', 'self/a-b'), "
            "('self/a-b', 'environment/pedestal', 'scenario/2')]))")
    named = set()
    for seed in range(5):
        environment = dict(os.environ, PYTHONHASHSEED=str(seed))
        named.add(subprocess.run([sys.executable, '-c', code], env=environment, check=True,
                                 capture_output=True, text=True).stdout.strip())
    assert named == {'scenario/2'}
