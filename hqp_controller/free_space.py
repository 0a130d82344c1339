"""Collision-free joint configurations and segments with margins, for the detour planner.

Beyond the thesis (it has no planner): :class:`FreeSpace` measures a configuration q with the
geometry the controller's avoidance rows keep clear, so a path it calls free is one the rows
need not stop:

* obstacles: tool0 (a point) and the link capsules of the robot description (Eq. 3.12's
  segments) against each ``Ellipsoid``, surface to surface (``segment_distance``). A moving
  obstacle (velocity v not zero) stands for its swept volume over ``horizon`` s,
  conservatively the sphere about c + v horizon / 2 of radius ``bounding_radius`` +
  |v| horizon / 2 (``ObstacleSet.swept_bounds``). An obstacle's own ``margin`` (the
  tracker's) is added to ``obstacle_margin``;
* environment (pedestal, floor: ``hqp_controller.environment``): the same capsules but the
  description's ``environment_excluded`` pairs, as the ``environment_avoidance`` task with
  ``exclude: robot`` and ``hqp_dmp.goal_margins.CapsuleArm``;
* self collision: the hull pairs of ``SelfCollisionModel`` (the sim's geometry).

The default margins are above the controller's safety distances (2 cm obstacles and
environment, 1 cm self), so following a free path leaves the hard avoidance rows slack.

Segments are checked with a certificate where the clearance allows it: a point fixed to joint
k's link moves by at most sum_j R_j |dq_j| (j <= k) when q changes by dq, R_j a bound of its
distance from joint j's axis valid in every configuration (the chain's constant link lengths,
triangle inequality). So a sample with clearance c certifies the segment on until that bound
reaches c; where it does not, samples are ``resolution`` rad apart (max over the joints).
"""

import copy
from dataclasses import dataclass
import functools
from typing import Generator, Optional, Sequence, Tuple, Union

from hqp_controller import environment as environment_model
from hqp_controller.environment import Environment
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import RobotModel
from hqp_controller.segment_distance import segment_distance
from hqp_controller.tasks.self_avoidance import SelfCollisionModel
# The clearances of collision_avoidance's rows, from its compiled kernel (no rows built).
from hqp_controller.tasks.sphere_rows import _sphere_clearances
import numpy as np
import pinocchio as pin

#: Self pairs whose bounding spheres are farther apart than their margin plus this (m) are not
#: evaluated: their clearance counts as that (lower) bound.
SELF_REACH = 0.05
#: The sphere kernel's reach: no pair is skipped.
_EVERYWHERE = 1e9


@dataclass(frozen=True)
class Clearances:
    """The clearances of one configuration, m (distance less margin; >= 0 is free).

    Attributes:
        obstacles: least over the obstacle pairs (inf without obstacles); a static
            ellipsoid's pairs are refined from their bounding sphere only while they could be
            the least of all three, so where another kind is lower this may be a lower bound.
        environment: least over the environment pairs (inf without shapes).
        self_collision: least over the self pairs (beyond ``SELF_REACH``: a lower bound).
    """

    obstacles: float
    environment: float
    self_collision: float

    @property
    def least(self) -> float:
        """Return the least of the three, m."""
        return min(self.obstacles, self.environment, self.self_collision)


def _chain_bounds(origins: np.ndarray, point_joints: np.ndarray,
                  point_offsets: np.ndarray) -> np.ndarray:
    """Bounds R (P, n), m, of each point's distance from each joint axis moving it.

    Args:
        origins: (n, 3) a point on each joint axis at one configuration, m (joint j's origin is
            fixed to the links of joints j - 1 and j, so consecutive distances are constant).
        point_joints: (P,) the joint whose link carries each point.
        point_offsets: (P,) its constant distance from that joint's origin, m.

    Returns:
        R[p, j] = sum_{i=j+1..k} |o_i - o_{i-1}| + offset_p for j <= k = point_joints[p], else 0.
    """
    count = len(origins)
    links = np.zeros(count)
    links[1:] = np.linalg.norm(np.diff(origins, axis=0), axis=1)
    cumulative = np.cumsum(links)
    bounds = np.zeros((len(point_joints), count))
    for p, (k, offset) in enumerate(zip(point_joints.tolist(), point_offsets.tolist())):
        bounds[p, :k + 1] = cumulative[k] - cumulative[:k + 1] + offset
    return bounds


