"""Targets with a bad rotation, to a controller whose stack tracks the orientation.

A ``/dmp/target`` whose rotation or angular velocity is not finite used to be read after the
target's checks: its ``ValueError`` escaped to the callback guard, counted as a fault of the
node, and the fault ramp brought the arm to rest. It is a bad target like any other: refused,
counted in ``rejected_targets``, and the good target before it is still tracked.
"""

import math

from hqp_dmp_ros import conversions
import numpy as np
import pytest
from ros_graph import Q0, RosGraph
from safety_graph import check_commands, ClockDriver

pytestmark = pytest.mark.ros


def test_a_target_with_a_rotation_that_is_not_finite_is_refused_not_a_fault(
        graph: RosGraph) -> None:
    controller = graph.controller(mode='tracking', stack='pose_tracking')
    driver = graph.add(ClockDriver(graph, controller, Q0, start=1.0))
    robot = controller.controller.robot
    for _ in range(3):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    position, orientation = controller._end_effector.copy(), controller._orientation.copy()
    velocity = np.array([0.0, 0.05, 0.0])
    bad = [(np.array([math.nan, 0.0, 0.0, 1.0]), None),
           (np.array([1e300, 1e300, 0.0, 0.0]), None),
           (orientation, np.array([0.0, math.inf, 0.0]))]
    for k in range(60):
        t = driver.t
        target = position + velocity * (t - 1.0)
        stamp = conversions.seconds_to_stamp(t)
        if k % 4 == 3:
            rotation, omega = bad[(k // 4) % len(bad)]
            driver.send(driver.targets, conversions.target_to_msg(
                target, velocity, np.zeros(3), stamp, 'base_link', rotation, omega),
                'targets_received')
        else:
            driver.send(driver.targets, conversions.target_to_msg(
                target, velocity, np.zeros(3), stamp, 'base_link', orientation),
                'targets_received')
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    counters = controller.counters
    assert counters['rejected_targets'] == 15
    assert counters['callback_exceptions'] == 0 and not controller._faulted
    assert controller._reference == 'tracking /dmp/target'
    check_commands(np.array(driver.commands), robot.qd_max,
                   robot.qdd_max[0] * controller.controller.dt)
    # The good targets were followed: the tool moved along them.
    assert np.linalg.norm(robot.tool_position(driver.q) - position) > 0.01
