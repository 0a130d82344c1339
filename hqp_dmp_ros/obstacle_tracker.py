"""The obstacle set of ``/obstacles``: markers by ``ns/id``, stamped poses, velocity estimates.

One tracker is kept by the controller, the DMP node (with a coupling term) and the sim bridge;
the report replays a recording through one. Stamps, windows and margins: docs/latency_budget.md.
"""

import bisect
from dataclasses import dataclass, field
import math
from typing import Sequence

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.rotations import quaternion_matrix
from hqp_controller.vector3 import as_point
from hqp_dmp_ros import conversions
import numpy as np
from visualization_msgs.msg import Marker, MarkerArray


#: The marker actions and the one type read, as ints: a message class constant costs a property
#: call on every read.
ADD, DELETE, DELETEALL, SPHERE = Marker.ADD, Marker.DELETE, Marker.DELETEALL, Marker.SPHERE
#: Fewest stamped poses, and shortest stamp span, s, over which a velocity is estimated.
MIN_SAMPLES = 3
MIN_SPAN = 0.1
#: Longest age, s, an untrusted obstacle's margin covers at ``max_obstacle_speed``: a 20 Hz
#: stream with 50 ms of latency. Older, it is taken to have stopped, as any unrefreshed obstacle.
UNTRUSTED_AGE = 0.1
#: Share of ``deadband`` by which the window's mean of a noisy obstacle at rest may wander before
#: its held pose follows, so that detector noise moves nothing. No margin covers it: a drift below
#: the deadband already lags the mean as much, and is taken as no motion.
HOLD_FRACTION = 0.25


def _norm(vector: np.ndarray) -> float:
    """Return the length of ``vector`` (3,) exactly as ``np.linalg.norm`` does, sqrt(v . v).

    The same dot product and the same correctly rounded square root, without its Python checks,
    which cost more than the arithmetic on every pose of every obstacle of two trackers.
    """
    return math.sqrt(float(vector.dot(vector)))


def _derived(obstacle: Ellipsoid, **values: object) -> Ellipsoid:
    """Return ``obstacle`` with some of centre (3,) m, velocity (3,) m/s, margin m replaced.

    The values come from poses ``Ellipsoid`` has already validated, so its checks (which cost
    more than the rest of a tick's obstacle handling) are not run again. The copy is what
    ``copy.copy`` makes of a frozen dataclass (a new instance of the class, its ``__dict__``
    copied), without ``copy``'s dispatch and ``__reduce_ex__`` round, which cost more than the
    copy on every moving obstacle of every message and tick of two trackers.
    """
    derived = object.__new__(type(obstacle))
    derived.__dict__.update(obstacle.__dict__)
    for name, value in values.items():
        object.__setattr__(derived, name, np.ascontiguousarray(value, dtype=float)
                           if name != 'margin' else float(value))
    return derived


@dataclass
class _Tracked:
    """One marker's state: its shape, its stamped centres and the velocity estimate."""

    obstacle: Ellipsoid
    received: float
    expires: float | None
    times: list[float] = field(default_factory=list)
    centers: list[np.ndarray] = field(default_factory=list)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    untrusted_until: float = -math.inf
    static: Ellipsoid | None = None
    #: The pose at rest last handed out for a noisy obstacle (``static`` is rebuilt per pose).
    held: Ellipsoid | None = None
    #: The newest pose lies more than ``deadband`` from ``static``: a motion the velocity fit
    #: has not taken yet (set with ``static``).
    moved: bool = False
    #: The ``conversions.MarkerRecord.geometry`` that ``obstacle`` was built from.
    geometry: tuple[float, ...] = ()
    #: No velocity, and every centre in the window is the last one: a further pose of that same
    #: centre changes nothing but the window (the fit of equal centres is zero).
    still: bool = True

    @property
    def stamp(self) -> float:
        """Stamp of the newest pose, s."""
        return self.times[-1]


