"""ROS 2 shell of the HQP controller: a loop at ``rate`` (Fig. 6.1's centre).

With ``use_sim_time`` the loop is an rclpy timer on the node clock: one cycle per period of
``/clock``. On wall time the timer is on the steady clock and ``hqp_dmp.cycle_schedule`` keeps the
deadlines: after a late wake-up the missed cycles (at most ``max_catch_up``) run at once, so the
command rate and the acceleration ramps keep wall time where a plain timer would drop periods.

Subscribes ``/joint_states`` (read by joint name), ``/dmp/target`` (tracking mode), ``/goal``
(attractor mode) and ``/obstacles`` (SPHERE markers = ellipsoids); publishes
``/forward_velocity_controller/commands`` (UR driver joint order), ``/hqp/end_effector`` and
``/hqp/status``. Every behaviour of the stack is in ``hqp_controller.controller.Controller``; this
node converts messages and time and runs the watchdog:

* joint states older than ``state_timeout`` (receive time, node clock): the command ramps to zero
  at the acceleration bound, then zeros are sent until states come back; the reason is logged and
  shown in ``/hqp/status``. A command computed from a state that old would act on where the arm
  was, not where it is.
* no fresh target for ``target_timeout`` (tracking) or no goal yet (attractor): the end-effector
  holds the position it had when the reference went missing, with the whole stack still active.
* a core output that is not finite or exceeds the velocity bounds is never sent (the core
  guarantees it; this is the last line of defence): the watchdog ramp is sent instead and counted.

The watchdog runs on the node clock. With ``use_sim_time`` that clock is the sim bridge's
``/clock``: if the bridge dies, sim time stops with it and so does the (simulated) world; the case
that matters on a real UR10, where the node runs on wall time, is covered by the ramp above.

The ramp is ``Controller.stop_command``, so the core's acceleration baseline stays the command
actually sent and the first command after recovery is bounded relative to it.
"""

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, Quaternion
from hqp_controller.controller import Controller, ControllerConfig
from hqp_controller.robot import CB3_VELOCITY_LIMITS
from hqp_controller.targets import Goal, Target
from hqp_dmp import conversions as cv
from hqp_dmp.cycle_schedule import CycleSchedule
from hqp_dmp.input_checks import arm_points, CappedTracker, InputGuard
from hqp_dmp.params import declare, Param
from hqp_dmp.spin import spin_node
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

COMMAND_TOPIC = '/forward_velocity_controller/commands'

