"""Panagou's dipole and vortex fields blended with an attraction (thesis §4.2, Eqs. 4.9-4.11)."""

from typing import Optional, Sequence

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.fields.base import (DEFAULT_MAX_SPEED, FieldOutput, obstacle_list,
                                        smooth_step, TINY)
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.validation import positive
from hqp_controller.vector3 import as_point, dot, norm, saturate
import numpy as np


def dipole_field(r: np.ndarray, direction: np.ndarray, lam: float) -> np.ndarray:
    """Evaluate Panagou's family of fields f = λ (pᵀ r) r - p (rᵀ r) (Eq. 4.10).

    λ = 0 gives a uniform field, λ = 1 a vortex (orthogonal to r, integral curves are circles
    about the origin) and λ = 2 an attractive dipole. Eq. 4.9 is the planar λ = 1 case.

    Args:
        r: (3,) relative position, m (p_e - p_o for an obstacle field).
        direction: (3,) the vector p, unit.
        lam: λ, the shape parameter.

    Returns:
        (3,) the raw field, m² (direction information; not a velocity yet).
    """
    r = as_point(r, 'r')
    direction = as_point(direction, 'direction')
    return lam * dot(direction, r) * r - direction * dot(r, r)


def vortex_field(p: np.ndarray, goal: np.ndarray, obstacles: Sequence[Ellipsoid],
                 speed: float, influence: float, attraction: Optional[np.ndarray] = None,
                 safety: float = 0.0, max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Panagou vortex fields blended with an attraction: f = Π σ_i f_a + Σ (1 - σ_i) f_o,i.

    Eq. 4.11 with f_o,i the λ = 1 field of Eq. 4.10 about obstacle i's centre, normalised to
    ``speed``. σ_i is a C¹ step of the surface distance η_i: 0 for η_i <= ``safety`` (pure
    vortex), 1 for η_i >= ``influence`` (pure attraction).

    The direction vector is p = (p_o - p_g) / ||p_o - p_g||, i.e. the opposite of the thesis's
    Φ = atan2(y_g - y_o, x_g - x_o): with Eq. 4.9 as printed and p pointing to the goal, the
    circulation runs from the goal side of the obstacle to the far side (at r ⟂ p it equals
    -p ||r||²), which carries an approaching point away from the goal. The reversed p makes the
    flow go around the obstacle towards the goal. On the line through obstacle and goal the
    vortex vanishes (the continuum of singular points of Panagou's λ = 1 field).

    Args:
        p: (3,) controlled point, m.
        goal: (3,) goal, m.
        obstacles: obstacles (an Ellipsoid or a sequence of them).
        speed: magnitude of each vortex f_o,i, m/s, > 0.
        influence: surface distance beyond which an obstacle is ignored, m, > ``safety``.
        attraction: (3,) f_a, m/s; zero if None (then only the avoidance part remains).
        safety: surface distance below which the vortex acts alone, m, >= 0.
        max_speed: saturation, m/s.

    Returns:
        The blended field and whether any obstacle is within its influence.
    """
    p = as_point(p, 'p')
    goal = as_point(goal, 'goal')
    speed = positive(speed, 'speed')
    if not 0.0 <= safety < influence:
        raise ValueError(f'need 0 <= safety < influence, got {safety!r}, {influence!r}')
    f_a = np.zeros(3) if attraction is None else as_point(attraction, 'attraction')
    weight = 1.0
    avoidance = np.zeros(3)
    active = False
    for obstacle in obstacle_list(obstacles):
        eta = ellipsoid_distance(p, obstacle).distance
        sigma = smooth_step(eta, safety, influence)
        if sigma >= 1.0:
            continue
        active = True
        weight *= sigma
        away_from_goal = obstacle.center - goal
        length = norm(away_from_goal)
        if length <= TINY:
            continue
        raw = dipole_field(p - obstacle.center, away_from_goal / length, 1.0)
        raw_norm = norm(raw)
        if raw_norm > TINY:
            avoidance += (1.0 - sigma) * speed * raw / raw_norm
    return FieldOutput(saturate(weight * f_a + avoidance, max_speed), active)