@dataclass
class ObstacleTracker:
    """The current set of ellipsoid obstacles, kept from a stream of MarkerArray messages.

    Markers are keyed by ``ns/id`` as RViz keys them: ADD (= MODIFY) inserts or replaces, DELETE
    removes one, DELETEALL removes every marker (only those of its ``ns`` when one is given; an
    empty ns clears all). Only SPHERE markers describe obstacles (centre = pose, scale = diameters,
    so semi-axes = scale / 2, orientation = the ellipsoid's axes). A marker with a non-zero
    ``lifetime`` vanishes when it has not been received again within it (counted from receipt,
    as RViz does, so that a publisher on another clock does not make obstacles vanish).

    Time comes from the marker's ``header.stamp``, not from when it arrived: transport and
    executor delays say nothing about how the obstacle moves. **A zero stamp means "now"** (the
    ``now`` of ``apply``), for publishers that do not stamp. A marker stamped before the newest
    pose of its key is refused (out of order).

    The model is static: an obstacle is held where it was seen, at the mean of the poses in its
    window (detector noise averages out; a displacement too small to be a motion enters over the
    window, and a jump restarts the window at once). A noisy obstacle at rest keeps the pose it
    was handed out at until that mean wanders ``HOLD_FRACTION * deadband`` from it: noise alone
    then moves nothing. A velocity is estimated only from
    a window of stamped poses (``velocity_window`` s, at least ``MIN_SAMPLES`` poses over
    ``MIN_SPAN`` s) by a least-squares line, with noise rejected twice: a fitted displacement over
    the window below ``deadband`` is no motion, and a moving estimate changes by at most
    ``max_acceleration`` per second of stamps (the first fit past the deadband is taken
    whole). The velocity is used in Eq. 3.12's obstacle term, and the pose of a moving obstacle
    is its last one, never extrapolated: instead it carries a
    ``margin`` of its speed times its age (``now`` less its stamp), the distance it may have
    travelled since it was seen. An estimate that cannot be trusted (faster than
    ``max_obstacle_speed``, or a pose that jumps farther from the prediction than ``deadband``
    plus ``max_obstacle_speed`` times the stamp step) falls back to static, for
    ``velocity_window`` after it, with a margin of ``deadband`` plus ``max_obstacle_speed`` times
    its age (at most ``UNTRUSTED_AGE``). So does an obstacle without a velocity whose newest pose
    lies more than ``deadband`` from its pose at rest: it has started to move and the fit, which
    needs its displacement over the window past the deadband, lags (at 0.3 m/s and 100 Hz the
    window's mean, with no margin, was 3.3 cm behind the newest pose). An obstacle not
    refreshed within ``velocity_window`` is taken to have stopped (publishers of static
    obstacles often publish only on change): its
    velocity is dropped and its margin stays at what it had grown to.

    With ``estimate_velocity`` off (the simulation's ground truth) obstacles are exactly where
    the markers put them, held between updates, with no velocity and no margin.

    Attributes:
        frame_id: the frame obstacles must be given in (an empty frame means this one).
        velocity_window: span of stamps, s, over which a velocity is estimated.
        estimate_velocity: estimate velocities and margins (off: poses only).
        max_obstacle_speed: fastest obstacle believed, m/s.
        max_acceleration: largest change of the velocity estimate, m/s^2.
        deadband: displacement over the window, m, below which an obstacle is static.
        shortcuts: skip the refit of a still obstacle's repeated pose and return the last list
            while it holds (off: every pose refitted, every list rebuilt; the reference the
            shortcuts are tested against).
        rejected: counts of refused markers by reason (shown in ``/hqp/status``).
    """

    frame_id: str = 'base_link'
    velocity_window: float = 0.5
    estimate_velocity: bool = True
    max_obstacle_speed: float = 1.0
    max_acceleration: float = 3.0
    deadband: float = 0.02
    shortcuts: bool = True
    rejected: dict[str, int] = field(default_factory=dict)
    _tracked: dict[str, _Tracked] = field(default_factory=dict)
    #: Bumped by every message applied; ``obstacles`` reuses its last list while it holds.
    _version: int = 0
    _cache: tuple[int, float, float, list[Ellipsoid]] | None = None

    def __post_init__(self) -> None:
        for name in ('velocity_window', 'max_obstacle_speed', 'max_acceleration', 'deadband'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')

    def _reject(self, reason: str) -> str:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return reason

    def apply(self, msg: MarkerArray, now: float) -> list[str]:
        """Update the obstacle set from one MarkerArray received at ``now``.

        Args:
            msg: the markers, applied in order.
            now: receive time, s, on the caller's clock: the time of zero-stamped markers, and
                the start of lifetimes.

        Returns:
            One reason per refused marker (empty when all were applied).
        """
        return self.apply_records(conversions.marker_records(msg), now)

    def apply_records(self, records: Sequence[conversions.MarkerRecord], now: float) -> list[str]:
        """Update the obstacle set from the markers of one message, as ``apply`` does.

        Args:
            records: the markers (:func:`marker_records`), applied in order.
            now: receive time, s (see ``apply``).

        Returns:
            One reason per refused marker (empty when all were applied).
        """
        self._version += 1
        problems: list[str] = []
        for marker in records:
            key = f'{marker.ns}/{marker.marker_id}'
            if marker.action == DELETEALL:
                self._tracked = {k: v for k, v in self._tracked.items()
                                 if marker.ns and not k.startswith(marker.ns + '/')}
                continue
            if marker.action == DELETE:
                self._tracked.pop(key, None)
                continue
            if marker.action != ADD:
                problems.append(self._reject(f'marker {key}: unknown action {marker.action}'))
                continue
            if marker.marker_type != SPHERE:
                problems.append(self._reject(
                    f'marker {key}: type {marker.marker_type} is not SPHERE ({SPHERE})'))
                continue
            try:
                if marker.frame_id and marker.frame_id != self.frame_id:
                    conversions.check_frame(marker.frame_id, self.frame_id, f'marker {key}')
                entry = self._tracked.get(key)
                # An unchanged pose and scale is the obstacle already built (and checked); a
                # new position alone (a moving obstacle) needs only the position checked.
                if entry is not None and entry.geometry == marker.geometry:
                    obstacle = entry.obstacle
                elif entry is None or entry.geometry[3:] != marker.geometry[3:]:
                    obstacle = self._ellipsoid(marker.geometry, key)
                else:
                    obstacle = _derived(entry.obstacle, center=as_point(
                        marker.geometry[0:3], f'marker {key} position'))
                self._update(key, obstacle, marker.stamp or now, now, marker.lifetime,
                             marker.geometry)
            except ValueError as error:
                problems.append(self._reject(str(error)))
        return problems

    @staticmethod
    def _ellipsoid(geometry: tuple[float, ...], key: str) -> Ellipsoid:
        center = as_point(geometry[0:3], f'marker {key} position')
        scale = as_point(geometry[7:10], f'marker {key} scale')
        if np.any(scale <= 0.0):
            raise ValueError(f'marker {key}: scale must be > 0, got {scale}')
        rotation = quaternion_matrix(geometry[3:7])
        return Ellipsoid(center=center, semi_axes=scale / 2.0, rotation=rotation, name=key)

    def _update(self, key: str, obstacle: Ellipsoid, stamp: float, now: float,
                lifetime: float, geometry: tuple[float, ...] = ()) -> None:
        """Add the pose of ``key`` stamped ``stamp`` (s) and re-estimate its velocity."""
        expires = now + lifetime if lifetime > 0.0 else None
        entry = self._tracked.get(key)
        if entry is not None and stamp < entry.stamp:
            if now >= entry.received:
                raise ValueError(f'marker {key}: stamped {stamp:.6f} s, before its last pose at '
                                 f'{entry.stamp:.6f} s (out of order)')
            # The receiving clock went back too (a restarted simulation): its stamps start again,
            # and nothing is known of how the obstacle moved across the jump.
            entry = None
        if entry is None or stamp - entry.stamp > self.velocity_window:
            # New, or back after a gap: nothing is known of how it moved meanwhile.
            self._tracked[key] = _Tracked(obstacle, now, expires, [stamp], [obstacle.center],
                                          geometry=geometry)
            return
        same = obstacle is entry.obstacle
        entry.obstacle, entry.received, entry.expires = obstacle, now, expires
        entry.geometry = geometry
        if same and entry.still and self.estimate_velocity and self.shortcuts:
            # The same centre again, at rest: the fit would give zero once more; only the
            # window moves on (and the window's mean, ``static``, stays what it is).
            if stamp != entry.stamp:
                self._slide(entry, stamp, obstacle.center)
            return
        entry.static = None
        entry.still = False
        if stamp == entry.stamp:
            entry.centers[-1] = obstacle.center
        elif not self.estimate_velocity:
            entry.times, entry.centers = [stamp], [obstacle.center]
        else:
            self._estimate(entry, stamp, obstacle.center)

    def _slide(self, entry: _Tracked, stamp: float, center: np.ndarray) -> None:
        """Append a pose newer than the window's last; drop those older than the window."""
        entry.times.append(stamp)
        entry.centers.append(center)
        start = bisect.bisect_left(entry.times, stamp - self.velocity_window)
        del entry.times[:start], entry.centers[:start]

    def _estimate(self, entry: _Tracked, stamp: float, center: np.ndarray) -> None:
        """Take a new centre (3,) m stamped after the window's last into the velocity estimate."""
        step = stamp - entry.stamp
        predicted = entry.centers[-1] + entry.velocity * step
        if _norm(center - predicted) > self.deadband + self.max_obstacle_speed * step:
            # Faster than any obstacle believed: a re-detection elsewhere, not a velocity.
            entry.times, entry.centers = [stamp], [center]
            entry.velocity = np.zeros(3)
            entry.untrusted_until = stamp + self.velocity_window
            entry.still = True
            return
        self._slide(entry, stamp, center)
        entry.velocity = self._next_velocity(entry, self._fit(entry.times, entry.centers),
                                             stamp, step)
        last = entry.centers[-1]
        entry.still = not entry.velocity.any() and all(
            c is last or np.array_equal(c, last) for c in entry.centers)

    def _next_velocity(self, entry: _Tracked, fitted: np.ndarray, stamp: float,
                       step: float) -> np.ndarray:
        """Return the estimate (3,) m/s after a fit of ``fitted`` m/s, ``step`` s on."""
        if _norm(fitted) > self.max_obstacle_speed:
            entry.untrusted_until = stamp + self.velocity_window
            return np.zeros(3)
        if entry.velocity.any():
            change = fitted - entry.velocity
            limit = self.max_acceleration * step
            norm = _norm(change)
            return entry.velocity + (change if norm <= limit else change * (limit / norm))
        # The first motion seen: the fit over the window (past the deadband) is the estimate.
        # Ramped up from zero at max_acceleration, a 0.5 m/s obstacle would be taken for
        # slower for 0.17 s, 8 cm of travel the arm does not brake for.
        return fitted

    def _fit(self, times: list[float], centers: list[np.ndarray]) -> np.ndarray:
        """Least-squares velocity (3,) m/s of stamped centres, zero within the deadband."""
        span = times[-1] - times[0]
        if len(times) < MIN_SAMPLES or span < MIN_SPAN:
            return np.zeros(3)
        t = np.asarray(times) - times[0]
        # The means as ndarray.mean computes them (the same sum, divided by the count), without
        # its Python wrapper.
        t -= np.add.reduce(t) / len(t)
        c = np.asarray(centers)
        velocity = (t @ (c - np.add.reduce(c, axis=0) / len(c))) / float(t @ t)
        if _norm(velocity) * span < self.deadband:
            return np.zeros(3)
        return velocity

    def obstacles(self, now: float) -> list[Ellipsoid]:
        """Return the obstacles in effect at ``now`` (expired lifetimes dropped), by name.

        Each is at its last pose, with its velocity estimate and the margin its age calls for
        (see the class). While no message is applied and nothing in the set depends on ``now``
        (no velocity, margin or lifetime running out), or again at the same ``now``, the same
        list is returned again, so that the caller can tell an unchanged set by identity: do
        not modify it. (A second call at the same ``now`` with no message between would build
        equal obstacles: the rest poses it keeps are the ones the first call kept, and the
        margins and lifetimes are those of the same time. The controller node builds the list
        when a message arrives and asks again at the tick, in lockstep at the same time.)
        """
        cache = self._cache
        if (self.shortcuts and cache is not None and cache[0] == self._version
                and (cache[1] <= now < cache[2] or now == cache[1])):
            return cache[3]
        self._tracked = {k: v for k, v in self._tracked.items()
                         if v.expires is None or v.expires >= now}
        result = []
        # Until when the result stays what it is: the next lifetime to run out, or now when an
        # obstacle's velocity or margin depends on the time.
        valid_until = math.inf
        for key in sorted(self._tracked):
            entry = self._tracked[key]
            if entry.expires is not None:
                valid_until = min(valid_until, entry.expires)
            if not self.estimate_velocity:
                result.append(entry.obstacle)
                continue
            if entry.static is not None and now > entry.untrusted_until and not entry.moved:
                # Set below, and dropped by any pose that could give a velocity.
                result.append(entry.static)
                continue
            age = min(max(now - entry.stamp, 0.0), self.velocity_window)
            stopped = now - entry.stamp > self.velocity_window
            if now > entry.untrusted_until and not entry.velocity.any():
                # Static: the window's mean pose, so that detector noise averages out; the same
                # object until the next pose, as the obstacle does not change in between.
                if entry.static is None:
                    entry.static = self._at_rest(entry)
                    gap = _norm(entry.obstacle.center - entry.static.center)
                    entry.moved = gap > self.deadband
                if not entry.moved:
                    result.append(entry.static)
                    continue
            if now <= entry.untrusted_until or not entry.velocity.any():
                # Untrusted, or moving before the fit says so: the newest pose, and a margin of
                # the fastest obstacle believed over the pose's age (never an extrapolation).
                entry.held = None
                velocity = np.zeros(3)
                margin = self.deadband + self.max_obstacle_speed * min(age, UNTRUSTED_AGE)
                valid_until = now
            else:
                entry.held = None
                velocity = np.zeros(3) if stopped else entry.velocity
                margin = _norm(entry.velocity) * age
                valid_until = now
            result.append(_derived(entry.obstacle, velocity=velocity, margin=margin))
        self._cache = (self._version, now, valid_until, result)
        return result

    def _at_rest(self, entry: _Tracked) -> Ellipsoid:
        """Return the pose of an obstacle without velocity: its own, or its window's mean.

        A noisy one is held where it was handed out until the mean wanders more than
        ``HOLD_FRACTION * deadband`` from it, so that detector noise on a static obstacle moves
        nothing.
        """
        if len(entry.centers) == 1 or entry.still:
            entry.held = None
            return entry.obstacle
        mean = np.mean(entry.centers, axis=0)
        hold = HOLD_FRACTION * self.deadband
        held = entry.held
        if entry.times[-1] - entry.times[0] < 0.5 * self.velocity_window:
            # Too few poses for a mean that stays within the hold of later ones.
            entry.held = None
            return _derived(entry.obstacle, center=mean)
        if (held is None or float(np.linalg.norm(mean - held.center)) > hold
                or not np.array_equal(held.semi_axes, entry.obstacle.semi_axes)
                or not np.array_equal(held.rotation, entry.obstacle.rotation)):
            entry.held = _derived(entry.obstacle, center=mean)
        return entry.held

    def __len__(self) -> int:
        """Count the obstacles held (including ones whose lifetime may have run out)."""
        return len(self._tracked)
