"""Which control cycles are due: deadlines on a steady clock, missed ones caught up (bounded).

The controller node runs on wall time from an rclpy timer on the steady clock. When that timer
fires late, rcl moves its next call past now and the periods in between are gone: on a machine that
stalls for tens of milliseconds (docs/measurements.md), that lowers the command rate and stretches
every acceleration-bounded ramp of the controller (braking included) over more wall time than
designed. ``CycleSchedule`` keeps the
deadlines ``t0 + k * period`` and says how many cycles are due at a timer call, so the node runs
the missed ones at once and its ramps keep wall time, as ``ros2_control_node``'s update loop does
by sleeping until absolute deadlines. Each cycle still moves every joint speed by at most
``qdd_max * period`` (Eq. 3.7). A stall longer than ``max_catch_up`` periods is not caught up
beyond that: those cycles are skipped and counted, and by then the joint-state watchdog owns the
arm.
"""

from dataclasses import dataclass
import math


@dataclass
class ScheduleStats:
    """What the schedule has seen.

    Attributes:
        cycles: cycles handed out (run).
        stalls: calls that came a whole period or more after the oldest due deadline.
        caught_up: cycles run at once after a stall (each one a period a plain timer drops).
        skipped: cycles given up because a stall exceeded ``max_catch_up`` periods.
        worst_lateness: largest delay of a call after the oldest due deadline, s.
    """

    cycles: int = 0
    stalls: int = 0
    caught_up: int = 0
    skipped: int = 0
    worst_lateness: float = 0.0


class CycleSchedule:
    """Deadlines every ``period`` s from the first call; :meth:`due` counts the cycles to run."""

    def __init__(self, period: float, max_catch_up: int) -> None:
        """Prepare an empty schedule; the first :meth:`due` call sets the first deadline.

        Args:
            period: time between deadlines, s (> 0, finite).
            max_catch_up: most missed cycles run at once after a stall (>= 0; 0 drops them
                all, like a plain timer).

        Raises:
            ValueError: on a period that is not positive and finite, or a negative
                ``max_catch_up``.
        """
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be > 0 s, got {period}')
        if max_catch_up < 0:
            raise ValueError(f'max_catch_up must be >= 0, got {max_catch_up}')
        self.period = float(period)
        self.max_catch_up = int(max_catch_up)
        self.stats = ScheduleStats()
        self._next: float | None = None

    @property
    def next_deadline(self) -> float | None:
        """The next deadline, s on the steady clock (None before the first call)."""
        return self._next

    def due(self, now: float) -> int:
        """Count the cycles to run at ``now`` and move the next deadline past them.

        Args:
            now: steady-clock time of the timer call, s (``time.monotonic``).

        Returns:
            0 when the call is more than half a period early (nothing is due yet), else
            ``1 + min(behind, max_catch_up)``, where ``behind`` is the number of whole periods
            since the oldest due deadline.
        """
        if self._next is None:
            self._next = now
        lateness = now - self._next
        if lateness < -0.5 * self.period:
            return 0
        stats = self.stats
        behind = max(0, int(lateness // self.period))
        stats.worst_lateness = max(stats.worst_lateness, lateness)
        if behind:
            stats.stalls += 1
        run = 1 + min(behind, self.max_catch_up)
        stats.caught_up += run - 1
        stats.skipped += behind + 1 - run
        stats.cycles += run
        self._next += (behind + 1) * self.period
        return run
