"""The ``collision_avoidance`` task: tool0 (Eq. 3.11) and link segments (Eq. 3.12) kept clear.

One row per (control capsule, obstacle) pair: n^T J qd >= kappa / dt (d_0 - d) + n^T v_o, with d
the distance from the capsule's axis to the obstacle's surface, n its gradient and J the
Jacobian of the closest point (Algorithm 2, Eq. 3.13), bounded further by the braking bound
(``braking.Braking``, shared with the other avoidance families; ``capsule_margins`` serves the
environment). A moving obstacle gets a second row per capsule, against its swept volume over the
prediction horizon (``swept_segment_distance``, ``braking.prediction_gain``,
docs/latency_budget.md). Spheres are handled for all pairs at once by compiled kernels
(``sphere_rows``), other ellipsoids pair by pair.
"""

from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import Kinematics
from hqp_controller.segment_distance import segment_distance, segment_normal, SegmentDistance
from hqp_controller.tasks.base import LATENCY, Rows, Task, TickState
from hqp_controller.tasks.braking import (avoidance_lower, Braking, braking_of, check_latency,
                                          prediction_gain)
from hqp_controller.tasks.obstacle_reach import (arm_speed, largest_reach, obstacle_reaches,
                                                 unbounded)
from hqp_controller.tasks.sphere_rows import _repeated, SPHERE_BISECTIONS, sphere_rows
from hqp_controller.validation import positive
import numpy as np

#: Prediction horizon of moving obstacles in the default stack's ``prediction`` level, s
#: (``CollisionAvoidanceTask``'s own default is 0: the thesis's rows); see
#: docs/latency_budget.md, "Moving obstacles: where they will be" (2.5 s: as long as the upper
#: arm's slow points near the shoulder need to leave an obstacle's path).
HORIZON = 2.5


class CollisionAvoidanceTask(Task):
    """Tool0 (Eq. 3.11) and link-segment (Eq. 3.12, Algorithm 2) avoidance rows.

    With ``braking`` (the default) the margins are derived rather than tuned
    (``Braking``): a row also bounds the closing speed to what the acceleration bounds of
    the level above can stop within the clearance after ``latency`` s, and it turns on at
    max(``activation``, v^2 / (2 a) + v ``latency``) + ``safety_distance`` for the closing speed
    v, so a link never reaches an obstacle because braking started too late. Each obstacle's
    ``margin`` (the distance it may have moved since it was seen, from the obstacle tracker) is
    added to its clearance. With ``horizon`` > 0 a moving obstacle is also avoided where it will
    be over the next ``horizon`` s (its swept volume, ``prediction_gain``), so a link in its path
    gets out of the way sideways before it arrives; ``present: false`` keeps only those rows,
    for a level of their own (the default stack's ``prediction``). ``braking: false`` (and the
    default ``horizon: 0``) gives the thesis's rows alone.
    """

    type_name = 'collision_avoidance'
    defaults = {'name': None, 'segments': True, 'tool': True, 'tool_radius': 0.0,
                'safety_distance': 0.02, 'activation': 0.1, 'kappa': None, 'braking': True,
                'latency': LATENCY, 'horizon': 0.0, 'present': True}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        check_latency(self.type_name, self.params['latency'])
        horizon = self.params['horizon']
        if not (isinstance(horizon, (int, float)) and 0.0 <= horizon <= 10.0):
            raise ValueError(f'collision_avoidance: horizon must be a number of s in [0, 10], '
                             f'got {horizon!r}')
        if not self.params['present'] and not horizon > 0.0:
            raise ValueError('collision_avoidance: present: false (the swept-volume rows alone) '
                             'needs a horizon > 0')
        self.sources: List[str] = []
        self._sources_key: Optional[tuple] = None

    def rows(self, state: TickState) -> Rows:
        """Return one row per (control point or segment, obstacle) pair."""
        params = self.params
        safety = float(params['safety_distance'])
        braking = braking_of(state, params, safety)
        capsules = (int(bool(params['tool']))
                    + (len(state.robot.segments) if params['segments'] else 0))
        obstacles = ObstacleSet.of(state.obstacles)
        # collision_avoidance's order: obstacle by obstacle, the spheres first. Rebuilt
        # only when the obstacles' names or the capsules change (a new /obstacles message).
        present = bool(params['present'])
        names = obstacles.row_names if present else ()
        if params['horizon'] > 0.0:
            names = names + moving_subset(obstacles).row_names
        key = (names, capsules)
        if key != self._sources_key:
            self.sources = [name for name in names for _ in range(capsules)]
            self._sources_key = key
        return collision_avoidance(
            state.kinematics, obstacles, self._kappa(state), state.dt,
            safety_distance=safety, activation=float(params['activation']),
            segments=bool(params['segments']), tool=bool(params['tool']),
            tool_radius=float(params['tool_radius']), braking=braking,
            horizon=float(params['horizon']), present=present)


