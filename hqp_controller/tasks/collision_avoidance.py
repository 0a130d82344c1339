"""The ``collision_avoidance`` task: tool0 (Eq. 3.11) and link segments (Eq. 3.12) kept clear.

One row per (control capsule, obstacle) pair: n^T J qd >= kappa / dt (d_0 - d) + n^T v_o, with d
the distance from the capsule's axis to the obstacle's surface, n its gradient and J the
Jacobian of the closest point (Algorithm 2, Eq. 3.13), bounded further by the braking bound
(``braking.Braking``, shared with the other avoidance families; ``capsule_margins`` serves the
environment).
Spheres are handled for all pairs at once by compiled kernels, other ellipsoids pair by pair.
"""

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hqp_controller.jit import compiled
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import Kinematics
from hqp_controller.segment_distance import segment_distance
from hqp_controller.tasks.base import LATENCY, Rows, Task, TickState
from hqp_controller.tasks.braking import avoidance_lower, Braking, braking_of, check_latency
from hqp_controller.validation import positive
import numpy as np


class CollisionAvoidanceTask(Task):
    """Tool0 (Eq. 3.11) and link-segment (Eq. 3.12, Algorithm 2) avoidance rows.

    With ``braking`` (the default) the margins are derived rather than tuned
    (``Braking``): a row also bounds the closing speed to what the acceleration bounds of
    the level above can stop within the clearance after ``latency`` s, and it turns on at
    max(``activation``, v^2 / (2 a) + v ``latency``) + ``safety_distance`` for the closing speed
    v, so a link never reaches an obstacle because braking started too late. Each obstacle's
    ``margin`` (the distance it may have moved since it was seen, from the obstacle tracker) is
    added to its clearance. ``braking: false`` gives the thesis's rows alone.
    """

    type_name = 'collision_avoidance'
    defaults = {'name': None, 'segments': True, 'tool': True, 'tool_radius': 0.0,
                'safety_distance': 0.02, 'activation': 0.1, 'kappa': None, 'braking': True,
                'latency': LATENCY}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        check_latency(self.type_name, self.params['latency'])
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
        key = (obstacles.row_names, capsules)
        if key != self._sources_key:
            self.sources = [name for name in obstacles.row_names for _ in range(capsules)]
            self._sources_key = key
        return collision_avoidance(
            state.kinematics, obstacles, self._kappa(state), state.dt,
            safety_distance=safety, activation=float(params['activation']),
            segments=bool(params['segments']), tool=bool(params['tool']),
            tool_radius=float(params['tool_radius']), braking=braking)


def _avoidance_row(normal: np.ndarray, point_jacobian: np.ndarray, distance: float,
                   margin: float, obstacle: Ellipsoid, gain: float, activation: float,
                   name: str, braking: Optional[Braking] = None) -> Rows:
    """One row n^T J qd >= gain (d_0 - d) + n^T v_o (Eqs. 3.11-3.12), with ``braking``.

    Beyond activation the row is kept with a -inf bound: it constrains nothing, and the
    level keeps its size from tick to tick, which keeps the solver's warm start.
    """
    row = (normal @ point_jacobian)[None, :]
    x = np.array([distance - margin - obstacle.margin])
    lower = avoidance_lower(x, row, np.array([float(normal @ obstacle.velocity)]), gain,
                            activation, braking)
    return Rows(row, lower, np.array([np.inf]), name)


def segment_avoidance(start: np.ndarray, end: np.ndarray, start_jacobian: np.ndarray,
                      end_jacobian: np.ndarray, obstacle: Ellipsoid, margin: float,
                      kappa: float, dt: float, activation: float,
                      name: str = 'segment_avoidance', braking: Optional[Braking] = None
                      ) -> Rows:
    """Keep a link segment ``margin`` away from an obstacle (Algorithm 2, Eqs. 3.11-3.13).

    The closest point p_cl = p1 + t (p2 - p1) gives one row. For t in (0, 1), Eq. 3.12 with
    J_cl of Eq. 3.13: because p_cl - p_o is orthogonal to the segment there, the dt terms of
    J_cl and the d12 d12^T p_o' term of Eq. 3.12 vanish from the row, which leaves
    n^T (J1 + t (J2 - J1)) qd >= kappa / dt (d_0 - d) + n^T p_o'. For t = 0 or 1, Eq. 3.11 with
    p_e = p1 or p2.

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
    """
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    result = segment_distance(start, end, obstacle)
    jacobian = start_jacobian + result.t * (end_jacobian - start_jacobian)
    return _avoidance_row(result.normal, jacobian, result.distance, margin, obstacle, gain,
                          activation, name, braking)


