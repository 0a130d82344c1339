"""Is the arm blocked? Stopped short of its goal while an avoidance row binds.

A stack with hard avoidance rows stops the arm safely in front of an obstacle it cannot get
around (or short of a goal inside one), and the reference task's slack then just stays. This
monitor turns that into a statement. Over the last ``window`` ticks:

* the goal is still farther than ``tolerance`` and came less than ``min_progress`` closer;
* tool0 moved less than ``min_progress`` (an arm going around an obstacle, or following a moving
  target at its tracking lag, is not blocked);
* avoidance rows were active (held at their bound, Alg. 1's active set) in at least half of the
  ticks.

The obstacle named is the one whose rows were active in the most ticks of the window. Once
blocked, the arm stays blocked until it moves or gets ``min_progress`` closer to the goal, reaches
it, or gets a new goal: the report does not flicker with the active set.
"""

from collections import Counter, deque
import math
from typing import Deque, Optional, Sequence, Tuple

import numpy as np

#: Ticks looked back over (1 s at 100 Hz).
DEFAULT_WINDOW = 100
#: Progress towards the goal, and tool0 motion, over the window below which the arm counts as
#: stopped short, m.
DEFAULT_MIN_PROGRESS = 0.01
#: Distance to the goal within which the arm has arrived and is never blocked, m.
DEFAULT_TOLERANCE = 0.01


class BlockedMonitor:
    """Tick-by-tick decision "blocked by <source>" (see the module docstring).

    Args:
        window: ticks looked back over, >= 2.
        min_progress: m over the window.
        tolerance: m.
    """

    def __init__(self, window: int = DEFAULT_WINDOW, min_progress: float = DEFAULT_MIN_PROGRESS,
                 tolerance: float = DEFAULT_TOLERANCE) -> None:
        if int(window) < 2:
            raise ValueError(f'blocked window must be >= 2 ticks, got {window}')
        if not (min_progress > 0.0 and tolerance >= 0.0):
            raise ValueError(f'blocked min_progress must be > 0 and tolerance >= 0 m, got '
                             f'{min_progress}, {tolerance}')
        self.window = int(window)
        self.min_progress = float(min_progress)
        self.tolerance = float(tolerance)
        self._history: Deque[Tuple[float, np.ndarray, Tuple[str, ...]]] = deque(
            maxlen=self.window)
        self._goal: Optional[np.ndarray] = None
        self._since: Optional[Tuple[float, np.ndarray]] = None
        self.blocked_by = ''
        self.distance = math.nan

    def reset(self) -> None:
        """Forget the history (a new goal, a restart)."""
        self._history.clear()
        self._goal = None
        self._since = None
        self.blocked_by = ''
        self.distance = math.nan

    def update(self, tool: np.ndarray, goal: Optional[np.ndarray],
               active_sources: Sequence[str]) -> str:
        """Record one tick and return what blocks the arm ('' when nothing does).

        Args:
            tool: (3,) tool0 position, m.
            goal: (3,) where the arm is going (the movement's goal, else the reference), m;
                None without one (never blocked). A goal that moves starts the window over.
            active_sources: the sources (obstacle ``ns/id``, ``environment/<shape>``) of this
                tick's active avoidance rows, one entry per active row.
        """
        if goal is None:
            self.reset()
            return ''
        goal = np.array(goal, dtype=float)
        if self._goal is None or np.abs(goal - self._goal).max() > 1e-3:
            self.reset()
            self._goal = goal
        tool = np.array(tool, dtype=float)
        self.distance = distance = _norm(goal - tool)
        self._history.append((distance, tool, tuple(active_sources)))
        if self._since is not None:
            if not self._progressed(distance, tool, *self._since):
                return self.blocked_by
            self._since = None
            self.blocked_by = ''
        history = self._history
        if len(history) < self.window or self._progressed(distance, tool, *history[0][:2]):
            return ''
        binding = [sources for _, _, sources in history if sources]
        if 2 * len(binding) < len(history):
            return ''
        counts = Counter(source for sources in binding for source in set(sources))
        self.blocked_by = counts.most_common(1)[0][0]
        self._since = (distance, tool)
        return self.blocked_by

    def _progressed(self, distance: float, tool: np.ndarray, then_distance: float,
                    then_tool: np.ndarray) -> bool:
        """Whether the arm arrived, came closer or moved since ``then`` (distance m, tool (3,))."""
        return (distance <= self.tolerance or then_distance - distance >= self.min_progress
                or _norm(tool - then_tool) >= self.min_progress)


def _norm(vector: np.ndarray) -> float:
    """Euclidean norm of a (3,) vector: ``np.linalg.norm``'s sqrt(x . x), without its overhead."""
    return math.sqrt(vector.dot(vector))
