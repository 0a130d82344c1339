"""The kinematics of a serial chain of revolute joints in one compiled call (``RobotModel``).

``chain`` computes the world positions and linear Jacobians of points fixed to the chain's
joints, and the tool frame's orientation and quaternion, from the joint placements that
``hqp_controller.robot`` reads from Pinocchio once: the same numbers as Pinocchio's
``forwardKinematics`` + ``computeFrameJacobian`` without some 40 wrapper calls per tick.
"""

from hqp_controller.jit import compiled, MATRIX, TENSOR, VECTOR
import numpy as np


@compiled(VECTOR, MATRIX, TENSOR, MATRIX)
def _joint_frames(q: np.ndarray, joints: np.ndarray, frames: np.ndarray,
                  origins: np.ndarray) -> None:
    """Fill the (J, 3, 3) world orientations and (J, 3) origins, m, of the chain's joints.

    Args:
        q: (J,) joint positions, rad (finite).
        joints: (J, 13) as ``chain`` takes them.
        frames: (J, 3, 3) R_i, written.
        origins: (J, 3) o_i, written.
    """
    count = q.size
    parent = np.eye(3)
    base = np.zeros(3)
    placed = np.empty(3)
    for i in range(count):
        c = np.cos(q[i])
        s = np.sin(q[i])
        a = int(joints[i, 12])
        b = (a + 1) % 3
        d = (a + 2) % 3
        for r in range(3):
            for k in range(3):
                placed[k] = (parent[r, 0] * joints[i, k] + parent[r, 1] * joints[i, 3 + k]
                             + parent[r, 2] * joints[i, 6 + k])
            origins[i, r] = base[r] + (parent[r, 0] * joints[i, 9] + parent[r, 1] * joints[i, 10]
                                       + parent[r, 2] * joints[i, 11])
            # Right-multiplying by the rotation about axis a mixes the other two columns.
            frames[i, r, a] = placed[a]
            frames[i, r, b] = c * placed[b] + s * placed[d]
            frames[i, r, d] = c * placed[d] - s * placed[b]
        for r in range(3):
            base[r] = origins[i, r]
            for k in range(3):
                parent[r, k] = frames[i, r, k]


@compiled(MATRIX, MATRIX, TENSOR, MATRIX, VECTOR)
def _point_jacobians(joints: np.ndarray, points: np.ndarray, frames: np.ndarray,
                     origins: np.ndarray, out: np.ndarray) -> None:
    """Fill the head of ``out`` with the points' (P, 3) positions and (P, 3, J) Jacobians.

    Column j <= k of the Jacobian of a point p fixed to joint k is a_j x (p - o_j), zero
    beyond (Eq. 3.4's J_v). Arguments as ``chain`` takes them, with ``_joint_frames``' output.
    """
    count = joints.shape[0]
    total = points.shape[0]
    jacobian_start = 3 * total
    for p in range(total):
        k = int(points[p, 0])
        for r in range(3):
            out[3 * p + r] = origins[k, r] + (frames[k, r, 0] * points[p, 1]
                                              + frames[k, r, 1] * points[p, 2]
                                              + frames[k, r, 2] * points[p, 3])
        row = jacobian_start + 3 * count * p
        for j in range(count):
            if j > k:
                out[row + j] = 0.0
                out[row + count + j] = 0.0
                out[row + 2 * count + j] = 0.0
                continue
            a = int(joints[j, 12])
            ax = frames[j, 0, a]
            ay = frames[j, 1, a]
            az = frames[j, 2, a]
            dx = out[3 * p] - origins[j, 0]
            dy = out[3 * p + 1] - origins[j, 1]
            dz = out[3 * p + 2] - origins[j, 2]
            out[row + j] = ay * dz - az * dy
            out[row + count + j] = az * dx - ax * dz
            out[row + 2 * count + j] = ax * dy - ay * dx


@compiled(MATRIX, VECTOR)
def _quaternion(m: np.ndarray, quaternion: np.ndarray) -> None:
    """Fill ``quaternion`` (x, y, z, w) of the rotation ``m`` (3, 3) as Eigen's does (Shepperd)."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        t = np.sqrt(trace + 1.0)
        quaternion[3] = 0.5 * t
        t = 0.5 / t
        quaternion[0] = (m[2, 1] - m[1, 2]) * t
        quaternion[1] = (m[0, 2] - m[2, 0]) * t
        quaternion[2] = (m[1, 0] - m[0, 1]) * t
    else:
        i = 0
        if m[1, 1] > m[0, 0]:
            i = 1
        if m[2, 2] > m[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = np.sqrt(m[i, i] - m[j, j] - m[k, k] + 1.0)
        quaternion[i] = 0.5 * t
        t = 0.5 / t
        quaternion[3] = (m[k, j] - m[j, k]) * t
        quaternion[j] = (m[j, i] + m[i, j]) * t
        quaternion[k] = (m[k, i] + m[i, k]) * t


@compiled(VECTOR, MATRIX, MATRIX, MATRIX, VECTOR)
def chain(q: np.ndarray, joints: np.ndarray, points: np.ndarray, tool_rotation: np.ndarray,
          out: np.ndarray) -> bool:
    """Positions and linear Jacobians of points fixed to a serial chain of revolute joints.

    Joint i sits at its placement (R, t) in the frame of joint i - 1 (the base for i = 0) and
    turns about its own axis (0 x, 1 y, 2 z); o_i, R_i and a_i are its world origin, orientation
    and axis. A point p fixed to joint k moves with column j <= k of its Jacobian
    a_j x (p - o_j), zero beyond (Eq. 3.4's J_v). One compiled call replaces some 40 numpy and
    Pinocchio-wrapper calls of a few us each; the results go into ``out`` because returning
    arrays from compiled code costs more than computing them.

    Args:
        q: (J,) joint positions, rad.
        joints: (J, 13) per joint the placement's rotation (row-major), its translation (m)
            and the axis index.
        points: (P, 4) per point the index of its joint and its position in that joint's
            frame, m.
        tool_rotation: (3, 3) orientation of the tool frame in the frame of point 0's joint.
        out: (3 P + 3 P J + 13,) filled with the (P, 3) positions, m, the (P, 3, J) linear
            Jacobians, m/rad, the (3, 3) tool frame orientation, all row-major, and its
            quaternion (x, y, z, w).

    Returns:
        False (``out`` untouched) when q is not finite.
    """
    count = q.size
    for i in range(count):
        if not np.isfinite(q[i]):
            return False
    frames = np.empty((count, 3, 3))
    origins = np.empty((count, 3))
    _joint_frames(q, joints, frames, origins)
    _point_jacobians(joints, points, frames, origins, out)
    k = int(points[0, 0])
    start = 3 * points.shape[0] * (1 + count)
    m = np.empty((3, 3))
    for r in range(3):
        for c2 in range(3):
            m[r, c2] = (frames[k, r, 0] * tool_rotation[0, c2]
                        + frames[k, r, 1] * tool_rotation[1, c2]
                        + frames[k, r, 2] * tool_rotation[2, c2])
            out[start + 3 * r + c2] = m[r, c2]
    quaternion = np.empty(4)
    _quaternion(m, quaternion)
    for r in range(4):
        out[start + 9 + r] = quaternion[r]
    return True
