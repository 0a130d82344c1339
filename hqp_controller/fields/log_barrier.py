"""Stavridis et al.'s logarithmic-barrier avoidance field (thesis §4.2, Eqs. 4.17-4.18)."""

import math
from typing import Sequence

from hqp_controller.ellipsoid_distance import implicit_gradient, implicit_value
from hqp_controller.fields.base import (DEFAULT_MAX_SPEED, FieldOutput, huge, obstacle_list,
                                        TINY)
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.validation import positive
from hqp_controller.vector3 import as_point, dot, norm, saturate
import numpy as np


def log_barrier_field(p: np.ndarray, goal: np.ndarray, obstacles: Sequence[Ellipsoid],
                      gain: float, d_max: float, repel_only: bool = True,
                      max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Stavridis et al.'s logarithmic-barrier avoidance term u_h (Eqs. 4.17-4.18).

    With d(p) = ||p - p_h||, the attractor d_m = ||p_g - p_h|| (so the goal stays an equilibrium),
    σ = d - d_m, the lower bound d_min(p) = d_m - ρ(p) where ρ(p) = d(p) / f(p) is the centre to
    surface distance along the ray through p (σ -> -d_min exactly at the surface), the upper bound
    ``d_max`` and T(σ) = ln((1 + σ/d_min) / (1 - σ/d_max)):
    u_h = -k_h ∂T/∂σ T(σ) ξ, ξ = (1 - f) (p - p_h)/||p - p_h|| + f / cos φ · n_h / ||n_h||,
    f = h^(1/2m), cos φ = (p - p_h)ᵀ n_h / (||p - p_h|| ||n_h||). The thesis leaves d_m, d_min
    open; the choices above are the ones that make T a barrier on the surface.

    Args:
        p: (3,) controlled point, m.
        goal: (3,) goal, m; must be outside every obstacle.
        obstacles: obstacles (an Ellipsoid or a sequence of them).
        gain: k_h, m³/s, > 0.
        d_max: upper bound of σ, m, > 0; σ is clipped just below it.
        repel_only: keep only the σ < 0 branch (the point is closer to the obstacle than the
            goal is). The σ > 0 branch pulls the point towards the obstacle, which a kinematic
            stack with its own attractor does not want.
        max_speed: saturation, m/s.

    Returns:
        The field and whether it is non-zero for some obstacle.

    Raises:
        ValueError: if the goal is inside an obstacle.
    """
    p = as_point(p, 'p')
    goal = as_point(goal, 'goal')
    gain = positive(gain, 'gain')
    d_max = positive(d_max, 'd_max')
    total = np.zeros(3)
    active = False
    for obstacle in obstacle_list(obstacles):
        if implicit_value(goal, obstacle) <= 1.0:
            raise ValueError(f'goal {goal} is inside obstacle {obstacle.name!r}')
        offset = p - obstacle.center
        d = norm(offset)
        d_m = norm(goal - obstacle.center)
        f_value = implicit_value(p, obstacle)
        if d <= TINY or f_value <= 1.0:
            away = offset / d if d > TINY else _unit_or_default(obstacle.center - goal)
            total += (max_speed if math.isfinite(max_speed) else 1.0) * away
            active = True
            continue
        if repel_only and d >= d_m:
            continue
        contribution = _barrier_term(p, obstacle, d_m, f_value, gain, d_max)
        total += saturate(contribution, huge(max_speed))
        active = active or bool(np.any(contribution != 0.0))
    return FieldOutput(saturate(total, max_speed), active)


def _barrier_term(p: np.ndarray, obstacle: Ellipsoid, d_m: float, f_value: float, gain: float,
                  d_max: float) -> np.ndarray:
    """One obstacle's u_h (3,) m/s at ``p`` outside it (f > 1), before saturation (Eq. 4.18)."""
    offset = p - obstacle.center
    d = norm(offset)
    # An elongated ellipsoid can reach further along this ray than the goal's distance;
    # a tiny positive bound keeps T defined (σ > 0 > -d_min then).
    d_min = max(d_m - d / f_value, 1e-9)
    sigma = min(d - d_m, d_max * (1.0 - 1e-9))
    t_value = math.log((1.0 + sigma / d_min) / (1.0 - sigma / d_max))
    dt_dsigma = 1.0 / (d_min + sigma) + 1.0 / (d_max - sigma)
    normal = implicit_gradient(p, obstacle)
    normal_hat = normal / norm(normal)
    radial = offset / d
    cos_phi = dot(radial, normal_hat)
    xi = (1.0 - f_value) * radial + f_value / cos_phi * normal_hat
    return -gain * dt_dsigma * t_value * xi


def _unit_or_default(vector: np.ndarray) -> np.ndarray:
    length = norm(vector)
    return vector / length if length > TINY else np.array([0.0, 0.0, 1.0])