def _avoidance_row(result: SegmentDistance, tau: float, point_jacobian: np.ndarray,
                   margin: float, obstacle: Ellipsoid, gain: float, activation: float,
                   name: str, braking: Optional[Braking] = None) -> Rows:
    """One row n^T J qd >= gain (d_0 - d) + n^T v_o (Eqs. 3.11-3.12), with ``braking``.

    ``result`` is the segment's closest approach to the obstacle, ``tau`` s from now
    (``prediction_gain``). Beyond activation the row is kept with a -inf bound: it constrains
    nothing, and the level keeps its size from tick to tick, which keeps the solver's warm start.
    """
    row = (result.normal @ point_jacobian)[None, :]
    x = np.array([result.distance - margin - obstacle.margin])
    gains = prediction_gain(x, np.array([tau]), gain, braking)
    lower = avoidance_lower(x, row, np.array([float(result.normal @ obstacle.velocity)]), gains,
                            activation, braking)
    return Rows(row, lower, np.array([np.inf]), name)


def swept_segment_distance(start: np.ndarray, end: np.ndarray, obstacle: Ellipsoid,
                           horizon: float) -> Tuple[SegmentDistance, float]:
    """Closest approach of a segment to a moving ellipsoid over the next ``horizon`` s.

    The distance to the ellipsoid at c + tau v is a convex function of tau (the distance of a
    point moving on a line from the convex set segment - ellipsoid), with slope -n^T v: so tau*
    is 0 when the obstacle recedes (or stands still), ``horizon`` when it still approaches then,
    else found by bisection on the slope's sign: for an ellipsoid to ``horizon`` / 2^9 (the
    distance to within |v| ``horizon`` / 2^10, 0.5 mm at 0.5 m/s and 1 s; each step is an
    iterative distance), for a sphere as the compiled kernels do (``sphere_rows``). The segment
    is moved by -tau v instead of the obstacle by tau v: the same distance, normal and t.

    Args:
        start: (3,) segment end point p1, m.
        end: (3,) segment end point p2, m.
        obstacle: the ellipsoid, with its velocity (m/s).
        horizon: prediction horizon, s (0: the obstacle where it is).

    Returns:
        The segment distance at the closest approach, and tau*, s.
    """
    velocity = obstacle.velocity
    result = segment_distance(start, end, obstacle)
    if horizon <= 0.0 or float(result.normal @ velocity) <= 0.0:
        return result, 0.0

    def at(tau: float) -> SegmentDistance:
        return segment_distance(start - tau * velocity, end - tau * velocity, obstacle)
    result = at(horizon)
    if float(result.normal @ velocity) >= 0.0:
        return result, horizon
    low, high = 0.0, horizon
    for _ in range(SPHERE_BISECTIONS if obstacle.is_sphere else _ELLIPSOID_BISECTIONS):
        tau = 0.5 * (low + high)
        # Only the normal's sign decides a step: segment_normal, the same normal as at(tau)'s.
        if float(segment_normal(start - tau * velocity, end - tau * velocity, obstacle)
                 @ velocity) > 0.0:
            low = tau
        else:
            high = tau
    tau = 0.5 * (low + high)
    return at(tau), tau


#: Bisection steps of ``swept_segment_distance`` (each an iterative ellipsoid distance).
_ELLIPSOID_BISECTIONS = 8


