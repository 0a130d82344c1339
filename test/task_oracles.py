"""Oracles of the task rows: the thesis's equations one by one, as only the tests use them.

The product builds the safety bounds in one compiled pass (``tasks.joint_bounds``) and the
avoidance rows of all pairs at once (``tasks.collision_avoidance``); these functions state
Eqs. 3.5-3.7 and 3.10-3.11 separately, so that the tests can check the fast paths against them.
"""

from typing import Optional, Sequence

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.tasks.base import Rows
from hqp_controller.tasks.collision_avoidance import avoidance_lower, Braking
from hqp_controller.validation import positive
import numpy as np


def joint_position_bounds(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, kappa: float,
                          dt: float) -> Rows:
    """Joint position bounds at the velocity level (Eq. 3.5).

    kappa / dt (q_min - q) <= qd <= kappa / dt (q_max - q), from q_t = q_{t-1} + qd dt; kappa in
    (0, 1] is the fraction of the remaining range allowed per tick.

    Args:
        q: (n,) joint positions, rad.
        q_min: (n,) lower limits, rad.
        q_max: (n,) upper limits, rad.
        kappa: gain in (0, 1].
        dt: control period, s.
    """
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    n = len(q)
    return Rows(np.eye(n), gain * (q_min - q), gain * (q_max - q), 'joint_position')


def joint_velocity_bounds(qd_max: np.ndarray, qd_min: Optional[np.ndarray] = None) -> Rows:
    """Joint velocity bounds qd_min <= qd <= qd_max (Eq. 3.6), rad/s; qd_min = -qd_max."""
    qd_max = np.asarray(qd_max, dtype=float)
    qd_min = -qd_max if qd_min is None else np.asarray(qd_min, dtype=float)
    return Rows(np.eye(len(qd_max)), qd_min.copy(), qd_max.copy(), 'joint_velocity')


def joint_acceleration_bounds(qd_previous: np.ndarray, qdd_max: np.ndarray, dt: float) -> Rows:
    """Joint acceleration bounds by backward difference (Eq. 3.7).

    -qdd_max dt + qd_{t-1} <= qd_t <= qdd_max dt + qd_{t-1}.

    Args:
        qd_previous: (n,) previous command qd_{t-1}, rad/s.
        qdd_max: (n,) acceleration limits, rad/s^2.
        dt: control period, s.
    """
    step = np.asarray(qdd_max, dtype=float) * positive(dt, 'dt')
    n = len(qd_previous)
    return Rows(np.eye(n), qd_previous - step, qd_previous + step, 'joint_acceleration')


def safety_bounds(parts: Sequence[Rows]) -> Rows:
    """Intersect identity-row bounds (Eqs. 3.5-3.7) into one "safety bounds" level.

    ``parts`` are ordered hardest first: typically acceleration, velocity, position. Each part
    narrows the interval left by the previous ones; where a softer part does not meet it (e.g. q
    outside its limits asks for a return faster than the acceleration bound allows) the softer
    interval is clipped into it, i.e. the hardest bounds win and the softer one is approached as
    quickly as they allow. The result is never empty.

    Args:
        parts: identity-row ``Rows`` of the same size.
    """
    if not parts:
        raise ValueError('safety_bounds needs at least one part')
    lower = np.array(parts[0].lower, dtype=float)
    upper = np.array(parts[0].upper, dtype=float)
    if np.any(lower > upper):
        raise ValueError(f'{parts[0].name} bounds are empty: {lower} > {upper}')
    for part in parts[1:]:
        new_lower = np.clip(part.lower, lower, upper)
        new_upper = np.clip(part.upper, lower, upper)
        lower, upper = new_lower, new_upper
    return Rows(np.eye(len(lower)), lower, upper, 'safety_bounds')


def point_avoidance(position: np.ndarray, jacobian: np.ndarray, obstacle: Ellipsoid,
                    margin: float, kappa: float, dt: float, activation: float,
                    name: str = 'point_avoidance', braking: Optional[Braking] = None) -> Rows:
    """Keep a control point ``margin`` away from an obstacle surface (Eqs. 3.10-3.11).

    kappa / dt (d_0 - d) + n^T v_o <= n^T J_v qd, with d the signed distance to the ellipsoid
    surface and n its gradient (for a sphere, d = |p_e - p_o| - R and n = (p_e - p_o) / |..|,
    which is Eq. 3.11 with d_0 = R + margin). The n^T v_o term is Eq. 3.12's moving obstacle.

    Args:
        position: (3,) control point, m.
        jacobian: (3, n) its linear Jacobian, m/rad.
        obstacle: the ellipsoid, with its velocity (m/s).
        margin: clearance kept from the surface, m (the link girth plus a safety distance).
        kappa: gain in (0, 1].
        dt: control period, s.
        activation: the row is unbounded (-inf) when the clearance d - margin exceeds this, m.
            The row engages before the gap can close: crossing it in one tick takes a speed
            of activation / dt (10 m/s for 0.1 m at 100 Hz).
        name: task name.
        braking: also bound the closing speed so that the acceleration bounds can meet the
            row, and turn it on early enough (``Braking``); None: the thesis's row.
    """
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    result = ellipsoid_distance(position, obstacle)
    row = (result.normal @ jacobian)[None, :]
    x = np.array([result.distance - margin - obstacle.margin])
    lower = avoidance_lower(x, row, np.array([float(result.normal @ obstacle.velocity)]), gain,
                            activation, braking)
    return Rows(row, lower, np.array([np.inf]), name)
