"""How far an obstacle's avoidance rows reach: the broad phase of ``collision_avoidance``.

Beyond the clearance :func:`obstacle_reaches` gives, no row of an obstacle can be on this tick
(``braking.Braking.reach`` for the fastest closing speed of the arm's points plus the obstacle's
own); rows beyond it are the unbounded rows :func:`unbounded` gives. See docs/latency_budget.md.
"""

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


def arm_speed(start_j: np.ndarray, end_j: np.ndarray, braking: Braking) -> float:
    """Bound, m/s, of any capsule point's own speed next tick (no obstacle speed), one call.

    ``start_j``, ``end_j`` (S, 3, n) m/rad are the Jacobians of the capsules' ends; the bound is
    the previous command's speed plus one tick of ``braking``'s acceleration bounds
    (``controller_kernels.arm_closing_speed``).
    """
    return arm_closing_speed(start_j, end_j,
                             np.ascontiguousarray(braking.qd_previous, dtype=float),
                             np.ascontiguousarray(braking.qdd_max, dtype=float),
                             float(braking.dt))


def largest_reach(obstacle_speed: float, arm: float, activation: float,
                  braking: Optional[Braking]) -> float:
    """Return the largest of :func:`obstacle_reaches`, m, for the fastest obstacle's speed.

    ``Braking.reach`` grows with the speed, so the fastest obstacle (``obstacle_speed`` m/s)
    reaches farthest; ``arm`` is :func:`arm_speed`, m/s (unused without ``braking``).
    """
    if braking is None:
        return activation
    qd_previous = np.ascontiguousarray(braking.qd_previous, dtype=float)
    qdd_max = np.ascontiguousarray(braking.qdd_max, dtype=float)
    top = _NO_TOP if braking.qd_max is None else np.ascontiguousarray(braking.qd_max, dtype=float)
    return braking_reach(qd_previous, qdd_max, top, float(braking.dt), BRAKING_SHARE,
                         braking.reaction_time, float(activation),
                         float(braking.safety_distance), arm + obstacle_speed, obstacle_speed)


_NO_TOP = np.zeros(0)


def obstacle_reaches(velocities: np.ndarray, arm: float, activation: float,
                     braking: Braking) -> np.ndarray:
    """Per obstacle (O,), the clearance, m, beyond which none of its rows can be on.

    ``Braking.reach`` for the closing speed bound of the arm's points (``arm``,
    :func:`arm_speed`, m/s) plus the obstacle's speed (``velocities`` (O, 3) m/s): a moving
    obstacle reaches farther than a static one, as its weakest rows must turn on while their
    point can still get up to speed.
    """
    speeds = np.sqrt(np.einsum('ok,ok->o', velocities, velocities))
    return np.asarray(braking.reach(activation, arm + speeds, speeds), dtype=float)