PARAMETERS = (
    Param('rate', 100.0, 'Control rate, Hz: on the steady clock, or on sim time with '
          'use_sim_time.',
          low=1.0, high=1000.0, read_only=True),
    Param('mode', 'tracking', 'Reference: tracking follows /dmp/target (Eq. 3.4); attractor '
          'goes to /goal with the attractive field (Eqs. 4.2-4.5).',
          choices=('tracking', 'attractor')),
    Param('stack', 'table_4_4', 'Stack preset (config/stacks/<name>.yaml) or YAML path.',
          read_only=True),
    Param('safe_exit', 'predict', 'Command when the active search hits its iteration cap '
          '(Alg. 3): zero, predict or hold.', choices=('zero', 'predict', 'hold'),
          read_only=True),
    Param('max_iterations', 100, 'Active-search iteration cap of the HQP solver.', low=1,
          high=10000, read_only=True),
    Param('kappa', 0.2, 'Default gain of the inequality tasks (Eqs. 3.5, 3.9, 3.11).',
          low=0.001, high=1.0, read_only=True),
    Param('acceleration_limit', 5.0, 'Joint acceleration bound (Eq. 3.7), rad/s^2; also the '
          'watchdog deceleration.', low=0.1, high=100.0, read_only=True),
    Param('velocity_limits', list(CB3_VELOCITY_LIMITS), 'Joint speed limits, rad/s, UR driver '
          "order; default the UR10 CB3's of ur_description (example-robot-data's URDF allows "
          '2.16-3.2 rad/s, more than the real arm).', low=0.01, high=10.0, length=6,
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
    Param('status_every', 1, 'Publish /hqp/status every this many ticks.', low=1, high=1000),
    Param('max_catch_up', 5, 'Wall time: after a late wake-up, at most this many missed cycles '
          'run at once (so the rate and the acceleration ramps keep wall time); more are '
          'skipped and counted. 0 drops them all, like a plain timer. Unused with use_sim_time.',
          low=0, high=100, read_only=True),
    Param('max_target_offset', 0.5, 'Targets farther than this from the measured end-effector '
          '(m) are refused as jumps.', low=0.01, high=10.0),
)


class ControllerNode(Node):
    """The HQP controller behind the UR driver's velocity interface (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        """Create the node; ``kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""
        super().__init__('controller', **kwargs)
        p = declare(self, PARAMETERS, on_refused=lambda reason: self._guard.parameter_refused(
            reason))
        self._dt = 1.0 / float(p['rate'])
        self._frame_id = str(p['frame_id'])
        self._controller = _make_controller(p)
        self._joint_names = [str(p['joint_prefix']) + n
                             for n in self._controller.robot.joint_names]
        self._qd_max = np.asarray(self._controller.robot.qd_max, dtype=float)
        self._acceleration = float(p['acceleration_limit'])

        self._q: np.ndarray | None = None
        self._state_time: float | None = None
        self._target: Target | None = None
        self._target_time: float | None = None
        self._goal: Goal | None = None
        self._hold: np.ndarray | None = None
        self._end_effector: np.ndarray | None = None
        self._orientation: np.ndarray | None = None
        self._command = np.zeros(len(self._joint_names))
        self._watchdog = 'waiting for /joint_states'
        self._reference = 'none'
        self._tracker = CappedTracker(frame_id=self._frame_id)
        self._guard = InputGuard(self._joint_names, self.get_logger())
        self._ticks = 0
        self._counters = {'unsafe_outputs': 0, 'stale_ticks': 0, 'watchdog_stops': 0,
                          'rejected_joint_states': 0, 'rejected_targets': 0,
                          'rejected_goals': 0, 'rejected_obstacles': 0}
        self._diagnostics: dict[str, Any] = {}
        self._blocked = ''

        self._command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)
        self._end_effector_pub = self.create_publisher(
            PoseStamped, '/hqp/end_effector', 10)
        self._status_pub = self.create_publisher(DiagnosticArray, '/hqp/status', 10)
        self.create_subscription(JointState, '/joint_states', self._on_joint_state, 10)
        self.create_subscription(MultiDOFJointTrajectory, '/dmp/target', self._on_target, 10)
        self.create_subscription(PointStamped, '/goal', self._on_goal, 10)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles, 10)
        self._schedule: CycleSchedule | None = None
        self._reported_stalls = 0
        if self.get_parameter('use_sim_time').value:
            self.create_timer(self._dt, self._on_tick)
            loop = 'sim time'
        else:
            self._schedule = CycleSchedule(self._dt, int(p['max_catch_up']))
            self._pending = 0
            self._catch_up = self.create_guard_condition(self._on_catch_up)
            self.create_timer(self._dt, self._on_wall_timer,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            loop = f'steady clock, catch-up <= {p["max_catch_up"]} cycles'
        self.get_logger().info(
            f'HQP controller at {p["rate"]:g} Hz ({loop}), stack {p["stack"]!r}, '
            f'mode {p["mode"]!r}, safe exit {p["safe_exit"]!r}; waiting for /joint_states')

    @property
    def controller(self) -> Controller:
        """The controller core."""
        return self._controller

    @property
    def counters(self) -> dict[str, int]:
        """Counts of rejected inputs, watchdog stops and unsafe outputs (as in /hqp/status)."""
        return {**self._counters, **self._guard.counters}

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reject(self, counter: str, error: Exception) -> None:
        self._counters[counter] += 1
        # Throttled per kind, so that a flood of one kind does not hide another.
        self._guard.log(counter, f'{counter.replace("_", " ")[:-1]}: {error}',
                        count=self._counters[counter])

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q, qdot = cv.joint_state_to_arrays(msg, self._joint_names)
        except ValueError as error:
            self._reject('rejected_joint_states', error)
            return
        try:
            self._guard.joint_state(msg, self._now())
        except ValueError:
            return
        if self._q is None:
            # The arm may already be moving (another controller, a restart): bound the first
            # command's acceleration relative to what the joints do, not to rest.
            self._controller.reset(q, qdot)
            self._command = self._controller.previous_command
        self._q = q
        self._state_time = self._now()

    def _on_target(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            position, velocity, _ = cv.msg_to_target(msg, self._frame_id)
            self._guard.target(position, self._end_effector,
                               self.get_parameter('max_target_offset').value)
        except ValueError as error:
            self._reject('rejected_targets', error)
            return
        self._target = Target(position, velocity)
        self._target_time = self._now()

    def _on_goal(self, msg: PointStamped) -> None:
        try:
            position = cv.point_to_array(msg, self._frame_id)
            self._guard.goal(position)
            self._goal = Goal(position)
        except ValueError as error:
            self._reject('rejected_goals', error)
            return
        self.get_logger().info(f'goal {np.round(self._goal.position, 3).tolist()}')

    def _on_obstacles(self, msg: MarkerArray) -> None:
        for problem in self._tracker.apply(msg, self._now()):
            self._reject('rejected_obstacles', ValueError(problem))
        self._guard.markers_capped(self._tracker)

    def _reference_for(self, now: float) -> Target | Goal:
        mode = self.get_parameter('mode').value
        if mode == 'tracking':
            fresh = (self._target_time is not None
                     and now - self._target_time <= self.get_parameter('target_timeout').value)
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
        if what != self._watchdog:
            log = self.get_logger().warning if what != 'ok' else self.get_logger().info
            if what != 'ok':
                log(f'watchdog: {what}')
            elif self._counters['watchdog_stops']:
                log(f'watchdog: joint states are back after {self._watchdog!r}; resuming')
            else:
                log('first joint states received; controlling')
            self._watchdog = what

    def _on_wall_timer(self) -> None:
        due = self._schedule.due(time.monotonic())
        if due == 1:
            self._on_tick()
        elif due > 1:
            # The executor serves timers before subscriptions: the joint states that came in
            # during the stall are taken in first, then the guard condition runs the batch.
            self._pending += due
            self._catch_up.trigger()
        stats = self._schedule.stats
        if stats.stalls > self._reported_stalls:
            self._reported_stalls = stats.stalls
            self.get_logger().warning(
                f'control loop woke up late {stats.stalls} time(s) so far (worst '
                f'{stats.worst_lateness * 1e3:.1f} ms): {stats.caught_up} missed cycle(s) run at '
                f'once, {stats.skipped} skipped', throttle_duration_sec=10.0)

    def _on_catch_up(self) -> None:
        pending, self._pending = self._pending, 0
        for _ in range(pending):
            self._on_tick()

    def _on_tick(self) -> None:
        now = self._now()
        self._ticks += 1
        if self._ticks % max(1, round(1.0 / self._dt)) == 1:
            self._guard.command_publishers(self, COMMAND_TOPIC)
        if self._q is None:
            # Nothing to command from; say so, so /hqp/status explains the silence.
            if self._ticks % self.get_parameter('status_every').value == 0:
                self._status_pub.publish(self._status(self.get_clock().now().to_msg(), now))
            return
        age = now - self._state_time
        timeout = self.get_parameter('state_timeout').value
        if age > timeout:
            if self._watchdog == 'ok':
                self._counters['watchdog_stops'] += 1
                self._guard.states_lost()
            self._set_watchdog(f'joint states {age:.3f} s old (> {timeout:g} s): decelerating '
                               f'to zero at {self._acceleration:g} rad/s^2')
            self._counters['stale_ticks'] += 1
            self._send(self._controller.stop_command(), now)
            return
        self._set_watchdog('ok')
        if self._end_effector is None:
            self._end_effector = np.asarray(self._controller.robot.tool_position(self._q))
        reference = self._reference_for(now)
        # The movement's goal lets fields configured with ``goal: movement`` see past the target.
        goal = None if self._goal is None else self._goal.position
        self._guard.tick()
        obstacles = self._guard.obstacles(self._tracker.obstacles(now),
                                          lambda: arm_points(self._controller.robot, self._q))
        output = self._controller.step(self._q, reference, obstacles, now, goal=goal)
        command = np.asarray(output.command, dtype=float)
        self._diagnostics = dict(output.diagnostics)
        self._log_blocked(str(self._diagnostics.get('blocked_by', '')))
        self._end_effector = np.asarray(output.end_effector.position, dtype=float)
        self._orientation = np.asarray(output.end_effector.orientation, dtype=float)
        bound = self._acceleration * self._dt * (1.0 + 1e-9) + 1e-12
        safe = (command.shape == self._command.shape and np.all(np.isfinite(command))
                and np.all(np.abs(command) <= self._qd_max * (1.0 + 1e-9))
                and np.all(np.abs(command - self._command) <= bound))
        if not safe:
            self._counters['unsafe_outputs'] += 1
            self.get_logger().error(f'controller output {command} is not finite or exceeds '
                                    f'the velocity or acceleration bounds: decelerating instead')
            self._controller.reset(self._q, self._command)
            command = self._controller.stop_command()
        self._send(command, now)

    def _log_blocked(self, blocked: str) -> None:
        if blocked == self._blocked:
            return
        if blocked:
            self.get_logger().warning(
                f'blocked by obstacle {blocked}: the goal, '
                f'{self._diagnostics.get("goal_distance", math.nan):.3f} m away, is not '
                f'approached while its avoidance rows bind')
        else:
            self.get_logger().info(f'no longer blocked by obstacle {self._blocked}')
        self._blocked = blocked

    def _send(self, command: np.ndarray, now: float) -> None:
        self._command = command
        msg = Float64MultiArray(data=[float(v) for v in command])
        msg.layout.dim = [MultiArrayDimension(label='joints', size=len(command), stride=1)]
        self._command_pub.publish(msg)
        stamp = self.get_clock().now().to_msg()
        if self._end_effector is not None:
            pose = cv.arrays_to_pose(self._end_effector, None, stamp, self._frame_id)
            if self._orientation is not None:
                x, y, z, w = (float(v) for v in self._orientation)
                pose.pose.orientation = Quaternion(x=x, y=y, z=z, w=w)
            self._end_effector_pub.publish(pose)
        if self._ticks % self.get_parameter('status_every').value == 0:
            self._status_pub.publish(self._status(stamp, now))

    def _status(self, stamp: Any, now: float) -> DiagnosticArray:
        state_age = now - self._state_time if self._state_time is not None else math.inf
        values = {'watchdog': self._watchdog, 'reference': self._reference,
                  'mode': self.get_parameter('mode').value, 'node_ticks': self._ticks,
                  'obstacles': len(self._tracker), 'state_age': state_age}
        values.update(self.counters)
        if self._schedule is not None:
            stats = self._schedule.stats
            values.update({'loop_stalls': stats.stalls, 'loop_caught_up': stats.caught_up,
                           'loop_skipped': stats.skipped,
                           'loop_worst_lateness_ms': stats.worst_lateness * 1e3})
        for key, value in self._diagnostics.items():
            _flatten(values, key, value)
        level = DiagnosticStatus.OK
        message = self._reference
        if self._q is None:
            level, message = DiagnosticStatus.WARN, self._watchdog
        elif self._watchdog != 'ok':
            level, message = DiagnosticStatus.ERROR, self._watchdog
        elif self._guard.counters['other_command_publishers']:
            level = DiagnosticStatus.ERROR
            message = (f'{self._guard.counters["other_command_publishers"]} other publisher(s) '
                       f'on {COMMAND_TOPIC}')
        elif self._diagnostics.get('blocked_by'):
            level = DiagnosticStatus.WARN
            message = f'blocked by obstacle {self._diagnostics["blocked_by"]}; {self._reference}'
        elif self._diagnostics.get('safe_exit') or self._diagnostics.get('clamped') or \
                self._diagnostics.get('error'):
            level = DiagnosticStatus.WARN
            message = (f'{self._reference}; safe exit {self._diagnostics.get("safe_exit")!r}, '
                       f'clamped {self._diagnostics.get("clamped")}, '
                       f'error {self._diagnostics.get("error")!r}')
        status = DiagnosticStatus(level=level, name='hqp_controller', message=message,
                                  hardware_id='ur10',
                                  values=[KeyValue(key=k, value=_text(v))
                                          for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = stamp
        return array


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


def _make_controller(p: dict[str, Any]) -> Controller:
    """Build the controller core from the node's parameters."""
    limits = [float(v) * float(p['velocity_scale']) for v in p['velocity_limits']]
    config = ControllerConfig(
        stack=str(p['stack']), rate=float(p['rate']), kappa=float(p['kappa']),
        safe_exit=str(p['safe_exit']), max_iterations=int(p['max_iterations']),
        qd_max=limits, qdd_max=[float(p['acceleration_limit'])] * len(limits))
    return Controller(config)


def main(args: list[str] | None = None) -> None:
    """Run the controller until SIGINT (``ros2 run hqp_dmp controller``)."""
    spin_node(ControllerNode, args)
