"""The obstacle inputs' caps and bounds, and the nearest obstacles a tick hands the controller.

* :class:`CappedTracker`: at most ``MAX_MARKERS_PER_MESSAGE`` markers read from one message and
  ``MAX_TRACKED`` obstacles held (reading markers costs enough that a thousand of them would
  stall the 100 Hz loop for a large part of a second); markers whose centre lies beyond
  ``WORKSPACE_BOUND`` or whose size exceeds ``MAX_OBSTACLE_DIAMETER`` are refused before any
  arithmetic (a SPHERE at x = 1e300 overflowed the distance arithmetic).
* :class:`NearestSelection`: the ``MAX_CONTROLLER_OBSTACLES`` obstacles nearest to the arm,
  exactly as ``hqp_controller.nearest_obstacles`` picks them, recomputed only when the arm has
  moved far enough to change the pick, so that a large held set costs a tick almost nothing.
"""

import math
from typing import Any, Sequence

from hqp_controller.nearest_obstacles import obstacle_arrays
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp_ros import conversions
from hqp_dmp_ros.obstacle_tracker import ADD, DELETE, DELETEALL, ObstacleTracker
import numpy as np

MAX_MARKERS_PER_MESSAGE = 100
MAX_TRACKED = 100
MAX_CONTROLLER_OBSTACLES = 20
#: m: obstacle centres beyond this in any coordinate, and diameters above it, are refused.
WORKSPACE_BOUND = 20.0
MAX_OBSTACLE_DIAMETER = 20.0


class CappedTracker(ObstacleTracker):
    """An ``ObstacleTracker`` that reads at most so many markers per message and holds so many.

    Deletions are always applied; additions beyond either cap are dropped and counted in
    ``capped`` (markers already held may still be updated when the set is full).

    Args:
        per_message: most ADD markers read from one message.
        total: most obstacles held.
        **kwargs: ``ObstacleTracker`` fields.
    """

    def __init__(self, per_message: int = MAX_MARKERS_PER_MESSAGE, total: int = MAX_TRACKED,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.per_message = int(per_message)
        self.total = int(total)
        self.capped = 0
        self.implausible = 0

    def apply_records(self, records: Sequence[conversions.MarkerRecord], now: float) -> list[str]:
        """Apply markers like ``ObstacleTracker.apply_records``, within the caps; see the class.

        ADD markers outside the workspace bound are refused first (counted in
        ``implausible``), so no later arithmetic sees a centre of 1e300 m.
        """
        problems: list[str] = []
        markers = []
        for marker in records:
            reason = implausible_marker(marker)
            if reason is None:
                markers.append(marker)
            else:
                self.implausible += 1
                problems.append(reason)
        return problems + self._apply_capped(markers, now)

    def _apply_capped(self, records: list[conversions.MarkerRecord], now: float) -> list[str]:
        if len(records) <= self.per_message and len(self) + len(records) <= self.total:
            return super().apply_records(records, now)
        held = set(self._tracked)
        kept: list[conversions.MarkerRecord] = []
        added = dropped = 0
        for marker in records:
            key = f'{marker.ns}/{marker.marker_id}'
            if marker.action == DELETEALL:
                held = {k for k in held if marker.ns and not k.startswith(marker.ns + '/')}
            elif marker.action == DELETE:
                held.discard(key)
            elif added >= self.per_message or (key not in held and len(held) >= self.total):
                dropped += 1
                continue
            else:
                added += 1
                held.add(key)
            kept.append(marker)
        problems = super().apply_records(kept, now)
        if dropped:
            self.capped += dropped
            problems.append(f'{dropped} of {len(records)} markers dropped: at most '
                            f'{self.per_message} read per message and {self.total} obstacles '
                            f'held')
        return problems


def implausible_marker(marker: conversions.MarkerRecord) -> str | None:
    """Explain why an ADD marker cannot be a real obstacle near a UR10, or return ``None``.

    Only finite values are judged here (``conversions`` refuses NaN and Inf with its own
    reason): a centre beyond ``WORKSPACE_BOUND`` m in any coordinate, or a diameter above
    ``MAX_OBSTACLE_DIAMETER`` m.
    """
    if marker.action != ADD:
        return None
    geometry = marker.geometry
    x, y, z = geometry[0:3]
    sx, sy, sz = geometry[7:10]
    bound, largest = WORKSPACE_BOUND, MAX_OBSTACLE_DIAMETER
    if (-bound <= x <= bound and -bound <= y <= bound and -bound <= z <= bound
            and sx <= largest and sy <= largest and sz <= largest):
        return None  # the common case, without the generators below (NaN goes on to them)
    center, scale = geometry[0:3], geometry[7:10]
    if any(math.isfinite(v) and abs(v) > WORKSPACE_BOUND for v in center):
        return (f'marker {marker.ns}/{marker.marker_id}: centre {center} is beyond the '
                f'workspace bound of {WORKSPACE_BOUND:g} m')
    if any(math.isfinite(v) and v > MAX_OBSTACLE_DIAMETER for v in scale):
        return (f'marker {marker.ns}/{marker.marker_id}: scale {scale} exceeds '
                f'{MAX_OBSTACLE_DIAMETER:g} m')
    return None


class NearestSelection:
    """The ``count`` obstacles nearest to the arm, as ``nearest_obstacles`` picks them.

    An obstacle's distance is that of its centre to the nearest arm point less its bounding
    radius. When every arm point has moved by at most ``d`` since the last pick, every distance
    has changed by at most ``d``; so while ``2 d`` is less than the gap between the farthest
    obstacle picked and the nearest one left out, the pick is the same, and it is not computed
    again (a tie, a gap of zero, is always recomputed). The result is exactly
    ``nearest_obstacles(obstacles, points, count)``.

    Args:
        count: how many obstacles to pick.
    """

    def __init__(self, count: int = MAX_CONTROLLER_OBSTACLES) -> None:
        self.count = int(count)
        #: Picks computed (the rest reused): for tests and benchmarks.
        self.computed = 0
        self._obstacles: Sequence[Ellipsoid] | None = None
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None
        self._points: np.ndarray | None = None
        self._slack = 0.0
        self._picked: list[Ellipsoid] = []

    def select(self, obstacles: Sequence[Ellipsoid], points: np.ndarray) -> list[Ellipsoid]:
        """Return the ``count`` obstacles nearest to ``points`` (n, 3) m, in their given order.

        ``obstacles`` is taken to be unchanged while it is the same object (the tracker returns
        the same list while its set is unchanged).
        """
        if len(obstacles) <= self.count:
            return list(obstacles)
        if obstacles is not self._obstacles:
            self._obstacles, self._arrays = obstacles, obstacle_arrays(obstacles)
        elif self._points is not None and self._points.shape == points.shape:
            moved = float(np.max(np.linalg.norm(points - self._points, axis=1)))
            if 2.0 * moved < self._slack:
                return list(self._picked)
        centers, sizes = self._arrays
        distances = np.min(np.linalg.norm(centers[:, None, :] - points[None, :, :], axis=2),
                           axis=1) - sizes
        order = np.argsort(distances, kind='stable')
        self._picked = [obstacles[i] for i in np.sort(order[:self.count])]
        slack = float(distances[order[self.count]] - distances[order[self.count - 1]])
        self._slack = slack if math.isfinite(slack) else 0.0
        self._points = np.array(points, dtype=float)
        self.computed += 1
        return list(self._picked)
