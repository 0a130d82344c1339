"""QoS profiles the package's nodes agree on, where the default (volatile, depth 10) is wrong.

* ``/goal``: transient local, keep last 1, reliable, on every publisher and subscriber. A node
  that starts (or restarts) after the goal was given still gets the current goal; a
  transient-local subscription only matches transient-local publishers, so both sides use it.
* ``/joint_states`` (the controller's subscription): keep last 1. States waiting in a deeper
  queue are older than they look; only the newest matters, and its age is taken from its stamp
  or its DDS arrival time, not from when the callback runs.
* ``/dmp/target`` (the controller's subscription on wall time, taken by its loop thread before
  each tick): keep last 1, for the same reason; its age is its DDS arrival time.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

GOAL_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      reliability=ReliabilityPolicy.RELIABLE)
JOINT_STATE_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE)
TARGET_QOS = JOINT_STATE_QOS
