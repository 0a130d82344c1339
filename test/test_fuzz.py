"""Invariants under random input (issue 9), seeded: every command finite, bounded, smooth, on time.

* ``Controller.step``: 12 000 ticks of states that jump and leave the joint limits, references
  that jump, run away or vanish, and up to a dozen obstacles of any shape and speed, some
  swallowing the arm; several stacks and safe exits.
* The running controller node over real rclpy: 1 200 ticks of a /clock this test drives, and
  between ticks random joint states, targets, goals, markers and parameter changes, valid and
  not, about 2 500 messages in all. Each tick must produce exactly one command before the next.
"""

import math
import time
from typing import Any

from hqp_controller.controller import Controller
from hqp_controller.node import COMMAND_TOPIC
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Goal, Target
from hqp_dmp import conversions as cv
from hqp_dmp.qos import GOAL_QOS
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_graph import Q0
from rosgraph_msgs.msg import Clock as ClockMsg
from safety_graph import check_commands, Graph
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

CORE_TICKS = 12_000
NODE_TICKS = 1_200
RADII = [0.1, 0.0, -0.1, math.nan, 0.3]  # marker radii, m: valid, zero, negative, NaN


def _random_obstacle(rng: np.random.Generator, near: np.ndarray) -> Ellipsoid:
    kind = rng.integers(4)
    center = near + rng.normal(scale=(0.05, 0.3, 1.0, 3.0)[kind], size=3)
    if rng.random() < 0.1:
        axes = np.full(3, rng.uniform(1.0, 5.0))  # swallows the whole arm
    elif rng.random() < 0.2:
        axes = rng.uniform(1e-3, 0.01, size=3)  # needle
    else:
        axes = rng.uniform(0.02, 0.4, size=3)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation *= np.sign(np.linalg.det(rotation))
    velocity = rng.normal(scale=(0.0, 0.3, 3.0)[rng.integers(3)], size=3)
    return Ellipsoid(center, axes, rotation, velocity)


def _random_reference(rng: np.random.Generator, tool: np.ndarray) -> Target | Goal | None:
    kind = rng.random()
    position = tool + rng.normal(scale=(0.01, 0.3, 2.0)[rng.integers(3)], size=3)
    if kind < 0.1:
        return None
    if kind < 0.5:
        return Goal(position)
    return Target(position, rng.normal(scale=(0.1, 1.0, 10.0)[rng.integers(3)], size=3))


def random_events(rng: np.random.Generator, robot: Any, q: np.ndarray,
                  reference: Target | Goal | None, obstacles: list[Ellipsoid], t: float,
                  dt: float) -> tuple[np.ndarray, Target | Goal | None, list[Ellipsoid], float]:
    """One tick's random events: state jumps, new references and obstacles, time jumps."""
    event = rng.random()
    if event < 0.05:
        q = q + rng.normal(scale=0.5, size=6)  # a jump in the measured state
    elif event < 0.08:
        q = rng.uniform(robot.q_min - 0.5, robot.q_max + 0.5)
    if rng.random() < 0.05:
        reference = _random_reference(rng, robot.tool_position(q))
    if rng.random() < 0.05:
        obstacles = [_random_obstacle(rng, robot.tool_position(q))
                     for _ in range(rng.integers(0, 13))]
    t += dt if rng.random() > 0.02 else rng.uniform(-1.0, 1.0)
    return q, reference, obstacles, t