def collision_avoidance(kinematics: Kinematics, obstacles: Sequence[Ellipsoid], kappa: float,
                        dt: float, safety_distance: float = 0.02, activation: float = 0.1,
                        segments: bool = True, tool: bool = True,
                        tool_radius: float = 0.0, braking: Optional[Braking] = None) -> Rows:
    """All avoidance rows of the arm: tool0 (Eq. 3.11) and every link segment (Eq. 3.12).

    One row per (capsule, obstacle) pair, obstacle by obstacle (the spheres first, in their
    order, then the other ellipsoids), tool0 first among the capsules. Spheres are handled for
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
    """
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    kin = kinematics
    n = kin.tool_jacobian.shape[1]
    # Capsule 0 is tool0, a segment of length zero (p1 = p2, J1 = J2); then the link segments.
    first, last = (0 if tool else 1), (len(kin.capsule_starts) if segments else 1)
    if first >= last or not len(obstacles):
        return Rows.empty(n, 'collision_avoidance')
    obstacles = ObstacleSet.of(obstacles)
    starts, ends = kin.capsule_starts[first:last], kin.capsule_ends[first:last]
    start_j = kin.capsule_start_jacobians[first:last]
    end_j = kin.capsule_end_jacobians[first:last]
    margins = capsule_margins(tool_radius, kin.segment_radii, safety_distance, first, last)
    # Per obstacle, the clearance beyond which no row can be on this tick (``Braking.reach``).
    reach = (np.full(len(obstacles), activation) if braking is None
             else _reaches(obstacles.velocities, start_j, end_j, activation, braking))
    if obstacles.all_spheres:
        return _sphere_rows(starts, ends, start_j, end_j, margins, obstacles.centers,
                            obstacles.padded_radii, obstacles.velocities, gain, activation,
                            float(np.max(reach)), braking)
    spheres = obstacles.spheres
    blocks = []
    if spheres.any():
        blocks.append(_sphere_rows(starts, ends, start_j, end_j, margins,
                                   obstacles.centers[spheres], obstacles.padded_radii[spheres],
                                   obstacles.velocities[spheres], gain, activation,
                                   float(np.max(reach[spheres])), braking))
    others = ~spheres
    # The bounding sphere's distance is a lower bound of the ellipsoid's: only the capsules it
    # brings within reach need the exact (iterative) segment distance.
    _, _, norms = _closest_to_centers(starts, ends, obstacles.centers[others])
    near_all = (norms - obstacles.padded_bounding_radii[others][:, None] - margins
                <= reach[others][:, None])
    for obstacle, near in zip(obstacles.subset(others), near_all):
        for i in range(len(starts)):
            if near[i]:
                blocks.append(segment_avoidance(starts[i], ends[i], start_j[i], end_j[i],
                                                obstacle, margins[i], kappa, dt, activation,
                                                braking=braking))
            else:
                blocks.append(Rows(np.zeros((1, n)), np.array([-np.inf]), np.array([np.inf])))
    return Rows.concatenate(blocks, 'collision_avoidance', n)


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


def _reaches(velocities: np.ndarray, start_j: np.ndarray, end_j: np.ndarray,
             activation: float, braking: Braking) -> np.ndarray:
    """Per obstacle (O,), the clearance, m, beyond which none of its rows can be on.

    ``Braking.reach`` for the closing speed bound of the arm's points plus the obstacle's speed
    (``velocities`` (O, 3) m/s): a moving obstacle reaches farther than a static one, as its
    weakest rows must turn on while their point can still get up to speed.
    """
    speeds = np.sqrt(np.einsum('ok,ok->o', velocities, velocities))
    arm = closing_speed_bound(np.zeros((1, 3)), start_j, end_j, braking)
    return np.asarray(braking.reach(activation, arm + speeds, speeds), dtype=float)


def closing_speed_bound(obstacle_velocities: np.ndarray, start_j: np.ndarray,
                        end_j: np.ndarray, braking: Braking) -> float:
    """Upper bound, m/s, of any capsule point's closing speed on any obstacle next tick.

    Args:
        obstacle_velocities: (O, 3) obstacle velocities, m/s, O >= 1.
        start_j: (S, 3, n) linear Jacobians of the capsule starts, m/rad.
        end_j: (S, 3, n) linear Jacobians of the capsule ends, m/rad.
        braking: the braking bound (previous command and acceleration bounds).
    """
    jacobians = np.concatenate((start_j, end_j))
    velocities = jacobians @ braking.qd_previous
    speed = math.sqrt(float(np.max(np.einsum('sk,sk->s', velocities, velocities))))
    columns = np.sqrt(np.einsum('skj,skj->sj', jacobians, jacobians))
    step = float(np.max(columns @ braking.qdd_max)) * braking.dt
    obstacle = obstacle_velocities
    return speed + step + math.sqrt(float(np.max(np.einsum('ok,ok->o', obstacle, obstacle))))


