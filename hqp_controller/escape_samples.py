"""The pinch escape's samples evaluated cheaply, with the same numbers (beyond the thesis).

``hqp_controller.pinch_escape`` measures a few hundred configurations a search, each against
the obstacles moved to where their estimated velocities take them at the sample's time. Through
``FreeSpace.with_obstacles`` each placement costs building an ``Ellipsoid`` per obstacle and an
``ObstacleSet`` (validation, ~0.4 ms a placement), and each configuration its kinematics, its
self pairs and its environment pairs again however often it recurs (a certificate samples the
configurations its candidate's evaluation already measured). This module gives the same
numbers for less:

* :class:`Placements`: the free space with every obstacle at c + v t, its obstacle arrays
  computed as ``FreeSpace._build_obstacles`` computes them for the moved ellipsoids (the same
  float operations in the same order on (O, 3) arrays instead of per obstacle, so bit for bit
  the same; ``test_escape_samples`` checks it against ``with_obstacles``);
* :class:`Configurations`: the part of ``FreeSpace._evaluate`` that depends on q alone (the
  capsules' kinematics, the self pairs, the environment pairs: the robot, hulls and
  environment are fixed) kept by the exact bytes of q, so a configuration met again is not
  computed again; the obstacle part is computed for every placement as ``_evaluate`` does.

Both read ``FreeSpace``'s private obstacle and environment fields: they are the fast path of
that class's own evaluation for one caller, and the test compares them with it.
"""

from typing import Dict, List, Sequence, Tuple

from hqp_controller import environment as environment_model
from hqp_controller.free_space import Clearances, FreeSpace
from hqp_controller.obstacles import Ellipsoid
import numpy as np

#: Configurations kept by a :class:`Configurations` before it starts afresh (a search measures
#: ~500; each entry is a few hundred floats).
CAPACITY = 4096

#: A configuration's parts that depend on q alone: self pairs (P,), capsule starts and ends
#: (S + 1, 3), environment clearances (K, S + 1), and the least of self and environment.
Parts = Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]


class Placements:
    """A free space's obstacles moved at their velocities, one space per time.

    Args:
        free: the free space to place them in (margins, environment, hulls; no obstacles).
        obstacles: the obstacles at time 0, with their velocities and margins.
    """

    def __init__(self, free: FreeSpace, obstacles: Sequence[Ellipsoid]) -> None:
        self._free = free
        self._obstacles = list(obstacles)
        count = len(self._obstacles)
        self._centers = np.array([o.center for o in obstacles], dtype=float).reshape(count, 3)
        self._velocities = np.array([o.velocity for o in obstacles],
                                    dtype=float).reshape(count, 3)
        margins = np.array([o.margin for o in obstacles], dtype=float).reshape(count)
        bounding = np.array([o.bounding_radius for o in obstacles], dtype=float).reshape(count)
        spheres = np.array([o.is_sphere for o in obstacles], dtype=bool).reshape(count)
        # As ObstacleSet and FreeSpace._build_obstacles compute them for ellipsoids at rest
        # (speeds 0, horizon 0: the swept bound's terms are + 0.0, kept for the same floats).
        padded_bounding = bounding + margins
        self._radii = (padded_bounding + 0.0 * np.zeros(count)) - margins
        self._margins = margins + free.obstacle_margin
        self._padded = np.ascontiguousarray(self._radii + self._margins)
        self._still = np.zeros((count, 3))
        # The swept bound's displacement of ellipsoids at rest: 0.0 * zero velocities.
        self._rest = 0.0 * np.zeros((count, 3))
        self._exact_rows = np.nonzero(spheres)[0]
        self._inexact = np.nonzero(~spheres)[0]

    def at(self, time: float) -> FreeSpace:
        """Return the free space with every obstacle where its velocity takes it in ``time`` s.

        The same numbers as ``free.with_obstacles([Ellipsoid(o.center + o.velocity * time,
        ...)])``; its ``obstacles`` attribute is left as ``free``'s (the space is for
        evaluations only).
        """
        centers = self._centers + self._velocities * time
        # copy.copy's shallow copy without its protocol's dispatch (~20 us a placement).
        space = object.__new__(type(self._free))
        space.__dict__.update(self._free.__dict__)
        space.checks = 0
        space._centers = np.ascontiguousarray(centers + self._rest)
        space._radii = self._radii
        space._margins = self._margins
        space._padded = self._padded
        space._still = self._still
        space._exact_rows = self._exact_rows
        space._inexact = self._inexact
        space._shapes = _Shapes(self._obstacles, centers)
        return space


