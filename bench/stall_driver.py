"""The UR driver's side of ``bench/stall.py``: joint states from a thread, commands taken in.

The driver publishes ``/joint_states`` every ``DRIVER_PERIOD`` (stamped, the velocities being
the command it holds), integrates the commands it receives, goes silent for ``SILENCE`` when
asked, and keeps the controller's ``/hqp/status`` reports for the analysis.
"""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import DEFAULT_ACCELERATION_LIMIT
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC
from hqp_dmp_ros.qos import GOAL_QOS
import numpy as np
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

NAMES = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
         'wrist_2_joint', 'wrist_3_joint']
Q0 = [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
START = np.array([0.53, 0.57, -0.47])
GOALS = [START + np.array([-0.3, 0.2, 0.2]), START + np.array([0.1, -0.2, 0.15])]
#: The controller's rate (Hz), state timeout (s) and acceleration limit (rad/s^2).
RATE, STATE_TIMEOUT, ACCELERATION = 100.0, 0.05, DEFAULT_ACCELERATION_LIMIT
#: The driver's period and the length of one silence, s.
DRIVER_PERIOD, SILENCE = 0.008, 0.150


def marker_map(count: int, seed: int) -> bytes:
    """Return ``count`` serialised spheres 3 m from the origin (far from the arm)."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.0, 1.0, size=(count, 3))
    centres = 3.0 * centres / np.linalg.norm(centres, axis=1, keepdims=True)
    return serialize_message(MarkerArray(markers=[
        conversions.ellipsoid_to_marker(Ellipsoid.sphere(c, 0.05), k, conversions.Time(), ns='map')
        for k, c in enumerate(centres)]))


class Driver(Node):
    """The UR driver's side: states from a thread of its own, commands and status taken in."""

    def __init__(self) -> None:
        super().__init__('bench_driver')
        self.joints = self.create_publisher(JointState, '/joint_states', 10)
        self.unread = self.create_publisher(JointState, '/bench/unread_joint_states', 10)
        self.burst_topic = '/joint_states'
        self.goals = self.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self.markers = self.create_publisher(MarkerArray, '/obstacles', 10)
        self.commands: list[tuple[float, np.ndarray]] = []
        self.status: list[dict[str, str]] = []
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)
        self.create_subscription(DiagnosticArray, '/hqp/status', self._on_status, 100)
        self.q = np.array(Q0)
        self.held = np.zeros(6)
        self.lock = threading.Lock()
        self.silent_until = 0.0
        self.last_fresh: list[float] = []  # stamp of the last state before each silence
        self.burst = 1
        self.running = True
        self.fresh = 0.0
        self._silent = False

    def _on_command(self, msg: Float64MultiArray, info: dict) -> None:
        command = np.array(msg.data)
        with self.lock:
            self.held = command
            self.commands.append((info['source_timestamp'] * 1e-9, command))

    def _on_status(self, msg: DiagnosticArray) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.status.append({'stamp': repr(stamp), **values})

    def run(self) -> None:
        last = time.monotonic()
        deadline = last
        while self.running:
            deadline += DRIVER_PERIOD
            time.sleep(max(0.0, deadline - time.monotonic()))
            now = time.monotonic()
            with self.lock:
                self.q = self.q + self.held * (now - last)
                held = self.held.copy()
            last = now
            if now < self.silent_until:
                if not self._silent:
                    self.last_fresh.append(self.fresh)
                    self._silent = True
                continue
            self._silent = False
            msg = conversions.arrays_to_joint_state(NAMES, self.q, held, conversions.Time())
            extra = self.joints if self.burst_topic == '/joint_states' else self.unread
            for k in range(self.burst):
                # One message per period, restamped: the load is the controller's to take, not
                # this process's to build (a driver sends what it measured once).
                stamp = time.time()
                msg.header.stamp = conversions.seconds_to_stamp(stamp)
                publisher = self.joints if k == 0 else extra
                publisher.publish(msg)
                if publisher is self.joints:
                    self.fresh = stamp

    def silence(self) -> None:
        self.silent_until = time.monotonic() + SILENCE
