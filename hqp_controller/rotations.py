"""Unit quaternions (x, y, z, w, the ROS order) and rotation matrices: products, log and exp maps.

Shared by the orientation tasks of the stack (``hqp_controller.tasks.orientation``) and the
quaternion DMP (``dmp_generator.quaternion_dmp``). The log map of a unit quaternion q = (v, w) is
log q = atan2(|v|, w) v / |v| (half the rotation vector); exp is its inverse, so that
2 log(q1 * conj(q2)) is the rotation vector taking q2 to q1 (Ude et al. 2014, Eq. 16-19).
"""

import math
from typing import Sequence

import numpy as np


def as_quaternion(value: Sequence[float], what: str = 'quaternion') -> np.ndarray:
    """Return ``value`` as a normalised (4,) quaternion x, y, z, w.

    Raises:
        ValueError: not 4 finite numbers, or of norm below 1e-9.
    """
    q = np.asarray(value, dtype=float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f'{what} must be 4 finite numbers x, y, z, w, got {value!r}')
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ValueError(f'{what} must not be zero, got {value!r}')
    return q / norm


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the Hamilton product a * b of two (4,) quaternions x, y, z, w."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def conjugate(q: np.ndarray) -> np.ndarray:
    """Return the (4,) conjugate of q: the inverse of a unit quaternion."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


def log(q: np.ndarray) -> np.ndarray:
    """Return log q (3,) of a unit quaternion: half its rotation vector, rad.

    Taken on the hemisphere w >= 0, so that q and -q (the same rotation) give the same value,
    of norm at most pi / 2: the shortest rotation.
    """
    if q[3] < 0.0:
        q = -q
    v = q[:3]
    norm = math.sqrt(float(v @ v))
    if norm < 1e-12:
        return v.copy()
    return math.atan2(norm, float(q[3])) / norm * v


def exp(r: np.ndarray) -> np.ndarray:
    """Return exp r (4,), the unit quaternion of the rotation vector 2 r (r (3,) rad)."""
    angle = math.sqrt(float(r @ r))
    if angle < 1e-12:
        q = np.array([r[0], r[1], r[2], 1.0])
        return q / np.linalg.norm(q)
    s = math.sin(angle) / angle
    return np.array([s * r[0], s * r[1], s * r[2], math.cos(angle)])


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Return the (3, 3) rotation matrix of a unit quaternion x, y, z, w."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_matrix(quaternion: Sequence[float]) -> np.ndarray:
    """Return the (3, 3) rotation of any quaternion x, y, z, w (a ROS pose's), normalised first.

    A zero quaternion (an unset ``Pose.orientation``, as RViz users often leave it) is read as
    the identity, which is what RViz does too.

    Raises:
        ValueError: on a quaternion that is not finite.
    """
    q = np.asarray(quaternion, dtype=float).reshape(4)
    norm = np.linalg.norm(q)
    if not np.isfinite(norm):
        raise ValueError(f'quaternion is not finite: {q}')
    if norm < 1e-9:
        return np.eye(3)
    return to_matrix(q / norm)


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Return the unit quaternion x, y, z, w (w >= 0) of a (3, 3) rotation matrix (Shepperd)."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s, 0.25 * s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s,
                      (m[2, 1] - m[1, 2]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s,
                      (m[0, 2] - m[2, 0]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s,
                      (m[1, 0] - m[0, 1]) / s])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Return the rotation vector (3,) rad of R_target R_current^T, in the base frame.

    Its log map, from the quaternions so that it stays accurate up to and at pi (where the
    matrix formula divides by sin(angle) ~ 0). For a rotation by exactly pi the axis sign is
    the one of the quaternion's hemisphere: either is a shortest rotation.

    Args:
        target: (3, 3) R_target.
        current: (3, 3) R_current.
    """
    return 2.0 * log(from_matrix(target @ current.T))


def continuous(quaternions: np.ndarray) -> np.ndarray:
    """Return (P, 4) unit quaternions, each sign chosen next to the previous one (q ~ -q)."""
    q = np.asarray(quaternions, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    signs = np.ones(len(q))
    for k in range(1, len(q)):
        signs[k] = signs[k - 1] * (1.0 if q[k] @ q[k - 1] >= 0.0 else -1.0)
    return q * signs[:, None]


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Return the rotation angle (rad, in [0, pi]) between two unit quaternions, q ~ -q."""
    dot = min(1.0, abs(float(a @ b)))
    return 2.0 * math.acos(dot)
