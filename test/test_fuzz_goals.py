"""Goals and feedback nobody should send, to the DMP node and to the controller's attractor.

Each is refused with its reason and counted, plans nothing, and a good goal after them is
planned as if they had never come: a goal that is not finite, beyond the reach, inside the
pedestal or below the floor (no tool gets there), in another frame; a /goal_pose whose
quaternion is not finite; end-effector feedback that is not finite. A zero or non-unit
quaternion is read as RViz does (zero: the identity; otherwise normalised).
"""

import math
from typing import Any

from hqp_dmp_ros import conversions
from hqp_dmp_ros.qos import GOAL_QOS
import numpy as np
import pytest
from ros_graph import Q0, RosGraph, START
from rosgraph_msgs.msg import Clock
from safety_graph import ClockDriver

pytestmark = pytest.mark.ros

GOOD = START + np.array([-0.2, 0.2, 0.1])
#: Each refused by the DMP node and the controller alike, with a word of the reason.
BAD_GOALS = [((math.nan, 0.5, 0.2), 'base_link', 'finite'),
             ((0.5, -math.inf, 0.2), 'base_link', 'finite'),
             ((1e300, 0.0, 0.0), 'base_link', 'reach'),
             ((0.0, 0.0, -0.6), 'base_link', 'pedestal'),
             ((0.1, 0.1, -1.21), 'base_link', 'floor'),
             ((0.5, 0.5, 0.2), 'world', 'frame')]


def _pose(position: Any, quaternion: Any, stamp: Any) -> conversions.PoseStamped:
    msg = conversions.arrays_to_pose(np.asarray(position, dtype=float), None, stamp)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion
    return msg


def _finite_targets(targets: list) -> bool:
    return all(np.all(np.isfinite(np.concatenate(t))) for t in targets)


def test_bad_goals_poses_and_feedback_are_refused_counted_and_plan_nothing(
        graph: RosGraph, capfd: Any) -> None:
    dmp = graph.dmp(orientation=True, demo='minimum_jerk', demo_duration=1.0, tau=1.0)
    user = graph.user()
    feedback = user.create_publisher(conversions.PoseStamped, '/hqp/end_effector', 10)
    goal_pose = user.create_publisher(conversions.PoseStamped, '/goal_pose', GOAL_QOS)
    targets: list = []
    user.create_subscription(conversions.MultiDOFJointTrajectory, '/dmp/target',
                             lambda m: targets.append(conversions.msg_to_target(m)), 100)
    assert graph.spin_until(lambda: user.goal_pub.get_subscription_count() > 0
                            and goal_pose.get_subscription_count() > 0
                            and feedback.get_subscription_count() > 0, 30.0)
    stamp = conversions.Time()
    # Feedback first, so that a goal that got through would be planned at once.
    for k, bad in enumerate(((math.nan, 0.5, 0.2), (0.5, 0.5, math.inf))):
        feedback.publish(conversions.arrays_to_pose(np.asarray(bad), None, stamp))
        assert graph.spin_until(lambda: dmp.rejected['feedback'] == k + 1, 30.0)
    feedback.publish(_pose(START, (math.nan, 0.0, 0.0, 1.0), stamp))
    assert graph.spin_until(lambda: dmp.rejected['feedback'] == 3, 30.0)
    feedback.publish(conversions.arrays_to_pose(START, None, stamp))
    refused = 0
    for position, frame, reason in BAD_GOALS:
        user.goal_pub.publish(conversions.array_to_point(np.asarray(position), stamp, frame))
        refused += 1
        assert graph.spin_until(lambda: dmp.rejected['goals'] == refused, 30.0), reason
    for quaternion in ((math.nan, 0.0, 0.0, 1.0), (0.0, math.inf, 0.0, 1.0)):
        goal_pose.publish(_pose(GOOD, quaternion, stamp))
        refused += 1
        assert graph.spin_until(lambda: dmp.rejected['goals'] == refused, 30.0), quaternion
    # Logged per kind: the bad feedback just before does not hide the goals.
    err = capfd.readouterr().err
    assert 'ignored feedback' in err and 'ignored goal' in err, err
    assert 'Traceback' not in err and 'RuntimeWarning' not in err, err
    for position, frame, reason in BAD_GOALS:
        with pytest.raises(ValueError, match=reason):
            dmp._check_goal(conversions.point_to_array(conversions.array_to_point(
                np.asarray(position), stamp, frame)))
    assert not targets, 'planned towards a refused goal'
    assert dmp.rejected['faults'] == 0
    # A zero quaternion is the identity, a non-unit one normalised: both planned, finitely.
    clock = user.create_publisher(Clock, '/clock', 10)
    now = [1.0]

    def tick() -> bool:
        # The DMP node runs on sim time: each wait moves /clock on by one period.
        now[0] += 0.01
        clock.publish(Clock(clock=conversions.seconds_to_stamp(now[0])))
        return True

    for quaternion in ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 3.0, 3.0)):
        count = len(targets)
        goal_pose.publish(_pose(GOOD, quaternion, stamp))
        assert graph.spin_until(lambda: tick() and len(targets) > count + 3, 30.0), quaternion
    assert _finite_targets(targets) and dmp.rejected['faults'] == 0


def test_the_attractor_refuses_goals_no_tool_reaches_and_keeps_the_good_one(
        graph: RosGraph) -> None:
    controller = graph.controller(mode='attractor')
    driver = graph.add(ClockDriver(graph, controller, Q0, start=1.0))
    stamp = conversions.seconds_to_stamp(driver.t)
    driver.send(driver.goals, conversions.array_to_point(GOOD, stamp), 'goals_received')
    for position, frame, _ in BAD_GOALS:
        driver.send(driver.goals, conversions.array_to_point(np.asarray(position), stamp, frame),
                    'goals_received')
    counters = controller.counters
    assert counters['rejected_goals'] == len(BAD_GOALS)
    assert counters['unreachable_goals'] == 3  # the far one, the pedestal and the floor
    np.testing.assert_array_equal(controller._goal.position, GOOD)