def test_controller_step_invariants_over_random_inputs() -> None:
    rng = np.random.default_rng(20261212)
    configurations = [('table_4_4', 'predict'), ('table_4_4', 'zero'), ('table_4_3', 'hold'),
                      ('collision_avoidance', 'predict'), ('goal_attractor', 'zero')]
    ticks = 0
    while ticks < CORE_TICKS:
        stack, policy = configurations[rng.integers(len(configurations))]
        controller = Controller(stack, safe_exit=policy,
                                max_iterations=int(rng.choice([1, 3, 100])))
        robot, dt = controller.robot, controller.dt
        q = rng.uniform(robot.q_min * 0.5, robot.q_max * 0.5)
        controller.reset(q, rng.uniform(-robot.qd_max, robot.qd_max))
        previous = controller.previous_command
        tool = robot.tool_position(q)
        obstacles = [_random_obstacle(rng, tool) for _ in range(rng.integers(0, 13))]
        reference = _random_reference(rng, tool)
        t = 0.0
        for _ in range(400):
            q, reference, obstacles, t = random_events(rng, robot, q, reference, obstacles, t,
                                                       dt)
            output = controller.step(q, reference, obstacles, t)
            check_commands(output.command[None, :], robot.qd_max, robot.qdd_max[0] * dt,
                           previous)
            previous = output.command
            q = q + output.command * dt
            ticks += 1
    # Tick durations on such scenes are measured by bench/tick.py --load, not asserted here.
    print(f'{ticks} random ticks through Controller.step: all finite and within the bounds')


class Fuzzer(Node):
    """Drives the controller's clock and sends it random inputs between ticks."""

    def __init__(self, graph: Graph, joint_names: list[str]) -> None:
        super().__init__('fuzzer', context=graph.context)
        self.rng = np.random.default_rng(99)
        self.names = list(joint_names)
        self.inputs = 0
        self.clock = self.create_publisher(ClockMsg, '/clock', 10)
        self.joints = self.create_publisher(JointState, '/joint_states', 100)
        self.targets = self.create_publisher(cv.MultiDOFJointTrajectory, '/dmp/target', 100)
        self.goals = self.create_publisher(cv.PointStamped, '/goal', GOAL_QOS)
        self.markers = self.create_publisher(cv.MarkerArray, '/obstacles', 100)
        self.commands: list[np.ndarray] = []
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC,
                                 lambda m: self.commands.append(np.array(m.data)), 1000)
        self.q = np.array(Q0)

    def joint_state(self, t: float, valid: bool = True) -> JointState:
        rng = self.rng
        order = rng.permutation(6) if rng.random() < 0.5 else np.arange(6)
        if rng.random() < 0.3:
            self.q = self.q + rng.normal(scale=0.05, size=6)
        msg = JointState(name=[self.names[i] for i in order],
                         position=[float(self.q[i]) for i in order],
                         velocity=[float(v) for v in rng.normal(scale=0.5, size=6)])
        stamp = t if rng.random() > 0.05 else max(0.0, t - rng.uniform(0.0, 1.0))
        msg.header.stamp = cv.seconds_to_stamp(stamp)
        if not valid:
            broken = rng.integers(4)
            if broken == 0:
                msg.position[rng.integers(6)] = float(rng.choice([math.nan, math.inf]))
            elif broken == 1:
                msg.position = msg.position[:rng.integers(6)]
            elif broken == 2:
                msg.name = msg.name[1:] + ['gripper']
            else:
                msg.velocity = msg.velocity[:3]
        return msg

    def point(self) -> np.ndarray:
        rng = self.rng
        values = rng.normal(loc=(0.5, 0.5, -0.3), scale=rng.choice([0.05, 0.5, 3.0]), size=3)
        if rng.random() < 0.1:
            values[rng.integers(3)] = float(rng.choice([math.nan, math.inf, -math.inf]))
        return values

    def frame(self) -> str:
        return 'base_link' if self.rng.random() > 0.1 else str(self.rng.choice(['', 'world']))

    def markers_msg(self, stamp: Any) -> cv.MarkerArray:
        rng = self.rng
        count = int(rng.choice([1, 5, 20, 500], p=[0.5, 0.3, 0.15, 0.05]))
        markers = []
        for _ in range(count):
            center = self.point()
            radius = float(rng.choice(RADII, p=[0.6, 0.1, 0.1, 0.1, 0.1]))
            marker = cv.ellipsoid_to_marker(Ellipsoid.sphere((0.0, 0.0, 0.0), 0.1),
                                            int(rng.integers(50)), stamp, ns='fuzz',
                                            frame_id=self.frame())
            marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = (
                float(v) for v in center)
            marker.scale.x = marker.scale.y = marker.scale.z = 2.0 * radius
            marker.type = int(rng.choice([cv.Marker.SPHERE, cv.Marker.CUBE], p=[0.9, 0.1]))
            marker.action = int(rng.choice([cv.Marker.ADD, cv.Marker.DELETE,
                                            cv.Marker.DELETEALL, 5], p=[0.8, 0.1, 0.05, 0.05]))
            markers.append(marker)
        return cv.MarkerArray(markers=markers)

    def send_random(self, t: float, controller: Node) -> None:
        rng = self.rng
        stamp = cv.seconds_to_stamp(t)
        for _ in range(int(rng.integers(1, 4))):
            kind = rng.random()
            if kind < 0.45:
                self.joints.publish(self.joint_state(t, valid=rng.random() > 0.3))
            elif kind < 0.7:
                self.targets.publish(cv.target_to_msg(self.point(), self.point() - 0.5,
                                                      np.zeros(3), stamp, self.frame()))
            elif kind < 0.8:
                self.goals.publish(cv.array_to_point(self.point(), stamp, self.frame()))
            elif kind < 0.95:
                self.markers.publish(self.markers_msg(stamp))
            else:
                name, value = [('mode', 'attractor'), ('mode', 'tracking'), ('mode', 'warp'),
                               ('state_timeout', float(rng.uniform(-1.0, 1.0))),
                               ('target_timeout', 'never'),
                               ('max_target_offset', float(rng.uniform(0.0, 2.0)))][
                    rng.integers(6)]
                controller.set_parameters([Parameter(name, value=value)])
            self.inputs += 1


