"""The controller node's inputs: subscriptions, their checks, faults, and the reference.

Mixed into :class:`hqp_dmp_ros.controller_node.ControllerNode`, whose state (``_lock``,
``_guard``, ``_tracker``, ...) these methods share with the control tick:

* ``/joint_states`` (read by joint name, keep last 1; on wall time taken by the loop thread,
  ``joint_state_gate``): each state is checked (``input_checks.InputGuard``) and aged from its
  stamp, or from its DDS arrival time when the stamp is zero or from another clock, never from
  when its callback ran; until its velocities agree with the positions' motion the controller
  does not control (``joint_state_gate.StartGate``).
* ``/dmp/target`` (tracking mode; on wall time keep last 1, taken by the loop thread like the
  joint states, aged from its DDS arrival), ``/goal`` (attractor mode; transient local, keep
  last 1), ``/hqp/twist_cmd`` (jogging): refused when implausible, each kind counted.
* ``/obstacles``: read serialized, the first markers' fields straight from the CDR
  (``marker_cdr``), applied to the capped tracker under a lock of its own (``_tracker_lock``,
  never the node's ``_lock``); the tick never waits for it (``_current_obstacles``).
* an exception in a callback is caught, counted (``callback_exceptions``) and logged with its
  traceback once per kind (``_fault``); the tick then ramps the arm to rest.
* the reference: the fresh target, the goal, or the end-effector held where it was when the
  reference went missing (``_reference_for``).
"""

import functools
import traceback
from typing import Any, Callable

from geometry_msgs.msg import PointStamped, TwistStamped
from hqp_controller.targets import Goal, Target
from hqp_controller.twist_jog import command_from_message
from hqp_dmp_ros import conversions
from hqp_dmp_ros.joint_state_gate import sent, TakenByTheLoop
from hqp_dmp_ros.marker_cdr import read_marker_array
from hqp_dmp_ros.obstacle_input import MAX_MARKERS_PER_MESSAGE
from hqp_dmp_ros.qos import GOAL_QOS, JOINT_STATE_QOS, TARGET_QOS
import numpy as np
from rclpy.event_handler import SubscriptionEventCallbacks
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray


