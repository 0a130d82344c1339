"""The simulation's compiled kernels: the velocity servo law, obstacle placement, broad phase.

Each is one numba call (``hqp_controller.jit.compiled``, ahead of time where built) on views of
MuJoCo's buffers: at a physics step of ~10 µs, numpy's call and indexing overhead on (6,) and
(O, 3) arrays would cost more than the arithmetic.
"""

from hqp_controller.jit import compiled, FLOAT, INDEX_MATRIX, INDICES, INT, MATRIX, VECTOR
import numpy as np

#: Time constant of the velocity servo's first-order lag, s (2 % settling in ~ 4 of them).
SERVO_TIME_CONSTANT = 0.008
#: In servo mode a joint near a limit is commanded at most (distance to the limit) / this, s:
#: it brakes onto the limit instead of running into it. Four servo time constants make the
#: braking critically damped, so the joint does not overshoot the limit.
LIMIT_APPROACH_TIME = 4.0 * SERVO_TIME_CONSTANT

_SERVO_GAIN = 1.0 / SERVO_TIME_CONSTANT
LIMIT_GAIN = 1.0 / LIMIT_APPROACH_TIME


@compiled(VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, VECTOR)
def servo_velocity(qpos: np.ndarray, qvel: np.ndarray, command: np.ndarray,
                   lower: np.ndarray, upper: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (n,) 1/s^2 with the servo's (clip(u, limits) - qdot) / time constant.

    Near a limit u is clipped to (limit - q) / LIMIT_APPROACH_TIME (``lower`` and ``upper``
    are the limits over that time), so that the joint brakes onto it.
    """
    for i in range(qpos.size):
        offset = qpos[i] * -LIMIT_GAIN
        velocity = min(max(command[i], lower[i] + offset), upper[i] + offset)
        out[i] = (velocity - qvel[i]) * _SERVO_GAIN


@compiled(VECTOR, VECTOR)
def add_to(target: np.ndarray, values: np.ndarray) -> None:
    """Add ``values`` (n,) to ``target`` (n,) in place: ``np.add(..., out=)``, called cheaper."""
    for i in range(target.size):
        target[i] += values[i]


@compiled(MATRIX, INDICES, MATRIX, MATRIX, FLOAT)
def place_obstacles(mocap_pos: np.ndarray, slots: np.ndarray, centers: np.ndarray,
                    velocities: np.ndarray, elapsed: float) -> None:
    """Set the rows ``slots`` (O,) of ``mocap_pos`` (nmocap, 3) m to centre + velocity elapsed.

    Args:
        mocap_pos: (nmocap, 3) MjData.mocap_pos, world frame, m (written).
        slots: (O,) the mocap ids of the obstacles.
        centers: (O, 3) centres at the obstacles' start time, world frame, m.
        velocities: (O, 3) m/s.
        elapsed: s since that start time.
    """
    for k in range(slots.size):
        row = slots[k]
        for axis in range(3):
            mocap_pos[row, axis] = centers[k, axis] + velocities[k, axis] * elapsed


@compiled(MATRIX, VECTOR, INDICES, INDICES, FLOAT, INDEX_MATRIX, VECTOR)
def sphere_gaps(positions: np.ndarray, radii: np.ndarray, robot: np.ndarray,
                obstacles: np.ndarray, reach: float, pairs: np.ndarray,
                gaps: np.ndarray) -> int:
    """List the (robot geom, obstacle geom) pairs whose bounding spheres are within ``reach``.

    Args:
        positions: (ngeom, 3) geom centres, m.
        radii: (ngeom,) bounding-sphere radii, m.
        robot: (R,) robot geom ids.
        obstacles: (O,) obstacle geom ids.
        reach: largest gap to keep, m (``inf``: all pairs).
        pairs: (R O, 2) filled with the kept pairs, obstacle by obstacle.
        gaps: (R O,) filled with their gaps (centre distance minus both radii), m.

    Returns:
        The number of pairs kept.
    """
    count = 0
    for o in obstacles:
        for r in robot:
            dx = positions[o, 0] - positions[r, 0]
            dy = positions[o, 1] - positions[r, 1]
            dz = positions[o, 2] - positions[r, 2]
            gap = np.sqrt(dx * dx + dy * dy + dz * dz) - radii[o] - radii[r]
            if gap <= reach:
                pairs[count, 0] = r
                pairs[count, 1] = o
                gaps[count] = gap
                count += 1
    return count


#: Columns of ``pair_bounds``'s state: the reference pose (r0, R0), the current pose (r, R),
#: each 12 wide from its start, the distance measured at the reference, the bound now.
REFERENCE_START, CURRENT_START, DISTANCE, BOUND = 0, 12, 24, 25
#: Width of that state.
PAIR_STATE = 26


@compiled(MATRIX, MATRIX, INT, INT, MATRIX, INT, inline=True)
def _store_relative_pose(positions: np.ndarray, rotations: np.ndarray, a: int, b: int,
                         state: np.ndarray, k: int) -> None:
    """Write geom b's pose relative to geom a into row ``k`` of the state, from CURRENT_START.

    The pose is (r, R) = (Ra^T (xb - xa), Ra^T Rb), R row-major (R[i, j] at 3 i + j).

    Args:
        positions: (ngeom, 3) MjData.geom_xpos, m.
        rotations: (ngeom, 9) MjData.geom_xmat, row-major.
        a: the geom whose frame the pose is in.
        b: the geom whose pose it is.
        state: (P, PAIR_STATE) ``pair_bounds``'s state (written).
        k: the pair's row.
    """
    # Both rotations in locals first: the stores into state below could alias them
    # otherwise, and every product would reload them.
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = rotations[a, 0], rotations[a, 1], \
        rotations[a, 2], rotations[a, 3], rotations[a, 4], rotations[a, 5], \
        rotations[a, 6], rotations[a, 7], rotations[a, 8]
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = rotations[b, 0], rotations[b, 1], \
        rotations[b, 2], rotations[b, 3], rotations[b, 4], rotations[b, 5], \
        rotations[b, 6], rotations[b, 7], rotations[b, 8]
    dx = positions[b, 0] - positions[a, 0]
    dy = positions[b, 1] - positions[a, 1]
    dz = positions[b, 2] - positions[a, 2]
    pose = (a0 * dx + a3 * dy + a6 * dz, a1 * dx + a4 * dy + a7 * dz,
            a2 * dx + a5 * dy + a8 * dz,
            a0 * b0 + a3 * b3 + a6 * b6, a0 * b1 + a3 * b4 + a6 * b7,
            a0 * b2 + a3 * b5 + a6 * b8,
            a1 * b0 + a4 * b3 + a7 * b6, a1 * b1 + a4 * b4 + a7 * b7,
            a1 * b2 + a4 * b5 + a7 * b8,
            a2 * b0 + a5 * b3 + a8 * b6, a2 * b1 + a5 * b4 + a8 * b7,
            a2 * b2 + a5 * b5 + a8 * b8)
    for i in range(12):
        state[k, CURRENT_START + i] = pose[i]


@compiled(MATRIX, INT, FLOAT, inline=True)
def _motion_bound(state: np.ndarray, k: int, reach: float) -> float:
    """Return row ``k``'s distance at its reference minus the motion since, m (NaN: -inf).

    Args:
        state: (P, PAIR_STATE) ``pair_bounds``'s state, the pose now already stored.
        k: the pair's row.
        reach: the bounding-sphere radius of the moving geom b, m.
    """
    shift = 0.0
    turn = 0.0
    for i in range(12):
        change = (state[k, CURRENT_START + i] - state[k, REFERENCE_START + i]) ** 2
        if i < 3:
            shift += change
        else:
            turn += change
    # ||R - R0||_2 = ||R0^T R - I||_2 = 2 sin(angle / 2) = ||R - R0||_F / sqrt(2) for
    # rotations (R0^T R - I is normal, its singular values 0 and twice 2 sin(angle / 2)).
    bound = state[k, DISTANCE] - np.sqrt(shift) - reach * np.sqrt(0.5 * turn)
    if np.isnan(bound):
        # A diverged state: no bound at all.
        return -np.inf
    return bound


@compiled(MATRIX, MATRIX, VECTOR, INDEX_MATRIX, MATRIX, FLOAT, INDICES)
def pair_bounds(positions: np.ndarray, rotations: np.ndarray, radii: np.ndarray,
                pairs: np.ndarray, state: np.ndarray, threshold: float,
                doubtful: np.ndarray) -> int:
    """Bound every pair's distance from below by its last measurement and its motion since.

    For a pair (a, b), b's pose relative to a is (r, R) = (Ra^T (xb - xa), Ra^T Rb). Measured at
    distance d0 at the relative pose (r0, R0), no point of b has since moved by more than
    |r - r0| + rbound_b ||R - R0||_2 relative to a (each point is r + R p with |p| <= rbound_b),
    so the pair is at least d0 minus that apart: a conservative bound, at any pose.

    Args:
        positions: (ngeom, 3) MjData.geom_xpos, m.
        rotations: (ngeom, 9) MjData.geom_xmat, row-major.
        radii: (ngeom,) MjModel.geom_rbound (bounding spheres about geom_xpos), m.
        pairs: (P, 2) geom ids (a, b).
        state: (P, PAIR_STATE) per pair: the relative pose (r0, R0 row-major) and distance (m,
            -inf: never measured) of its last measurement (read), the pose and bound now
            (written), in the columns REFERENCE_START, CURRENT_START, DISTANCE, BOUND.
        threshold: bounds at or below this are doubtful, m (a NaN bound is -inf).
        doubtful: (P,) filled with the indices of the doubtful pairs.

    Returns:
        The number of doubtful pairs.
    """
    count = 0
    for k in range(pairs.shape[0]):
        b = pairs[k, 1]
        _store_relative_pose(positions, rotations, pairs[k, 0], b, state, k)
        bound = _motion_bound(state, k, radii[b])
        state[k, BOUND] = bound
        if bound <= threshold:
            doubtful[count] = k
            count += 1
    return count


@compiled(MATRIX, INT, FLOAT)
def remember(state: np.ndarray, pair: int, distance: float) -> None:
    """Make ``distance`` (m) and the pose now ``pair``'s reference in ``pair_bounds``'s state."""
    state[pair, DISTANCE] = distance
    for i in range(12):
        state[pair, REFERENCE_START + i] = state[pair, CURRENT_START + i]


@compiled(VECTOR)
def all_finite(values: np.ndarray) -> bool:
    """Return whether every entry of ``values`` (n,) is finite."""
    for value in values:
        if not np.isfinite(value):
            return False
    return True
