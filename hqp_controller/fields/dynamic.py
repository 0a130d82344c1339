"""The dynamic potential field of Hoffmann et al. (thesis §4.2, Eqs. 4.13-4.15)."""

from typing import Sequence

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.fields.base import DEFAULT_MAX_SPEED, FieldOutput, huge, obstacle_list, TINY
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.validation import positive
from hqp_controller.vector3 import as_point, dot, norm, saturate
import numpy as np


def dynamic_potential_field(p: np.ndarray, velocity: np.ndarray,
                            obstacles: Sequence[Ellipsoid], gain: float, beta: float = 2.0,
                            max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Dynamic potential field of Hoffmann et al. (Eqs. 4.13-4.15).

    With x = p - p_cl (from the closest surface point to the controlled point), p(x) = ||x|| = η
    and cos θ = vᵀx / (||v|| p(x)), v the velocity relative to the obstacle:
    f = λ (-cos θ)^(β-1) ||v|| / p(x) (β ∇_x cos θ - cos θ / p(x) ∇_x p(x)) when π/2 < θ <= π,
    0 otherwise, with ∇_x cos θ = (v/||v|| - cos θ x/||x||) / ||x|| and ∇_x p(x) = x/||x||.
    Eq. 4.15 is -∇U_o of Eq. 4.13. Inside an obstacle x is replaced by the outward normal
    direction and the field saturates.

    Args:
        p: (3,) controlled point, m.
        velocity: (3,) its velocity, m/s (the obstacle's own velocity is subtracted here).
        obstacles: obstacles (an Ellipsoid or a sequence of them).
        gain: λ, m² (f = λ ||v|| / p(x)² is then in m/s), > 0.
        beta: β, > 1 (2 in the thesis).
        max_speed: saturation, m/s.

    Returns:
        The field and whether any obstacle is approached (π/2 < θ).
    """
    p = as_point(p, 'p')
    velocity = as_point(velocity, 'velocity')
    gain = positive(gain, 'gain')
    if not beta > 1.0:
        raise ValueError(f'beta must be > 1, got {beta!r}')
    total = np.zeros(3)
    active = False
    for obstacle in obstacle_list(obstacles):
        relative = velocity - obstacle.velocity
        speed = norm(relative)
        where = ellipsoid_distance(p, obstacle)
        distance = max(where.distance, TINY)
        x_hat = where.normal
        if speed <= TINY:
            continue
        cos_theta = dot(relative, x_hat) / speed
        if cos_theta >= 0.0:
            continue
        active = True
        grad_cos = (relative / speed - cos_theta * x_hat) / distance
        scale = gain * (-cos_theta) ** (beta - 1.0) * speed / distance
        contribution = scale * (beta * grad_cos - cos_theta / distance * x_hat)
        total += saturate(contribution, huge(max_speed))
    return FieldOutput(saturate(total, max_speed), active)
