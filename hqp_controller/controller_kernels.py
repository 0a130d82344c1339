"""The controller's per-tick arithmetic compiled: the command clip, the level summary, speeds.

One compiled call each instead of some ten numpy calls on vectors of six entries or a few
dozen rows (:class:`hqp_controller.controller.Controller` calls their machine code directly).
"""

from hqp_controller.jit import compiled, FLAGS, FLOAT, INDICES, MATRIX, TENSOR, VECTOR
import numpy as np

__all__ = ['arm_closing_speed', 'braking_reach', 'clip_command', 'level_summary', 'near_pairs']


@compiled(FLAGS, VECTOR, INDICES, MATRIX)
def level_summary(active: np.ndarray, slack: np.ndarray, ends: np.ndarray,
                  summary: np.ndarray) -> None:
    """Per level, the active rows and the slack norm ``||w_k||``, into ``summary`` (2, p).

    ``active`` (M,) and ``slack`` (M,) are over the stacked rows, level k's ending at ``ends[k]``.
    """
    start = 0
    for k in range(ends.size):
        count = 0
        total = 0.0
        for i in range(start, ends[k]):
            count += active[i]
            total += slack[i] * slack[i]
        summary[0, k] = count
        summary[1, k] = np.sqrt(total)
        start = ends[k]


@compiled(VECTOR, VECTOR, VECTOR, VECTOR, VECTOR)
def clip_command(command: np.ndarray, previous: np.ndarray, qd_max: np.ndarray,
                 step_limit: np.ndarray, clipped: np.ndarray) -> int:
    """``command`` (6,) rad/s clipped into Eq. 3.6 and Eq. 3.7 about ``previous``, in ``clipped``.

    The arithmetic of ``Controller._bounds`` and the first test of ``_enforce_bounds`` (numpy's
    maximum and minimum keep the first operand on ties), in one call instead of some ten numpy
    calls.

    Returns:
        -1 when ``command`` has a NaN or infinite entry, 1 when clipping moved some entry by
        more than 1e-9 rad/s (the change is to be scaled), else 0.
    """
    for i in range(command.size):
        if not np.isfinite(command[i]):
            return -1
    state = 0
    for i in range(command.size):
        low = -qd_max[i]
        other = previous[i] - step_limit[i]
        low = low if low >= other else other
        up = qd_max[i]
        other = previous[i] + step_limit[i]
        up = up if up <= other else other
        value = command[i]
        value = value if value >= low else low
        value = value if value <= up else up
        clipped[i] = value
        if abs(value - command[i]) > 1e-9:
            state = 1
    return state


@compiled(TENSOR, TENSOR, VECTOR, VECTOR, FLOAT)
def arm_closing_speed(start_j: np.ndarray, end_j: np.ndarray, qd_previous: np.ndarray,
                      qdd_max: np.ndarray, dt: float) -> float:
    """Bound the capsule points' closing speed on static shapes, m/s, in one call.

    The largest speed |J qd_previous| of a capsule end plus the largest
    sum_j |J[:, j]| qdd_max_j dt (one tick of acceleration), over the (S, 3, n) Jacobians
    ``start_j`` and ``end_j`` (m/rad) of the capsule ends; about ten numpy calls otherwise.
    """
    speed2 = 0.0
    step = 0.0
    for jacobians in (start_j, end_j):
        for s in range(jacobians.shape[0]):
            squares = 0.0
            for k in range(jacobians.shape[1]):
                velocity = 0.0
                for j in range(jacobians.shape[2]):
                    velocity += jacobians[s, k, j] * qd_previous[j]
                squares += velocity * velocity
            speed2 = max(speed2, squares)
            reach = 0.0
            for j in range(jacobians.shape[2]):
                column = 0.0
                for k in range(jacobians.shape[1]):
                    column += jacobians[s, k, j] * jacobians[s, k, j]
                reach += np.sqrt(column) * qdd_max[j]
            step = max(step, reach)
    return np.sqrt(speed2) + step * dt


@compiled(VECTOR, VECTOR, VECTOR, FLOAT, FLOAT, FLOAT, FLOAT, FLOAT, FLOAT, FLOAT)
def braking_reach(qd_previous: np.ndarray, qdd_max: np.ndarray, qd_max: np.ndarray, dt: float,
                  share: float, reaction_time: float, activation: float, safety_distance: float,
                  speed: float, obstacle_speed: float) -> float:
    """``Braking.reach`` for one closing speed ``speed`` (m/s), in one call instead of twelve.

    The same arithmetic in the same order (``test_broad_far_obstacles`` compares the two):
    ``qd_previous`` (n,) rad/s, ``qdd_max`` (n,) rad/s^2, ``qd_max`` (n,) rad/s or empty for
    no top speed, ``share`` the braking share, ``obstacle_speed`` m/s (> 0: a moving obstacle).

    Returns:
        The largest clearance, m, at which a row closing at ``speed`` can turn on.
    """
    slowest = -np.inf
    for i in range(qd_previous.size):
        slowest = max(slowest, abs(qd_previous[i]) / qdd_max[i])
    arm = (slowest + dt) / share
    top = np.inf
    if qd_max.size:
        top = -np.inf
        for i in range(qd_max.size):
            top = max(top, qd_max[i] / qdd_max[i])
        top = top / share
    horizon = max(arm, top) if obstacle_speed > 0.0 else 0.5 * arm
    on = speed * (reaction_time + horizon)
    return max(activation, on) + safety_distance


@compiled(MATRIX, VECTOR, FLOAT, FLAGS)
def near_pairs(rows: np.ndarray, margins: np.ndarray, reach: float, skipped: np.ndarray) -> int:
    """How many (shape, segment) pairs may have a row on: ``distance - margin <= reach``.

    ``rows`` (K S, 5) are ``shape_distance.closest_rows``' ``[t, distance, normal]`` (m),
    shape by shape; ``margins`` (S,) m; ``skipped`` (K S,) pairs without a row, or empty for
    none. The test of ``environment_avoidance._shape_rows`` (a NaN distance counts as near),
    in one call instead of five numpy calls.
    """
    count = margins.size
    near = 0
    for row in range(rows.shape[0]):
        if skipped.size and skipped[row]:
            continue
        if not rows[row, 1] - margins[row % count] > reach:
            near += 1
    return near
