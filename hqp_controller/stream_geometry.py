"""The stream frame and the free vortex of thesis §4.3 (Eqs. 4.20-4.24), point by point.

The geometry :class:`hqp_controller.stream.AdaptiveStream` is built on: the plane through the
controlled point, the stream centre and the goal, its frame, the vortex velocity in it and the
angle that releases the stream.
"""

import math
from typing import Optional

from hqp_controller.vector3 import as_point, cross, dot, norm
import numpy as np

#: Lengths (m) at or below which a vector counts as zero.
TINY = 1e-12


def _unit(vector: np.ndarray) -> Optional[np.ndarray]:
    length = norm(vector)
    return vector / length if length > TINY else None


def _points(p_e: np.ndarray, p_ob: np.ndarray, p_g: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the (3,) controlled point, stream centre and goal as float arrays, m."""
    as_array = np.asarray
    return as_array(p_e, dtype=float), as_array(p_ob, dtype=float), as_array(p_g, dtype=float)


def any_perpendicular(x: np.ndarray) -> np.ndarray:
    """Return a unit vector orthogonal to unit ``x``, from the world axis least aligned with it.

    Args:
        x: (3,) unit vector.

    Returns:
        (3,) unit vector orthogonal to ``x``.
    """
    x = np.asarray(x, dtype=float)
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(x)))] = 1.0
    z = axis - dot(axis, x) * x
    return z / norm(z)


def frame_from_normal(p_e: np.ndarray, p_ob: np.ndarray, normal: np.ndarray,
                      fallback_x: Optional[np.ndarray] = None) -> np.ndarray:
    """Stream frame R_0^str = [x_str y_str z_str] (Eq. 4.22) for a given plane normal.

    x_str = (p_ob - p_e) / ||p_ob - p_e||; z_str is ``normal`` made orthogonal to x_str (so the
    plane always contains p_ob - p_e); y_str = z_str × x_str (Eq. 4.21).

    Args:
        p_e: (3,) controlled point, m.
        p_ob: (3,) stream centre (obstacle centre or surface point), m.
        normal: (3,) desired plane normal (need not be unit or orthogonal to x_str).
        fallback_x: (3,) unit x_str used when p_e == p_ob; the world x axis if None.

    Returns:
        (3, 3) rotation matrix whose columns are x_str, y_str, z_str.
    """
    p_e = np.asarray(p_e, dtype=float)
    p_ob = np.asarray(p_ob, dtype=float)
    normal = np.asarray(normal, dtype=float)
    x = _unit(p_ob - p_e)
    if x is None:
        x = _unit(np.asarray(fallback_x, dtype=float)) if fallback_x is not None else None
        x = np.array([1.0, 0.0, 0.0]) if x is None else x
    z = _unit(normal - dot(normal, x) * x)
    if z is None:
        z = any_perpendicular(x)
    frame = np.empty((3, 3))
    frame[:, 0] = x
    frame[:, 1] = cross(z, x)
    frame[:, 2] = z
    return frame


def plane_normal(p_e: np.ndarray, p_ob: np.ndarray, p_g: np.ndarray,
                 singular_sine: float = 1e-3) -> Optional[np.ndarray]:
    """z_str = x_str × p_og / ||x_str × p_og|| of Eq. 4.21, or None near the singularity.

    Args:
        p_e: (3,) controlled point, m.
        p_ob: (3,) stream centre, m.
        p_g: (3,) goal, m.
        singular_sine: the points count as aligned when the sine of the angle between
            p_ob - p_e and p_g - p_ob is below this.

    Returns:
        (3,) unit normal of the plane through the three points, or None when they are aligned
        (or coincide) and the plane is not defined.
    """
    p_e, p_ob, p_g = _points(p_e, p_ob, p_g)
    x = _unit(p_ob - p_e)
    p_og = p_g - p_ob
    og_norm = norm(p_og)
    if x is None or og_norm <= TINY:
        return None
    z = cross(x, p_og)
    z_norm = norm(z)
    if z_norm < singular_sine * og_norm:
        return None
    return z / z_norm


def alignment_sine(p_e: np.ndarray, p_ob: np.ndarray, p_g: np.ndarray) -> float:
    """Return sin of the angle between p_ob - p_e and p_g - p_ob: 0 when the points are aligned.

    Args:
        p_e: (3,) controlled point, m.
        p_ob: (3,) stream centre, m.
        p_g: (3,) goal, m.

    Returns:
        The sine in [0, 1]; 0 when two of the points coincide.
    """
    p_e, p_ob, p_g = _points(p_e, p_ob, p_g)
    x = _unit(p_ob - p_e)
    g = _unit(p_g - p_ob)
    if x is None or g is None:
        return 0.0
    return min(1.0, norm(cross(x, g)))


def stream_frame(p_e: np.ndarray, p_ob: np.ndarray, p_g: np.ndarray,
                 previous_normal: Optional[np.ndarray] = None,
                 singular_sine: float = 1e-3) -> np.ndarray:
    """Stream frame of Eqs. 4.21-4.22, with the aligned-points singularity resolved.

    Args:
        p_e: (3,) controlled point, m.
        p_ob: (3,) stream centre, m.
        p_g: (3,) goal, m.
        previous_normal: (3,) plane normal of the previous tick, used when the points are
            aligned (any plane containing p_ob - p_e is then valid; keeping the previous one
            keeps the plane continuous). Without it a fixed perpendicular is chosen.
        singular_sine: see :func:`plane_normal`.

    Returns:
        (3, 3) rotation matrix [x_str y_str z_str], orthonormal, det = +1, never NaN.
    """
    p_e = as_point(p_e, 'p_e')
    p_ob = as_point(p_ob, 'p_ob')
    p_g = as_point(p_g, 'p_g')
    normal = plane_normal(p_e, p_ob, p_g, singular_sine)
    if normal is None and previous_normal is not None:
        normal = as_point(previous_normal, 'previous_normal')
    if normal is None:
        normal = np.zeros(3)
    return frame_from_normal(p_e, p_ob, normal, fallback_x=p_g - p_ob)


def stream_velocity(p_e: np.ndarray, p_ob: np.ndarray, frame: np.ndarray,
                    gain: float) -> np.ndarray:
    """Stream force of Eqs. 4.23-4.24 in the base frame.

    p_e|str = R^T (p_e - p_ob) (inverse of Eq. 4.22); f_str = K_s p_e|str / ||p_e|str||² in the
    stream plane (Eq. 4.23); f = R [f_y, -f_x, 0] (Eq. 4.24). Its norm is K_s / ||p_e - p_ob||
    and it is orthogonal to p_e - p_ob.

    Args:
        p_e: (3,) controlled point, m.
        p_ob: (3,) stream centre, m.
        frame: (3, 3) stream frame from :func:`stream_frame`.
        gain: K_s, m²/s.

    Returns:
        (3,) velocity, m/s; zero when p_e == p_ob (the vortex centre, where it is undefined).
    """
    p_e = np.asarray(p_e, dtype=float)
    p_ob = np.asarray(p_ob, dtype=float)
    frame = np.asarray(frame, dtype=float)
    local = frame.T @ (p_e - p_ob)
    planar = float(local[0] ** 2 + local[1] ** 2)
    if planar <= TINY ** 2:
        return np.zeros(3)
    f_x = gain * local[0] / planar
    f_y = gain * local[1] / planar
    return frame @ np.array([f_y, -f_x, 0.0])


def angle_at_obstacle(p_e: np.ndarray, p_ob: np.ndarray, p_g: np.ndarray) -> float:
    """Return the angle p_e p_ob p_g (vertex p_ob) that decides the release (Figs. 4.18-4.19).

    The points are ``alignment_sine``'s. The angle is in [0, π], rad; π when p_e or p_g
    coincides with p_ob (undefined, treated as blocked so that the stream is not released there).
    """
    # On Python floats: ``norm``, ``cross`` and ``dot`` of the differences, operation by
    # operation, without a numpy call per 3-vector.
    (e0, e1, e2), (o0, o1, o2), (g0, g1, g2) = (
        np.asarray(point, dtype=float).tolist() for point in (p_e, p_ob, p_g))
    a0, a1, a2 = e0 - o0, e1 - o1, e2 - o2
    b0, b1, b2 = g0 - o0, g1 - o1, g2 - o2
    if (math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) <= TINY
            or math.sqrt(b0 * b0 + b1 * b1 + b2 * b2) <= TINY):
        return math.pi
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), a0 * b0 + a1 * b1 + a2 * b2)
