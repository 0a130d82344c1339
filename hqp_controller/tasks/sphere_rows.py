"""The compiled sphere kernels of ``collision_avoidance``: S segments against O (swept) spheres.

Each pair's clearance is taken to the sphere's swept volume over the prediction horizon H: the
capsule {c + tau v : tau in [0, H]} of radius r (``hqp_controller.tasks.braking.prediction_gain``
says what the rows do with it). For a static sphere
(v = 0) or H = 0 it is the thesis's sphere (Eqs. 3.10-3.12, Algorithm 2).
"""

from typing import Dict, Optional, Tuple

from hqp_controller.jit import compiled
from hqp_controller.tasks.base import Rows
from hqp_controller.tasks.braking import avoidance_lower, Braking, prediction_gain
import numpy as np

#: Bisection steps of the swept closest point: the time tau* is found to H / 2^20, so the
#: clearance to within |v| H / 2^21 (0.3 um at 0.5 m/s and 1 s).
SPHERE_BISECTIONS = 20


def sphere_rows(starts: np.ndarray, ends: np.ndarray, start_j: np.ndarray, end_j: np.ndarray,
                margins: np.ndarray, spheres: Tuple[np.ndarray, np.ndarray, np.ndarray],
                gain: float, activation: float, reach: float, braking: Optional[Braking],
                horizon: float = 0.0) -> Rows:
    """Rows of Eqs. 3.11-3.12 for S segments (S, 3) against O spheres, (O S) rows.

    The compiled kernels give the clearances (to the swept spheres), the rows, n^T v and the
    times tau* of the closest approach; the bounds are those of :func:`avoidance_lower`, with
    the gains of ``prediction_gain``.

    Args:
        starts: (S, 3) segment end points p1, m (all arrays C-contiguous).
        ends: (S, 3) segment end points p2, m.
        start_j: (S, 3, n) linear Jacobians of the p1, m/rad.
        end_j: (S, 3, n) linear Jacobians of the p2, m/rad.
        margins: (S,) link girth plus safety distance, m.
        spheres: centres (O, 3) m, radii plus the obstacles' margins (O,) m, velocities (O, 3)
            m/s.
        gain: kappa / dt, 1/s.
        activation: clearance, m, beyond which a row of the thesis is unbounded.
        reach: clearance, m, beyond which no row can be on (``activation`` without braking).
        braking: the braking bound, or None for the thesis's rows alone.
        horizon: prediction horizon H, s (0: the spheres where they are).
    """
    centers, radii, velocities = spheres
    count = len(centers) * len(starts)
    n = start_j.shape[2]
    horizon = float(horizon)
    clearances = np.empty(count)
    times = np.empty(count)  # every entry written by _sphere_clearances
    if horizon > 0.0:
        # The swept capsule lies in the sphere about its middle through its ends.
        speeds = np.sqrt(np.einsum('ok,ok->o', velocities, velocities))
        bound_centers = np.ascontiguousarray(centers + (0.5 * horizon) * velocities)
        bound_radii = radii + (0.5 * horizon) * speeds
    else:
        # Without a horizon the swept spheres are the spheres (r + 0 |v| = r).
        bound_centers, bound_radii = centers, radii
    # Per pair the closest approach (t, offset (3,), |offset|), kept for the rows: each pair's
    # geometry is computed once a tick, not again for its Jacobian row.
    closest = np.empty((count, 5))
    if _sphere_closest(starts, ends, margins, centers, radii, velocities, bound_centers,
                       bound_radii, horizon, float(reach), clearances, times, closest):
        A = np.empty((count, n))
        normal_velocity = np.empty(count)
        _closest_rows(start_j, end_j, closest, velocities, A, normal_velocity)
        # Without a horizon every tau* is 0: no row is late, every gain is ``gain``.
        gains = (prediction_gain(clearances, times, gain, braking) if horizon > 0.0
                 else gain)
        lower = avoidance_lower(clearances, A, normal_velocity, gains, activation, braking)
        upper = times  # read above: its buffer serves for the +inf upper bounds
        upper.fill(np.inf)
        return Rows(A, lower, upper, 'collision_avoidance')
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


