"""Read-only views of the controller node's state, for tests and tools.

Mixed into :class:`hqp_dmp_ros.controller_node.ControllerNode`: what a test waits on or checks
(the ticks run, the wall-time loop's schedule, the live parameters) and the parts it drives
through their own public methods (the input guard, the obstacle tracker, the lock the inputs
and the tick share). Nothing here changes the node.
"""

import threading
from typing import Any

from hqp_controller.controller import Controller
from hqp_controller.cycle_schedule import ScheduleStats
from hqp_dmp_ros.input_checks import InputGuard
from hqp_dmp_ros.obstacle_input import CappedTracker


class ControllerView:
    """The node's state, read-only (see the module docstring)."""

    @property
    def controller(self) -> Controller:
        """The controller core."""
        return self._controller

    @property
    def velocities_known(self) -> bool:
        """Whether the measured velocities have agreed with the positions (control started)."""
        return self._gate.velocities_known

    @property
    def obstacles_held(self) -> int:
        """How many obstacles of ``/obstacles`` the node holds (``ns/id`` keys)."""
        return len(self._tracker)

    @property
    def counters(self) -> dict[str, int]:
        """Counts of rejected inputs, watchdog stops, faults and unsafe outputs (/hqp/status)."""
        return {**self._counters, **self._guard.counters}

    @property
    def ticks(self) -> int:
        """Control ticks run since the start (``node_ticks`` of ``/hqp/status``)."""
        return self._ticks

    @property
    def loop_stats(self) -> ScheduleStats | None:
        """The wall-time loop's cycles, stalls and catch-ups (live), None on sim time."""
        return None if self._schedule is None else self._schedule.stats

    @property
    def live_parameters(self) -> dict[str, Any]:
        """A copy of the run-time parameters as the tick reads them (updated on every set)."""
        return dict(self._live)

    @property
    def input_guard(self) -> InputGuard:
        """The checks of every input and their counters."""
        return self._guard

    @property
    def obstacle_tracker(self) -> CappedTracker:
        """The tracker of ``/obstacles`` (guarded by a lock of its own, never ``state_lock``)."""
        return self._tracker

    @property
    def state_lock(self) -> threading.RLock:
        """The lock the input callbacks and the tick hold while they use the node's state."""
        return self._lock
