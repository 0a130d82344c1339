"""ROS 2 shell of the HQP controller: a loop at ``rate`` (Fig. 6.1's centre).

With ``use_sim_time`` the loop is an rclpy timer on the node clock: one cycle per period of
``/clock``, in the executor that spins the node (the lockstep runner's, so a run is
reproducible). On wall time the loop is a thread of its own that sleeps until the deadlines of
``hqp_controller.cycle_schedule``: the executor thread that takes the other inputs cannot delay
it, and after a late wake-up the missed cycles (at most ``max_catch_up``) run at once, so the
command rate and the acceleration ramps keep wall time. The loop thread takes the newest joint
state and the newest ``/dmp/target`` itself before each cycle (``hqp_dmp_ros.joint_state_gate``):
a flood of states costs one take per cycle, not an executor wake-up each.

The inputs, their checks and the reference are ``hqp_dmp_ros.controller_inputs``; ``/hqp/status``
is ``hqp_dmp_ros.controller_status``; every behaviour of the stack is the core's
(``hqp_controller.controller.Controller``). This node runs the tick and the watchdog
(``docs/safety.md``):

* a joint state older than ``state_timeout`` (by its stamp or arrival; checked again just before
  a command is published), or stamped ahead of a node clock that went back (``clock_jumps_back``):
  the command ramps to zero at the acceleration bound, then zeros are sent until states come
  back. A command from a state that old would act on where the arm was.
* after start: zeros while the measured joints are at rest, nothing while they move, control
  only once a state's velocities agree with the positions' motion (the first command bounded
  relative to the measured velocity).
* ``/hqp/twist_cmd`` jogs the tool at the tracking level, above ``/dmp/target``; stale by stamp
  it ramps to zero over ``twist_ramp`` (``hqp_controller.twist_jog``).
* a core output that is not finite or exceeds the velocity or acceleration bounds is never
  sent (the last line of defence): the watchdog ramp is sent instead and counted.
* an exception in a callback or a tick is caught, counted and logged once per kind; the arm
  ramps to rest, then control resumes. :meth:`ControllerNode.stop` (SIGINT, SIGTERM through
  ``hqp_dmp_ros.spin``) ramps the arm to zero before the node is destroyed.

The ramp is ``Controller.stop_command``, so the core's acceleration baseline stays the command
actually sent and the first command after recovery is bounded relative to it.
"""

import math
import os
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from hqp_controller import environment
from hqp_controller.cycle_schedule import CycleSchedule
from hqp_controller.detour import FOLLOWING
from hqp_controller.nearest_obstacles import arm_points
from hqp_controller.targets import Goal, Target
from hqp_controller.tasks.orientation import uses_orientation
from hqp_controller.twist_jog import JogConfig, TwistJog
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_inputs import ControllerInputs
from hqp_dmp_ros.controller_params import LIVE_PARAMETERS, make_controller, parameters
from hqp_dmp_ros.controller_params import PARAMETERS  # noqa: F401 - imported from here
from hqp_dmp_ros.controller_status import status_level, StatusReport
from hqp_dmp_ros.controller_stops import ControllerStops
from hqp_dmp_ros.controller_view import ControllerView
from hqp_dmp_ros.input_checks import InputGuard, STAMP_TOLERANCE
from hqp_dmp_ros.joint_state_gate import StartGate, take_newest
from hqp_dmp_ros.obstacle_input import CappedTracker
from hqp_dmp_ros.package_files import environment_file
from hqp_dmp_ros.params import declare, declare_robot, GuardedParameterService
from hqp_dmp_ros.scheduling_group import own_session, request_slice
from hqp_dmp_ros.spin import spin_node
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

COMMAND_TOPIC = '/forward_velocity_controller/commands'
#: s: the interpreter's thread switch interval once the wall-time loop thread runs.
SWITCH_INTERVAL = 0.0005