@functools.lru_cache(maxsize=1)
def _default_environment() -> Environment:
    """Return the source tree's environment, read once (its YAML costs ~17 ms a read)."""
    return environment_model.load()


def _least(values: np.ndarray, axis: int, count: int) -> np.ndarray:
    """Return the minimum of ``values`` along ``axis`` ((count,) of inf when it is empty)."""
    return values.min(axis=axis) if values.size else np.full(count, np.inf)


def _certified(slack: np.ndarray, rates: np.ndarray) -> float:
    """Return how far along a segment (in s) every clearance stays >= 0 (inf: none moves).

    Args:
        slack: (N,) clearances above the threshold, m (>= 0).
        rates: (N,) bounds of how fast each falls, m per unit of s.
    """
    moving = rates > 0.0
    if not moving.any():
        return np.inf
    return float(np.min(slack[moving] / rates[moving]))


class FreeSpace:
    """Whether configurations and straight joint-space segments keep margins (no ROS).

    Args:
        robot: the arm's model.
        obstacles: the obstacles, in base_link.
        environment: the static shapes; the source tree's ``config/environment.yaml`` if None.
        obstacle_margin: clearance kept from the obstacles' surfaces, m (>= 0).
        environment_margin: clearance kept from the environment, m (>= 0).
        self_margin: clearance kept between the hull pairs, m (>= 0).
        horizon: how long a moving obstacle's swept volume lasts, s (>= 0).
        self_model: the hull model to use (one is built for the robot if None: ~15 ms; with
            one passed, a FreeSpace takes ~1 ms to build). It may be the controller's own
            (every use places the hulls first), but not used by two threads at once.

    Attributes:
        checks: number of clearance evaluations so far.

    Raises:
        ValueError: a negative margin or horizon.
    """

    def __init__(self, robot: RobotModel, obstacles: Sequence[Ellipsoid], *,
                 environment: Optional[Environment] = None,
                 obstacle_margin: float = 0.05, environment_margin: float = 0.04,
                 self_margin: float = 0.01, horizon: float = 1.0,
                 self_model: Optional[SelfCollisionModel] = None) -> None:
        for name, value in (('obstacle_margin', obstacle_margin),
                            ('environment_margin', environment_margin),
                            ('self_margin', self_margin), ('horizon', horizon)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f'FreeSpace {name} must be a finite number >= 0, got {value!r}')
        self.robot = robot
        self.obstacles = ObstacleSet.of(obstacles)
        self.environment = _default_environment() if environment is None else environment
        self.obstacle_margin = float(obstacle_margin)
        self.environment_margin = float(environment_margin)
        self.self_margin = float(self_margin)
        self.horizon = float(horizon)
        self.self_model = self_model or SelfCollisionModel(robot.description)
        self.checks = 0
        self._build_obstacles()
        self._build_environment()
        self._build_bounds()

    def _build_obstacles(self) -> None:
        """Obstacle geometry as used: static ellipsoids as given, moving ones as swept spheres."""
        obstacles = self.obstacles
        centers, radii = obstacles.swept_bounds(self.horizon)
        moving = np.linalg.norm(obstacles.velocities, axis=1) > 0.0
        #: (O, 3) bounding (swept) sphere centres, m, and (O,) radii without the margins.
        self._centers = np.ascontiguousarray(centers)
        self._radii = radii - obstacles.margins
        self._margins = obstacles.margins + self.obstacle_margin
        #: (O,) the bounding spheres' radii with every margin, m; zero velocities.
        self._padded = np.ascontiguousarray(self._radii + self._margins)
        self._still = np.zeros((len(obstacles), 3))
        exact = moving | obstacles.spheres
        #: The obstacles checked as their bounding sphere (spheres, moving ones), and the rest.
        self._exact_rows = np.nonzero(exact)[0]
        self._inexact = np.nonzero(~exact)[0]
        self._shapes = [o if not m else Ellipsoid.sphere(c, r)
                        for o, m, c, r in zip(obstacles, moving.tolist(), centers, self._radii)]

    def _build_environment(self) -> None:
        """Keep the (shape, capsule) pairs with a row: all but the description's exclusions."""
        names = ('tool0',) + tuple(self.robot.segment_names)
        excluded = set(self.robot.description.environment_excluded)
        mask = np.array([[(shape.name, name) not in excluded for name in names]
                         for shape in self.environment.shapes], dtype=bool)
        mask = mask.reshape(len(self.environment.shapes), len(names))
        #: (S + 1,) capsule girths, m (tool0: 0).
        self._capsule_radii = np.concatenate(([0.0], self.robot.segment_radii))
        #: (K, S + 1) what a pair's distance less is its clearance, m: -inf for no pair.
        self._environment_offsets = np.where(
            mask, self._capsule_radii[None] + self.environment_margin, -np.inf)
        self._cutoffs = np.full(len(names), np.inf)

    def _build_bounds(self) -> None:
        """Per capsule and per self pair, how fast its clearance can change per rad of a joint."""
        robot = self.robot
        q0 = np.zeros(robot.dof)
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, q0)
        origins = np.array([data.oMi[j].translation for j in range(1, robot.model.njoints)])
        frames = [robot.tool_frame_id] + [robot.model.getFrameId(s.frame)
                                          for s in robot.segments]
        joints = np.array([robot.model.frames[f].parentJoint - 1 for f in frames])
        kinematics = robot.forward(q0)
        offsets = np.maximum(
            np.linalg.norm(kinematics.capsule_starts - origins[joints], axis=1),
            np.linalg.norm(kinematics.capsule_ends - origins[joints], axis=1))
        #: (S + 1, n): capsule axis motion per rad of each joint, m/rad (obstacles, environment
        #: fixed in base_link: every joint up to the capsule's counts).
        self._capsule_rates = _chain_bounds(origins, joints, offsets)
        model = self.self_model
        model.update(q0)
        data = model.data
        anchors = np.array(data.xanchor)
        pairs = model.pairs
        geoms_b, joints_a, joints_b = pairs[:, 1], pairs[:, 2], pairs[:, 3]
        own = joints_b - 1
        offsets = (np.linalg.norm(data.geom_xpos[geoms_b] - anchors[own], axis=1)
                   + model.model.geom_rbound[geoms_b])
        rates = _chain_bounds(anchors, own, offsets)
        # Hull b moves relative to hull a only through the joints between them.
        rates[np.arange(model.model.njnt)[None, :] < joints_a[:, None]] = 0.0
        #: (P, n): relative hull motion per rad of each joint, m/rad.
        self._self_rates = rates

    def clearances(self, q: np.ndarray) -> Clearances:
        """Return the clearances of ``q`` (n,) rad by kind (one evaluation)."""
        world, pairs = self._evaluate(q)
        obstacles = float(world[0].min()) if world[0].size else np.inf
        environment = float(world[1].min()) if world[1].size else np.inf
        return Clearances(obstacles, environment, float(pairs.min()) if pairs.size else np.inf)

    def clearance(self, q: np.ndarray) -> float:
        """Return min over all pairs of (distance - margin) at ``q`` (n,) rad, m; >= 0 is free.

        Exact below ``SELF_REACH``: self pairs farther apart than ``self_margin`` +
        ``SELF_REACH`` count as their bounding-sphere gap (a lower bound).
        """
        world, pairs = self._evaluate(q)
        least = np.inf
        for values in (world[0], world[1], pairs):
            if values.size:
                least = min(least, float(values.min()))
        return least

    def with_obstacles(self, obstacles: Sequence[Ellipsoid]) -> 'FreeSpace':
        """Return this free space with other obstacles (margins, environment, hulls kept).

        Builds the obstacles alone (the bounds and the environment pairs are shared), so a
        caller evaluating many obstacle placements pays little per placement; the copy shares
        ``self_model`` (not for two threads at once).
        """
        space = copy.copy(self)
        space.obstacles = ObstacleSet.of(obstacles)
        space.checks = 0
        space._build_obstacles()
        return space

    def capsule_clearances(self, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the clearances of ``q`` (n,) rad per capsule and per self pair, m.

        Returns:
            (S + 1,) each capsule's (tool0 first) least over the obstacles, (S + 1,) over the
            environment (inf without a pair), and (P,) the self pairs' (as :meth:`clearance`:
            beyond ``SELF_REACH`` a lower bound). With ``capsule_rates`` and ``self_rates``
            they bound the clearances between two configurations (``hqp_controller.
            pinch_escape``'s certificate).
        """
        world, pairs = self._evaluate(q)
        count = len(self._capsule_radii)
        return _least(world[0], 0, count), _least(world[1], 0, count), pairs

    @property
    def capsule_rates(self) -> np.ndarray:
        """(S + 1, n) bound of each capsule's motion per rad of each joint, m/rad."""
        return self._capsule_rates

    @property
    def self_rates(self) -> np.ndarray:
        """(P, n) bound of each self pair's relative motion per rad of each joint, m/rad."""
        return self._self_rates

    def obstacle_clearances(self, q: np.ndarray) -> np.ndarray:
        """Return every obstacle's clearance (O, S + 1) to tool0 and each capsule at ``q``, m.

        Exact for every pair (no bounds), for callers that tell the obstacles apart.
        """
        self.checks += 1
        kinematics = self.robot.forward(np.asarray(q, dtype=float))
        return self._obstacle_clearances(kinematics.capsule_starts, kinematics.capsule_ends,
                                         np.inf)

    def free(self, q: np.ndarray) -> bool:
        """Return whether ``q`` (n,) rad keeps every margin."""
        return self.clearance(q) >= 0.0

    def segment_free(self, qa: np.ndarray, qb: np.ndarray, resolution: float = 0.05, *,
                     threshold: Union[float, Sequence[float]] = 0.0) -> bool:
        """Return whether the straight segment qa-qb ((n,) rad each) keeps the margins.

        Every configuration qa + s (qb - qa) at s = k / N, N the fewest steps in which no joint
        moves more than ``resolution`` rad (endpoints included), has clearances of at least
        ``threshold`` m: evaluated, or certified by an earlier sample's clearance (the module
        docstring). Certified points keep the threshold, so the answer is the same from either
        end.

        Args:
            qa: (n,) start, rad.
            qb: (n,) end, rad.
            resolution: largest joint step between samples, rad (> 0).
            threshold: least clearance accepted, m, for every kind of pair, or (3,) per kind
                (obstacles, environment, self collision). 0: free; the detour planner's
                segments from a start inside the margins use negative ones.
        """
        checks = self.segment_checks(qa, qb, resolution, threshold)
        while True:
            try:
                next(checks)
            except StopIteration as stop:
                return stop.value is not None

    def segment_checks(self, qa: np.ndarray, qb: np.ndarray, resolution: float = 0.05,
                       threshold: Union[float, Sequence[float]] = 0.0, *,
                       start_known: bool = False
                       ) -> Generator[np.ndarray, None, Optional[np.ndarray]]:
        """Check a segment as :meth:`segment_free` does, one evaluation at a time.

        A generator for budgeted callers (``end = yield from space.segment_checks(...)``): it
        yields each sample's (3,) least clearances by kind (obstacles, environment, self
        collision; m). The end qb is evaluated first (a blocked segment is most often blocked
        there), then the samples from qa on.

        Args:
            qa: (n,) start, rad.
            qb: (n,) end, rad.
            resolution: as for :meth:`segment_free`, rad.
            threshold: as for :meth:`segment_free`, m.
            start_known: qa is known to keep ``threshold`` (a planner's node): not evaluated.

        Returns:
            qb's (3,) least clearances by kind if the segment keeps ``threshold``, else None.
        """
        if not resolution > 0.0:
            raise ValueError(f'segment resolution must be > 0 rad, got {resolution}')
        limits = np.broadcast_to(np.asarray(threshold, dtype=float), (3,))
        qa = np.asarray(qa, dtype=float)
        delta = np.asarray(qb, dtype=float) - qa
        grid = max(1, int(np.ceil(float(np.abs(delta).max()) / resolution - 1e-9)))
        capsule_rates = self._capsule_rates @ np.abs(delta)
        self_rates = self._self_rates @ np.abs(delta)
        end = yield from self._sample(qb, limits)
        if end is None:
            return None
        k = 1 if start_known else 0
        while k < grid:
            sample = yield from self._sample(qa + (k / grid) * delta, limits)
            if sample is None:
                return None
            obstacles, environment, pairs = self._last
            certified = min(_certified(np.minimum(obstacles - limits[0],
                                                  environment - limits[1]), capsule_rates),
                            _certified(pairs - limits[2], self_rates))
            # The grid points the certificate covers are skipped: the samples are on the grid
            # s = k / grid whichever end the segment is checked from.
            k += 1 + int(np.floor(min(certified, 2.0) * grid))
        return end

    def _sample(self, q: np.ndarray,
                limits: np.ndarray) -> Generator[np.ndarray, None, Optional[np.ndarray]]:
        """Evaluate ``q``, yield its (3,) least clearances by kind, return them or None.

        None when one is below its limit in ``limits`` (3,) m; the per-capsule obstacle and
        environment clearances (S + 1,) and the self pairs' (P,) are left in ``_last``.
        """
        world, pairs = self._evaluate(q)
        count = len(self._capsule_radii)
        obstacles, environment = _least(world[0], 0, count), _least(world[1], 0, count)
        self._last = (obstacles, environment, pairs)
        least = np.array([obstacles.min(), environment.min(), pairs.min(initial=np.inf)])
        yield least
        return None if np.any(least < limits) else least

    def _evaluate(self, q: np.ndarray) -> Tuple[Tuple[np.ndarray, np.ndarray], np.ndarray]:
        """Clearances of ``q``: (obstacle (O, S + 1), environment (K, S + 1)), self (P,), m.

        Excluded environment pairs are inf; pairs that cannot be the least may be bounds.
        """
        self.checks += 1
        q = np.asarray(q, dtype=float)
        pairs = self._self_clearances(q)
        kinematics = self.robot.forward(q)
        starts, ends = kinematics.capsule_starts, kinematics.capsule_ends
        best = float(pairs.min(initial=np.inf))
        if self._environment_offsets.size:
            _, distances, _ = environment_model.closest_points(self.environment, starts, ends,
                                                               self._cutoffs)
            environment = distances - self._environment_offsets
            best = min(best, float(environment.min()))
        else:
            environment = self._environment_offsets
        return (self._obstacle_clearances(starts, ends, best), environment), pairs

    def _obstacle_clearances(self, starts: np.ndarray, ends: np.ndarray,
                             best: float) -> np.ndarray:
        """Return (O, S + 1) clearances, m: exact where they could be the least, else bounds.

        Spheres and swept spheres are exact from the compiled kernel of ``collision_avoidance``;
        a static ellipsoid's bounding sphere gives a lower bound (the signed distance of a set
        is at least that of a set holding it), refined with ``segment_distance`` in order while
        it is below the least clearance found (``best``, m, to begin with).
        """
        radii = self._capsule_radii
        count = len(self._shapes)
        if not count:
            return np.zeros((0, len(radii)))
        clearances = np.empty(count * len(radii))
        _sphere_clearances(starts, ends, radii, self._centers, self._padded, self._still,
                           self._centers, self._padded, 0.0, _EVERYWHERE, clearances,
                           np.empty(len(clearances)))
        clearances = clearances.reshape(count, len(radii))
        if self._inexact.size:
            best = min(best, float(clearances[self._exact_rows].min(initial=np.inf)))
            bounds = clearances[self._inexact]
            if float(bounds.min()) >= best:
                return clearances
            for flat in np.argsort(bounds, axis=None, kind='stable').tolist():
                row, s = divmod(flat, len(radii))
                if bounds[row, s] >= best:
                    break
                o = int(self._inexact[row])
                distance = segment_distance(starts[s], ends[s], self._shapes[o]).distance
                clearances[o, s] = distance - radii[s] - self._margins[o]
                best = min(best, float(clearances[o, s]))
        return clearances

    def _self_clearances(self, q: np.ndarray) -> np.ndarray:
        """Return (P,) hull pair clearances, m (beyond the reach: bounding-sphere gaps)."""
        model = self.self_model
        reach = self.self_margin + SELF_REACH
        model.update(q)
        distances = model.sphere_gaps()
        fromto = np.zeros(6)
        for pair in np.nonzero(distances <= reach)[0].tolist():
            distances[pair] = model.pair_distance(pair, reach + 1e-3, fromto)
        return distances - self.self_margin
