"""ROS 2 shell of the HQP controller: a loop at ``rate`` (Fig. 6.1's centre).

With ``use_sim_time`` the loop is an rclpy timer on the node clock: one cycle per period of
``/clock``, in the executor that spins the node (the lockstep runner's, so a run is
reproducible). On wall time the loop is a thread of its own that sleeps until the deadlines of
``hqp_controller.cycle_schedule``: the executor thread that takes the other inputs (obstacle maps,
targets, parameters) cannot delay it, and after a late wake-up the missed cycles (at most
``max_catch_up``) run at once, so the command rate and the acceleration ramps keep wall time.
The loop thread takes the newest joint state itself before each cycle (no executor runs that
subscription, :class:`TakenByTheLoop`): thousands of states a second then cost one take per
cycle, not an executor wake-up each, all of them holding the GIL the loop needs.

Subscribes ``/joint_states`` (read by joint name, keep last 1), ``/dmp/target`` (tracking mode),
``/goal`` (attractor mode; transient local, keep last 1) and ``/obstacles`` (SPHERE markers =
ellipsoids; read serialized, only the first markers' fields straight from the CDR); publishes
``/forward_velocity_controller/commands`` (UR driver joint order), ``/hqp/end_effector`` and
``/hqp/status`` (at ``status_rate``, with p50/p99 of the tick times of the window). Every
behaviour of the stack is in ``hqp_controller.controller.Controller``; this node converts
messages and time and runs the watchdog:

* each joint state is aged from its stamp (or, when the stamp is zero or from another clock, from
  its DDS arrival time), never from when its callback ran. Older than ``state_timeout``: the
  command ramps to zero at the acceleration bound, then zeros are sent until states come back;
  the reason is logged and shown in ``/hqp/status``. A command computed from a state that old
  would act on where the arm was, not where it is. The age is checked again just before a
  command is published.
* after start the controller does not know what the driver holds. It sends zeros while the
  measured joints are at rest, nothing while they move, and controls (the first command bounded
  relative to the measured velocity) only once a state's velocities agree with the finite
  difference of the positions (``docs/safety.md``: what a driver must provide).
* no fresh target for ``target_timeout`` (tracking) or no goal yet (attractor): the end-effector
  holds the position it had when the reference went missing, with the whole stack still active.
* ``/hqp/twist_cmd`` (geometry_msgs/TwistStamped in base_link or tool0) jogs the tool at the
  tracking level, above ``/dmp/target``; stale by stamp (> ``twist_timeout``) it ramps to zero
  over ``twist_ramp`` (``hqp_controller.twist_jog``). With an orientation task in the stack the
  rotation of ``/dmp/target`` is tracked too (``hqp_controller.tasks.orientation``).
* a core output that is not finite or exceeds the velocity bounds is never sent (the core
  guarantees it; this is the last line of defence): the watchdog ramp is sent instead and counted.
* an exception in a callback or a tick is caught, counted (``callback_exceptions``,
  ``tick_exceptions``) and logged with its traceback once per kind; the arm ramps to rest, then
  control resumes.
* :meth:`ControllerNode.stop` (SIGINT, SIGTERM through ``hqp_dmp_ros.spin``) ramps the arm to zero
  at the acceleration bound before the node is destroyed.

The ramp is ``Controller.stop_command``, so the core's acceleration baseline stays the command
actually sent and the first command after recovery is bounded relative to it.
"""

import functools
import math
import sys
import threading
import time
import traceback
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from hqp_controller.blocked import describe as describe_blocked
from hqp_controller.controller import Controller, ControllerConfig
from hqp_controller.cycle_schedule import CycleSchedule
from hqp_controller.nearest_obstacles import arm_points
from hqp_controller.robot_description import DEFAULT_ACCELERATION_LIMIT, load, RobotDescription
from hqp_controller.targets import Goal, Target
from hqp_controller.tasks.orientation import uses_orientation
from hqp_controller.twist_jog import command_from_message, JogConfig, TwistJog
from hqp_dmp_ros import conversions
from hqp_dmp_ros.input_checks import CappedTracker, InputGuard, read_marker_array
from hqp_dmp_ros.input_checks import MAX_MARKERS_PER_MESSAGE, VELOCITY_AGREEMENT
from hqp_dmp_ros.package_files import environment_parameters, stack_file
from hqp_dmp_ros.params import declare, declare_robot, GuardedParameterService, Param
from hqp_dmp_ros.params import with_defaults
from hqp_dmp_ros.qos import GOAL_QOS, JOINT_STATE_QOS
from hqp_dmp_ros.spin import spin_node
import numpy as np
from rclpy.callback_groups import CallbackGroup
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