class ControllerNode(ControllerInputs, ControllerStops, ControllerView, Node):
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
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        # The topics before the controller: DDS matches them with the driver's (0.1-2 s under
        # load, bench/results/startup.md) while the stack's models are built. Nothing is taken
        # or called back before the loop starts.
        self._create_interfaces()
        self._controller = make_controller(params, description)
        robot = self._controller.robot
        self._joint_names = [str(params['joint_prefix']) + n for n in robot.joint_names]
        self._qd_max = np.asarray(robot.qd_max, dtype=float)
        # Per joint, rad/s^2: the stops ramp each joint at its own bound, as the core does.
        self._acceleration = np.asarray(robot.qdd_max, dtype=float)
        self._step = self._acceleration * self._dt
        self._guard = InputGuard(self._joint_names, self.get_logger(),
                                 q_limits=(robot.q_min, robot.q_max),
                                 qd_limit=np.asarray(params['velocity_limits'], dtype=float),
                                 robot=description,
                                 environment=environment.load(environment_file()))
        self._guard.counters['refused_parameters'] += self._refused_early
        self._gate = StartGate(self._step, self._guard)
        self._init_state(params)
        # Run-time parameters, read once per change rather than through rclpy every tick.
        self._live = {name: self.get_parameter(name).value for name in LIVE_PARAMETERS}
        self.add_post_set_parameters_callback(self._parameters_set)
        self._jog = TwistJog(JogConfig(timeout=float(params['twist_timeout']),
                                       ramp=float(params['twist_ramp'])))
        self._track_orientation = uses_orientation(self._controller.stack)
        self._start_loop(params)

    def _init_state(self, params: dict[str, Any]) -> None:
        """Create the state the inputs and the tick share, and the messages built once."""
        self._q: np.ndarray | None = None
        self._state_time: float | None = None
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
        self._blocked = ''
        self._detour = ''
        self._detours_failed = 0
        self._escape = ''
        self._tracker = CappedTracker(frame_id=self._frame_id,
                                      max_obstacle_speed=float(params['max_obstacle_speed']))
        self._ticks = 0
        self._counters = {'unsafe_outputs': 0, 'stale_ticks': 0, 'watchdog_stops': 0,
                          'rejected_joint_states': 0, 'rejected_targets': 0,
                          'rejected_goals': 0, 'rejected_obstacles': 0,
                          'joint_states_received': 0, 'obstacle_messages_received': 0,
                          'targets_received': 0, 'goals_received': 0, 'twists_received': 0,
                          'rejected_twists': 0, 'clock_jumps_back': 0}
        self._diagnostics: dict[str, Any] = {}
        self._faults_logged: set[tuple[str, str]] = set()
        self._report = StatusReport(1.0 / float(params['status_rate'])
                                    if params['status_rate'] > 0.0 else 0.0)
        self._window = self._report.window
        self._pose_msg = conversions.arrays_to_pose(np.zeros(3), None, conversions.Time(),
                                                    self._frame_id)
        self._command_layout = MultiArrayLayout(dim=[MultiArrayDimension(
            label='joints', size=len(self._joint_names), stride=1)])

    def _create_interfaces(self) -> None:
        """Create the publishers, then the subscriptions (``ControllerInputs``)."""
        quiet_pub = PublisherEventCallbacks(use_default_callbacks=False)
        self._command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10,
                                                  event_callbacks=quiet_pub)
        self._end_effector_pub = self.create_publisher(PoseStamped, '/hqp/end_effector', 10,
                                                       event_callbacks=quiet_pub)
        self._status_pub = self.create_publisher(DiagnosticArray, '/hqp/status', 10,
                                                 event_callbacks=quiet_pub)
        self._subscribe()

    def _start_loop(self, params: dict[str, Any]) -> None:
        """Start the loop: a timer on sim time, on wall time a thread of its own."""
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

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _loop(self) -> None:
        """Wall time: run the cycles due by the steady-clock deadlines until halted."""
        self._raise_priority()
        slice_ = float(self.get_parameter('loop_slice').value)
        if slice_ > 0.0:
            self.get_logger().info(f'control loop thread: {request_slice(slice_)}')
        schedule = self._schedule
        while not self._halt.is_set():
            due = schedule.due(time.monotonic())
            for _ in range(due):
                take_newest(self._joint_state_sub, self._take_failed)
                take_newest(self._target_sub, self._take_failed)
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

    def _raise_priority(self) -> None:
        """Give the calling (loop) thread ``loop_priority`` under SCHED_FIFO, when asked and let.

        Other processes of the machine then cannot delay a deadline; the thread still waits for
        the interpreter lock, which the executor thread holds only between its C calls.
        """
        priority = int(self.get_parameter('loop_priority').value)
        if priority <= 0:
            return
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO,
                                  os.sched_param(priority))
        except (OSError, AttributeError) as error:
            self.get_logger().warning(f'loop_priority {priority}: SCHED_FIFO refused ({error}); '
                                      'the control loop runs with normal scheduling')
            return
        self.get_logger().info(f'control loop thread at SCHED_FIFO priority {priority}')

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
        if self._q is None or (not self._gate.velocities_known and not self._gate.at_rest):
            # Nothing to command from (or no knowing what the driver holds): say so.
            if self._q is not None:
                self._set_watchdog('waiting for joint velocities that agree with the positions')
            self._maybe_status(now)
            return
        age = now - self._state_time
        timeout = self._live['state_timeout']
        if age > timeout or age < -STAMP_TOLERANCE:
            # Too old, or stamped ahead of a node clock that went back (a restarted simulation):
            # either way it says where the arm was, not where it is.
            self._stop_stale(age, timeout, now)
            return
        if not self._gate.velocities_known:
            # At rest but not yet confirmed by a second state: zero is what the arm does.
            self._set_watchdog('waiting for a second joint state to confirm the arm is at rest')
            self._send(self._controller.stop_command(), now)
            return
        self._set_watchdog('ok')
        self._control(now, timeout)

    def _control(self, now: float, timeout: float) -> None:
        """Step the core on the newest state and send its command, checked once more."""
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
        command = self._step_core(reference, obstacles, now, goal)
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

    def _step_core(self, reference: Target | Goal, obstacles: list, now: float,
                   goal: np.ndarray | None) -> np.ndarray:
        """Return the core's command (n,) rad/s; keep its diagnostics and end-effector."""
        output = self._controller.step(self._q, reference, obstacles, now, goal=goal)
        self._diagnostics = dict(output.diagnostics)
        self._window['solve_time_us'].append(float(self._diagnostics.get('solve_time_us', 0.0)))
        self._window['step_cpu_us'].append(float(self._diagnostics.get('tick_cpu_us', 0.0)))
        self._log_blocked(str(self._diagnostics.get('blocked_by', '')))
        self._log_detour(str(self._diagnostics.get('detour', '')))
        self._log_escape(str(self._diagnostics.get('pinch_escape', '')))
        self._end_effector = np.asarray(output.end_effector.position, dtype=float)
        self._orientation = np.asarray(output.end_effector.orientation, dtype=float)
        return np.asarray(output.command, dtype=float)

    def _log_detour(self, detour: str) -> None:
        """Say once when a detour is planned, followed, or ends."""
        if detour == self._detour:
            return
        failed = self._diagnostics.get('detours_failed', 0)
        if detour:
            self.get_logger().info(f'detour: {detour} a joint-space path round the block')
        elif self._detour == FOLLOWING or failed > self._detours_failed:
            outcome = 'given up' if failed > self._detours_failed else 'path followed'
            self.get_logger().info(f'detour ended: {outcome}')
        self._detour, self._detours_failed = detour, failed

    def _log_escape(self, escape: str) -> None:
        """Say once when a pinch escape is taken and when it has ended."""
        if escape == self._escape:
            return
        if escape:
            clearance = float(self._diagnostics.get('pinch_escape_clearance', float('nan')))
            self.get_logger().warn(
                f'pinch escape: two obstacles close on a link from opposite sides; leaving '
                f'sideways (least predicted clearance {clearance:.3f} m)')
        else:
            self.get_logger().info('pinch escape ended')
        self._escape = escape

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
        if self._report.due(now):
            self._status_pub.publish(self._status(self.get_clock().now().to_msg(), now))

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
        level, message = status_level(
            controlling=self._q is not None and self._gate.velocities_known,
            watchdog=self._watchdog, reference=self._reference, faulted=self._faulted,
            diagnostics=self._diagnostics, counters=self._guard.counters,
            command_topic=COMMAND_TOPIC)
        return self._report.build(stamp, values, self._diagnostics, level, message)


def _executable_node() -> ControllerNode:
    """Build the node of the ``controller`` executable: on wall time, in a session of its own."""
    node = ControllerNode()
    if not node._sim_time and node.get_parameter('own_session').value:
        node.get_logger().info(f'own_session: {own_session()}')
    return node


def main(args: list[str] | None = None) -> None:
    """Run the controller until SIGINT or SIGTERM (``ros2 run hqp_dmp controller``)."""
    # This process never renders: without an OpenGL backend, importing MuJoCo (for the hull
    # rows) skips glfw, whose import runs a subprocess (0.1-0.4 s of start-up;
    # bench/results/startup.md). A user's own MUJOCO_GL is kept.
    os.environ.setdefault('MUJOCO_GL', 'disable')
    spin_node(_executable_node, args)
