"""Real rclpy graphs for tests: the package's nodes in a context of their own, one executor.

The test process has its own ROS domain (conftest.py); every node is a real one over Fast DDS.
"""

import json
import threading
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp.executor import OrderedExecutor
from hqp_dmp.scenario import config_parameters
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC, ControllerNode
from hqp_dmp_ros.dmp_node import DmpNode
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.qos import GOAL_QOS
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String, UInt32
from visualization_msgs.msg import MarkerArray

# tool0 at (0.53, 0.57, -0.47) m: the start of the thesis's arc (config/scenarios/avoid_vortex).
Q0 = [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
START = np.array([0.53, 0.57, -0.47])
SIM_TIME = [Parameter('use_sim_time', value=True)]


def logged_warnings(node: Node) -> list[str]:
    """Return the list that, from now on, receives every warning ``node`` logs (still logged)."""
    logged: list[str] = []
    warning = node.get_logger().warning

    def spy(message: str, **kwargs: object) -> None:
        logged.append(message)
        warning(message, **kwargs)

    node.get_logger().warning = spy
    return logged


class User(Node):
    """A separate node, as a user's: publishes inputs, listens to the graph's outputs.

    Inputs: ``/goal``, ``/obstacles``, ``/dmp/target`` and (made on first use) ``/joint_states``.
    Kept, in arrival order: commands with their receive time, joint states, sim clearance and
    contacts (counts and named pairs), the controller's and the DMP node's statuses, the latched
    robot description.
    """

    def __init__(self, context: Context, sim_time: bool = True, name: str = 'test_user') -> None:
        super().__init__(name, context=context,
                         parameter_overrides=SIM_TIME if sim_time else [])
        self.goal_pub = self.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self.obstacle_pub = self.create_publisher(MarkerArray, '/obstacles', 10)
        self.target_pub = self.create_publisher(conversions.MultiDOFJointTrajectory,
                                                '/dmp/target', 10)
        self._joint_pub = None
        self.commands: list[tuple[float, np.ndarray]] = []
        self.joint_states: list[tuple[float, JointState]] = []
        self.clearance: list[float] = []
        self.contacts: list[int] = []
        self.contact_pairs: list[list[dict[str, str]]] = []
        self.status: list[DiagnosticStatus] = []
        self.dmp_status: list[DiagnosticStatus] = []
        self.description: list[str] = []
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)
        self.create_subscription(JointState, '/joint_states',
                                 lambda m: self.joint_states.append((self.now(), m)), 1000)
        self.create_subscription(Float64, '/sim/clearance',
                                 lambda m: self.clearance.append(m.data), 1000)
        self.create_subscription(UInt32, '/sim/contacts',
                                 lambda m: self.contacts.append(m.data), 1000)
        self.create_subscription(String, '/sim/contact_pairs',
                                 lambda m: self.contact_pairs.append(json.loads(m.data)), 1000)
        self.create_subscription(DiagnosticArray, '/hqp/status',
                                 lambda m: self.status.extend(m.status), 1000)
        self.create_subscription(DiagnosticArray, '/dmp/status',
                                 lambda m: self.dmp_status.extend(m.status), 1000)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, '/robot_description',
                                 lambda m: self.description.append(m.data), latched)

    @property
    def joint_pub(self) -> Any:
        """A /joint_states publisher, made on first use (a second one there is warned of)."""
        if self._joint_pub is None:
            self._joint_pub = self.create_publisher(JointState, '/joint_states', 10)
        return self._joint_pub

    @property
    def joint_times(self) -> list[float]:
        """Receive times of the joint states, s on this node's clock."""
        return [t for t, _ in self.joint_states]

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def stamp(self) -> Any:
        return self.get_clock().now().to_msg()

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.commands.append((self.now(), np.array(msg.data)))

    def values(self) -> dict[str, str]:
        """Return the key-values of the last controller status."""
        return {kv.key: kv.value for kv in self.status[-1].values} if self.status else {}

    def count(self, key: str) -> int:
        """Return the last controller status's counter ``key`` (0 before any status)."""
        return int(self.values().get(key, '0'))

    def send_goal(self, position: Any, frame_id: str = 'base_link') -> None:
        msg = conversions.array_to_point(np.asarray(position, dtype=float), self.stamp(), frame_id)
        self.goal_pub.publish(msg)

    def send_target(self, position: Any, velocity: Any = (0.0, 0.0, 0.0),
                    frame_id: str = 'base_link') -> None:
        self.target_pub.publish(conversions.target_to_msg(
            np.asarray(position, dtype=float), np.asarray(velocity, dtype=float), np.zeros(3),
            self.stamp(), frame_id))

    def send_obstacle(self, obstacle: Ellipsoid, marker_id: int = 0, ns: str = 'test') -> None:
        self.obstacle_pub.publish(MarkerArray(markers=[conversions.ellipsoid_to_marker(
            obstacle, marker_id, self.stamp(), ns=ns)]))


class RosGraph:
    """Nodes of one test in their own context, spun by one ordered executor."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(args=[], context=self.context)
        self.executor = OrderedExecutor(context=self.context)
        self.nodes: list[Node] = []
        self._background: threading.Thread | None = None
        self._stop = threading.Event()

    def spin_in_background(self) -> None:
        """Spin the executor in a thread of its own; ``spin_until`` then only waits."""
        def spin() -> None:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.01)
        self._background = threading.Thread(target=spin, daemon=True)
        self._background.start()

    def user(self, sim_time: bool = True, name: str = 'test_user') -> User:
        """Add the test's :class:`User` node."""
        return self.add(User(self.context, sim_time, name))

    def add(self, node: Node) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def sim(self, **params: Any) -> SimBridgeNode:
        merged = config_parameters('sim_bridge')
        merged.update({'initial_q': Q0, 'mode': 'kinematic'})
        merged.update(params)
        return self.add(SimBridgeNode(context=self.context,
                                      parameter_overrides=override_list(merged)))

    def controller(self, sim_time: bool = True, cli_args: list[str] | None = None,
                   **params: Any) -> ControllerNode:
        merged = config_parameters('controller')
        merged.update(params)
        overrides = override_list(merged) + (SIM_TIME if sim_time else [])
        return self.add(ControllerNode(context=self.context, parameter_overrides=overrides,
                                       cli_args=cli_args))

    def dmp(self, **params: Any) -> DmpNode:
        merged = config_parameters('dmp_generator')
        merged.update(params)
        return self.add(DmpNode(context=self.context,
                                parameter_overrides=override_list(merged) + SIM_TIME))

    def spin_until(self, done: Callable[[], bool], wall_timeout: float) -> bool:
        deadline = time.monotonic() + wall_timeout
        while time.monotonic() < deadline:
            if self._background is None:
                self.executor.spin_once(timeout_sec=0.05)
            else:
                time.sleep(0.0002)
            if done():
                return True
        return False

    def remove(self, node: Node) -> None:
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def close(self) -> None:
        self._stop.set()
        if self._background is not None:
            self._background.join(timeout=5.0)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)
