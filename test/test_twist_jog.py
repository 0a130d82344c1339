"""Twist jogging: the core's ramp and frames, and /hqp/twist_cmd through the real graph."""

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from hqp_controller import rotations
from hqp_controller.twist_jog import JogConfig, TwistJog
import numpy as np
import pytest
from rclpy.node import Node
from ros_graph import RosGraph, SIM_TIME, START

DOWN = np.array([1.0, 0.0, 0.0, 0.0])


def test_fresh_twist_is_followed_and_a_stale_one_ramps_to_zero():
    jog = TwistJog(JogConfig(timeout=0.1, ramp=0.2))
    assert jog.reference(0.0, 0.01, START, DOWN) is None
    jog.command([0.1, 0.0, 0.0], [0.0, 0.0, 0.2], 'base_link', stamp=1.0, now=1.0)
    target = jog.reference(1.05, 0.01, START, DOWN)
    np.testing.assert_allclose(target.velocity, [0.1, 0.0, 0.0])
    np.testing.assert_allclose(target.angular_velocity, [0.0, 0.0, 0.2])
    np.testing.assert_allclose(target.position, START + [0.001, 0.0, 0.0])
    scales = [jog.speed_scale(t) for t in (1.1, 1.15, 1.2, 1.25, 1.3)]
    np.testing.assert_allclose(scales, [1.0, 0.75, 0.5, 0.25, 0.0], atol=1e-12)
    half = jog.reference(1.2, 0.01, START, DOWN)
    np.testing.assert_allclose(half.velocity, [0.05, 0.0, 0.0], atol=1e-12)
    assert jog.reference(1.3, 0.01, START, DOWN) is None
    assert not jog.active


def test_tool_frame_twist_is_rotated_and_the_reference_stays_near_the_tool():
    jog = TwistJog(JogConfig(lead=0.02, max_linear=0.5))
    # Along the tool's z (the approach axis): with the gripper down that is base -z.
    jog.command([0.0, 0.0, 2.0], [0.0, 0.0, 0.0], 'tool0', stamp=0.0, now=0.0)
    target = None
    for _ in range(100):  # the tool does not move: a blocked jog
        target = jog.reference(0.0, 0.01, START, DOWN)
    np.testing.assert_allclose(target.velocity, [0.0, 0.0, -0.5], atol=1e-12)
    np.testing.assert_allclose(target.position, START + [0.0, 0.0, -0.02], atol=1e-12)
    jog.command([0.0, 0.0, 0.0], [5.0, 0.0, 0.0], 'base_link', stamp=0.0, now=0.0)
    for _ in range(100):
        target = jog.reference(0.0, 0.01, START, DOWN)
    assert rotations.angle_between(target.orientation, DOWN) == pytest.approx(0.05, abs=1e-9)


@pytest.mark.parametrize('args, match', [
    (([0.0] * 3, [0.0] * 3, 'world', 0.0, 0.0), 'frame'),
    (([math.nan, 0.0, 0.0], [0.0] * 3, 'tool0', 0.0, 0.0), 'finite'),
    (([0.0] * 3, [0.0] * 3, 'base_link', 5.0, 1.0), 'ahead'),
])
def test_bad_twists_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        TwistJog().command(*args)
    with pytest.raises(ValueError, match='timeout'):
        JogConfig(timeout=0.0)


class Jogger(Node):
    """A user's node: publishes twists on sim time while ``jogging`` says so."""

    def __init__(self, context: Any, frame: str, linear: list, until: float) -> None:
        super().__init__('jogger', context=context, parameter_overrides=SIM_TIME)
        self.publisher = self.create_publisher(TwistStamped, '/hqp/twist_cmd', 10)
        self.frame, self.linear, self.until = frame, linear, until
        self.sent = 0
        self.status = []
        self.create_subscription(DiagnosticArray, '/hqp/status',
                                 lambda m: self.status.extend(m.status), 100)
        self.create_timer(0.01, self._tick)

    def _tick(self) -> None:
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        if 0.5 <= t < self.until:
            msg = TwistStamped()
            msg.header.stamp = now.to_msg()
            msg.header.frame_id = self.frame
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = self.linear
            self.publisher.publish(msg)
            self.sent += 1


