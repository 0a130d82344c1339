"""Is a detour being followed still getting on? Else the arm is blocked while on it.

A detour (``hqp_controller.detour``) is followed under every level above the reference task,
so an obstacle that comes into its way holds the arm, and the path's reference waits for it.
While the path moves on at a useful rate the arm is on its way round the block, not blocked,
and the blocked monitor is at rest. The path's progress is the arm's place along it, in path
time (``hqp_controller.detour``: the reference's path time less the arm's lag behind it), so an
arm closing in on a reference that waits for it gets on, and one pushed off it goes back. A
path whose arm moved on less than ``slow`` of its full speed over the last ``window`` ticks is
not getting on: the arm is blocked by whatever held it in at least half of
those ticks (an obstacle's ``ns/id``, ``environment/<shape>``), else by another limit acting
as often (``joint_limits``, ``field/<name>``), else by ``no_progress``, just as the blocked
monitor says it (``hqp_controller.blocked``). The report holds until the path moves at twice
``slow`` over a window again, so it does not flicker with a rate that waits and goes on.
"""

from collections import deque
from typing import Deque, Sequence, Tuple

from hqp_controller.blocked import most_frequent, NO_PROGRESS

#: Share of the full path speed, over a window, below which a detour is not getting on.
DEFAULT_SLOW = 0.2


class DetourProgress:
    """The arm's place along a followed detour over the last ``window`` ticks, and what held it.

    Args:
        window: ticks, >= 2.
        dt: control period, s (> 0).
        slow: share of full path speed in (0, 0.5].
    """

    def __init__(self, window: int, dt: float, slow: float = DEFAULT_SLOW) -> None:
        if int(window) < 2 or not dt > 0.0 or not 0.0 < slow <= 0.5:
            raise ValueError(f'detour progress needs window >= 2, dt > 0 and slow in (0, 0.5], '
                             f'got {window}, {dt}, {slow}')
        self.window = int(window)
        self.dt = float(dt)
        self.slow = float(slow)
        self._taus: Deque[float] = deque(maxlen=self.window + 1)
        self._held: Deque[Tuple[Tuple[str, ...], Tuple[str, ...]]] = deque(maxlen=self.window)
        self.blocked_by = ''

    def update(self, tau: float, binding: Sequence[str], limits: Sequence[str]) -> str:
        """Record a tick of the path and return what blocks it ('' while it gets on).

        Args:
            tau: the arm's place along the path this tick, s of path time.
            binding: sources of this tick's active avoidance rows, one per row.
            limits: other limits acting this tick.
        """
        self._taus.append(float(tau))
        self._held.append((tuple(binding), tuple(limits)))
        if len(self._taus) <= self.window:
            return ''
        advance = (self._taus[-1] - self._taus[0]) / (self.window * self.dt)
        if self.blocked_by and advance >= 2.0 * self.slow:
            self.blocked_by = ''
        elif not self.blocked_by and advance < self.slow:
            self.blocked_by = (most_frequent([held[0] for held in self._held])
                               or most_frequent([held[1] for held in self._held])
                               or NO_PROGRESS)
        return self.blocked_by
