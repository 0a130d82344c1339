"""Ellipsoid obstacles shared by the controller, the DMP generator and the simulation."""

from dataclasses import dataclass, field
from operator import is_
from typing import (Any, Callable, Dict, Hashable, Iterable, Iterator, Optional, overload,
                    Sequence, Tuple, Union)

from hqp_controller.jit import compiled, entry_point
from hqp_controller.vector3 import as_point
import numpy as np


def equal_semi_axes(semi_axes: Sequence[float]) -> bool:
    """Whether the three semi-axes (m) are equal, i.e. the ellipsoid is a sphere."""
    a, b, c = (float(v) for v in semi_axes)
    return a == b == c


#: ``np.allclose(R @ R.T, I, atol=1e-6)``'s bound on each element of R R^T - I (its default
#: rtol of 1e-5 times |I|).
_ORTHONORMAL_TOLERANCE = 1e-6 + 1e-5 * np.eye(3)
_EYE = np.eye(3)


def _orthonormal(rotation: np.ndarray) -> bool:
    """Whether the (3, 3) ``rotation`` is orthonormal, as ``np.allclose`` decides it.

    Obstacles are built for every marker of every message: ``np.allclose`` costs a dozen numpy
    calls in its own checks, this three.
    """
    return bool((np.abs(rotation @ rotation.T - _EYE) <= _ORTHONORMAL_TOLERANCE).all())


