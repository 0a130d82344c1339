"""Small, fast operations on 3-vectors for the per-tick field computations.

On a 3-vector, ``numpy.cross`` and ``numpy.linalg.norm`` cost more in axis handling and dispatch
than in arithmetic, and so does element indexing; unpacking ``tolist()`` into Python floats is the
cheapest route (figures: docs/measurements.md). The arguments must be numpy (3,) arrays. A field is
evaluated for every obstacle and control point at 100 Hz, so these plain versions keep a stream
update in the tens of microseconds.
"""

import math

from hqp_controller.validation import positive
import numpy as np


def as_point(value: object, what: str) -> np.ndarray:
    """Convert ``value`` to a float (3,) array.

    Args:
        value: anything array-like with three finite elements.
        what: name used in the error message.

    Returns:
        (3,) C-contiguous float array (a copy when a conversion was needed).

    Raises:
        ValueError: if ``value`` does not have exactly three finite elements (the one rule for
            3-vectors of the package: obstacles, targets, goals, messages).
    """
    # Contiguous: the compiled distance kernels take C-contiguous arrays only (a column of a
    # matrix is a strided view).
    array = np.ascontiguousarray(np.asarray(value, dtype=float).reshape(-1))
    if array.shape != (3,):
        raise ValueError(f'{what} must have 3 elements, got {value!r}')
    x, y, z = array.tolist()
    # x - x is 0 for every finite x and NaN for inf and NaN: one cheap test for all three.
    if (x - x) + (y - y) + (z - z) != 0.0:
        raise ValueError(f'{what} is not finite: {value!r}')
    return array


def norm(v: np.ndarray) -> float:
    """Return the Euclidean norm of the (3,) vector ``v``."""
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """Return the dot product of two (3,) vectors."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return a0 * b0 + a1 * b1 + a2 * b2


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the cross product a × b of two (3,) vectors as a (3,) array."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def saturate(velocity: np.ndarray, max_speed: float) -> np.ndarray:
    """Scale ``velocity`` down to norm ``max_speed`` if it is longer; keep its direction.

    Args:
        velocity: (3,) velocity, m/s.
        max_speed: bound on the norm, m/s, > 0 (``math.inf`` disables it).

    Returns:
        (3,) the saturated velocity, m/s.

    Raises:
        ValueError: if ``max_speed`` is not > 0.
    """
    positive(max_speed, 'max_speed', infinite=True)
    velocity = np.asarray(velocity, dtype=float)
    speed = norm(velocity)
    if speed > max_speed:
        return velocity * (max_speed / speed)
    return velocity