class ControllerInputs:
    """The input side of the controller node (see the module docstring)."""

    def _subscribe(self) -> None:
        """Create the subscriptions, each callback guarded against exceptions."""
        quiet_sub = SubscriptionEventCallbacks(use_default_callbacks=False)
        # On wall time no executor runs the joint-state callback: the loop thread takes the
        # newest state itself before each tick, so a flood of states (5 kHz bursts) costs one
        # take per tick instead of an executor wake-up per state, all holding the GIL.
        self._joint_state_sub = self.create_subscription(
            JointState, '/joint_states', self._guarded(self._on_joint_state), JOINT_STATE_QOS,
            event_callbacks=quiet_sub,
            callback_group=None if self._sim_time else TakenByTheLoop())
        # Likewise the targets (100 Hz from the DMP node): an executor wake-up each held the GIL
        # the tick then waited for, stretching a tick of 1.4 ms CPU to 4.3 ms of wall time
        # (bench/results/graph_realtime.md).
        self._target_sub = self.create_subscription(
            MultiDOFJointTrajectory, '/dmp/target', self._guarded(self._on_target),
            10 if self._sim_time else TARGET_QOS, event_callbacks=quiet_sub,
            callback_group=None if self._sim_time else TakenByTheLoop())
        # rclpy's default QoS event handler stays here: it warns of a volatile /goal publisher,
        # which a transient-local subscription does not match.
        self.create_subscription(PointStamped, '/goal', self._guarded(self._on_goal), GOAL_QOS)
        self.create_subscription(MarkerArray, '/obstacles', self._guarded(self._on_obstacles),
                                 10, raw=True, event_callbacks=quiet_sub)
        self.create_subscription(TwistStamped, '/hqp/twist_cmd', self._guarded(self._on_twist),
                                 10, event_callbacks=quiet_sub)

    def _parameters_set(self, parameters: list) -> None:
        with self._lock:
            for parameter in parameters:
                if parameter.name in self._live:
                    self._live[parameter.name] = parameter.value

    def _parameter_refused(self, reason: str) -> None:
        if self._guard is None:
            self._refused_early += 1
        else:
            self._guard.parameter_refused(reason)

    def _parameter_request_refused(self, counter: str, reason: str) -> None:
        with self._lock:
            self._guard.counters[counter] += 1
            self._guard.counters['refused_parameters'] += 1

    def _reject(self, counter: str, error: Exception) -> None:
        self._counters[counter] += 1
        # Throttled per kind, so that a flood of one kind does not hide another.
        self._guard.log(counter, f'{counter.replace("_", " ")[:-1]}: {error}',
                        count=self._counters[counter])

    def _guarded(self, callback: Callable[..., None]) -> Callable[..., None]:
        """Wrap an input callback so that an exception is a counted fault, never a crash."""
        @functools.wraps(callback)
        def guarded(*args: Any) -> None:
            try:
                callback(*args)
            except Exception as error:  # noqa: B902 - whatever it is, the node keeps running
                self._fault('callback_exceptions', callback.__name__, error)
        return guarded

    def _fault(self, counter: str, where: str, error: Exception) -> None:
        with self._lock:
            self._guard.counters[counter] += 1
            self._faulted = True
            kind = (where, type(error).__name__)
            if kind not in self._faults_logged:
                self._faults_logged.add(kind)
                self.get_logger().error(
                    f'{where} raised {type(error).__name__}: {error}; bringing the arm to rest '
                    f'({counter.replace("_", " ")}: {self._guard.counters[counter]})\n'
                    + ''.join(traceback.format_exception(error)))
            else:
                self._guard.log(counter, f'{where} raised {type(error).__name__}: {error}',
                                level='error')

    def _arrival(self, info: dict | None) -> float:
        if not self._sim_time and info:
            received = info.get('received_timestamp') or 0
            if received > 0:
                return received * 1e-9
        return self._now()

    def _on_joint_state(self, msg: JointState, info: dict | None) -> None:
        arrival = self._arrival(info)
        with self._lock:
            self._counters['joint_states_received'] += 1
            try:
                q, qdot = conversions.joint_state_to_arrays(msg, self._joint_names)
            except ValueError as error:
                self._reject('rejected_joint_states', error)
                return
            try:
                # On sim time the sender's wall-clock send times say nothing of the state rate
                # (a lockstep graph runs faster than real time): the node clock times it.
                sent_at = None if self._sim_time else sent(info)
                state_time = self._guard.joint_state(msg, q, qdot, self._now(), arrival, sent_at)
            except ValueError:
                return
            if not self._gate.velocities_known:
                self._start_from(q, qdot, state_time)
            self._q = q
            self._state_time = state_time

    def _take_failed(self, error: Exception) -> None:
        self._fault('callback_exceptions', 'taking a joint state or a target', error)

    def _start_from(self, q: np.ndarray, qdot: np.ndarray | None, t: float) -> None:
        """Start controlling once a state's velocities agree with the positions' motion."""
        reference = self._gate.learn(q, qdot, t)
        if reference is not None:
            # What the driver holds: the zeros sent so far, or the velocity measured.
            baseline = self._command if self._commanded else reference
            self._controller.reset(q, baseline)
            self._command = self._controller.previous_command

    def _on_target(self, msg: MultiDOFJointTrajectory, info: dict | None = None) -> None:
        arrival = self._arrival(info)
        with self._lock:
            self._counters['targets_received'] += 1
            try:
                position, velocity, _ = conversions.msg_to_target(msg, self._frame_id)
                self._guard.target(position, self._end_effector,
                                   self._live['max_target_offset'])
                # A rotation that is not finite is a bad target too, not a fault of the node.
                orientation, omega = (conversions.msg_to_target_orientation(msg)
                                      if self._track_orientation else (None, np.zeros(3)))
            except ValueError as error:
                self._reject('rejected_targets', error)
                return
            self._target = Target(position, velocity, orientation, omega)
            self._target_time = arrival

    def _on_twist(self, msg: TwistStamped) -> None:
        with self._lock:
            self._counters['twists_received'] += 1
            try:
                command_from_message(self._jog, msg, self._now(), self._frame_id)
            except ValueError as error:
                self._reject('rejected_twists', error)

    def _on_goal(self, msg: PointStamped) -> None:
        with self._lock:
            self._counters['goals_received'] += 1
            try:
                position = conversions.point_to_array(msg, self._frame_id)
                self._guard.goal(position)
                self._goal = Goal(position)
            except ValueError as error:
                self._reject('rejected_goals', error)
                return
        self.get_logger().info(f'goal {np.round(position, 3).tolist()}')

    def _on_obstacles(self, data: bytes | MarkerArray | list) -> None:
        # Never under ``_lock``: an executor thread descheduled while holding it would stall the
        # tick. The counters written here have this callback as their only writer, and the tick
        # only tries ``_tracker_lock``, so the loop never waits for an obstacle message.
        with self._tracker_lock:
            self._counters['obstacle_messages_received'] += 1
            try:
                markers, total = _markers_of(data)
            except ValueError as error:
                self._reject('rejected_obstacles', error)
                return
            now = self._now()
            problems = self._tracker.apply_records(markers, now)
            # Built here, off the tick's path: while nothing in the set depends on the time the
            # tick gets this same list back (``ObstacleTracker.obstacles``).
            self._tracker.obstacles(now)
            if total > len(markers):
                self._guard.oversize_array(total, len(markers))
            for problem in problems:
                self._reject('rejected_obstacles', ValueError(problem))
            self._guard.markers_capped(self._tracker)

    # In direct mode (``hqp_dmp.direct``) the bus hands this raw subscription the records of the
    # published message instead of serializing it for the CDR reader (the same markers),
    # converted once for this reader and the DMP node's.
    _on_obstacles.direct_convert = conversions.marker_records

    def _current_obstacles(self, now: float) -> list:
        # Never wait for a message being applied: the obstacles of the last tick are as recent.
        if self._tracker_lock.acquire(blocking=False):
            try:
                self._obstacles = self._tracker.obstacles(now)
            finally:
                self._tracker_lock.release()
        return self._obstacles

    def _reference_for(self, now: float) -> Target | Goal:
        mode = self._live['mode']
        if mode == 'tracking':
            fresh = (self._target_time is not None
                     and now - self._target_time <= self._live['target_timeout'])
            if fresh:
                self._set_reference('tracking /dmp/target')
                self._hold = None
                return self._target
            why = 'no target yet' if self._target is None else 'target stale'
        else:
            if self._goal is not None:
                self._set_reference('attracting to /goal')
                self._hold = None
                return self._goal
            why = 'no goal yet'
        if self._hold is None:
            self._hold = self._end_effector
        self._set_reference(f'holding position ({why})')
        return Target(self._hold, np.zeros(3))

    def _set_reference(self, what: str) -> None:
        if what != self._reference:
            self.get_logger().info(f'reference: {what}')
            self._reference = what


def _markers_of(data: bytes | MarkerArray | list) -> tuple[list, int]:
    """Return the first ``MAX_MARKERS_PER_MESSAGE`` markers of an obstacle message and its count.

    ``data`` is the serialized message (a DDS take, read without deserializing it), the message,
    or, handed over in memory, the records of all its markers (``conversions.marker_records``:
    the same records).

    Raises:
        ValueError: ``data`` is not a classic CDR MarkerArray (``read_marker_array``).
    """
    if isinstance(data, bytes):
        return read_marker_array(data, MAX_MARKERS_PER_MESSAGE)
    if isinstance(data, list):
        return data[:MAX_MARKERS_PER_MESSAGE], len(data)
    return conversions.marker_records(data, MAX_MARKERS_PER_MESSAGE), len(data.markers)
