"""Signed distances from points and segments to ellipsoid surfaces (Eq. 4.6 with m = 1).

The avoidance tasks need the distance d to the obstacle surface and its gradient, the outward
surface normal n at the closest surface point: d' = n^T (p' - v_obstacle). For spheres this is
the thesis's centre distance minus the radius (Eq. 3.10); for ellipsoids the true Euclidean
distance is computed, which Eq. 3.10's bounding sphere would overestimate by up to the
difference of the semi-axes.
"""

from dataclasses import dataclass
import math

from hqp_controller.obstacles import Ellipsoid
import numpy as np

_FALLBACK_NORMAL = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SurfaceDistance:
    """Signed distance of a point to an ellipsoid surface.

    Attributes:
        distance: signed distance, m (negative inside the ellipsoid).
        normal: (3,) outward unit normal at ``surface``: the gradient of ``distance``.
        surface: (3,) closest point of the surface in base_link, m.
    """

    distance: float
    normal: np.ndarray
    surface: np.ndarray


@dataclass(frozen=True)
class SegmentDistance:
    """Signed distance of a segment p1-p2 to an ellipsoid surface.

    Attributes:
        distance: signed distance, m (negative when the segment enters the ellipsoid).
        t: where along the segment the closest point is, in [0, 1].
        case: Algorithm 2's case: ``'inside'`` (0 < t < 1), ``'before'`` (t = 0), ``'after'``.
        point: (3,) closest point of the segment, m.
        normal: (3,) outward unit surface normal: the gradient of ``distance`` at ``point``.
        surface: (3,) closest point of the surface, m.
    """

    distance: float
    t: float
    case: str
    point: np.ndarray
    normal: np.ndarray
    surface: np.ndarray


def _lagrange_root(y: tuple, a: tuple, inside: bool) -> float:
    """Root s of F(s) = sum (a_i y_i / (s + a_i^2))^2 - 1 on the branch s > -min(a)^2.

    The closest surface point is x_i = a_i^2 y_i / (s + a_i^2). F decreases on that branch, so a
    safeguarded Newton iteration inside a bracket converges in a handful of steps.
    """
    squares = [ai * ai for ai in a]
    if inside:
        k = min(range(3), key=lambda i: a[i])
        low = -squares[k] + a[k] * abs(y[k])
        high = 0.0
    else:
        low = 0.0
        high = max(a) * math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    s = 0.5 * (low + high)
    for _ in range(60):
        value, slope = -1.0, 0.0
        for ai, yi, a2 in zip(a, y, squares):
            ratio = ai * yi / (s + a2)
            value += ratio * ratio
            slope -= 2.0 * ratio * ratio / (s + a2)
        if value > 0.0:
            low = s
        else:
            high = s
        step = s - value / slope if slope < 0.0 else 0.5 * (low + high)
        if not low < step < high:
            step = 0.5 * (low + high)
        if abs(step - s) <= 1e-14 * max(1.0, abs(s)):
            return step
        s = step
    return s


def point_distance(point: np.ndarray, ellipsoid: Ellipsoid) -> SurfaceDistance:
    """Signed distance from ``point`` (3,) m to the surface of ``ellipsoid``.

    Exact for spheres and for ellipsoids outside; inside an ellipsoid, exact unless the point
    lies on the plane of its shortest axis, where an estimate (scaled level-set distance, normal
    along the shortest axis) keeps the result finite and pointing the quickest way out.
    """
    point = np.asarray(point, dtype=float)
    local = ellipsoid.rotation.T @ (point - ellipsoid.center)
    a = ellipsoid.semi_axes
    norm = float(math.sqrt(local @ local))
    if ellipsoid.is_sphere:
        radius = float(a[0])
        direction = local / norm if norm > 1e-12 else _FALLBACK_NORMAL
        normal = ellipsoid.rotation @ direction
        return SurfaceDistance(norm - radius, normal, ellipsoid.center + radius * normal)
    level = float(np.sum((local / a) ** 2))
    inside = level < 1.0
    k = int(np.argmin(a))
    if inside and abs(local[k]) < 1e-9 * a[k]:
        direction = np.zeros(3)
        direction[k] = 1.0 if local[k] >= 0.0 else -1.0
        normal = ellipsoid.rotation @ direction
        distance = (math.sqrt(level) - 1.0) * float(a[k])
        return SurfaceDistance(distance, normal, point - distance * normal)
    if abs(level - 1.0) < 1e-15:
        surface_local = local
    else:
        s = _lagrange_root(tuple(local), tuple(a), inside)
        surface_local = a * a * local / (s + a * a)
    gradient = surface_local / (a * a)
    normal = ellipsoid.rotation @ (gradient / np.linalg.norm(gradient))
    gap = float(np.linalg.norm(local - surface_local))
    distance = -gap if inside else gap
    return SurfaceDistance(distance, normal, ellipsoid.center + ellipsoid.rotation @ surface_local)


def segment_distance(p1: np.ndarray, p2: np.ndarray, ellipsoid: Ellipsoid) -> SegmentDistance:
    """Signed distance from the segment p1-p2 (each (3,) m) to the surface of ``ellipsoid``.

    For a sphere, the closest point is the one nearest the centre (Algorithm 2, t_line clamped to
    [0, 1]). For an ellipsoid, the signed distance of a convex set is a convex function of t, so
    its minimum over [0, 1] is found by regula falsi on the slope n(t)^T (p2 - p1).
    """
    d12 = p2 - p1
    length2 = float(d12 @ d12)
    if ellipsoid.is_sphere or length2 <= 1e-18:
        t = 0.0 if length2 <= 1e-18 else float(d12 @ (ellipsoid.center - p1)) / length2
        t = min(max(t, 0.0), 1.0)
    else:
        t = _minimise_along(p1, d12, ellipsoid)
    case = 'before' if t <= 0.0 else ('after' if t >= 1.0 else 'inside')
    point = p1 + t * d12
    result = point_distance(point, ellipsoid)
    return SegmentDistance(result.distance, t, case, point, result.normal, result.surface)


def _minimise_along(p1: np.ndarray, d12: np.ndarray, ellipsoid: Ellipsoid) -> float:
    """Return the t in [0, 1] minimising the signed distance of p1 + t d12 to ``ellipsoid``."""
    def slope(t: float) -> float:
        return float(point_distance(p1 + t * d12, ellipsoid).normal @ d12)

    low, high = 0.0, 1.0
    slope_low, slope_high = slope(low), slope(high)
    if slope_low >= 0.0:
        return 0.0
    if slope_high <= 0.0:
        return 1.0
    t = 0.5
    side = 0
    for _ in range(40):
        t = (low * slope_high - high * slope_low) / (slope_high - slope_low)
        value = slope(t)
        if abs(value) < 1e-10 or high - low < 1e-10:
            return t
        # Illinois variant: halve the stale end's slope so the bracket shrinks from both sides.
        if value < 0.0:
            low, slope_low = t, value
            if side == -1:
                slope_high *= 0.5
            side = -1
        else:
            high, slope_high = t, value
            if side == 1:
                slope_low *= 0.5
            side = 1
    return t