@compiled('VfVf', inline=True)
def _beyond_arm(middle: np.ndarray, reach: float, center: np.ndarray, radius: float) -> bool:
    """Whether a sphere (centre (3,) m, radius m) is beyond ``reach`` of ``middle`` (3,) m.

    A box test first, so that huge coordinates cannot overflow.
    """
    bound = reach + radius
    dx = abs(center[0] - middle[0])
    dy = abs(center[1] - middle[1])
    dz = abs(center[2] - middle[2])
    return dx > bound or dy > bound or dz > bound or dx * dx + dy * dy + dz * dz > bound * bound


@compiled('MMifff', inline=True)
def _closest(starts: np.ndarray, ends: np.ndarray, s: int, cx: float, cy: float,
             cz: float) -> Tuple[float, float, float, float, float]:
    """Closest point of segment s to the point (cx, cy, cz) m (Algorithm 2's clamped t_line).

    Returns:
        ``(t, x, y, z, norm)``: t (0 on a zero-length segment), the offset from the point to
        the closest point, m, and its norm, m.
    """
    d0 = ends[s, 0] - starts[s, 0]
    d1 = ends[s, 1] - starts[s, 1]
    d2 = ends[s, 2] - starts[s, 2]
    length2 = d0 * d0 + d1 * d1 + d2 * d2
    inverse = 1.0 / length2 if length2 > 1e-18 else 0.0
    start_dot = starts[s, 0] * d0 + starts[s, 1] * d1 + starts[s, 2] * d2
    t = ((cx * d0 + cy * d1 + cz * d2) - start_dot) * inverse
    t = min(max(t, 0.0), 1.0)
    x = starts[s, 0] + t * d0 - cx
    y = starts[s, 1] + t * d1 - cy
    z = starts[s, 2] + t * d2 - cz
    return t, x, y, z, np.sqrt(x * x + y * y + z * z)


@compiled('MMiVVf', inline=True)
def _swept_closest(starts: np.ndarray, ends: np.ndarray, s: int, center: np.ndarray,
                   velocity: np.ndarray, horizon: float
                   ) -> Tuple[float, float, float, float, float, float]:
    """Closest approach of segment s to the centre's path c + tau v, tau in [0, ``horizon``].

    The distance from a segment to a point moving on a line is convex in tau, with slope
    -(offset . v) / |offset|: it falls while the offset from the centre to the closest point
    has a component along v. So tau* is 0 for a receding (or static) centre, ``horizon`` for
    one still approaching then, else found by bisection on the slope's sign.

    Returns:
        ``(t, x, y, z, norm, tau)``: as :func:`_closest` for the centre at tau*, and tau*, s.
    """
    vx, vy, vz = velocity[0], velocity[1], velocity[2]
    t, x, y, z, norm = _closest(starts, ends, s, center[0], center[1], center[2])
    if horizon <= 0.0 or x * vx + y * vy + z * vz <= 0.0:
        return t, x, y, z, norm, 0.0
    cx, cy, cz = center[0] + horizon * vx, center[1] + horizon * vy, center[2] + horizon * vz
    t, x, y, z, norm = _closest(starts, ends, s, cx, cy, cz)
    if x * vx + y * vy + z * vz >= 0.0:
        return t, x, y, z, norm, horizon
    low, high = 0.0, horizon
    for _ in range(SPHERE_BISECTIONS):
        tau = 0.5 * (low + high)
        t, x, y, z, norm = _closest(starts, ends, s, center[0] + tau * vx,
                                    center[1] + tau * vy, center[2] + tau * vz)
        if x * vx + y * vy + z * vz > 0.0:
            low = tau
        else:
            high = tau
    tau = 0.5 * (low + high)
    t, x, y, z, norm = _closest(starts, ends, s, center[0] + tau * vx, center[1] + tau * vy,
                                center[2] + tau * vz)
    return t, x, y, z, norm, tau