COMMAND_TOPIC = '/forward_velocity_controller/commands'
#: s: two states farther apart than this give no finite-difference velocity.
MAX_DIFFERENCE_GAP = 0.1
#: s: the interpreter's thread switch interval once the wall-time loop thread runs.
SWITCH_INTERVAL = 0.0005

PARAMETERS = (
    Param('rate', 100.0, 'Control rate, Hz: on the steady clock, or on sim time with '
          'use_sim_time.',
          low=1.0, high=1000.0, read_only=True),
    Param('mode', 'tracking', 'Reference: tracking follows /dmp/target (Eq. 3.4); attractor '
          'goes to /goal with the attractive field (Eqs. 4.2-4.5).',
          choices=('tracking', 'attractor')),
    Param('stack', 'table_4_4_smooth', 'Stack preset (config/stacks/<name>.yaml) or YAML path; '
          'the default protects tool0 and every link (docs/latency_budget.md).',
          read_only=True),
    Param('safe_exit', 'predict', 'Command when the active search hits its iteration cap '
          '(Alg. 3): zero, predict or hold.', choices=('zero', 'predict', 'hold'),
          read_only=True),
    Param('max_iterations', 100, 'Active-search iteration cap of the HQP solver.', low=1,
          high=10000, read_only=True),
    Param('kappa', 0.2, 'Default gain of the inequality tasks (Eqs. 3.5, 3.9, 3.11).',
          low=0.001, high=1.0, read_only=True),
    Param('acceleration_limit', DEFAULT_ACCELERATION_LIMIT, 'Joint acceleration bound (Eq. 3.7), '
          "rad/s^2; also the watchdog deceleration; default the robot description's.", low=0.1,
          high=100.0, read_only=True),
    Param('velocity_limits', list(load().qd_max), 'Joint speed limits, rad/s, in the joint '
          "order of the robot description; default its own (the UR10's: the CB3's of "
          "ur_description, as example-robot-data's URDF allows 2.16-3.2 rad/s, more than the "
          'real arm).', low=0.01, high=10.0, length=load().dof,
          read_only=True),
    Param('velocity_scale', 1.0, 'Fraction of velocity_limits used as the bounds (Eq. 3.6).',
          low=0.01, high=1.0, read_only=True),
    Param('state_timeout', 0.05, 'Joint states older than this (s, node clock) stop the arm.',
          low=0.001, high=10.0),
    Param('target_timeout', 0.1, 'Tracking: with no /dmp/target for this long (s) the '
          'end-effector holds its position.', low=0.001, high=60.0),
    Param('frame_id', 'base_link', 'Frame of targets, goals, obstacles and the end-effector.',
          read_only=True),
    Param('joint_prefix', '', "Prefix of the joint names (the UR driver's tf_prefix).",
          read_only=True),
    Param('status_rate', 10.0, 'Rate of /hqp/status on the node clock, Hz, with p50/p99 of the '
          'tick times since the last one; 0 publishes it every tick.', low=0.0, high=1000.0),
    Param('max_catch_up', 5, 'Wall time: after a late wake-up, at most this many missed cycles '
          'run at once (so the rate and the acceleration ramps keep wall time); more are '
          'skipped and counted. 0 drops them all, like a plain timer. Unused with use_sim_time.',
          low=0, high=100, read_only=True),
    Param('max_obstacle_speed', 1.0, 'Fastest obstacle believed, m/s: a faster velocity '
          'estimate from /obstacles stamps is untrusted, and the obstacle is held static with a '
          'larger margin (hqp_dmp_ros.obstacle_tracker.ObstacleTracker).', low=0.01, high=10.0,
          read_only=True),
    Param('max_target_offset', 0.5, 'Targets farther than this from the measured end-effector '
          '(m) are refused as jumps.', low=0.01, high=10.0),
    Param('twist_timeout', JogConfig.timeout, 'A /hqp/twist_cmd older than this by its stamp '
          '(s) is stale and ramps to zero.', low=0.001, high=10.0, read_only=True),
    Param('twist_ramp', JogConfig.ramp, 'Time over which a stale twist ramps to zero, s.',
          low=0.001, high=10.0, read_only=True),
)


