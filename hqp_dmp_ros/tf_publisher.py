"""Live ``/tf`` and ``/tf_static`` of the UR10 from ``/joint_states``, where tf2_msgs exists.

What robot_state_publisher does on a full ROS 2 install: the movable joints' transforms on
``/tf`` for every joint state (reliable, depth 100, as tf2's TransformBroadcaster), the fixed
joints' once on ``/tf_static`` (transient local, as tf2's StaticTransformBroadcaster). The bytes
come from :mod:`hqp_dmp_ros.tf_from_joints`, the same as the recorder writes. rclpy's PyPI wheels
have no tf2_msgs: :func:`live_tf_nodes` then returns no node and says once, in the log, what is
missing (the recording still gets ``/tf`` and ``/tf_static``, derived by the recorder).
"""

import importlib
from typing import Any

from hqp_dmp_ros.params import declare_robot
from hqp_dmp_ros.tf_from_joints import TfFromJoints
import rclpy.logging
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

MISSING = ('tf2_msgs is not importable (rclpy from PyPI has none): /tf and /tf_static are not '
           'published live; recordings still get them, derived from /joint_states. A full ROS 2 '
           'install (or robot_state_publisher) publishes them.')


def tf2_message_class() -> type | None:
    """Return ``tf2_msgs.msg.TFMessage``, or ``None`` where tf2_msgs is not installed."""
    try:
        return importlib.import_module('tf2_msgs.msg').TFMessage
    except (ImportError, AttributeError):
        return None


class TfPublisher(Node):
    """Publishes the arm's transforms (the ``robot`` parameter's) from its joint states.

    Args:
        message_class: ``tf2_msgs.msg.TFMessage``.
        **kwargs: Passed to :class:`rclpy.node.Node` (``context``...).
    """

    def __init__(self, message_class: type, **kwargs: Any) -> None:
        super().__init__('tf_publisher', **kwargs)
        self._tf = TfFromJoints(declare_robot(self).urdf_path)
        self._dynamic = self.create_publisher(message_class, '/tf', QoSProfile(depth=100))
        self._static = self.create_publisher(message_class, '/tf_static', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._static_sent = False
        self.create_subscription(JointState, '/joint_states', self._on_joints, 100, raw=True)

    def _on_joints(self, data: bytes) -> None:
        result = self._tf.tf_from_joint_state(data)
        if result is None:
            return
        tf, stamp = result
        if not self._static_sent:
            self._static.publish(self._tf.static_tf(stamp))
            self._static_sent = True
        self._dynamic.publish(tf)


def live_tf_nodes(**kwargs: Any) -> list[Node]:
    """Return ``[TfPublisher]`` where tf2_msgs exists; else ``[]``, after logging what is missing.

    Args:
        **kwargs: Passed to the node (``context``, ``parameter_overrides``...).
    """
    message_class = tf2_message_class()
    if message_class is None:
        rclpy.logging.get_logger('hqp_dmp.tf').info(MISSING)
        return []
    return [TfPublisher(message_class, **kwargs)]