def _sphere_rows(starts: np.ndarray, ends: np.ndarray, start_j: np.ndarray, end_j: np.ndarray,
                 margins: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                 velocities: np.ndarray, gain: float, activation: float, reach: float,
                 braking: Optional[Braking]) -> Rows:
    """Rows of Eqs. 3.11-3.12 for S segments (S, 3) against O spheres, (O S) rows.

    The compiled kernels give the clearances, the rows and n^T v; the bounds are those of
    :func:`avoidance_lower`, as for every other avoidance row.

    Args:
        starts: (S, 3) segment end points p1, m (all arrays C-contiguous).
        ends: (S, 3) segment end points p2, m.
        start_j: (S, 3, n) linear Jacobians of the p1, m/rad.
        end_j: (S, 3, n) linear Jacobians of the p2, m/rad.
        margins: (S,) link girth plus safety distance, m.
        centers: (O, 3) sphere centres, m.
        radii: (O,) sphere radii plus the obstacles' margins, m.
        velocities: (O, 3) sphere velocities, m/s.
        gain: kappa / dt, 1/s.
        activation: clearance, m, beyond which a row of the thesis is unbounded.
        reach: clearance, m, beyond which no row can be on (``activation`` without braking).
        braking: the braking bound, or None for the thesis's rows alone.
    """
    count = len(centers) * len(starts)
    n = start_j.shape[2]
    clearances = np.empty(count)
    # The kinematics' and the obstacle set's arrays are C-contiguous already.
    if _sphere_clearances(starts, ends, margins, centers, radii, float(reach), clearances):
        A = np.empty((count, n))
        normal_velocity = np.empty(count)
        _sphere_jacobians(starts, ends, start_j, end_j, margins, centers, radii, velocities,
                          float(reach), A, normal_velocity)
        lower = avoidance_lower(clearances, A, normal_velocity, float(gain), activation,
                                braking)
        return Rows(A, lower, np.full(count, np.inf), 'collision_avoidance')
    # No pair binds: the rows' directions do not matter, only their -inf bounds. Read-only
    # views repeating one value stand for the (O S, n) zeros and the +inf upper bounds, so far
    # obstacles cost one distance each and no memory.
    lower = clearances
    lower.fill(-np.inf)
    return Rows(_repeated(0.0, count, n), lower, _repeated(np.inf, count), 'collision_avoidance')


def _repeated(value: float, *shape: int) -> np.ndarray:
    """Return a read-only array of ``shape`` with every entry ``value``, not allocating it.

    A strided view on one element, kept per value and shape: being read-only, the same view
    serves every tick (``np.broadcast_to`` would build one at some 30 times the cost).
    """
    key = (value, shape)
    view = _REPEATED.get(key)
    if view is None:
        if len(_REPEATED) >= 64:
            _REPEATED.clear()
        view = _REPEATED[key] = np.ndarray(shape, dtype=float, buffer=_ONE_VALUE[value],
                                           strides=(0,) * len(shape))
    return view


_REPEATED: Dict[Tuple[float, Tuple[int, ...]], np.ndarray] = {}
# One float64 per value, as immutable bytes (so the views on them are read-only).
_ONE_VALUE = {0.0: np.zeros(1).tobytes(), np.inf: np.full(1, np.inf).tobytes()}


@compiled('MMVf')
def _arm_bound(starts: np.ndarray, ends: np.ndarray, margins: np.ndarray,
               activation: float) -> Tuple[np.ndarray, float]:
    """Broad phase of the arm: a centre (3,) m and a reach, m, beyond which nothing binds.

    Every segment lies in the sphere about the mean of the end points through the farthest of
    them, so an obstacle whose bounding sphere is farther than ``activation`` (the reach of the
    rows, m) beyond that sphere and the largest margin binds no segment.
    """
    count = starts.shape[0]
    middle = np.zeros(3)
    for s in range(count):
        for k in range(3):
            middle[k] += (starts[s, k] + ends[s, k]) / (2.0 * count)
    reach = 0.0
    widest = 0.0
    for s in range(count):
        widest = max(widest, margins[s])
        for point in (starts[s], ends[s]):
            dx = point[0] - middle[0]
            dy = point[1] - middle[1]
            dz = point[2] - middle[2]
            reach = max(reach, np.sqrt(dx * dx + dy * dy + dz * dz))
    return middle, reach + widest + activation


