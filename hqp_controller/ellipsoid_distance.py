"""Exact distance from a point to the surface of an ellipsoid obstacle (Eq. 4.6 with m = 1).

The closest surface point is found in the ellipsoid's own axes with Eberly's reduction ("Distance
from a point to an ellipse, an ellipsoid, or a hyperellipsoid", Geometric Tools 2013): the point
is reflected into the first octant, the axes are sorted in decreasing order and the closest point
is x_i = a_i^2 y_i / (t + a_i^2), where t is the unique root of a monotone convex function, found
here by a monotone Newton iteration. Zero coordinates (the medial planes, where the closest point
may jump) are handled case by case, so the result is defined for every point, inside or outside,
including the centre.
"""

from dataclasses import dataclass
import math
from typing import Tuple

from hqp_controller.jit import compiled
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.vector3 import as_point
import numpy as np

_NEWTON_ITERATIONS = 60
_SNAP = 1e-12


@dataclass(frozen=True)
class EllipsoidDistance:
    """Where a point is with respect to an ellipsoid's surface.

    Attributes:
        distance: signed distance to the surface, m: > 0 outside, 0 on it, < 0 inside.
        closest_point: (3,) closest point on the surface, m, base frame.
        normal: (3,) outward unit normal of the surface at ``closest_point``. It is the gradient
            of ``distance`` with respect to the point wherever that gradient exists.
    """

    distance: float
    closest_point: np.ndarray
    normal: np.ndarray


@compiled('ffffffff')
def _root(n0: float, n1: float, n2: float, c0: float, c1: float, c2: float, u: float,
          upper: float) -> float:
    """Root u > 0 of G(u) = sum_i (n_i / (u + c_i))^2 - 1, with c_i >= 0 and c_2 = 0 or n_2 = 0.

    u = s + 1 in Eberly's notation: working with u instead of s keeps full precision when the
    root is close to the pole s = -1 (points near the centre of a flat ellipsoid). G is
    decreasing and convex on u > 0, so Newton's method started left of the root (at ``u``,
    where G >= 0) increases monotonically to it; ``upper`` bounds it from the right. A term with
    n_i = 0 is absent (the 2-D case).
    """
    for _ in range(_NEWTON_ITERATIONS):
        q0 = n0 / (u + c0)
        q1 = n1 / (u + c1)
        q2 = n2 / (u + c2)
        value = q0 * q0 + q1 * q1 + q2 * q2 - 1.0
        slope = -2.0 * (q0 * q0 / (u + c0) + q1 * q1 / (u + c1) + q2 * q2 / (u + c2))
        u_next = min(u - value / slope, upper)
        if u_next <= u:
            break
        u = u_next
    return u


@compiled('ff')
def _offset(e: float, e_min: float) -> float:
    """Return r - 1 = (e / e_min)^2 - 1, computed without cancellation."""
    return (e - e_min) * (e + e_min) / (e_min * e_min)


@compiled('ffff')
def _closest_2d(e0: float, e1: float, y0: float, y1: float) -> Tuple[float, float]:
    """Closest point of the ellipse with semi-axes e0 >= e1 > 0 to (y0, y1) >= 0."""
    if y1 > 0.0:
        if y0 > 0.0:
            z0 = y0 / e0
            z1 = y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g == 0.0:
                return y0, y1
            r0 = (e0 / e1) ** 2
            c0 = _offset(e0, e1)
            upper = 1.0 if g < 0.0 else math.hypot(r0 * z0, z1)
            u = _root(r0 * z0, z1, 0.0, c0, 0.0, 1.0, z1, upper)
            return r0 * y0 / (u + c0), y1 / u
        return 0.0, e1
    denominator = e0 * e0 - e1 * e1
    numerator = e0 * y0
    if numerator < denominator:
        ratio = numerator / denominator
        return e0 * ratio, e1 * math.sqrt(max(0.0, 1.0 - ratio * ratio))
    return e0, 0.0