def _tool_at(graph: RosGraph, sim: Any, t: float) -> np.ndarray:
    assert graph.spin_until(lambda: sim.sim_time >= t - 1e-9, 30.0), f'sim time {t} not reached'
    return sim.sim.tool0_pose()[0].copy()


@pytest.mark.ros
def test_twist_jog_in_the_graph_moves_then_ramps_to_a_stop_when_stale(graph: RosGraph):
    """Jog at 0.1 m/s along base y for 0.5 s of sim time, then no more twists.

    The last twist is stamped 0.99 s: stale from 1.09 s, its speed halved at 1.19 s, zero from
    1.29 s; the controller then holds where the jog left the tool.
    """
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='tracking')
    jogger = graph.add(Jogger(graph.context, 'base_link', [0.0, 0.1, 0.0], until=1.0))
    _tool_at(graph, sim, 0.45)
    speeds = {}
    for t in (0.9, 1.15, 1.19, 1.45, 2.0):
        before = _tool_at(graph, sim, t - 0.02)
        after = _tool_at(graph, sim, t)
        speeds[t] = (after - before) / 0.02
    moved = _tool_at(graph, sim, 2.0)
    assert jogger.sent >= 45
    np.testing.assert_allclose(speeds[0.9], [0.0, 0.1, 0.0], atol=0.01)
    assert 0.02 < speeds[1.19][1] < speeds[1.15][1] < 0.1
    assert np.linalg.norm(speeds[1.45]) < 1e-3
    assert moved[1] - START[1] == pytest.approx(0.1 * 0.5 + 0.1 * 0.2 / 2, abs=0.01)
    np.testing.assert_allclose(_tool_at(graph, sim, 2.5), moved, atol=1e-3)
    messages = [status.message for status in jogger.status]
    assert 'jogging /hqp/twist_cmd' in messages
    assert messages[-1] == 'holding position (no target yet)'
    assert controller.counters['rejected_twists'] == 0
    assert controller.counters['twists_received'] == jogger.sent


@pytest.mark.ros
@pytest.mark.parametrize('frame, linear', [('world', [0.0, 0.1, 0.0]),
                                           ('base_link', [math.nan, 0.1, 0.0])])
def test_bad_twists_in_the_graph_are_refused_counted_and_move_nothing(
        graph: RosGraph, frame: str, linear: list) -> None:
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='tracking')
    jogger = graph.add(Jogger(graph.context, frame, linear, until=1.0))
    held = _tool_at(graph, sim, 0.45)
    after = _tool_at(graph, sim, 1.2)
    assert jogger.sent >= 45
    assert graph.spin_until(
        lambda: controller.counters['twists_received'] == jogger.sent, 30.0), 'twists lost'
    assert controller.counters['rejected_twists'] == jogger.sent
    np.testing.assert_allclose(after, held, atol=1e-3)
    assert 'jogging /hqp/twist_cmd' not in [status.message for status in jogger.status]


@pytest.mark.ros
def test_tool_frame_jog_with_the_pose_stack_keeps_the_orientation(graph: RosGraph):
    sim = graph.sim(lockstep=True)
    graph.controller(mode='tracking', stack='pose_tracking')
    graph.add(Jogger(graph.context, 'tool0', [0.0, 0.0, 0.1], until=1.0))
    _, start_rotation = sim.sim.tool0_pose()
    start = _tool_at(graph, sim, 0.45)
    _, rotation = sim.sim.tool0_pose()
    moved = _tool_at(graph, sim, 1.6) - start
    _, end_rotation = sim.sim.tool0_pose()
    axis = np.asarray(rotation)[:, 2]
    assert np.linalg.norm(moved) > 0.04
    assert float(moved @ axis) / np.linalg.norm(moved) > 0.99
    error = np.linalg.norm(rotations.rotation_error(np.asarray(rotation),
                                                    np.asarray(end_rotation)))
    assert math.degrees(error) < 0.5