def segment_avoidance(start: np.ndarray, end: np.ndarray, start_jacobian: np.ndarray,
                      end_jacobian: np.ndarray, obstacle: Ellipsoid, margin: float,
                      kappa: float, dt: float, activation: float,
                      name: str = 'segment_avoidance', braking: Optional[Braking] = None,
                      horizon: float = 0.0) -> Rows:
    """Keep a link segment ``margin`` away from an obstacle (Algorithm 2, Eqs. 3.11-3.13).

    The closest point p_cl = p1 + t (p2 - p1) gives one row. For t in (0, 1), Eq. 3.12 with
    J_cl of Eq. 3.13: because p_cl - p_o is orthogonal to the segment there, the dt terms of
    J_cl and the d12 d12^T p_o' term of Eq. 3.12 vanish from the row, which leaves
    n^T (J1 + t (J2 - J1)) qd >= kappa / dt (d_0 - d) + n^T p_o'. For t = 0 or 1, Eq. 3.11 with
    p_e = p1 or p2. A moving obstacle is taken at its closest approach over ``horizon``
    (``swept_segment_distance``, ``prediction_gain``).

    Args:
        start: (3,) segment end point p1, m.
        end: (3,) segment end point p2, m.
        start_jacobian: (3, n) linear Jacobian of p1, m/rad.
        end_jacobian: (3, n) linear Jacobian of p2, m/rad.
        obstacle: the ellipsoid, with its velocity (m/s).
        margin: link girth plus safety distance, m.
        kappa: gain in (0, 1].
        dt: control period, s.
        activation: the row is unbounded (-inf) when the clearance d - margin exceeds this, m.
        name: task name.
        braking: also bound the closing speed so that the acceleration bounds can meet the
            row, and turn it on early enough (``Braking``); None: the thesis's row.
        horizon: prediction horizon of a moving obstacle, s (0: where it is).
    """
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    result, tau = swept_segment_distance(start, end, obstacle, horizon)
    jacobian = start_jacobian + result.t * (end_jacobian - start_jacobian)
    return _avoidance_row(result, tau, jacobian, margin, obstacle, gain, activation, name,
                          braking)


class _Capsules(NamedTuple):
    """The control capsules of one tick: S segments (tool0 one of length zero) and margins."""

    starts: np.ndarray  # (S, 3) m
    ends: np.ndarray  # (S, 3) m
    start_j: np.ndarray  # (S, 3, n) m/rad
    end_j: np.ndarray  # (S, 3, n) m/rad
    margins: np.ndarray  # (S,) girth plus safety distance, m


def collision_avoidance(kinematics: Kinematics, obstacles: Sequence[Ellipsoid], kappa: float,
                        dt: float, safety_distance: float = 0.02, activation: float = 0.1,
                        segments: bool = True, tool: bool = True,
                        tool_radius: float = 0.0, braking: Optional[Braking] = None,
                        horizon: float = 0.0, present: bool = True) -> Rows:
    """All avoidance rows of the arm: tool0 (Eq. 3.11) and every link segment (Eq. 3.12).

    One row per (capsule, obstacle) pair, obstacle by obstacle (the spheres first, in their
    order, then the other ellipsoids), tool0 first among the capsules; with a ``horizon``, then
    as many rows again in that order for the moving obstacles' swept volumes
    (``moving_subset``): the rows of where an obstacle is keep braking against it, those of
    where it will be move a link out of its way early. Spheres are handled for
    all pairs at once by compiled kernels (the rows equal those of ``segment_avoidance``, tool0
    being a segment of length zero); other ellipsoids pair by pair, with the exact distance
    only where their bounding sphere is within reach (``activation``, or ``Braking.reach`` with
    braking).

    Args:
        kinematics: the robot's kinematics this tick.
        obstacles: ellipsoids in base_link; an ``ObstacleSet`` saves building its arrays.
        kappa: gain in (0, 1].
        dt: control period, s.
        safety_distance: clearance kept between surfaces, m.
        activation: rows bind only for pairs closer than this beyond their margin, m.
        segments: include the link segments (n_links n_obstacles rows at most).
        tool: include tool0 as a control point.
        tool_radius: girth around tool0 (e.g. a tool), m.
        braking: see ``segment_avoidance``; each obstacle's own ``margin`` adds to the margins.
        horizon: prediction horizon of moving obstacles, s (``segment_avoidance``).
        present: include the rows of where the obstacles are; without them only the swept
            volumes' rows (a level of their own below the hard avoidance level, so that the
            early escape never costs the rows of where the obstacles are).
    """
    positive(kappa, 'kappa'), positive(dt, 'dt')
    kin = kinematics
    n = kin.tool_jacobian.shape[1]
    # Capsule 0 is tool0, a segment of length zero (p1 = p2, J1 = J2); then the link segments.
    first, last = (0 if tool else 1), (len(kin.capsule_starts) if segments else 1)
    if first >= last or not len(obstacles):
        return Rows.empty(n, 'collision_avoidance')
    obstacles = ObstacleSet.of(obstacles)
    capsules = _Capsules(kin.capsule_starts[first:last], kin.capsule_ends[first:last],
                         kin.capsule_start_jacobians[first:last],
                         kin.capsule_end_jacobians[first:last],
                         capsule_margins(tool_radius, kin.segment_radii, safety_distance,
                                         first, last))
    blocks = (_obstacle_rows(capsules, obstacles, kappa, dt, activation, braking, 0.0)
              if present else [])
    if horizon > 0.0:
        moving = moving_subset(obstacles)
        if len(moving):
            blocks += _obstacle_rows(capsules, moving, kappa, dt, activation, braking, horizon)
    if len(blocks) == 1:
        return blocks[0]  # a block of (O S) > 0 rows named 'collision_avoidance' already
    return Rows.concatenate(blocks, 'collision_avoidance', n)


