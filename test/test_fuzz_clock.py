"""Time that misbehaves: /clock jumping back mid-motion, and twists stale when they arrive.

A simulation restarted while the controller runs (use_sim_time) sends /clock and joint states
from an earlier time. The last state the controller accepted is then stamped ahead of its
clock: it says where the arm was, and the new clock's states used to be refused as going
backwards until the clock caught up, while the controller kept commanding from the old state.
Now the watchdog ramps, counts the jump, forgets the old stamp and controls from the new states;
markers re-stamped on the new clock are taken, not refused as out of order.

The graph is driven by ``safety_graph.ClockDriver``: each period's inputs, then /clock, then
the period's command, all waited for; nothing depends on wall time.
"""

import math

from geometry_msgs.msg import TwistStamped
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp_ros import conversions
from hqp_dmp_ros.obstacle_tracker import ObstacleTracker
import numpy as np
import pytest
from ros_graph import Q0, RosGraph, START
from rosgraph_msgs.msg import Clock as ClockMsg
from safety_graph import check_commands, ClockDriver
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros

GOAL = START + np.array([-0.3, 0.3, 0.3])
OBSTACLE = START + np.array([0.0, -0.6, 0.0])


def _cycles(driver: ClockDriver, count: int) -> list[np.ndarray]:
    commands = []
    for _ in range(count):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        commands.append(driver.cycle())
    return commands


def _marker(center: np.ndarray, t: float) -> MarkerArray:
    return MarkerArray(markers=[conversions.ellipsoid_to_marker(
        Ellipsoid.sphere(center, 0.05), 0, conversions.seconds_to_stamp(t), ns='fuzz')])


def test_clock_jumping_back_mid_motion_ramps_counts_and_controls_from_the_new_states(
        graph: RosGraph) -> None:
    controller = graph.controller(mode='attractor')
    driver = graph.add(ClockDriver(graph, controller, Q0, start=5.0))
    robot = controller.controller.robot
    _cycles(driver, 3)
    driver.send(driver.goals, conversions.array_to_point(
        GOAL, conversions.seconds_to_stamp(driver.t)), 'goals_received')
    driver.send(driver.markers, _marker(OBSTACLE, driver.t), 'obstacle_messages_received')
    _cycles(driver, 60)
    before = driver.held.copy()
    assert np.max(np.abs(before)) > 0.1, 'not moving: a stop would prove nothing'
    distance_before = np.linalg.norm(robot.tool_position(driver.q) - GOAL)
    # The restarted simulation: its clock 3 s earlier, the arm where it is.
    driver.t = 2.0
    driver.clock.publish(ClockMsg(clock=conversions.seconds_to_stamp(driver.t)))
    assert graph.spin_until(lambda: abs(controller.get_clock().now().nanoseconds * 1e-9 - 2.0)
                            < 1e-9, 30.0)
    moved = OBSTACLE + np.array([0.0, -0.1, 0.0])
    driver.send(driver.markers, _marker(moved, driver.t), 'obstacle_messages_received')
    commands = _cycles(driver, 80)
    counters = controller.counters
    assert counters['clock_jumps_back'] == 1 and counters['watchdog_stops'] == 1
    # One state may come before the watchdog saw the jump; every later one is taken.
    assert counters['backwards_joint_states'] <= 1
    assert counters['rejected_obstacles'] == 0
    (held,) = controller.obstacle_tracker.obstacles(driver.t)
    np.testing.assert_allclose(held.center, moved)
    # The first command after the jump is the watchdog's ramp from the last one sent.
    step = robot.qdd_max[0] * controller.controller.dt
    np.testing.assert_allclose(commands[0], before - np.clip(before, -step, step), atol=1e-12)
    check_commands(np.array(driver.commands), robot.qd_max, step)
    assert controller._watchdog == 'ok'
    assert np.linalg.norm(robot.tool_position(driver.q) - GOAL) < distance_before - 0.02


def test_a_tracker_takes_re_stamped_markers_after_its_clock_went_back_only() -> None:
    tracker = ObstacleTracker()
    sphere = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START, 0.1), 0,
                                             conversions.seconds_to_stamp(5.0))
    assert tracker.apply(MarkerArray(markers=[sphere]), 5.0) == []
    # The clock moving on: an earlier stamp is out of order.
    sphere.header.stamp = conversions.seconds_to_stamp(4.0)
    (problem,) = tracker.apply(MarkerArray(markers=[sphere]), 5.5)
    assert 'out of order' in problem
    # The clock itself went back: a new history.
    sphere.pose.position.x += 0.2
    sphere.header.stamp = conversions.seconds_to_stamp(1.0)
    assert tracker.apply(MarkerArray(markers=[sphere]), 1.0) == []
    (obstacle,) = tracker.obstacles(1.0)
    np.testing.assert_allclose(obstacle.center, START + [0.2, 0.0, 0.0])
    np.testing.assert_array_equal(obstacle.velocity, np.zeros(3))


@pytest.mark.parametrize('age', [0.5, math.inf])
def test_a_twist_stale_on_arrival_or_unstamped_is_refused_counted_and_moves_nothing(
        graph: RosGraph, age: float) -> None:
    controller = graph.controller(mode='tracking')
    driver = graph.add(ClockDriver(graph, controller, Q0, start=5.0))
    twists = driver.create_publisher(TwistStamped, '/hqp/twist_cmd', 10)
    assert graph.spin_until(lambda: twists.get_subscription_count() > 0, 30.0)
    _cycles(driver, 3)
    q_before = driver.q.copy()
    for _ in range(20):
        msg = TwistStamped()
        msg.header.frame_id = 'base_link'
        if math.isfinite(age):
            msg.header.stamp = conversions.seconds_to_stamp(driver.t - age)
        msg.twist.linear.y = 0.2
        driver.send(twists, msg, 'twists_received')
        _cycles(driver, 1)
    assert controller.counters['rejected_twists'] == 20
    np.testing.assert_allclose(driver.q, q_before, atol=1e-6)
    assert controller._reference != 'jogging /hqp/twist_cmd'
