"""Signed distance from a link segment to an ellipsoid surface (Eq. 4.6 with m = 1).

The avoidance tasks need the distance d to the obstacle surface and its gradient, the outward
surface normal n at the closest surface point: d' = n^T (p' - v_obstacle). For spheres this is
the thesis's centre distance minus the radius (Eq. 3.10, Algorithm 2); for ellipsoids the true
Euclidean distance is used (point distances from :mod:`hqp_controller.ellipsoid_distance`),
which Eq. 3.10's bounding sphere would overestimate by up to the difference of the semi-axes.
"""

from dataclasses import dataclass

from hqp_controller.ellipsoid_distance import ellipsoid_distance, sphere_normal, surface_kernel
from hqp_controller.jit import compiled
from hqp_controller.obstacles import Ellipsoid
import numpy as np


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


def segment_distance(p1: np.ndarray, p2: np.ndarray, ellipsoid: Ellipsoid) -> SegmentDistance:
    """Signed distance from the segment p1-p2 (each (3,) m) to the surface of ``ellipsoid``.

    For a sphere, the closest point is the one nearest the centre (Algorithm 2, t_line clamped to
    [0, 1]). For an ellipsoid, the signed distance of a convex set is a convex function of t, so
    its minimum over [0, 1] is found by regula falsi on the slope n(t)^T (p2 - p1).
    """
    d12 = np.ascontiguousarray(p2 - p1, dtype=float)
    t = _closest_parameter(np.ascontiguousarray(p1, dtype=float), d12, ellipsoid)
    case = 'before' if t <= 0.0 else ('after' if t >= 1.0 else 'inside')
    point = p1 + t * d12
    result = ellipsoid_distance(point, ellipsoid)
    return SegmentDistance(result.distance, t, case, point, result.normal, result.closest_point)


def segment_normal(p1: np.ndarray, p2: np.ndarray, ellipsoid: Ellipsoid) -> np.ndarray:
    """Return the (3,) outward normal of ``segment_distance(p1, p2, ellipsoid)``, bit for bit.

    The same operations on the same arrays, without the result objects (``SegmentDistance``,
    ``EllipsoidDistance``) and the point's validation: for a bisection's inner steps
    (``collision_avoidance.swept_segment_distance``), whose end points are finite whenever
    those of its first, validated, call are. ``p1`` and ``p2`` must be C-contiguous float
    (3,) arrays.
    """
    d12 = p2 - p1
    point = p1 + _closest_parameter(p1, d12, ellipsoid) * d12
    axes = ellipsoid.semi_axes
    if axes[0] == axes[1] == axes[2]:
        return sphere_normal(point, ellipsoid.center)
    return surface_kernel(point, ellipsoid.center, ellipsoid.rotation, axes)[2]


def _closest_parameter(p1: np.ndarray, d12: np.ndarray, ellipsoid: Ellipsoid) -> float:
    """Return the t in [0, 1] of the segment p1 + t d12's closest point to ``ellipsoid``.

    For a sphere the clamped projection of the centre (Algorithm 2); for an ellipsoid
    :func:`_minimise_along`. ``p1`` and ``d12``: C-contiguous float (3,) arrays, m.
    """
    length2 = float(d12 @ d12)
    if ellipsoid.is_sphere or length2 <= 1e-18:
        t = 0.0 if length2 <= 1e-18 else float(d12 @ (ellipsoid.center - p1)) / length2
        return min(max(t, 0.0), 1.0)
    return _minimise_along(p1, d12, ellipsoid.center, ellipsoid.rotation, ellipsoid.semi_axes)


@compiled('VVVMV')
def _minimise_along(p1: np.ndarray, d12: np.ndarray, center: np.ndarray, rotation: np.ndarray,
                    axes: np.ndarray) -> float:
    """Return the t in [0, 1] minimising the signed distance of p1 + t d12 to the ellipsoid."""
    point = np.empty(3)

    def slope(t: float) -> float:
        for i in range(3):
            point[i] = p1[i] + t * d12[i]
        normal = surface_kernel(point, center, rotation, axes)[2]
        return normal[0] * d12[0] + normal[1] * d12[1] + normal[2] * d12[2]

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
