"""Full poses through the real graph: /goal_pose to the DMP node, rotations in /dmp/target."""

import math

from geometry_msgs.msg import PoseStamped
from hqp_controller import rotations
from hqp_dmp_ros import conversions
from hqp_dmp_ros.qos import GOAL_QOS
import numpy as np
import pytest
from rclpy.node import Node
from ros_graph import RosGraph, SIM_TIME, START
from trajectory_msgs.msg import MultiDOFJointTrajectory

pytestmark = pytest.mark.ros


def test_goal_pose_is_planned_and_tracked_in_position_and_orientation(graph: RosGraph):
    sim = graph.sim(lockstep=True)
    graph.controller(mode='tracking', stack='pose_tracking')
    dmp = graph.dmp(demo='minimum_jerk', demo_duration=2.0, tau=2.0, orientation=True,
                    demo_goal_orientation=[0.0, 0.0, math.sin(0.25), math.cos(0.25)])
    user = graph.add(Node('pose_user', context=graph.context, parameter_overrides=SIM_TIME))
    publisher = user.create_publisher(PoseStamped, '/goal_pose', GOAL_QOS)
    targets = []

    def on_target(msg: MultiDOFJointTrajectory) -> None:
        position = conversions.msg_to_target(msg)[0]
        targets.append((position, conversions.msg_to_target_orientation(msg)))

    user.create_subscription(MultiDOFJointTrajectory, '/dmp/target', on_target, 100)
    assert graph.spin_until(lambda: sim.sim_time >= 0.2, 30.0)
    _, start_rotation = sim.sim.tool0_pose()
    start = rotations.from_matrix(np.asarray(start_rotation))
    turn = rotations.exp(np.array([0.0, 0.0, 0.5 * math.radians(40.0)]))
    goal_orientation = rotations.multiply(turn, start)
    goal = START + np.array([-0.2, 0.1, 0.15])
    publisher.publish(conversions.arrays_to_pose(goal, rotations.to_matrix(goal_orientation),
                                                 user.get_clock().now().to_msg()))
    assert graph.spin_until(lambda: sim.sim_time >= 3.5, 120.0)
    assert dmp.generator.finished
    position, rotation = sim.sim.tool0_pose()
    assert np.linalg.norm(position - goal) < 0.01
    reached = rotations.from_matrix(np.asarray(rotation))
    assert math.degrees(rotations.angle_between(reached, goal_orientation)) < 1.0
    final = targets[-1][1][0]
    assert math.degrees(rotations.angle_between(final, goal_orientation)) < 0.5
    # The planned orientation starts at the measured one and turns smoothly, no jump.
    assert math.degrees(rotations.angle_between(targets[0][1][0], start)) < 0.5
    quaternions = np.array([q for _, (q, _) in targets])
    steps = [rotations.angle_between(a, b) for a, b in zip(quaternions[1:], quaternions[:-1])]
    assert math.degrees(max(steps)) < 1.0
    assert np.linalg.norm(targets[-1][1][1]) < 1e-2
