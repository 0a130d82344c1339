"""The controller node on wall time keeps its rate through stalls (issue 9), over real rclpy.

The test thread spins the graph and, every 150 ms, blocks for 45 ms: a stall of 4.5 periods,
as this shared VM produces on its own a few times a second. With catch-up the node still sends
one command per period of wall time, each within the acceleration bound of the one before; a
plain timer (``max_catch_up: 0``) drops the periods it was late for.
"""

import time

from hqp_controller.obstacles import Ellipsoid
from hqp_dmp import conversions as cv
import numpy as np
import pytest
from ros_graph import Q0, START
from safety_graph import check_commands, Graph

pytestmark = pytest.mark.ros

STALLS = 20
STALL_S = 0.045


@pytest.fixture
def graph() -> Graph:
    built = Graph()
    yield built
    built.close()


def _run_with_stalls(graph: Graph, max_catch_up: int) -> tuple[object, object, int, float]:
    controller = graph.controller(sim_time=False, mode='attractor', state_timeout=0.5,
                                  max_catch_up=max_catch_up)
    user = graph.user(sim_time=False)
    names = list(controller.controller.robot.joint_names)
    user.create_timer(0.008, lambda: user.joint_pub.publish(cv.arrays_to_joint_state(
        names, np.array(Q0), np.zeros(6), user.stamp())))
    assert graph.spin_until(lambda: len(user.commands) > 5, 20.0)
    user.send_goal(START + np.array([-0.2, 0.1, 0.2]))
    user.obstacle_pub.publish(cv.MarkerArray(markers=[cv.ellipsoid_to_marker(
        Ellipsoid.sphere(START + np.array([-0.1, 0.15, 0.05]), 0.06), 0, user.stamp())]))
    graph.spin_until(lambda: False, 0.2)
    first, started = len(user.commands), time.monotonic()
    for _ in range(STALLS):
        graph.spin_until(lambda: False, 0.15)
        time.sleep(STALL_S)
    graph.spin_until(lambda: False, 0.15)
    elapsed = time.monotonic() - started
    # Commands published up to now arrive within a few spins.
    graph.spin_until(lambda: False, 0.1)
    return controller, user, len(user.commands) - first, elapsed


def test_stalls_are_caught_up_and_every_command_is_bounded(graph: Graph) -> None:
    # A cap well above the stalls made here, so that the machine's own (up to 230 ms seen)
    # are caught up too and cannot make the count fall short.
    controller, user, count, elapsed = _run_with_stalls(graph, max_catch_up=30)
    dt = controller.controller.dt
    expected = elapsed / dt
    assert count >= 0.97 * expected - 3, f'{count} commands in {elapsed:.2f} s'
    robot = controller.controller.robot
    commands = np.array([c for _, c in user.commands])
    check_commands(commands, robot.qd_max, robot.qdd_max[0] * dt)
    assert np.max(np.abs(commands)) > 0.05, 'the arm was not commanded to move'
    # Each stall of 4.5 periods leaves at least 3 cycles to catch up.
    assert user.count('loop_caught_up') >= 3 * STALLS
    assert user.count('loop_stalls') >= STALLS
    assert float(user.values()['loop_worst_lateness_ms']) >= 30.0


def test_without_catch_up_the_stalled_periods_are_lost(graph: Graph) -> None:
    controller, user, count, elapsed = _run_with_stalls(graph, max_catch_up=0)
    expected = elapsed / controller.controller.dt
    assert count <= expected - 2 * STALLS, f'{count} commands in {elapsed:.2f} s'
    assert user.count('loop_skipped') >= 3 * STALLS
    assert user.count('loop_caught_up') == 0
