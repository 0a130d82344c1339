"""Small, fast operations on 3-vectors for the per-tick field computations.

``numpy.cross`` and ``numpy.linalg.norm`` cost several microseconds each on a 3-vector (axis
handling and dispatch); a field is evaluated for every obstacle and control point at 100 Hz, so
these plain versions keep a stream update in the tens of microseconds.
"""

import math

import numpy as np


def as_point(value: object, what: str) -> np.ndarray:
    """Convert ``value`` to a float (3,) array.

    Args:
        value: anything array-like with three finite elements.
        what: name used in the error message.

    Returns:
        (3,) float array (a copy when a conversion was needed).

    Raises:
        ValueError: if ``value`` does not have exactly three finite elements.
    """
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise ValueError(f'{what} must be a finite 3-vector, got {value!r}')
    return array


def norm(v: np.ndarray) -> float:
    """Return the Euclidean norm of the (3,) vector ``v``."""
    return math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """Return the dot product of two (3,) vectors."""
    return float(a[0]) * float(b[0]) + float(a[1]) * float(b[1]) + float(a[2]) * float(b[2])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the cross product a × b of two (3,) vectors as a (3,) array."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