@compiled('MMVMVMMVffVVM')
def _sphere_closest(starts: np.ndarray, ends: np.ndarray, margins: np.ndarray,
                    centers: np.ndarray, radii: np.ndarray, velocities: np.ndarray,
                    bound_centers: np.ndarray, bound_radii: np.ndarray, horizon: float,
                    reach: float, clearances: np.ndarray, times: np.ndarray,
                    closest: np.ndarray) -> int:
    """Fill the clearances (O S,) m and times tau* (O S,) s of :func:`sphere_rows`.

    Row o S + s pairs segment s with sphere o: its clearance is x = |offset| - r - margin at
    the closest approach over the horizon. Obstacles whose swept volume's bounding sphere
    (``bound_centers`` (O, 3) m, ``bound_radii`` (O,) m) is beyond :func:`_arm_bound` cost one
    distance and get x = inf. ``closest`` (O S, 5), unless it has no rows: per pair the
    segment's t, the offset (3,) m from the centre at tau* to the closest point and its norm, m
    (-1 for an obstacle beyond the arm), for :func:`_closest_rows`. Returns the number of pairs
    within ``reach``.
    """
    count_s = starts.shape[0]
    keep = closest.shape[0] > 0
    middle, arm = _arm_bound(starts, ends, margins, reach)
    near = 0
    for o in range(centers.shape[0]):
        if _beyond_arm(middle, arm, bound_centers[o], bound_radii[o]):
            for s in range(count_s):
                clearances[o * count_s + s] = np.inf
                times[o * count_s + s] = 0.0
                if keep:
                    closest[o * count_s + s, 4] = -1.0
            continue
        for s in range(count_s):
            result = _swept_closest(starts, ends, s, centers[o], velocities[o], horizon)
            row = o * count_s + s
            x = result[4] - radii[o] - margins[s]
            clearances[row] = x
            times[row] = result[5]
            if keep:
                for k in range(5):
                    closest[row, k] = result[k]
            if x <= reach:
                near += 1
    return near


@compiled('MMVMVMMVffVV')
def _sphere_clearances(starts: np.ndarray, ends: np.ndarray, margins: np.ndarray,
                       centers: np.ndarray, radii: np.ndarray, velocities: np.ndarray,
                       bound_centers: np.ndarray, bound_radii: np.ndarray, horizon: float,
                       reach: float, clearances: np.ndarray, times: np.ndarray) -> int:
    """:func:`_sphere_closest` without keeping the closest points (free space's clearances)."""
    return _sphere_closest(starts, ends, margins, centers, radii, velocities, bound_centers,
                           bound_radii, horizon, reach, clearances, times, np.empty((0, 5)))


@compiled('TTMMMV')
def _closest_rows(start_j: np.ndarray, end_j: np.ndarray, closest: np.ndarray,
                  velocities: np.ndarray, A: np.ndarray, normal_velocity: np.ndarray) -> None:
    """Fill the rows ``A`` (O S, n) of :func:`sphere_rows` and their n^T v (O S,) m/s.

    Row o S + s is n^T (J1 + t (J2 - J1)) (Eq. 3.11's J_cl on the segment), n the unit offset
    ``closest`` (O S, 5) holds from centre o (at its closest approach) to the closest point of
    segment s (+z at the centre), J1, J2 = ``start_j``, ``end_j`` (S, 3, n) m/rad. Obstacles
    beyond the arm (norm -1 in ``closest``) get zero rows.
    """
    count_s = start_j.shape[0]
    n = start_j.shape[2]
    for row in range(closest.shape[0]):
        o, s = row // count_s, row % count_s
        norm = closest[row, 4]
        if norm < 0.0:
            normal_velocity[row] = 0.0
            for j in range(n):
                A[row, j] = 0.0
            continue
        t, x, y, z = closest[row, 0], closest[row, 1], closest[row, 2], closest[row, 3]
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
