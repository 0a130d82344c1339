"""The controller node's ways to bring the arm to rest, and the watchdog's state in words.

Mixed into :class:`hqp_dmp_ros.controller_node.ControllerNode`, whose state and tick these
methods share. Every stop ramps each joint's command at its acceleration bound (the core's
``qdd_max / rate`` per tick, Eq. 3.7), so the arm is never asked for a jump to zero:

* the watchdog (``_stop_stale``): joint states older than ``state_timeout``, or stamped ahead of
  a node clock that went back (``clock_jumps_back``); counted in ``watchdog_stops`` (each time it
  takes over) and ``stale_ticks``;
* a fault (``_ramp_after_fault``): an exception in a tick or a callback, after which control
  resumes from rest;
* shutdown (:meth:`ControllerStops.stop`): SIGINT or SIGTERM through ``hqp_dmp_ros.spin``.
"""

import math
import time

from hqp_controller.blocked import describe as describe_blocked
import numpy as np
from rclpy.duration import Duration


def rates(values: np.ndarray) -> str:
    """Return per-joint bounds in words: one number when they are all equal, else all."""
    values = np.asarray(values, dtype=float)
    if np.all(values == values[0]):
        return f'{values[0]:g}'
    return '/'.join(f'{value:g}' for value in values)


class ControllerStops:
    """The stops of the controller node (see the module docstring)."""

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

    def _ramp_after_fault(self) -> None:
        with self._lock:
            if not self._commanded:
                return
            command = self._command - np.clip(self._command, -self._step, self._step)
            try:
                self._controller.reset(None, command)
            finally:
                self._publish_command(command)

    def _stop_stale(self, age: float, timeout: float, now: float) -> None:
        if self._watchdog == 'ok':
            self._counters['watchdog_stops'] += 1
            self._guard.states_lost()
        if age < 0.0:
            if not self._watchdog.startswith('joint states'):
                self._counters['clock_jumps_back'] += 1
            what = f'stamped {-age:.3f} s ahead of the node clock, which went back'
        else:
            what = f'{age:.3f} s old (> {timeout:g} s)'
        self._set_watchdog(f'joint states {what}: decelerating to zero at '
                           f'{rates(self._acceleration)} rad/s^2')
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

    def stop(self, timeout: float | None = None) -> bool:
        """Ramp the arm to zero at the acceleration bound, then stop ticking (before exiting).

        Args:
            timeout: wall seconds to wait for the ramp; default the longest ramp plus 1 s.

        Returns:
            Whether a zero command was sent (and acknowledged by the subscribers) in time.
        """
        if timeout is None:
            timeout = float(np.max(self._qd_max / self._acceleration)) + 1.0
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
