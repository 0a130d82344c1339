"""Messages of every topic of the graph, with distinct contents, for recorder and replay tests."""

import math
import threading
import time
from typing import Any, Callable

from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import PoseStamped
from geometry_msgs.msg import Transform
from geometry_msgs.msg import Twist
from hqp_dmp_ros.recorder import GRAPH_TOPICS
from hqp_dmp_ros.recorder import import_message
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String
from std_msgs.msg import UInt32
from trajectory_msgs.msg import MultiDOFJointTrajectory
from trajectory_msgs.msg import MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

UR10_JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint']
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def _stamp(k: int) -> Time:
    return Time(sec=100 + k, nanosec=1000 * k + 7)


def sample(topic: str, k: int) -> Any:
    """Return the ``k``-th sample message of a graph topic; different ``k`` differ."""
    x = 0.1 * k
    if topic == '/joint_states':
        msg = JointState(name=list(UR10_JOINTS), position=[x + 0.1 * i for i in range(6)],
                         velocity=[0.01 * i - x for i in range(6)])
        msg.header.stamp = _stamp(k)
        msg.header.frame_id = 'base_link'
        return msg
    if topic == '/forward_velocity_controller/commands':
        return Float64MultiArray(data=[x, -x, 2 * x, 0.0, 1e-3, math.pi])
    if topic == '/hqp/end_effector':
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = _stamp(k), 'base_link'
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.5 + x, -0.2, 0.8
        msg.pose.orientation.w = 1.0
        return msg
    if topic == '/dmp/target':
        point = MultiDOFJointTrajectoryPoint(
            transforms=[Transform()], velocities=[Twist()], accelerations=[Twist()],
            time_from_start=DurationMsg(sec=0, nanosec=10_000_000 * k))
        point.transforms[0].translation.x = 0.5 + x
        point.transforms[0].rotation.w = 1.0
        point.velocities[0].linear.y = -x
        point.accelerations[0].linear.z = 2 * x
        msg = MultiDOFJointTrajectory(joint_names=['tool0'], points=[point])
        msg.header.stamp, msg.header.frame_id = _stamp(k), 'base_link'
        return msg
    if topic == '/goal':
        msg = PointStamped()
        msg.header.stamp, msg.header.frame_id = _stamp(k), 'base_link'
        msg.point.x, msg.point.y, msg.point.z = 0.7, 0.1 * k, 0.3
        return msg
    if topic == '/obstacles':
        marker = Marker(ns='obstacles', id=k, type=Marker.SPHERE, action=Marker.ADD)
        marker.header.frame_id = 'base_link'
        marker.pose.position.x, marker.pose.orientation.w = 0.6 + x, 1.0
        marker.scale.x = marker.scale.y = marker.scale.z = 0.2
        marker.color.r, marker.color.a = 1.0, 0.5
        return MarkerArray(markers=[marker])
    if topic == '/hqp/status':
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name='hqp', message='ok', values=[
            KeyValue(key='solve_time_us', value=str(50 + k)),
            KeyValue(key='iterations', value=str(k)),
            KeyValue(key='safe_exit', value='false')])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = _stamp(k)
        return msg
    if topic == '/clock':
        return Clock(clock=_stamp(k))
    if topic == '/robot_description':
        return String(data=f'<robot name="ur10_{k}"/>')
    if topic == '/sim/clearance':
        return Float64(data=0.25 - 0.01 * k)
    if topic == '/sim/contacts':
        return UInt32(data=k % 3)
    raise KeyError(topic)


def qos_for(topic: str) -> QoSProfile:
    """Return the QoS the graph's publisher of ``topic`` offers."""
    if topic == '/robot_description':
        return LATCHED
    if topic == '/clock':
        return CLOCK_QOS
    return QoSProfile(depth=100)


def message_type(topic: str) -> type:
    """Return the message class of a graph topic."""
    return import_message(GRAPH_TOPICS[topic])


def wait_for(condition: Callable[[], bool], timeout: float = 60.0, period: float = 0.02) -> bool:
    """Poll ``condition`` until it holds or ``timeout`` s pass; return its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period)
    return bool(condition())


class SpinningContext:
    """An rclpy context with an executor spinning in a background thread."""

    def __init__(self) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def node(self, name: str) -> rclpy.node.Node:
        """Create a node in this context and spin it."""
        node = rclpy.create_node(name, context=self.context)
        self.executor.add_node(node)
        return node

    def add(self, node: rclpy.node.Node) -> None:
        """Spin an existing node."""
        self.executor.add_node(node)

    def shutdown(self) -> None:
        """Stop spinning and shut the context down."""
        self.executor.shutdown(timeout_sec=2.0)
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