class TakenByTheLoop(CallbackGroup):
    """A callback group that no executor runs: its subscriptions are taken by their owner.

    The executor leaves an entity whose group cannot execute out of its wait set, so a sample on
    such a subscription neither wakes the executor nor runs Python in it.
    """

    def can_execute(self, entity: Any) -> bool:
        """Never: the owner takes the samples."""
        return False

    def beginning_execution(self, entity: Any) -> bool:
        """Never: the owner takes the samples."""
        return False

    def ending_execution(self, entity: Any) -> None:
        """Nothing to release."""


class ControllerNode(Node):
    """The HQP controller behind the UR driver's velocity interface (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        """Create the node; ``kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""
        kwargs.setdefault('start_parameter_services', False)
        super().__init__('controller', **kwargs)
        # The state shared by the input callbacks and the tick (another thread on wall time).
        self._lock = threading.RLock()
        self._tracker_lock = threading.Lock()
        self._guard: InputGuard | None = None
        self._refused_early = 0
        description = declare_robot(self)
        params = declare(self, parameters(description), on_refused=self._parameter_refused)
        self._parameter_service = GuardedParameterService(self, self._parameter_request_refused)
        self._dt = 1.0 / float(params['rate'])
        self._frame_id = str(params['frame_id'])
        self._controller = _make_controller(params, description)
        robot = self._controller.robot
        self._joint_names = [str(params['joint_prefix']) + n for n in robot.joint_names]
        self._qd_max = np.asarray(robot.qd_max, dtype=float)
        self._acceleration = float(params['acceleration_limit'])
        self._step = self._acceleration * self._dt
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._guard = InputGuard(self._joint_names, self.get_logger(),
                                 q_limits=(robot.q_min, robot.q_max),
                                 qd_limit=np.asarray(params['velocity_limits'], dtype=float),
                                 robot=description)
        self._guard.counters['refused_parameters'] += self._refused_early

        self._q: np.ndarray | None = None
        self._state_time: float | None = None
        self._previous_state: tuple[np.ndarray, float] | None = None
        self._previous_difference: np.ndarray | None = None
        self._at_rest = False
        self._velocities_known = False
        self._commanded = False
        self._faulted = False
        self._stopping = False
        self._target: Target | None = None
        self._target_time: float | None = None
        self._goal: Goal | None = None
        self._hold: np.ndarray | None = None
        self._end_effector: np.ndarray | None = None
        self._orientation: np.ndarray | None = None
        self._obstacles: list = []
        self._command = np.zeros(len(self._joint_names))
        self._watchdog = 'waiting for /joint_states'
        self._reference = 'none'
        self._tracker = CappedTracker(frame_id=self._frame_id,
                                      max_obstacle_speed=float(params['max_obstacle_speed']))
        self._ticks = 0
        self._counters = {'unsafe_outputs': 0, 'stale_ticks': 0, 'watchdog_stops': 0,
                          'rejected_joint_states': 0, 'rejected_targets': 0,
                          'rejected_goals': 0, 'rejected_obstacles': 0,
                          'joint_states_received': 0, 'obstacle_messages_received': 0,
                          'targets_received': 0, 'goals_received': 0, 'twists_received': 0,
                          'rejected_twists': 0}
        self._diagnostics: dict[str, Any] = {}
        self._faults_logged: set[tuple[str, str]] = set()
        self._window: dict[str, list[float]] = {k: [] for k in WINDOW_KEYS}
        self._status_msg = DiagnosticArray(status=[DiagnosticStatus(name='hqp_controller',
                                                                    hardware_id='ur10')])
        self._status_values: dict[str, KeyValue] = {}
        self._status_period = (1.0 / float(params['status_rate']) if params['status_rate'] > 0.0
                               else 0.0)
        self._last_status: float | None = None
        self._pose_msg = conversions.arrays_to_pose(np.zeros(3), None, conversions.Time(),
                                                    self._frame_id)
        self._command_layout = MultiArrayLayout(dim=[MultiArrayDimension(
            label='joints', size=len(self._joint_names), stride=1)])
        # Run-time parameters, read once per change rather than through rclpy every tick.
        self._live = {name: self.get_parameter(name).value for name in LIVE_PARAMETERS}
        self.add_post_set_parameters_callback(self._parameters_set)
        self._blocked = ''

        quiet_pub = PublisherEventCallbacks(use_default_callbacks=False)
        quiet_sub = SubscriptionEventCallbacks(use_default_callbacks=False)
        self._command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10,
                                                  event_callbacks=quiet_pub)
        self._end_effector_pub = self.create_publisher(PoseStamped, '/hqp/end_effector', 10,
                                                       event_callbacks=quiet_pub)
        self._status_pub = self.create_publisher(DiagnosticArray, '/hqp/status', 10,
                                                 event_callbacks=quiet_pub)
        # On wall time no executor runs the joint-state callback: the loop thread takes the
        # newest state itself before each tick, so a flood of states (5 kHz bursts) costs one
        # take per tick instead of an executor wake-up per state, all holding the GIL.
        self._joint_state_sub = self.create_subscription(
            JointState, '/joint_states', self._guarded(self._on_joint_state), JOINT_STATE_QOS,
            event_callbacks=quiet_sub,
            callback_group=None if self._sim_time else TakenByTheLoop())
        self.create_subscription(MultiDOFJointTrajectory, '/dmp/target', self._guarded(
            self._on_target), 10, event_callbacks=quiet_sub)
        # rclpy's default QoS event handler stays here: it warns of a volatile /goal publisher,
        # which a transient-local subscription does not match.
        self.create_subscription(PointStamped, '/goal', self._guarded(self._on_goal), GOAL_QOS)
        self.create_subscription(MarkerArray, '/obstacles', self._guarded(self._on_obstacles),
                                 10, raw=True, event_callbacks=quiet_sub)
        self._jog = TwistJog(JogConfig(timeout=float(params['twist_timeout']),
                                       ramp=float(params['twist_ramp'])))
        self._track_orientation = uses_orientation(self._controller.stack)
        self.create_subscription(TwistStamped, '/hqp/twist_cmd', self._guarded(self._on_twist),
                                 10, event_callbacks=quiet_sub)
        self._schedule: CycleSchedule | None = None
        self._reported_stalls = 0
        self._halt = threading.Event()
        self._stopped = threading.Event()
        self._thread: threading.Thread | None = None
        if self._sim_time:
            self.create_timer(self._dt, self._tick)
            loop = 'sim time'
        else:
            self._schedule = CycleSchedule(self._dt, int(params['max_catch_up']))
            self._thread = threading.Thread(target=self._loop, name='hqp_control_loop',
                                            daemon=True)
            loop = f'steady clock, own thread, catch-up <= {params["max_catch_up"]} cycles'
        self.get_logger().info(
            f'HQP controller at {params["rate"]:g} Hz ({loop}), stack {params["stack"]!r}, '
            f'mode {params["mode"]!r}, safe exit {params["safe_exit"]!r}; '
            'waiting for /joint_states')
        if self._thread is not None:
            # The executor thread runs Python for every input; by default it would keep the GIL
            # for up to 5 ms whenever the loop thread wants it back (after each C call).
            sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
            self._thread.start()

    @property
    def controller(self) -> Controller:
        """The controller core."""
        return self._controller

    @property
    def obstacles_held(self) -> int:
        """How many obstacles of ``/obstacles`` the node holds (``ns/id`` keys)."""
        return len(self._tracker)

    @property
    def counters(self) -> dict[str, int]:
        """Counts of rejected inputs, watchdog stops, faults and unsafe outputs (/hqp/status)."""
        return {**self._counters, **self._guard.counters}

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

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
                sent = None if self._sim_time else _sent(info)
                state_time = self._guard.joint_state(msg, q, qdot, self._now(), arrival, sent)
            except ValueError:
                return
            if not self._velocities_known:
                self._learn_velocities(q, qdot, state_time)
            self._q = q
            self._state_time = state_time

    def _take_joint_state(self) -> None:
        """Wall time: run the joint-state callback on the newest state queued (keep last 1)."""
        subscription = self._joint_state_sub
        try:
            with subscription.handle:
                taken = subscription.handle.take_message(subscription.msg_type,
                                                         subscription.raw)
        except InvalidHandle:
            return  # the node is being destroyed
        except Exception as error:  # noqa: B902 - the loop thread must survive whatever it is
            self._fault('callback_exceptions', 'taking a joint state', error)
            return
        if taken is not None:
            subscription.callback(*taken)

    def _learn_velocities(self, q: np.ndarray, qdot: np.ndarray | None, t: float) -> None:
        """Start controlling once a state's velocities agree with the positions' motion."""
        self._at_rest = qdot is not None and bool(np.all(np.abs(qdot) <= self._step))
        previous, self._previous_state = self._previous_state, (q, t)
        if previous is None or not 0.0 < t - previous[1] <= MAX_DIFFERENCE_GAP:
            self._previous_difference = None
            return
        difference = (q - previous[0]) / (t - previous[1])
        reference = qdot if qdot is not None else self._previous_difference
        self._previous_difference = difference
        if reference is None:
            return
        absolute, relative = VELOCITY_AGREEMENT
        if np.any(np.abs(reference - difference) > absolute + relative * np.abs(difference)):
            self._guard.counters['inconsistent_joint_velocities'] += 1
            self._guard.log('inconsistent_joint_velocities', f'joint velocities '
                            f'{np.round(reference, 3).tolist()} disagree with the motion of the '
                            f'positions {np.round(difference, 3).tolist()}: not controlling yet')
            return
        self._velocities_known = True
        # What the driver holds: the zeros sent so far, or the velocity measured.
        baseline = self._command if self._commanded else reference
        self._controller.reset(q, baseline)
        self._command = self._controller.previous_command

    def _on_target(self, msg: MultiDOFJointTrajectory) -> None:
        with self._lock:
            self._counters['targets_received'] += 1
            try:
                position, velocity, _ = conversions.msg_to_target(msg, self._frame_id)
                self._guard.target(position, self._end_effector,
                                   self._live['max_target_offset'])
            except ValueError as error:
                self._reject('rejected_targets', error)
                return
            orientation, omega = (conversions.msg_to_target_orientation(msg)
                                  if self._track_orientation else (None, np.zeros(3)))
            self._target = Target(position, velocity, orientation, omega)
            self._target_time = self._now()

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

    def _on_obstacles(self, data: bytes) -> None:
        with self._lock:
            self._counters['obstacle_messages_received'] += 1
        try:
            markers, total = read_marker_array(data, MAX_MARKERS_PER_MESSAGE)
        except ValueError as error:
            with self._lock:
                self._reject('rejected_obstacles', error)
            return
        with self._tracker_lock:
            problems = self._tracker.apply_records(markers, self._now())
        with self._lock:
            if total > len(markers):
                self._guard.oversize_array(total, len(markers))
            for problem in problems:
                self._reject('rejected_obstacles', ValueError(problem))
            self._guard.markers_capped(self._tracker)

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

    def _set_watchdog(self, what: str) -> None:
        if what.startswith('joint states') and self._watchdog.startswith('joint states'):
            self._watchdog = what  # the age in the text grows every tick: logged once
            return
        if what != self._watchdog:
            if what.startswith('waiting'):
                self.get_logger().info(f'watchdog: {what}')
            elif what != 'ok':
                self.get_logger().warning(f'watchdog: {what}')
            elif self._counters['watchdog_stops']:
                self.get_logger().info(f'watchdog: joint states are back after '
                                       f'{self._watchdog!r}; resuming')
            else:
                self.get_logger().info('joint states with consistent velocities received; '
                                       'controlling')
            self._watchdog = what

    def _loop(self) -> None:
        """Wall time: run the cycles due by the steady-clock deadlines until halted."""
        schedule = self._schedule
        while not self._halt.is_set():
            due = schedule.due(time.monotonic())
            for _ in range(due):
                self._take_joint_state()
                self._tick()
            stats = schedule.stats
            if stats.stalls > self._reported_stalls:
                self._reported_stalls = stats.stalls
                self.get_logger().warning(
                    f'control loop woke up late {stats.stalls} time(s) so far (worst '
                    f'{stats.worst_lateness * 1e3:.1f} ms): {stats.caught_up} missed cycle(s) '
                    f'run at once, {stats.skipped} skipped', throttle_duration_sec=10.0)
            if self._stopped.is_set():
                return
            self._halt.wait(max(0.0, schedule.next_deadline - time.monotonic()))

    def _tick(self) -> None:
        cpu, wall = time.thread_time(), time.perf_counter()
        try:
            with self._lock:
                self._tick_locked()
        except Exception as error:  # noqa: B902 - a crash would leave the arm at full speed
            self._fault('tick_exceptions', 'the control tick', error)
            self._ramp_after_fault()
        with self._lock:
            window = self._window
            window['node_tick_cpu_us'].append((time.thread_time() - cpu) * 1e6)
            window['node_tick_time_us'].append((time.perf_counter() - wall) * 1e6)

    def _ramp_after_fault(self) -> None:
        with self._lock:
            if not self._commanded:
                return
            command = self._command - np.clip(self._command, -self._step, self._step)
            try:
                self._controller.reset(None, command)
            finally:
                self._publish_command(command)

    def _tick_locked(self) -> None:
        now = self._now()
        self._ticks += 1
        if self._ticks % max(1, round(1.0 / self._dt)) == 1:
            self._guard.command_publishers(self, COMMAND_TOPIC)
            self._guard.joint_state_publishers(self)
        if self._stopping or self._faulted:
            if self._commanded:
                self._send(self._controller.stop_command(), now)
            if not np.any(self._command):
                if self._stopping:
                    self._stopped.set()
                elif self._faulted:
                    self._faulted = False
                    self._controller.reset(None, self._command)
            return
        if self._q is None or (not self._velocities_known and not self._at_rest):
            # Nothing to command from (or no knowing what the driver holds): say so.
            if self._q is not None:
                self._set_watchdog('waiting for joint velocities that agree with the positions')
            self._maybe_status(now)
            return
        age = now - self._state_time
        timeout = self._live['state_timeout']
        if age > timeout:
            self._stop_stale(age, timeout, now)
            return
        if not self._velocities_known:
            # At rest but not yet confirmed by a second state: zero is what the arm does.
            self._set_watchdog('waiting for a second joint state to confirm the arm is at rest')
            self._send(self._controller.stop_command(), now)
            return
        self._set_watchdog('ok')
        if self._end_effector is None:
            self._end_effector = np.asarray(self._controller.robot.tool_position(self._q))
        jog = None if self._orientation is None else self._jog.reference(
            now, self._dt, self._end_effector, self._orientation)
        if jog is None:
            reference = self._reference_for(now)
        else:
            # Held afterwards is where the jog left the tool, not where it started.
            reference, self._hold = jog, None
            self._set_reference('jogging /hqp/twist_cmd')
        # The movement's goal lets fields configured with ``goal: movement`` see past the target.
        goal = None if self._goal is None else self._goal.position
        self._guard.tick()
        obstacles = self._guard.obstacles(self._current_obstacles(now),
                                          lambda: arm_points(self._controller.robot, self._q))
        output = self._controller.step(self._q, reference, obstacles, now, goal=goal)
        command = np.asarray(output.command, dtype=float)
        self._diagnostics = dict(output.diagnostics)
        self._window['solve_time_us'].append(float(self._diagnostics.get('solve_time_us', 0.0)))
        self._window['step_cpu_us'].append(float(self._diagnostics.get('tick_cpu_us', 0.0)))
        self._log_blocked(str(self._diagnostics.get('blocked_by', '')))
        self._end_effector = np.asarray(output.end_effector.position, dtype=float)
        self._orientation = np.asarray(output.end_effector.orientation, dtype=float)
        bound = self._step * (1.0 + 1e-9) + 1e-12
        safe = (command.shape == self._command.shape and np.all(np.isfinite(command))
                and np.all(np.abs(command) <= self._qd_max * (1.0 + 1e-9))
                and np.all(np.abs(command - self._command) <= bound))
        if not safe:
            self._counters['unsafe_outputs'] += 1
            self.get_logger().error(f'controller output {command} is not finite or exceeds '
                                    f'the velocity or acceleration bounds: decelerating instead')
            self._controller.reset(self._q, self._command)
            command = self._controller.stop_command()
        elif not self._sim_time and self._now() - self._state_time > timeout:
            # The tick itself outlasted the state (a stall of this process): too old to act on.
            self._controller.reset(self._q, self._command)
            self._stop_stale(self._now() - self._state_time, timeout, now)
            return
        self._send(command, now)

    def _stop_stale(self, age: float, timeout: float, now: float) -> None:
        if self._watchdog == 'ok':
            self._counters['watchdog_stops'] += 1
            self._guard.states_lost()
        self._set_watchdog(f'joint states {age:.3f} s old (> {timeout:g} s): decelerating '
                           f'to zero at {self._acceleration:g} rad/s^2')
        self._counters['stale_ticks'] += 1
        self._send(self._controller.stop_command(), now)

    def _log_blocked(self, blocked: str) -> None:
        if blocked == self._blocked:
            return
        if blocked:
            self.get_logger().warning(
                f'blocked by {describe_blocked(blocked)}: the goal, '
                f'{self._diagnostics.get("goal_distance", math.nan):.3f} m away, is not '
                f'approached')
        else:
            self.get_logger().info(f'no longer blocked by {describe_blocked(self._blocked)}')
        self._blocked = blocked

    def _publish_command(self, command: np.ndarray) -> None:
        self._command = command
        self._commanded = True
        # The layout is never changed after it is built: every command shares it.
        self._command_pub.publish(Float64MultiArray(layout=self._command_layout,
                                                    data=command.tolist()))

    def _send(self, command: np.ndarray, now: float) -> None:
        self._publish_command(command)
        if self._end_effector is not None:
            pose = self._pose_msg
            pose.header.stamp = self.get_clock().now().to_msg()
            p = pose.pose.position
            p.x, p.y, p.z = self._end_effector.tolist()
            if self._orientation is not None:
                o = pose.pose.orientation
                o.x, o.y, o.z, o.w = self._orientation.tolist()
            self._end_effector_pub.publish(pose)
        self._maybe_status(now)

    def _maybe_status(self, now: float) -> None:
        last = self._last_status
        if last is not None and last <= now < last + self._status_period - 1e-9:
            return
        self._last_status = now
        self._status_pub.publish(self._status(self.get_clock().now().to_msg(), now))

    def stop(self, timeout: float | None = None) -> bool:
        """Ramp the arm to zero at the acceleration bound, then stop ticking (before exiting).

        Args:
            timeout: wall seconds to wait for the ramp; default the longest ramp plus 1 s.

        Returns:
            Whether a zero command was sent (and acknowledged by the subscribers) in time.
        """
        if timeout is None:
            timeout = float(np.max(self._qd_max)) / self._acceleration + 1.0
        with self._lock:
            self._stopping = True
            self.get_logger().info('stopping: ramping the arm to zero before exiting')
        if self._thread is not None and self._thread.is_alive():
            done = self._stopped.wait(timeout)
        else:
            deadline = time.monotonic() + timeout
            while not self._stopped.is_set() and time.monotonic() < deadline:
                with self._lock:
                    self._tick_locked()
                    if not self._commanded:
                        self._stopped.set()
                time.sleep(self._dt)
            done = self._stopped.is_set()
        self._halt.set()
        if self._commanded:
            done = self._command_pub.wait_for_all_acked(Duration(seconds=1.0)) and done
        return done

    def destroy_node(self) -> None:
        """Stop the loop thread, then destroy the node."""
        self._halt.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        super().destroy_node()

    def _status(self, stamp: Any, now: float) -> DiagnosticArray:
        state_age = now - self._state_time if self._state_time is not None else math.inf
        values = {'watchdog': self._watchdog, 'reference': self._reference,
                  'mode': self._live['mode'], 'node_ticks': self._ticks,
                  'obstacles': len(self._tracker), 'state_age': state_age}
        values.update(self.counters)
        if self._schedule is not None:
            stats = self._schedule.stats
            values.update({'loop_stalls': stats.stalls, 'loop_caught_up': stats.caught_up,
                           'loop_skipped': stats.skipped,
                           'loop_worst_lateness_ms': stats.worst_lateness * 1e3})
        values['window_ticks'] = len(self._window['node_tick_cpu_us'])
        for key, samples in self._window.items():
            samples.sort()
            values[f'{key}_p50'] = _percentile(samples, 50.0)
            values[f'{key}_p99'] = _percentile(samples, 99.0)
            samples.clear()
        for key, value in self._diagnostics.items():
            _flatten(values, key, value)
        level = DiagnosticStatus.OK
        message = self._reference
        if self._q is None or not self._velocities_known:
            level, message = DiagnosticStatus.WARN, self._watchdog
        elif self._watchdog != 'ok':
            level, message = DiagnosticStatus.ERROR, self._watchdog
        elif self._guard.counters['other_command_publishers']:
            level = DiagnosticStatus.ERROR
            message = (f'{self._guard.counters["other_command_publishers"]} other publisher(s) '
                       f'on {COMMAND_TOPIC}')
        elif self._faulted:
            level, message = DiagnosticStatus.ERROR, 'fault: bringing the arm to rest'
        elif self._diagnostics.get('safe_exit') or self._diagnostics.get('clamped') or \
                self._diagnostics.get('error'):
            # Before "blocked": a solver that fails is the cause of an arm that does not arrive.
            level = DiagnosticStatus.WARN
            message = (f'{self._reference}; safe exit {self._diagnostics.get("safe_exit")!r}, '
                       f'clamped {self._diagnostics.get("clamped")}, '
                       f'error {self._diagnostics.get("error")!r}')
        elif self._diagnostics.get('blocked_by'):
            level = DiagnosticStatus.WARN
            message = (f'blocked by {describe_blocked(self._diagnostics["blocked_by"])}; '
                       f'{self._reference}')
        elif self._guard.counters['other_joint_state_publishers']:
            level = DiagnosticStatus.WARN
            message = (f'{self._guard.counters["other_joint_state_publishers"] + 1} publishers '
                       f'on /joint_states')
        array = self._status_msg
        status = array.status[0]
        status.level, status.message = level, message
        # Built once, updated in place: new keys (a level's rows appearing) are appended.
        kept = self._status_values
        for key, value in values.items():
            entry = kept.get(key)
            if entry is None:
                entry = kept[key] = KeyValue(key=key)
                status.values.append(entry)
            entry.value = _text(value)
        array.header.stamp = stamp
        return array