@compiled('ffffff')
def _closest_sorted(e0: float, e1: float, e2: float, y0: float, y1: float, y2: float
                    ) -> Tuple[float, float, float]:
    """Closest point of the axis-aligned ellipsoid, semi-axes e0 >= e1 >= e2, to y >= 0."""
    if y2 > 0.0:
        if y1 > 0.0:
            if y0 > 0.0:
                z0, z1, z2 = y0 / e0, y1 / e1, y2 / e2
                g = z0 * z0 + z1 * z1 + z2 * z2 - 1.0
                if g == 0.0:
                    return y0, y1, y2
                r0 = (e0 / e2) ** 2
                r1 = (e1 / e2) ** 2
                c0 = _offset(e0, e2)
                c1 = _offset(e1, e2)
                n0, n1 = r0 * z0, r1 * z1
                upper = 1.0 if g < 0.0 else math.sqrt(n0 * n0 + n1 * n1 + z2 * z2)
                u = _root(n0, n1, z2, c0, c1, 0.0, z2, upper)
                return r0 * y0 / (u + c0), r1 * y1 / (u + c1), y2 / u
            x1, x2 = _closest_2d(e1, e2, y1, y2)
            return 0.0, x1, x2
        if y0 > 0.0:
            x0, x2 = _closest_2d(e0, e2, y0, y2)
            return x0, 0.0, x2
        return 0.0, 0.0, e2
    denominator0 = e0 * e0 - e2 * e2
    denominator1 = e1 * e1 - e2 * e2
    numerator0 = e0 * y0
    numerator1 = e1 * y1
    if numerator0 < denominator0 and numerator1 < denominator1:
        ratio0 = numerator0 / denominator0
        ratio1 = numerator1 / denominator1
        discriminant = 1.0 - ratio0 * ratio0 - ratio1 * ratio1
        if discriminant > 0.0:
            return e0 * ratio0, e1 * ratio1, e2 * math.sqrt(discriminant)
    x0, x1 = _closest_2d(e0, e1, y0, y1)
    return x0, x1, 0.0


@compiled('VVMV')
def surface_kernel(point: np.ndarray, center: np.ndarray, rotation: np.ndarray,
                   axes: np.ndarray) -> Tuple[float, np.ndarray, np.ndarray]:
    """Compiled core of :func:`ellipsoid_distance` for any ellipsoid, spheres included.

    Args:
        point: (3,) query point, m, base frame.
        center: (3,) ellipsoid centre, m.
        rotation: (3, 3) its axes in the base frame.
        axes: (3,) its semi-axes, m, all > 0.

    Returns:
        The signed distance (m), the closest surface point (3,) m and the outward normal (3,).
    """
    local = np.zeros(3)
    for i in range(3):
        for j in range(3):
            local[i] += rotation[j, i] * (point[j] - center[j])
    # Axes in decreasing order, ties in index order (a stable sort of three).
    order = np.array([0, 1, 2])
    for i in range(1, 3):
        k = i
        while k > 0 and axes[order[k]] > axes[order[k - 1]]:
            order[k], order[k - 1] = order[k - 1], order[k]
            k -= 1
    # Coordinates this small are zero to round-off; the zero branches are the exact limit and
    # avoid a root bracket that collapses onto the pole s = -1.
    snap = _SNAP * axes[order[0]]
    y = np.zeros(3)
    for i in range(3):
        magnitude = abs(local[order[i]])
        y[i] = magnitude if magnitude >= snap else 0.0
    x0, x1, x2 = _closest_sorted(axes[order[0]], axes[order[1]], axes[order[2]],
                                 y[0], y[1], y[2])
    closest_local = np.zeros(3)
    closest_local[order[0]], closest_local[order[1]], closest_local[order[2]] = x0, x1, x2
    implicit = 0.0
    gradient_norm = 0.0
    magnitude = 0.0
    for i in range(3):
        if local[i] < 0.0:
            closest_local[i] = -closest_local[i]
        implicit += (local[i] / axes[i]) ** 2
        gradient_norm += (closest_local[i] / axes[i] ** 2) ** 2
        magnitude += (local[i] - closest_local[i]) ** 2
    gradient_norm = math.sqrt(gradient_norm)
    magnitude = math.sqrt(magnitude)
    closest = np.zeros(3)
    normal = np.zeros(3)
    for i in range(3):
        closest[i] = center[i]
        for j in range(3):
            closest[i] += rotation[i, j] * closest_local[j]
            normal[i] += rotation[i, j] * closest_local[j] / axes[j] ** 2 / gradient_norm
    return (-magnitude if implicit < 1.0 else magnitude), closest, normal


