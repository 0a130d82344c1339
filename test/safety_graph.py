"""A real rclpy graph for the safety tests: nodes in a context of their own, checks on commands.

The test process has its own ROS domain (conftest.py). Every node is a real one over Fast DDS.
"""

from typing import Any

from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC
from hqp_dmp_ros.qos import GOAL_QOS
import numpy as np
from rclpy.node import Node
from ros_graph import RosGraph
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray


def check_commands(commands: np.ndarray, qd_max: np.ndarray, step: float,
                   first_previous: np.ndarray | None = None) -> None:
    """Assert every command is finite, within ``qd_max`` and within ``step`` of the previous.

    Args:
        commands: (n, 6) rad/s in the order sent.
        qd_max: (6,) velocity bounds, rad/s.
        step: acceleration bound times the control period, rad/s.
        first_previous: the command before the first one, if known.
    """
    commands = np.asarray(commands, dtype=float)
    assert commands.ndim == 2 and commands.shape[1] == 6, commands.shape
    assert np.all(np.isfinite(commands)), 'a command is not finite'
    over = np.abs(commands) - qd_max
    assert np.all(over <= 1e-9), f'velocity bound exceeded by {over.max()} rad/s'
    if first_previous is not None:
        commands = np.vstack([first_previous, commands])
    jumps = np.abs(np.diff(commands, axis=0))
    assert np.all(jumps <= step + 1e-9), f'acceleration bound: step {jumps.max()} > {step}'


class ClockDriver(Node):
    """Stands where the UR driver is, on a clock the test drives: states, inputs, then /clock.

    The driver holds the last command it received, like the UR forward velocity controller,
    and integrates it (a kinematic arm). Each :meth:`cycle` publishes inputs, waits until the
    controller has taken every one of them (its ``*_received`` counters), then publishes /clock
    one period on and waits for the period's command: nothing depends on wall time.
    """

    def __init__(self, graph: RosGraph, controller: Any, q0: Any, start: float = 1.0) -> None:
        super().__init__('clock_driver', context=graph.context)
        self.graph = graph
        self.controller = controller
        self.names = list(controller.controller.robot.joint_names)
        self.dt = controller.controller.dt
        self.t = start
        self.q = np.array(q0, dtype=float)
        self.held = np.zeros(6)
        self.commands: list[np.ndarray] = []
        self.clock = self.create_publisher(ClockMsg, '/clock', 10)
        self.joints = self.create_publisher(JointState, '/joint_states', 10)
        self.goals = self.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self.targets = self.create_publisher(conversions.MultiDOFJointTrajectory, '/dmp/target',
                                             100)
        self.markers = self.create_publisher(MarkerArray, '/obstacles', 100)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC,
                                 lambda m: self.commands.append(np.array(m.data)), 1000)
        assert graph.spin_until(lambda: all(p.get_subscription_count() > 0 for p in (
            self.clock, self.joints, self.goals, self.targets, self.markers)), 20.0)
        self.clock.publish(ClockMsg(clock=conversions.seconds_to_stamp(self.t)))
        assert graph.spin_until(lambda: controller.get_clock().now().nanoseconds > 0, 10.0)

    def state(self, velocity: Any = None) -> JointState:
        """Return the arm's state now: positions, the held command as velocities, stamped now."""
        qdot = self.held if velocity is None else velocity
        return conversions.arrays_to_joint_state(self.names, self.q, qdot,
                                                 conversions.seconds_to_stamp(self.t))

    def send(self, publisher: Any, msg: Any, counter: str | None) -> None:
        """Publish ``msg`` and wait until the controller's ``counter`` has counted it."""
        before = self.controller.counters[counter] if counter else 0
        publisher.publish(msg)
        if counter:
            assert self.graph.spin_until(
                lambda: self.controller.counters[counter] > before, 10.0), counter

    def cycle(self, expect_command: bool = True) -> np.ndarray | None:
        """Advance /clock one period; return the period's command (the driver then holds it)."""
        count, ticks = len(self.commands), self.controller.ticks
        self.t += self.dt
        self.clock.publish(ClockMsg(clock=conversions.seconds_to_stamp(self.t)))
        if not expect_command:
            assert self.graph.spin_until(lambda: self.controller.ticks > ticks, 10.0)
            assert len(self.commands) == count, 'a command while none was expected'
            return None
        assert self.graph.spin_until(lambda: len(self.commands) > count, 10.0), 'no command'
        assert len(self.commands) == count + 1, 'more than one command in a period'
        self.held = self.commands[-1]
        self.q = self.q + self.held * self.dt
        return self.held