@compiled('VfVf')
def _beyond_arm(middle: np.ndarray, reach: float, center: np.ndarray, radius: float) -> bool:
    """Whether a sphere (centre (3,) m, radius m) is beyond ``reach`` of ``middle`` (3,) m.

    A box test first, so that huge coordinates cannot overflow.
    """
    bound = reach + radius
    dx = abs(center[0] - middle[0])
    dy = abs(center[1] - middle[1])
    dz = abs(center[2] - middle[2])
    return dx > bound or dy > bound or dz > bound or dx * dx + dy * dy + dz * dz > bound * bound


@compiled('MMiV')
def _closest(starts: np.ndarray, ends: np.ndarray, s: int,
             center: np.ndarray) -> Tuple[float, float, float, float, float]:
    """Closest point of segment s to ``center`` (Algorithm 2's t_line clamped to [0, 1]).

    Returns:
        ``(t, x, y, z, norm)``: t (0 on a zero-length segment), the offset from the centre to
        the closest point, m, and its norm, m.
    """
    d0 = ends[s, 0] - starts[s, 0]
    d1 = ends[s, 1] - starts[s, 1]
    d2 = ends[s, 2] - starts[s, 2]
    length2 = d0 * d0 + d1 * d1 + d2 * d2
    inverse = 1.0 / length2 if length2 > 1e-18 else 0.0
    start_dot = starts[s, 0] * d0 + starts[s, 1] * d1 + starts[s, 2] * d2
    t = ((center[0] * d0 + center[1] * d1 + center[2] * d2) - start_dot) * inverse
    t = min(max(t, 0.0), 1.0)
    x = starts[s, 0] + t * d0 - center[0]
    y = starts[s, 1] + t * d1 - center[1]
    z = starts[s, 2] + t * d2 - center[2]
    return t, x, y, z, np.sqrt(x * x + y * y + z * z)


@compiled('MMVMVfV')
def _sphere_clearances(starts: np.ndarray, ends: np.ndarray, margins: np.ndarray,
                       centers: np.ndarray, radii: np.ndarray, reach: float,
                       clearances: np.ndarray) -> int:
    """Fill the clearances ``clearances`` (O S,) m of :func:`_sphere_rows`; the number in reach.

    Row o S + s pairs segment s with sphere o: its clearance is x = |offset| - r - margin.
    Obstacles beyond :func:`_arm_bound` cost one distance and get x = inf.
    """
    count_s = starts.shape[0]
    middle, arm = _arm_bound(starts, ends, margins, reach)
    near = 0
    for o in range(centers.shape[0]):
        if _beyond_arm(middle, arm, centers[o], radii[o]):
            for s in range(count_s):
                clearances[o * count_s + s] = np.inf
            continue
        for s in range(count_s):
            x = _closest(starts, ends, s, centers[o])[4] - radii[o] - margins[s]
            clearances[o * count_s + s] = x
            if x <= reach:
                near += 1
    return near


@compiled('MMTTVMVMfMV')
def _sphere_jacobians(starts: np.ndarray, ends: np.ndarray, start_j: np.ndarray,
                      end_j: np.ndarray, margins: np.ndarray, centers: np.ndarray,
                      radii: np.ndarray, velocities: np.ndarray, reach: float,
                      A: np.ndarray, normal_velocity: np.ndarray) -> None:
    """Fill the rows ``A`` (O S, n) of :func:`_sphere_rows` and their n^T v (O S,) m/s.

    Row o S + s is n^T (J1 + t (J2 - J1)), n the unit offset from centre o to the closest
    point of segment s (+z at the centre). Obstacles beyond :func:`_arm_bound` get zero rows.
    """
    count_s = starts.shape[0]
    n = start_j.shape[2]
    middle, arm = _arm_bound(starts, ends, margins, reach)
    for o in range(centers.shape[0]):
        if _beyond_arm(middle, arm, centers[o], radii[o]):
            for row in range(o * count_s, (o + 1) * count_s):
                normal_velocity[row] = 0.0
                for j in range(n):
                    A[row, j] = 0.0
            continue
        for s in range(count_s):
            row = o * count_s + s
            t, x, y, z, norm = _closest(starts, ends, s, centers[o])
            if norm < 1e-12:
                # At a sphere's centre every direction is a shortest way out; +z is as good.
                x, y, z = 0.0, 0.0, 1e-12
                norm = 1e-12
            x /= norm
            y /= norm
            z /= norm
            for j in range(n):
                j0 = start_j[s, 0, j] + t * (end_j[s, 0, j] - start_j[s, 0, j])
                j1 = start_j[s, 1, j] + t * (end_j[s, 1, j] - start_j[s, 1, j])
                j2 = start_j[s, 2, j] + t * (end_j[s, 2, j] - start_j[s, 2, j])
                A[row, j] = x * j0 + y * j1 + z * j2
            normal_velocity[row] = (x * velocities[o, 0] + y * velocities[o, 1]
                                    + z * velocities[o, 2])
