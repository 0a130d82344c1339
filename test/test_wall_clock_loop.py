"""The controller node on wall time keeps its deadlines through stalls (issue 9), over real rclpy.

The control loop is a thread of its own, so a busy executor thread does not stall it; what still
can is anything that holds the state it needs (the node's lock) or the CPU. The test holds the
lock for 45 ms, 20 times, each once the loop has run on time again and only after the loop has
seen the one before: a stall of 4.5 periods, as this shared VM produces on its own a few times a
second. With catch-up the missed cycles are run at once, each command within the
acceleration bound of the one before; a plain timer (``max_catch_up: 0``) skips them. What is
asserted are the loop's own counts; the command rate on a loaded machine is measured in
``bench/graph_realtime.py`` and ``bench/stall.py``.
"""

import time

from hqp_controller.obstacles import Ellipsoid
from hqp_dmp_ros import conversions
import numpy as np
import pytest
from ros_graph import Q0, RosGraph, START
from safety_graph import check_commands
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros

STALLS = 20
STALL_S = 0.045


def _run_with_stalls(graph: RosGraph, max_catch_up: int) -> tuple[object, object]:
    controller = graph.controller(sim_time=False, mode='attractor', state_timeout=0.5,
                                  max_catch_up=max_catch_up)
    user = graph.user(sim_time=False)
    names = list(controller.controller.robot.joint_names)
    user.create_timer(0.008, lambda: user.joint_pub.publish(conversions.arrays_to_joint_state(
        names, np.array(Q0), np.zeros(6), user.stamp())))
    assert graph.spin_until(lambda: len(user.commands) > 5, 20.0)
    user.send_goal(START + np.array([-0.2, 0.1, 0.2]))
    user.obstacle_pub.publish(MarkerArray(markers=[conversions.ellipsoid_to_marker(
        Ellipsoid.sphere(START + np.array([-0.1, 0.15, 0.05]), 0.06), 0, user.stamp())]))
    assert graph.spin_until(lambda: np.max(np.abs(user.commands[-1][1])) > 0.01, 20.0)
    stats = controller.loop_stats
    for _ in range(STALLS):
        # One stall at a time: the loop runs on time again, then the lock is held, then the
        # loop has seen the stall. (A machine that stalls the loop thread itself for longer than
        # the gap between two holds would otherwise merge them into one late wake-up.)
        cycles = stats.cycles
        assert graph.spin_until(lambda: stats.cycles >= cycles + 3, 30.0)
        stalls = stats.stalls
        with controller.state_lock:
            time.sleep(STALL_S)
        assert graph.spin_until(lambda: stats.stalls > stalls, 30.0), 'the loop saw no stall'
    stalls = stats.stalls
    assert graph.spin_until(lambda: user.count('loop_stalls') >= stalls, 30.0)
    return controller, user


def test_stalls_are_caught_up_and_every_command_is_bounded(graph: RosGraph) -> None:
    controller, user = _run_with_stalls(graph, max_catch_up=30)
    dt = controller.controller.dt
    robot = controller.controller.robot
    commands = np.array([c for _, c in user.commands])
    check_commands(commands, robot.qd_max, robot.qdd_max[0] * dt)
    assert np.max(np.abs(commands)) > 0.05, 'the arm was not commanded to move'
    # Each stall of 4.5 periods leaves at least 2 cycles to catch up, whatever its phase.
    assert user.count('loop_caught_up') >= 2 * STALLS
    assert user.count('loop_stalls') >= STALLS
    assert float(user.values()['loop_worst_lateness_ms']) >= 20.0


def test_without_catch_up_the_stalled_periods_are_lost(graph: RosGraph) -> None:
    controller, user = _run_with_stalls(graph, max_catch_up=0)
    assert user.count('loop_skipped') >= 2 * STALLS
    assert user.count('loop_caught_up') == 0