def _sphere_distance(point: np.ndarray, center: np.ndarray, radius: float) -> EllipsoidDistance:
    # On Python floats, operation by operation as on the arrays: a numpy call per operation
    # on a 3-vector costs more than its arithmetic.
    (p0, p1, p2), (c0, c1, c2) = point.tolist(), center.tolist()
    x, y, z = p0 - c0, p1 - c1, p2 - c2
    length = math.sqrt(x * x + y * y + z * z)
    # At the centre every surface point is closest: any fixed direction is a valid answer.
    x, y, z = (x / length, y / length, z / length) if length > 0.0 else (0.0, 0.0, 1.0)
    return EllipsoidDistance(length - radius,
                             np.array([c0 + radius * x, c1 + radius * y, c2 + radius * z]),
                             np.array([x, y, z]))


def sphere_normal(point: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Return the (3,) outward normal of ``_sphere_distance(point, center, r)``, bit for bit."""
    (p0, p1, p2), (c0, c1, c2) = point.tolist(), center.tolist()
    x, y, z = p0 - c0, p1 - c1, p2 - c2
    length = math.sqrt(x * x + y * y + z * z)
    return np.array([x / length, y / length, z / length] if length > 0.0 else [0.0, 0.0, 1.0])


def ellipsoid_distance(point: np.ndarray, ellipsoid: Ellipsoid) -> EllipsoidDistance:
    """Signed distance, closest surface point and outward normal of ``ellipsoid`` from ``point``.

    Implements the shortest distance to the surface of Eq. 4.6 (m = 1) used by all avoidance
    fields of §4.2. Spheres take a closed form; general ellipsoids the exact reduction described
    in the module docstring (accurate to round-off; compiled, about a microsecond).

    Args:
        point: (3,) query point, m, base frame.
        ellipsoid: the obstacle.

    Returns:
        The signed distance (m), the closest surface point (3,) m and the outward unit normal
        (3,) there.

    Raises:
        ValueError: if ``point`` is not a finite 3-vector.
    """
    p = as_point(point, 'point')
    axes = ellipsoid.semi_axes
    if axes[0] == axes[1] == axes[2]:
        return _sphere_distance(p, ellipsoid.center, float(axes[0]))
    distance, closest, normal = surface_kernel(p, ellipsoid.center, ellipsoid.rotation, axes)
    return EllipsoidDistance(distance, closest, normal)


def implicit_value(point: np.ndarray, ellipsoid: Ellipsoid) -> float:
    """f(p) = h(p)^(1/2m) of Eq. 4.6 with m = 1: 1 on the surface, < 1 inside, 0 at the centre.

    Args:
        point: (3,) query point, m.
        ellipsoid: the obstacle.

    Returns:
        The dimensionless value ||R^T (p - c) / a||.
    """
    local = ellipsoid.rotation.T @ (np.asarray(point, dtype=float) - ellipsoid.center)
    return float(np.linalg.norm(local / ellipsoid.semi_axes))


def implicit_gradient(point: np.ndarray, ellipsoid: Ellipsoid) -> np.ndarray:
    """Gradient n_h(p) of h(p) of Eq. 4.6 (m = 1) at ``point``: 2 R diag(a)^-2 R^T (p - c).

    Args:
        point: (3,) query point, m.
        ellipsoid: the obstacle.

    Returns:
        (3,) gradient, 1/m; zero at the centre.
    """
    local = ellipsoid.rotation.T @ (np.asarray(point, dtype=float) - ellipsoid.center)
    return ellipsoid.rotation @ (2.0 * local / ellipsoid.semi_axes ** 2)