def moving_subset(obstacles: ObstacleSet) -> ObstacleSet:
    """Return the obstacles of ``obstacles`` that move, as a set (kept on ``obstacles``).

    Their swept volumes get rows of their own after the rows of every obstacle where it is.
    """
    return obstacles.moving


def _obstacle_rows(capsules: _Capsules, obstacles: ObstacleSet, kappa: float, dt: float,
                   activation: float, braking: Optional[Braking], horizon: float) -> List[Rows]:
    """Rows of the capsules against ``obstacles``: the spheres first, then the ellipsoids.

    Spheres alone without braking (every reach ``activation``) go to the kernels at once, whose
    broad phase leaves the obstacles beyond the arm at one distance each. Otherwise, when every
    obstacle is beyond the arm's reach (``ObstacleSet.beyond_arm``, the largest reach of any of
    them), the rows are the unbounded ones the kernels would give, at once.
    """
    n = capsules.start_j.shape[2]
    gain = kappa / dt
    if braking is None and obstacles.all_spheres:
        # Every reach is ``activation``, and the kernels' own broad phase (``sphere_rows``)
        # gives the unbounded rows of obstacles beyond the arm: no broad phase of the set first.
        return [sphere_rows(*capsules, (obstacles.centers, obstacles.padded_radii,
                                        obstacles.velocities),
                            gain, activation, float(activation), braking, horizon)]
    arm = 0.0 if braking is None else arm_speed(capsules.start_j, capsules.end_j, braking)
    if obstacles.beyond_arm(capsules.starts, capsules.ends, capsules.margins,
                            largest_reach(obstacles.max_speed, arm, activation, braking),
                            horizon):
        count = len(obstacles) * len(capsules.starts)
        return [Rows(_repeated(0.0, count, n), unbounded(count), _repeated(np.inf, count),
                     'collision_avoidance')]
    spheres = obstacles.spheres
    blocks = []
    # Per obstacle, the clearance beyond which no row can be on this tick (``Braking.reach``).
    reach = (np.full(len(obstacles), activation) if braking is None
             else obstacle_reaches(obstacles.velocities, arm, activation, braking))
    if obstacles.all_spheres or spheres.any():
        mask = slice(None) if obstacles.all_spheres else spheres
        blocks.append(sphere_rows(*capsules, (obstacles.centers[mask],
                                              obstacles.padded_radii[mask],
                                              obstacles.velocities[mask]),
                                  gain, activation, float(np.max(reach[mask])), braking,
                                  horizon))
    if not obstacles.all_spheres:
        blocks.extend(_ellipsoid_rows(capsules, obstacles, reach, kappa, dt, activation,
                                      braking, horizon))
    return blocks