@pytest.mark.ros
def test_controller_node_invariants_over_random_inputs() -> None:
    graph = Graph()
    try:
        controller = graph.controller(mode='attractor', state_timeout=0.05)
        robot = controller.controller.robot
        fuzzer = graph.add(Fuzzer(graph, list(robot.joint_names)))
        dt = controller.controller.dt
        assert graph.spin_until(lambda: fuzzer.joints.get_subscription_count() > 0
                                and fuzzer.clock.get_subscription_count() > 0, 20.0)
        start = 1.0
        fuzzer.clock.publish(ClockMsg(clock=cv.seconds_to_stamp(start)))
        first = fuzzer.joint_state(start)
        first.velocity = [0.0] * 6
        first.header.stamp = cv.seconds_to_stamp(start)
        fuzzer.joints.publish(first)
        assert graph.spin_until(lambda: controller.counters['rejected_joint_states'] == 0
                                and controller._q is not None, 10.0)
        late = []
        started = time.monotonic()
        for k in range(1, NODE_TICKS + 1):
            t = start + k * dt
            fuzzer.send_random(t - dt / 2.0, controller)
            fuzzer.clock.publish(ClockMsg(clock=cv.seconds_to_stamp(t)))
            if not graph.spin_until(lambda: len(fuzzer.commands) >= k, 5.0):
                late.append(k)
                break
            # Exactly one command per period: none skipped, none doubled.
            assert len(fuzzer.commands) == k, (k, len(fuzzer.commands))
        wall = time.monotonic() - started
        assert not late, f'no command for tick {late}'
        commands = np.array(fuzzer.commands)
        check_commands(commands, robot.qd_max, robot.qdd_max[0] * dt, np.zeros(6))
        counters = controller.counters
        print(f'{fuzzer.inputs} random inputs and {NODE_TICKS} ticks through the controller '
              f'node in {wall:.1f} s: {len(commands)} commands, all finite, within the bounds, '
              f'one per period; counters {counters}')
        assert fuzzer.inputs >= 1000
        assert counters['unsafe_outputs'] == 0
        # The inputs were really mixed: some of each refused, and the arm was commanded.
        for key in ('rejected_joint_states', 'rejected_targets', 'rejected_goals',
                    'rejected_obstacles', 'refused_parameters', 'backwards_joint_states'):
            assert counters[key] > 0, key
        assert np.max(np.abs(commands)) > 0.1
    finally:
        graph.close()