class _Shapes(Sequence[Ellipsoid]):
    """The moved ellipsoids, built only when an inexact pair is refined (the costly part)."""

    def __init__(self, obstacles: List[Ellipsoid], centers: np.ndarray) -> None:
        self._obstacles = obstacles
        self._centers = centers
        self._built: Dict[int, Ellipsoid] = {}
        self._count = len(obstacles)

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, index: int) -> Ellipsoid:  # type: ignore[override]
        shape = self._built.get(index)
        if shape is None:
            o = self._obstacles[index]
            shape = self._built[index] = Ellipsoid(self._centers[index], o.semi_axes,
                                                   o.rotation, name=o.name, margin=o.margin)
        return shape


class Configurations:
    """``FreeSpace`` evaluations with the parts that depend on q alone kept per q.

    Args:
        free: the free space whose robot, hulls, environment and margins every placement
            shares (``Placements`` of it).
    """

    def __init__(self, free: FreeSpace) -> None:
        self._free = free
        self._parts: Dict[bytes, Parts] = {}
        self._kinematics: Dict[bytes, Tuple[np.ndarray, np.ndarray]] = {}

    def _capsules(self, q: np.ndarray, key: bytes) -> Tuple[np.ndarray, np.ndarray]:
        capsules = self._kinematics.get(key)
        if capsules is None:
            if len(self._kinematics) >= CAPACITY:
                self._kinematics.clear()
            kinematics = self._free.robot.forward(q)
            capsules = self._kinematics[key] = (kinematics.capsule_starts,
                                                kinematics.capsule_ends)
        return capsules

    def parts(self, q: np.ndarray) -> Parts:
        """Return q's self, capsule and environment parts, computed as ``_evaluate`` does."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        parts = self._parts.get(key)
        if parts is None:
            if len(self._parts) >= CAPACITY:
                self._parts.clear()
            free = self._free
            pairs = free._self_clearances(q)
            starts, ends = self._capsules(q, key)
            best = float(pairs.min(initial=np.inf))
            if free._environment_offsets.size:
                _, distances, _ = environment_model.closest_points(free.environment, starts,
                                                                   ends, free._cutoffs)
                environment = distances - free._environment_offsets
                best = min(best, float(environment.min()))
            else:
                environment = free._environment_offsets
            parts = self._parts[key] = (pairs, starts, ends, environment, best)
        return parts

    def evaluate(self, space: FreeSpace,
                 q: np.ndarray) -> Tuple[Tuple[np.ndarray, np.ndarray], np.ndarray]:
        """Return what ``space._evaluate`` returns for q: ((obstacles, environment), self), m."""
        pairs, starts, ends, environment, best = self.parts(q)
        return (space._obstacle_clearances(starts, ends, best), environment), pairs

    def clearances(self, space: FreeSpace, q: np.ndarray) -> Clearances:
        """Return the clearances by kind of q in ``space``, as ``FreeSpace.clearances``."""
        world, pairs = self.evaluate(space, q)
        obstacles = float(world[0].min()) if world[0].size else np.inf
        environment = float(world[1].min()) if world[1].size else np.inf
        return Clearances(obstacles, environment, float(pairs.min()) if pairs.size else np.inf)

    def capsule_clearances(self, space: FreeSpace,
                           q: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return q's clearances per capsule and self pair in ``space``, as ``FreeSpace``'s."""
        world, pairs = self.evaluate(space, q)
        count = len(space._capsule_radii)
        return _least(world[0], count), _least(world[1], count), pairs

    def obstacle_clearances(self, space: FreeSpace, q: np.ndarray) -> np.ndarray:
        """Return every obstacle's clearance (O, S + 1) at q in ``space``, every pair exact, m."""
        q = np.asarray(q, dtype=float)
        starts, ends = self._capsules(q, q.tobytes())
        return space._obstacle_clearances(starts, ends, np.inf)

    def capsules(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return the capsule starts and ends (S + 1, 3) at q, m (``RobotModel.forward``)."""
        q = np.asarray(q, dtype=float)
        return self._capsules(q, q.tobytes())


def _least(values: np.ndarray, count: int) -> np.ndarray:
    """Return the minimum of ``values`` over axis 0 ((count,) of inf when it is empty)."""
    return values.min(axis=0) if values.size else np.full(count, np.inf)