def _ellipsoid_rows(capsules: _Capsules, obstacles: ObstacleSet, reach: np.ndarray,
                    kappa: float, dt: float, activation: float, braking: Optional[Braking],
                    horizon: float) -> List[Rows]:
    """Rows of the capsules against the obstacles that are not spheres, pair by pair.

    The bounding sphere's distance is a lower bound of the ellipsoid's: only the capsules it
    brings within reach need the exact (iterative) segment distance. A moving obstacle's
    bounding sphere covers its swept volume: about the middle of its path over ``horizon``.
    """
    starts, ends, start_j, end_j, margins = capsules
    n = start_j.shape[2]
    others = ~obstacles.spheres
    velocities = obstacles.velocities[others]
    speeds = np.sqrt(np.einsum('ok,ok->o', velocities, velocities))
    _, _, norms = _closest_to_centers(starts, ends,
                                      obstacles.centers[others] + 0.5 * horizon * velocities)
    near_all = (norms - (obstacles.padded_bounding_radii[others] + 0.5 * horizon * speeds)[:, None]
                - margins <= reach[others][:, None])
    # One block of every pair's row, obstacle by obstacle: the rows of the pairs out of reach
    # are zero with bounds (-inf, inf), those of the near pairs are filled in below.
    count = len(near_all) * len(starts)
    A = np.zeros((count, n))
    lower = np.full(count, -np.inf)
    near_rows, clearances, times, normal_velocities = [], [], [], []
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    for o, (obstacle, near) in enumerate(zip(obstacles.subset(others), near_all)):
        for i in np.flatnonzero(near).tolist():
            result, tau = swept_segment_distance(starts[i], ends[i], obstacle, horizon)
            row = o * len(starts) + i
            A[row] = result.normal @ (start_j[i] + result.t * (end_j[i] - start_j[i]))
            near_rows.append(row)
            clearances.append(result.distance - margins[i] - obstacle.margin)
            times.append(tau)
            normal_velocities.append(float(result.normal @ obstacle.velocity))
    if near_rows:
        # The bounds of segment_avoidance's rows, for all near pairs in one pass: element by
        # element the same operations, and the row products one row at a time as there.
        x = np.array(clearances)
        gains = prediction_gain(x, np.array(times), gain, braking)
        lower[near_rows] = avoidance_lower(x, A[near_rows], np.array(normal_velocities), gains,
                                           activation, braking, rowwise=True)
    return [Rows(A, lower, np.full(count, np.inf), 'collision_avoidance')]


def capsule_margins(tool_radius: float, segment_radii: np.ndarray, safety_distance: float,
                    first: int, last: int) -> np.ndarray:
    """Margins (last - first,) m of the capsules tool0 and the segments ``first:last``.

    Each is the capsule's girth (``tool_radius`` for tool0, ``segment_radii`` (S,) m for the
    segments) plus ``safety_distance``. The same every tick of a stack: kept per inputs, a fresh
    (writeable) copy returned.
    """
    key = (tool_radius, safety_distance, first, last, segment_radii.tobytes())
    margins = _MARGINS.get(key)
    if margins is None:
        if len(_MARGINS) >= 64:
            _MARGINS.clear()
        margins = _MARGINS[key] = (np.concatenate(([tool_radius], segment_radii))[first:last]
                                   + safety_distance)
    return margins.copy()


_MARGINS: Dict[tuple, np.ndarray] = {}


def _closest_to_centers(starts: np.ndarray, ends: np.ndarray, centers: np.ndarray
                        ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of S segments to O centres (Algorithm 2's t_line clamped to [0, 1]).

    Args:
        starts: (S, 3) segment starts, m.
        ends: (S, 3) segment ends, m.
        centers: (O, 3) points, m.

    Returns:
        t (O, S) along each segment, offsets (O, S, 3) from each centre to the closest point, m,
        and their norms (O, S), m.
    """
    d12 = ends - starts
    length2 = np.einsum('sk,sk->s', d12, d12)
    # A zero-length segment (tool0) has t = 0: its inverse length is taken as 0.
    inverse = np.divide(1.0, length2, out=np.zeros_like(length2), where=length2 > 1e-18)
    t = (centers @ d12.T - np.einsum('sk,sk->s', starts, d12)) * inverse
    t = np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
    offsets = starts + t[..., None] * d12 - centers[:, None, :]
    return t, offsets, np.sqrt(np.einsum('osk,osk->os', offsets, offsets))
