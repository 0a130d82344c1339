"""The distance kernels of ``hqp_controller.environment``'s convex shapes (numba-compiled).

A shape enters as its kind code (``CYLINDER``, ``BOX``, ``HALF_SPACE``) and its parameters, a
(6,) row (``Environment.kernel_arrays``). Every shape is convex, so the signed distance of a
point of a segment p1 + t (p2 - p1) is a convex function of t and its minimum over [0, 1] is
found by golden-section search; its gradient at the minimiser is the normal of the avoidance
row (Eqs. 3.11-3.13 with a static obstacle).
"""

import math
from typing import Tuple

from hqp_controller.jit import compiled, FLOAT, INDICES, INT, MATRIX, VECTOR
import numpy as np

#: Kind codes of the shapes.
CYLINDER, BOX, HALF_SPACE = 0, 1, 2
# Golden-section iterations: the bracket shrinks by 0.618 each, 45 leave < 1e-9 of [0, 1].
_GOLDEN_ITERATIONS = 45
_INVERSE_PHI = (math.sqrt(5.0) - 1.0) / 2.0


@compiled(VECTOR, VECTOR, INT, inline=True)
def point_distance(point: np.ndarray, params: np.ndarray,
                   kind: int) -> Tuple[float, float, float, float]:
    """Signed distance (m) of ``point`` (3,) to a shape and its gradient (the outward normal)."""
    if kind == HALF_SPACE:
        return (point[0] * params[0] + point[1] * params[1] + point[2] * params[2] - params[3],
                params[0], params[1], params[2])
    if kind == CYLINDER:
        dx, dy = point[0] - params[0], point[1] - params[1]
        rho = math.sqrt(dx * dx + dy * dy)
        radial = rho - params[2]
        below, above = params[3] - point[2], point[2] - params[4]
        axial = max(below, above)
        sign = -1.0 if below > above else 1.0
        if rho > 1e-12:
            ux, uy = dx / rho, dy / rho
        else:
            ux, uy = 1.0, 0.0
        if radial > 0.0 and axial > 0.0:
            distance = math.sqrt(radial * radial + axial * axial)
            return distance, ux * radial / distance, uy * radial / distance, \
                sign * axial / distance
        if radial > axial:
            return radial, ux, uy, 0.0
        return axial, 0.0, 0.0, sign
    q = np.empty(3)
    for i in range(3):
        q[i] = abs(point[i] - params[i]) - params[3 + i]
    outside = 0.0
    for i in range(3):
        if q[i] > 0.0:
            outside += q[i] * q[i]
    if outside > 0.0:
        distance = math.sqrt(outside)
        normal = np.zeros(3)
        for i in range(3):
            if q[i] > 0.0:
                normal[i] = math.copysign(q[i] / distance, point[i] - params[i])
        return distance, normal[0], normal[1], normal[2]
    axis = 0
    for i in range(1, 3):
        if q[i] > q[axis]:
            axis = i
    normal = np.zeros(3)
    normal[axis] = math.copysign(1.0, point[axis] - params[axis])
    return q[axis], normal[0], normal[1], normal[2]


@compiled(VECTOR, VECTOR, VECTOR, INT, VECTOR)
def closest_along(p1: np.ndarray, p2: np.ndarray, shape: np.ndarray, kind: int,
                  point: np.ndarray) -> float:
    """Return the t in [0, 1] minimising the signed distance of p1 + t (p2 - p1).

    ``point`` (3,) is scratch space.

    The distance is convex in t: linear for a half-space (an end is closest), else found by
    golden-section search, the ends compared too (the search never evaluates them exactly).
    """
    if kind == HALF_SPACE:
        first = p1[0] * shape[0] + p1[1] * shape[1] + p1[2] * shape[2]
        last = p2[0] * shape[0] + p2[1] * shape[1] + p2[2] * shape[2]
        return 0.0 if first <= last else 1.0
    low, high = 0.0, 1.0
    a = high - _INVERSE_PHI * (high - low)
    b = low + _INVERSE_PHI * (high - low)
    for i in range(3):
        point[i] = p1[i] + a * (p2[i] - p1[i])
    fa = point_distance(point, shape, kind)[0]
    for i in range(3):
        point[i] = p1[i] + b * (p2[i] - p1[i])
    fb = point_distance(point, shape, kind)[0]
    for _ in range(_GOLDEN_ITERATIONS):
        if fa <= fb:
            high, b, fb = b, a, fa
            a = high - _INVERSE_PHI * (high - low)
            for i in range(3):
                point[i] = p1[i] + a * (p2[i] - p1[i])
            fa = point_distance(point, shape, kind)[0]
        else:
            low, a, fa = a, b, fb
            b = low + _INVERSE_PHI * (high - low)
            for i in range(3):
                point[i] = p1[i] + b * (p2[i] - p1[i])
            fb = point_distance(point, shape, kind)[0]
    best = 0.5 * (low + high)
    for i in range(3):
        point[i] = p1[i] + best * (p2[i] - p1[i])
    value = point_distance(point, shape, kind)[0]
    for end in (0.0, 1.0):
        for i in range(3):
            point[i] = p1[i] + end * (p2[i] - p1[i])
        candidate = point_distance(point, shape, kind)[0]
        if candidate < value:
            best, value = end, candidate
    return best


@compiled(MATRIX, MATRIX, INT, INT, VECTOR, FLOAT, MATRIX, INT, VECTOR, inline=True)
def closest_row(starts: np.ndarray, ends: np.ndarray, s: int, kind: int, shape: np.ndarray,
                cutoff: float, out: np.ndarray, row: int, point: np.ndarray) -> None:
    """Fill ``out[row]`` with the row of ``closest_rows`` of segment ``s`` and one shape.

    ``point`` (3,) is scratch space.
    """
    length = 0.0
    for i in range(3):
        point[i] = 0.5 * (starts[s, i] + ends[s, i])
        length += (ends[s, i] - starts[s, i]) ** 2
    bound = point_distance(point, shape, kind)[0] - 0.5 * math.sqrt(length)
    if bound > cutoff:
        out[row, 0], out[row, 1] = 0.5, bound
        out[row, 2], out[row, 3], out[row, 4] = 0.0, 0.0, 1.0
        return
    t = closest_along(starts[s], ends[s], shape, kind, point)
    for i in range(3):
        point[i] = starts[s, i] + t * (ends[s, i] - starts[s, i])
    distance, nx, ny, nz = point_distance(point, shape, kind)
    out[row, 0], out[row, 1], out[row, 2], out[row, 3], out[row, 4] = t, distance, nx, ny, nz


@compiled(MATRIX, MATRIX, INDICES, MATRIX, VECTOR)
def closest_rows(starts: np.ndarray, ends: np.ndarray, kinds: np.ndarray,
                 params: np.ndarray, cutoffs: np.ndarray) -> np.ndarray:
    """Rows [t, distance, nx, ny, nz] (K S, 5) of each segment's closest point to each shape.

    A segment whose midpoint is farther from the shape than ``cutoff`` plus half its length
    (the signed distance is 1-Lipschitz) is not searched: its row holds t = 0.5 and that lower
    bound of the distance, above its cutoff.
    """
    count = starts.shape[0]
    out = np.empty((kinds.shape[0] * count, 5))
    point = np.empty(3)
    for k in range(kinds.shape[0]):
        kind, shape = kinds[k], params[k]
        for s in range(count):
            closest_row(starts, ends, s, kind, shape, cutoffs[s], out, k * count + s, point)
    return out