def _sent(info: dict | None) -> tuple[int, float] | None:
    """(publication sequence number, source time s) of a sample, when the middleware gives them."""
    if not info or not info.get('publication_sequence_number') or not info.get(
            'source_timestamp'):
        return None
    return int(info['publication_sequence_number']), info['source_timestamp'] * 1e-9


LIVE_PARAMETERS = ('mode', 'state_timeout', 'target_timeout', 'max_target_offset')
WINDOW_KEYS = ('node_tick_cpu_us', 'node_tick_time_us', 'step_cpu_us', 'solve_time_us')


def _percentile(ordered: list[float], q: float) -> float:
    """``numpy.percentile(ordered, q)`` (linear, to the bit) of sorted samples; nan if none.

    A status carries eight of these: numpy's call overhead would cost more than the sort.
    """
    if not ordered:
        return math.nan
    virtual = (len(ordered) - 1) * (q / 100.0)
    below = math.floor(virtual)
    low, high = ordered[below], ordered[min(below + 1, len(ordered) - 1)]
    gamma = virtual - below
    # numpy's lerp: from the nearer end, so that the result is monotonic in q.
    if gamma >= 0.5:
        return high - (high - low) * (1.0 - gamma)
    return low + (high - low) * gamma


def _flatten(into: dict[str, Any], key: str, value: Any) -> None:
    if isinstance(value, dict):
        for sub, item in value.items():
            _flatten(into, f'{key}.{sub}', item)
    else:
        into[key] = value


def _text(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.ndarray):
        return str(value.tolist())
    return str(value)


def parameters(description: RobotDescription) -> tuple[Param, ...]:
    """Return ``PARAMETERS`` with the defaults of ``description``'s arm (limits, joint count)."""
    return with_defaults(PARAMETERS, {'acceleration_limit': description.acceleration_limit,
                                      'velocity_limits': list(description.qd_max)})


def _make_controller(params: dict[str, Any], description: RobotDescription) -> Controller:
    """Build the controller core from the node's parameters."""
    limits = [float(v) * float(params['velocity_scale']) for v in params['velocity_limits']]
    config = ControllerConfig(
        stack=stack_file(str(params['stack'])), rate=float(params['rate']),
        kappa=float(params['kappa']),
        safe_exit=str(params['safe_exit']), max_iterations=int(params['max_iterations']),
        robot=description,
        qd_max=limits, qdd_max=[float(params['acceleration_limit'])] * len(limits),
        task_parameters=environment_parameters())
    return Controller(config)


def main(args: list[str] | None = None) -> None:
    """Run the controller until SIGINT (``ros2 run hqp_dmp controller``)."""
    spin_node(ControllerNode, args)
