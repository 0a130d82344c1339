"""How far an obstacle's avoidance rows reach: the broad phase of ``collision_avoidance``.

Beyond the clearance :func:`obstacle_reaches` gives, no row of an obstacle can be on this tick
(``braking.Braking.reach`` for the fastest closing speed of the arm's points plus the obstacle's
own); rows beyond it are the unbounded rows :func:`unbounded` gives. See docs/latency_budget.md.
"""

import math
from typing import Dict, Optional

from hqp_controller.controller_kernels import arm_closing_speed, braking_reach
from hqp_controller.tasks.braking import Braking, BRAKING_SHARE
import numpy as np


def unbounded(count: int) -> np.ndarray:
    """Return a fresh (count,) array of -inf (a copy of a kept one: ``np.full`` is slower)."""
    template = _UNBOUNDED.get(count)
    if template is None:
        if len(_UNBOUNDED) >= 64:
            _UNBOUNDED.clear()
        template = _UNBOUNDED[count] = np.full(count, -np.inf)
    return template.copy()


_UNBOUNDED: Dict[int, np.ndarray] = {}


def largest_reach(obstacle_speed: float, start_j: np.ndarray, end_j: np.ndarray,
                  activation: float, braking: Optional[Braking]) -> float:
    """Return the largest of :func:`obstacle_reaches`, m, for the fastest obstacle's speed.

    ``Braking.reach`` grows with the speed, so the fastest obstacle (``obstacle_speed`` m/s)
    reaches farthest; ``start_j``, ``end_j`` (S, 3, n) m/rad are the Jacobians of the
    capsules' ends.
    """
    if braking is None:
        return activation
    qd_previous = np.ascontiguousarray(braking.qd_previous, dtype=float)
    qdd_max = np.ascontiguousarray(braking.qdd_max, dtype=float)
    arm = arm_closing_speed(start_j, end_j, qd_previous, qdd_max, float(braking.dt))
    speed = obstacle_speed
    top = _NO_TOP if braking.qd_max is None else np.ascontiguousarray(braking.qd_max, dtype=float)
    return braking_reach(qd_previous, qdd_max, top, float(braking.dt), BRAKING_SHARE,
                         braking.reaction_time, float(activation),
                         float(braking.safety_distance), arm + speed, speed)


_NO_TOP = np.zeros(0)


def obstacle_reaches(velocities: np.ndarray, start_j: np.ndarray, end_j: np.ndarray,
                     activation: float, braking: Braking) -> np.ndarray:
    """Per obstacle (O,), the clearance, m, beyond which none of its rows can be on.

    ``Braking.reach`` for the closing speed bound of the arm's points plus the obstacle's speed
    (``velocities`` (O, 3) m/s): a moving obstacle reaches farther than a static one, as its
    weakest rows must turn on while their point can still get up to speed.
    """
    speeds = np.sqrt(np.einsum('ok,ok->o', velocities, velocities))
    # closing_speed_bound with no obstacle speed, in one compiled call.
    arm = arm_closing_speed(start_j, end_j,
                            np.ascontiguousarray(braking.qd_previous, dtype=float),
                            np.ascontiguousarray(braking.qdd_max, dtype=float),
                            float(braking.dt))
    return np.asarray(braking.reach(activation, arm + speeds, speeds), dtype=float)


def closing_speed_bound(obstacle_velocities: np.ndarray, start_j: np.ndarray,
                        end_j: np.ndarray, braking: Braking) -> float:
    """Upper bound, m/s, of any capsule point's closing speed on any obstacle next tick.

    Args:
        obstacle_velocities: (O, 3) obstacle velocities, m/s, O >= 1.
        start_j: (S, 3, n) linear Jacobians of the capsule starts, m/rad.
        end_j: (S, 3, n) linear Jacobians of the capsule ends, m/rad.
        braking: the braking bound (previous command and acceleration bounds).
    """
    jacobians = np.concatenate((start_j, end_j))
    velocities = jacobians @ braking.qd_previous
    speed = math.sqrt(float(np.max(np.einsum('sk,sk->s', velocities, velocities))))
    columns = np.sqrt(np.einsum('skj,skj->sj', jacobians, jacobians))
    step = float(np.max(columns @ braking.qdd_max)) * braking.dt
    obstacle = obstacle_velocities
    return speed + step + math.sqrt(float(np.max(np.einsum('ok,ok->o', obstacle, obstacle))))