@dataclass(frozen=True)
class Ellipsoid:
    """An obstacle {p : ||R^T (p - c) / a|| <= 1} (Eq. 4.6 with m = 1).

    Attributes:
        center: (3,) centre c in base_link, m.
        semi_axes: (3,) semi-axes a along the ellipsoid's own axes, m, all > 0.
        rotation: (3, 3) orientation R of the ellipsoid's axes in base_link.
        velocity: (3,) velocity of the centre in base_link, m/s (Eq. 3.12's obstacle term).
        name: identifier, e.g. ``ns/id`` of the marker it came from.
        margin: extra clearance, m, that the collision avoidance keeps from this obstacle's
            surface: how far it may have moved since it was observed
            (``hqp_dmp_ros.obstacle_tracker.ObstacleTracker``); 0 for an exactly known obstacle.
    """

    center: np.ndarray
    semi_axes: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = ''
    margin: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'center', as_point(self.center, 'center'))
        object.__setattr__(self, 'semi_axes', as_point(self.semi_axes, 'semi_axes'))
        object.__setattr__(self, 'velocity', as_point(self.velocity, 'velocity'))
        rotation = np.asarray(self.rotation, dtype=float)
        if not (rotation.shape == (3, 3) and _orthonormal(rotation)):
            raise ValueError(f'rotation must be a 3x3 rotation matrix, got {rotation}')
        object.__setattr__(self, 'rotation', np.ascontiguousarray(rotation))
        semi_axes = self.semi_axes.tolist()
        if min(semi_axes) <= 0.0:
            raise ValueError(f'semi_axes must be > 0, got {self.semi_axes}')
        margin = float(self.margin)
        if not (margin >= 0.0 and np.isfinite(margin)):
            raise ValueError(f'margin must be a finite number of m >= 0, got {self.margin!r}')
        object.__setattr__(self, 'margin', margin)
        # Read on every tick by the distance and stream code: computed once here.
        object.__setattr__(self, '_is_sphere', equal_semi_axes(semi_axes))
        object.__setattr__(self, '_bounding_radius', float(max(semi_axes)))

    @classmethod
    def sphere(cls, center: object, radius: float, velocity: object = (0.0, 0.0, 0.0),
               name: str = '') -> 'Ellipsoid':
        """Build a sphere of ``radius`` (m) around ``center`` (3,) m."""
        return cls(center=center, semi_axes=np.full(3, float(radius)), velocity=velocity,
                   name=name)

    @property
    def is_sphere(self) -> bool:
        """Whether all semi-axes are equal."""
        return self._is_sphere

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest sphere about ``center`` containing the ellipsoid, m."""
        return self._bounding_radius


class ObstacleSet(Sequence[Ellipsoid]):
    """A fixed sequence of ellipsoids with their data as arrays, built once per change of the set.

    The controller evaluates every obstacle on every tick; building these arrays from the
    ellipsoids costs a few us per obstacle, so it is done when the set changes (a new
    ``/obstacles`` message), not per tick. It is a ``Sequence`` of the ellipsoids, so whatever
    takes a list of them takes a set too. Treat it as immutable, arrays included (they are
    left writeable only because the compiled kernels take writeable arrays).

    Args:
        obstacles: the ellipsoids (an ``ObstacleSet`` is returned as it is by :meth:`of`).

    Attributes:
        centers: (O, 3) centres in base_link, m.
        semi_axes: (O, 3) semi-axes, m.
        rotations: (O, 3, 3) orientations of the axes in base_link.
        velocities: (O, 3) velocities of the centres, m/s.
        spheres: (O,) bool, whether all semi-axes are equal.
        all_spheres: whether every obstacle is a sphere.
        radii: (O,) the first semi-axis of each, the radius of the spheres, m.
        bounding_radii: (O,) radius of the smallest sphere about each centre holding it, m.
        margins: (O,) each obstacle's ``margin``, m (the avoidance adds it to the radii).
        padded_radii: (O,) ``radii`` plus ``margins``, m.
        padded_bounding_radii: (O,) ``bounding_radii`` plus ``margins``, m.
        names: (O,) each obstacle's ``name``, '' if unnamed.
        row_names: the names in the order of the avoidance rows (``collision_avoidance`` of
            ``hqp_controller.tasks.collision_avoidance``: the spheres first, then the other
            ellipsoids), 'unnamed' for ''.

    Raises:
        ValueError: an entry is not an ``Ellipsoid``.
    """

    def __init__(self, obstacles: Iterable[Ellipsoid] = ()) -> None:
        items = tuple(obstacles)
        for obstacle in items:
            if not isinstance(obstacle, Ellipsoid):
                raise ValueError(f'obstacles must be Ellipsoid instances, got {obstacle!r}')
        count = len(items)
        self._items = items
        self.centers = np.array([o.center for o in items], dtype=float).reshape(count, 3)
        self.semi_axes = np.array([o.semi_axes for o in items], dtype=float).reshape(count, 3)
        self.rotations = np.array([o.rotation for o in items], dtype=float).reshape(count, 3, 3)
        self.velocities = np.array([o.velocity for o in items], dtype=float).reshape(count, 3)
        self.spheres = np.array([o.is_sphere for o in items], dtype=bool).reshape(count)
        self.all_spheres = bool(self.spheres.all())
        self.radii = np.ascontiguousarray(self.semi_axes[:, 0])
        self.bounding_radii = np.array([o.bounding_radius for o in items],
                                       dtype=float).reshape(count)
        self.margins = np.array([o.margin for o in items], dtype=float).reshape(count)
        self.padded_radii = self.radii + self.margins
        self.padded_bounding_radii = self.bounding_radii + self.margins
        self.names = tuple(o.name for o in items)
        ordered = ([o for o in items if o.is_sphere] + [o for o in items if not o.is_sphere])
        self.row_names = tuple(o.name or 'unnamed' for o in ordered)
        self.speeds = np.sqrt(np.einsum('ok,ok->o', self.velocities, self.velocities))
        self.max_speed = float(self.speeds.max()) if count else 0.0
        self._swept: Dict[float, Tuple[np.ndarray, np.ndarray]] = {}
        self._moving: Optional['ObstacleSet'] = None
        self._derived: Dict[Hashable, Any] = {}

    @classmethod
    def of(cls, obstacles: Union['ObstacleSet', Iterable[Ellipsoid]]) -> 'ObstacleSet':
        """Return ``obstacles`` if it is a set already, else a new set of them."""
        return obstacles if isinstance(obstacles, ObstacleSet) else cls(obstacles)

    def same_items(self, obstacles: Sequence[Ellipsoid]) -> bool:
        """Whether ``obstacles`` holds exactly these ellipsoid objects, in this order.

        Ellipsoids are immutable, so the same objects mean the same arrays; comparing identities
        is a few ns per obstacle (comparing contents would be some us).
        """
        items = self._items
        return len(obstacles) == len(items) and all(map(is_, obstacles, items))

    def beyond(self, point: np.ndarray, distance: float) -> bool:
        """Whether ``point`` (3,) m is farther than ``distance`` (m) from every obstacle.

        |p - c| minus the bounding radius is a lower bound of the distance to the surface: a
        broad phase that rules out most obstacles with a box test per axis, so that no square
        of a huge coordinate is ever taken (a marker at x = 1e300 is simply far).
        """
        return _BEYOND(np.ascontiguousarray(point, dtype=float), self.centers,
                       self.bounding_radii, float(distance))

    def derived(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """Return ``build()`` for this set, computed at the first call with ``key`` and kept.

        For what depends on the obstacles alone (the stream's clusters of overlapping
        obstacles): the set is immutable, so it is computed once per ``/obstacles`` message
        instead of every tick. The caller must not change what it gets.
        """
        try:
            return self._derived[key]
        except KeyError:
            value = self._derived[key] = build()
            return value

    @property
    def moving(self) -> 'ObstacleSet':
        """The obstacles that move (a velocity not zero), as a set built at the first call."""
        if self._moving is None:
            moving = [bool(np.any(o.velocity)) for o in self._items]
            self._moving = self if all(moving) else self._masked(np.array(moving, dtype=bool))
        return self._moving

    def _masked(self, mask: np.ndarray) -> 'ObstacleSet':
        """Return the set of the obstacles where ``mask`` (O,) bool is true, from these arrays.

        Equal, array by array and bit for bit, to ``ObstacleSet`` of those obstacles: every
        array is element by element (row by row for the speeds' sums of three squares), so
        rows taken out of the whole set's arrays are those a set of the rows would compute,
        without the ellipsoids' arrays gathered again (tested against a set built afresh).
        """
        subset = object.__new__(ObstacleSet)
        subset._items = self.subset(mask)
        for name in ('centers', 'semi_axes', 'rotations', 'velocities', 'spheres', 'radii',
                     'bounding_radii', 'margins', 'padded_radii', 'padded_bounding_radii',
                     'speeds'):
            setattr(subset, name, getattr(self, name)[mask])
        subset.all_spheres = bool(subset.spheres.all())
        subset.names = tuple(o.name for o in subset._items)
        subset.row_names = tuple(o.name or 'unnamed' for o in (
            [o for o in subset._items if o.is_sphere]
            + [o for o in subset._items if not o.is_sphere]))
        subset.max_speed = float(subset.speeds.max()) if len(subset._items) else 0.0
        subset._swept = {}
        subset._moving = subset
        subset._derived = {}
        return subset

    def swept_bounds(self, horizon: float) -> Tuple[np.ndarray, np.ndarray]:
        """Spheres holding each obstacle's swept volume over ``horizon`` s, kept per horizon.

        The volume c + tau v, tau in [0, H], lies in the sphere about c + H v / 2 of radius
        the padded bounding radius plus H |v| / 2.

        Returns:
            Centres (O, 3) m (C-contiguous) and radii (O,) m.
        """
        horizon = float(horizon)
        bounds = self._swept.get(horizon)
        if bounds is None:
            if len(self._swept) >= 8:
                self._swept.clear()
            half = 0.5 * horizon
            bounds = self._swept[horizon] = (
                np.ascontiguousarray(self.centers + half * self.velocities),
                self.padded_bounding_radii + half * self.speeds)
        return bounds

    def beyond_arm(self, starts: np.ndarray, ends: np.ndarray, margins: np.ndarray,
                   reach: float, horizon: float = 0.0) -> bool:
        """Whether no obstacle can come within ``reach`` of any capsule over ``horizon`` s.

        The broad phase of the avoidance, in one compiled pass over the cached bounds
        (:meth:`swept_bounds`): every capsule lies in the sphere about the mean of its end
        points through the farthest of them, so an obstacle whose swept bounding sphere is
        farther than that sphere's radius, the widest margin and ``reach`` (plus 1 um for
        round-off) from its centre is beyond every pair's reach: all its rows are unbounded.

        Args:
            starts: (S, 3) capsule axis starts, m.
            ends: (S, 3) capsule axis ends, m.
            margins: (S,) capsule girth plus safety distance, m.
            reach: clearance, m, beyond which no avoidance row can be on this tick.
            horizon: prediction horizon of moving obstacles, s (0: where they are).
        """
        if not self._items:
            return True
        centers, radii = self.swept_bounds(horizon)
        return _BEYOND_ARM(np.ascontiguousarray(starts, dtype=float),
                           np.ascontiguousarray(ends, dtype=float),
                           np.ascontiguousarray(margins, dtype=float), float(reach) + 1e-6,
                           centers, radii)

    def subset(self, mask: np.ndarray) -> Tuple[Ellipsoid, ...]:
        """Return the ellipsoids where ``mask`` (O,) bool is true, in order."""
        return tuple(o for o, keep in zip(self._items, mask.tolist()) if keep)

    def __len__(self) -> int:
        """Return the number of obstacles."""
        return len(self._items)

    @overload
    def __getitem__(self, index: int) -> Ellipsoid: ...

    @overload
    def __getitem__(self, index: slice) -> Tuple[Ellipsoid, ...]: ...

    def __getitem__(self, index):
        """Return the obstacle at ``index`` (a tuple of them for a slice)."""
        return self._items[index]

    def __iter__(self) -> Iterator[Ellipsoid]:
        """Iterate over the ellipsoids in order."""
        return iter(self._items)

    def __repr__(self) -> str:
        """Short description: the number of obstacles and their names."""
        return f'ObstacleSet({len(self._items)} obstacles: {[o.name for o in self._items]})'


@compiled('VMVf')
def _beyond(point: np.ndarray, centers: np.ndarray, radii: np.ndarray, distance: float) -> bool:
    """Whether ``point`` (3,) is beyond ``radii`` (O,) + ``distance`` of every centre (O, 3)."""
    for o in range(centers.shape[0]):
        reach = radii[o] + distance
        dx = abs(point[0] - centers[o, 0])
        dy = abs(point[1] - centers[o, 1])
        dz = abs(point[2] - centers[o, 2])
        if dx > reach or dy > reach or dz > reach:
            continue
        if dx * dx + dy * dy + dz * dz <= reach * reach:
            return False
    return True


@compiled('MMVfMV')
def _beyond_arm(starts: np.ndarray, ends: np.ndarray, margins: np.ndarray, reach: float,
                centers: np.ndarray, radii: np.ndarray) -> bool:
    """Whether every sphere (``centers`` (O, 3), ``radii`` (O,)) is beyond the arm's reach.

    The arm's sphere: about the mean of the capsules' end points (S, 3), through the farthest,
    grown by the widest of ``margins`` (S,) and ``reach``; a box test first, so that huge
    coordinates cannot overflow.
    """
    count = starts.shape[0]
    mx, my, mz = 0.0, 0.0, 0.0
    for s in range(count):
        mx += (starts[s, 0] + ends[s, 0]) / (2.0 * count)
        my += (starts[s, 1] + ends[s, 1]) / (2.0 * count)
        mz += (starts[s, 2] + ends[s, 2]) / (2.0 * count)
    arm = 0.0
    widest = 0.0
    for s in range(count):
        widest = max(widest, margins[s])
        for point in (starts[s], ends[s]):
            dx = point[0] - mx
            dy = point[1] - my
            dz = point[2] - mz
            arm = max(arm, np.sqrt(dx * dx + dy * dy + dz * dz))
    arm += widest + reach
    for o in range(centers.shape[0]):
        bound = arm + radii[o]
        dx = abs(centers[o, 0] - mx)
        dy = abs(centers[o, 1] - my)
        dz = abs(centers[o, 2] - mz)
        if dx > bound or dy > bound or dz > bound:
            continue
        if not dx * dx + dy * dy + dz * dz > bound * bound:
            return False
    return True


_BEYOND = entry_point(_beyond)
_BEYOND_ARM = entry_point(_beyond_arm)
