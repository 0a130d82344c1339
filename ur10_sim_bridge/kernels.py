"""The simulation's compiled kernels: the velocity servo law, obstacle placement, broad phase.

Each is one numba call (``hqp_controller.jit.compiled``, ahead of time where built) on views of
MuJoCo's buffers: at a physics step of ~10 µs, numpy's call and indexing overhead on (6,) and
(O, 3) arrays would cost more than the arithmetic.
"""

from hqp_controller.jit import compiled
import numpy as np

#: Time constant of the velocity servo's first-order lag, s (2 % settling in ~ 4 of them).
SERVO_TIME_CONSTANT = 0.008
#: In servo mode a joint near a limit is commanded at most (distance to the limit) / this, s:
#: it brakes onto the limit instead of running into it. Four servo time constants make the
#: braking critically damped, so the joint does not overshoot the limit.
LIMIT_APPROACH_TIME = 4.0 * SERVO_TIME_CONSTANT

_SERVO_GAIN = 1.0 / SERVO_TIME_CONSTANT
LIMIT_GAIN = 1.0 / LIMIT_APPROACH_TIME


@compiled('VVVVVV')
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


@compiled('MIMMf')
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


@compiled('MVIIfJV')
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
