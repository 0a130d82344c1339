"""A real rclpy graph for the safety tests: nodes in a context of their own, checks on commands.

The test process has its own ROS domain (conftest.py). Every node is a real one over Fast DDS.
"""

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from hqp_controller.node import COMMAND_TOPIC
from hqp_dmp import conversions as cv
from hqp_dmp.qos import GOAL_QOS
import numpy as np
from rclpy.context import Context
from rclpy.node import Node
from ros_graph import RosGraph, SIM_TIME
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, UInt32


class Graph(RosGraph):
    """A test graph whose user is this module's :class:`User`."""

    def user(self, sim_time: bool = True, name: str = 'safety_user') -> 'User':
        return self.add(User(self.context, sim_time, name))


class User(Node):
    """A separate node, as a user's: publishes inputs, listens to commands, status, sim truth."""

    def __init__(self, context: Context, sim_time: bool, name: str) -> None:
        super().__init__(name, context=context,
                         parameter_overrides=SIM_TIME if sim_time else [])
        self.goal_pub = self.create_publisher(cv.PointStamped, '/goal', GOAL_QOS)
        self.obstacle_pub = self.create_publisher(cv.MarkerArray, '/obstacles', 10)
        self.target_pub = self.create_publisher(cv.MultiDOFJointTrajectory, '/dmp/target', 10)
        self.joint_pub = self.create_publisher(JointState, '/joint_states', 10)
        self.commands: list[tuple[float, np.ndarray]] = []
        self.joint_states: list[tuple[float, JointState]] = []
        self.clearance: list[float] = []
        self.contacts: list[int] = []
        self.status: list[DiagnosticStatus] = []
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)
        self.create_subscription(JointState, '/joint_states',
                                 lambda m: self.joint_states.append((self.now(), m)), 1000)
        self.create_subscription(Float64, '/sim/clearance',
                                 lambda m: self.clearance.append(m.data), 1000)
        self.create_subscription(UInt32, '/sim/contacts',
                                 lambda m: self.contacts.append(m.data), 1000)
        self.create_subscription(DiagnosticArray, '/hqp/status',
                                 lambda m: self.status.extend(m.status), 1000)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def stamp(self) -> Any:
        return self.get_clock().now().to_msg()

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.commands.append((self.now(), np.array(msg.data)))

    def values(self) -> dict[str, str]:
        """Return the key-values of the last status."""
        return {kv.key: kv.value for kv in self.status[-1].values} if self.status else {}

    def count(self, key: str) -> int:
        """Return the last status's counter ``key`` (0 before any status)."""
        return int(self.values().get(key, '0'))

    def send_goal(self, position: Any, frame_id: str = 'base_link') -> None:
        msg = cv.array_to_point(np.asarray(position, dtype=float), self.stamp(), frame_id)
        self.goal_pub.publish(msg)

    def send_target(self, position: Any, velocity: Any = (0.0, 0.0, 0.0),
                    frame_id: str = 'base_link') -> None:
        self.target_pub.publish(cv.target_to_msg(np.asarray(position, dtype=float),
                                                 np.asarray(velocity, dtype=float), np.zeros(3),
                                                 self.stamp(), frame_id))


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
