"""Rotations: the one quaternion to rotation matrix conversion of the package."""

from typing import Sequence

import numpy as np


def quaternion_matrix(quaternion: Sequence[float]) -> np.ndarray:
    """Return the (3, 3) rotation of a quaternion ordered x, y, z, w, normalised first.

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
    x, y, z, w = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
