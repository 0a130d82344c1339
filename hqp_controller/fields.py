"""Artificial force fields of thesis chapter 4, used as equality tasks J_v q̇ = f (Eq. 4.1).

Every field maps a control point p (3,) m (the end-effector or any point of the robot), plus goal
and obstacle data, to a desired Cartesian velocity f (3,) m/s and says whether it is active. The
stateful adaptive stream of §4.3 lives in :mod:`hqp_controller.stream`.

Obstacles are :class:`~hqp_controller.obstacles.Ellipsoid`; the distance η used by the avoidance
fields is the exact distance to the ellipsoid surface (:mod:`hqp_controller.ellipsoid_distance`).
Fields over several obstacles are superposed (Eq. 4.1). Each field's magnitude is saturated at
``max_speed`` (m/s) so that the controller never receives an unbounded velocity: the repulsive
and barrier fields tend to infinity at the surface by design, and a saturated direction keeps
their intent while keeping the command finite.
"""

import math
from typing import NamedTuple, Optional, Sequence

from hqp_controller.ellipsoid_distance import ellipsoid_distance, implicit_gradient
from hqp_controller.ellipsoid_distance import implicit_value
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.validation import positive
from hqp_controller.vector3 import as_point, dot, norm, saturate
import numpy as np

DEFAULT_MAX_SPEED = 0.5
"""Default saturation of every field, m/s."""
#: The shapes of :func:`attractive_field`.
ATTRACTOR_SHAPES = ('paraboloidal', 'conical', 'combined')

_TINY = 1e-12


class FieldOutput(NamedTuple):
    """A field's value at a point.

    Attributes:
        velocity: (3,) desired Cartesian velocity f, m/s, finite and at most ``max_speed``.
        active: whether the field acts here (outside its influence region it is exactly zero).
    """

    velocity: np.ndarray
    active: bool


def attractive_field(error: np.ndarray, gain: float, shape: str = 'combined',
                     radius: float = 1.0) -> np.ndarray:
    """Attractive force field towards a goal, m/s (Eqs. 4.2-4.5).

    ``paraboloidal``: f = k_a e (4.4); ``conical``: f = k_a e / |e| (4.5); ``combined``:
    paraboloidal within ``radius`` of the goal and conical beyond it, scaled by ``radius`` so the
    two meet continuously at |e| = radius (the thesis's switch at |e| = 1, in metres here).

    Args:
        error: (3,) e = p_goal - p_e, m.
        gain: k_a, 1/s (paraboloidal) or m/s (conical).
        shape: one of ``ATTRACTOR_SHAPES``.
        radius: switching distance of the combined field, m.

    Returns:
        (3,) the force f, used as a desired end-effector velocity, m/s.
    """
    gain = positive(gain, 'attractor gain')
    error = np.asarray(error, dtype=float)
    norm = float(np.linalg.norm(error))
    if shape == 'paraboloidal':
        return gain * error
    if shape == 'conical':
        return gain * error / norm if norm > 1e-12 else np.zeros(3)
    if shape == 'combined':
        radius = positive(radius, 'attractor radius')
        return gain * error if norm <= radius else gain * radius * error / norm
    raise ValueError(f'attractor shape must be one of {ATTRACTOR_SHAPES}, got {shape!r}')


def _obstacle_list(obstacles: Sequence[Ellipsoid]) -> Sequence[Ellipsoid]:
    if isinstance(obstacles, Ellipsoid):
        return [obstacles]
    for obstacle in obstacles:
        if not isinstance(obstacle, Ellipsoid):
            raise ValueError(f'obstacles must be Ellipsoid instances, got {obstacle!r}')
    return obstacles


def paraboloidal_attraction(p: np.ndarray, goal: np.ndarray, gain: float,
                            max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Paraboloidal attraction f = k_a e with e = p_goal - p (Eqs. 4.2, 4.4).

    Args:
        p: (3,) controlled point, m.
        goal: (3,) goal, m.
        gain: k_a, 1/s, > 0.
        max_speed: saturation, m/s.

    Returns:
        The attraction (always active).
    """
    error = as_point(goal, 'goal') - as_point(p, 'p')
    return FieldOutput(saturate(positive(gain, 'gain') * error, max_speed), True)


def conical_attraction(p: np.ndarray, goal: np.ndarray, gain: float,
                       max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Conical attraction f = k_a e / ||e|| (Eqs. 4.3, 4.5); zero at the goal (undefined there).

    Args:
        p: (3,) controlled point, m.
        goal: (3,) goal, m.
        gain: k_a, here the constant speed, m/s, > 0.
        max_speed: saturation, m/s.

    Returns:
        The attraction (always active).
    """
    error = as_point(goal, 'goal') - as_point(p, 'p')
    gain = positive(gain, 'gain')
    length = norm(error)
    velocity = gain * error / length if length > _TINY else np.zeros(3)
    return FieldOutput(saturate(velocity, max_speed), True)


def combined_attraction(p: np.ndarray, goal: np.ndarray, gain: float,
                        switch_distance: float = 1.0,
                        max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Paraboloidal near the goal, conical far from it (§4.1, after Eqs. 4.4-4.5).

    With ρ = ``switch_distance`` (the thesis's ||e|| = 1, scaled to the workspace):
    f = k_a e for ||e|| <= ρ and f = k_a ρ e / ||e|| beyond. The conical branch is scaled by ρ
    so that the force is continuous at ||e|| = ρ; its potential k_a ρ ||e|| - k_a ρ² / 2 is then
    C¹ with the paraboloid k_a ||e||² / 2 (the smooth switch of the thesis's reference [24]).

    Args:
        p: (3,) controlled point, m.
        goal: (3,) goal, m.
        gain: k_a, 1/s, > 0.
        switch_distance: ρ, m, > 0.
        max_speed: saturation, m/s.

    Returns:
        The attraction (always active); its norm never exceeds k_a ρ.
    """
    error = as_point(goal, 'goal') - as_point(p, 'p')
    gain = positive(gain, 'gain')
    rho = positive(switch_distance, 'switch_distance')
    length = norm(error)
    velocity = gain * error if length <= rho else gain * rho * error / length
    return FieldOutput(saturate(velocity, max_speed), True)


def repulsive_field(p: np.ndarray, obstacles: Sequence[Ellipsoid], gain: float,
                    influence: float, gamma: float = 2.0,
                    max_speed: float = DEFAULT_MAX_SPEED) -> FieldOutput:
    """Repulsion f = k_r / η² (1/η - 1/η_0)^(γ-1) ∇η inside η <= η_0 (Eqs. 4.7-4.8).

    η is the distance of ``p`` to each obstacle's surface and ∇η the outward surface normal at
    the closest point; contributions of several obstacles add up. Inside an obstacle (η <= 0) the
    field is the saturated outward normal.

    Args:
        p: (3,) controlled point, m.
        obstacles: obstacles (an Ellipsoid or a sequence of them).
        gain: k_r, m^(γ+1)/s, > 0.
        influence: range of influence η_0, m, > 0.
        gamma: exponent γ >= 1 (2 in the workspace, as in the thesis).
        max_speed: saturation, m/s.

    Returns:
        The repulsion and whether any obstacle is within its range of influence.
    """
    p = as_point(p, 'p')
    gain = positive(gain, 'gain')
    influence = positive(influence, 'influence')
    if not gamma >= 1.0:
        raise ValueError(f'gamma must be >= 1, got {gamma!r}')
    total = np.zeros(3)
    active = False
    for obstacle in _obstacle_list(obstacles):
        where = ellipsoid_distance(p, obstacle)
        eta = where.distance
        if eta >= influence:
            continue
        active = True
        if eta <= 0.0:
            total += max_speed * where.normal if math.isfinite(max_speed) else where.normal
            continue
        magnitude = gain / eta ** 2 * (1.0 / eta - 1.0 / influence) ** (gamma - 1.0)
        total += min(magnitude, _huge(max_speed)) * where.normal
    return FieldOutput(saturate(total, max_speed), active)


def _huge(max_speed: float) -> float:
    # A finite cap on one contribution before superposition, so that sums stay finite.
    return 1e3 * max_speed if math.isfinite(max_speed) else 1e12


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


def smooth_step(value: float, start: float, end: float) -> float:
    """C¹ step: 0 for value <= start, 1 for value >= end, 3t² - 2t³ in between.

    Args:
        value: the argument (e.g. a distance, m).
        start: where the step begins.
        end: where it ends, > start.

    Returns:
        The step value in [0, 1].
    """
    if value <= start:
        return 0.0
    if value >= end:
        return 1.0
    t = (value - start) / (end - start)
    return t * t * (3.0 - 2.0 * t)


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
    for obstacle in _obstacle_list(obstacles):
        eta = ellipsoid_distance(p, obstacle).distance
        sigma = smooth_step(eta, safety, influence)
        if sigma >= 1.0:
            continue
        active = True
        weight *= sigma
        away_from_goal = obstacle.center - goal
        length = norm(away_from_goal)
        if length <= _TINY:
            continue
        raw = dipole_field(p - obstacle.center, away_from_goal / length, 1.0)
        raw_norm = norm(raw)
        if raw_norm > _TINY:
            avoidance += (1.0 - sigma) * speed * raw / raw_norm
    return FieldOutput(saturate(weight * f_a + avoidance, max_speed), active)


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
    for obstacle in _obstacle_list(obstacles):
        relative = velocity - obstacle.velocity
        speed = norm(relative)
        where = ellipsoid_distance(p, obstacle)
        distance = max(where.distance, _TINY)
        x_hat = where.normal
        if speed <= _TINY:
            continue
        cos_theta = dot(relative, x_hat) / speed
        if cos_theta >= 0.0:
            continue
        active = True
        grad_cos = (relative / speed - cos_theta * x_hat) / distance
        scale = gain * (-cos_theta) ** (beta - 1.0) * speed / distance
        contribution = scale * (beta * grad_cos - cos_theta / distance * x_hat)
        total += saturate(contribution, _huge(max_speed))
    return FieldOutput(saturate(total, max_speed), active)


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
    for obstacle in _obstacle_list(obstacles):
        if implicit_value(goal, obstacle) <= 1.0:
            raise ValueError(f'goal {goal} is inside obstacle {obstacle.name!r}')
        offset = p - obstacle.center
        d = norm(offset)
        d_m = norm(goal - obstacle.center)
        f_value = implicit_value(p, obstacle)
        if d <= _TINY or f_value <= 1.0:
            away = offset / d if d > _TINY else _unit_or_default(obstacle.center - goal)
            total += (max_speed if math.isfinite(max_speed) else 1.0) * away
            active = True
            continue
        if repel_only and d >= d_m:
            continue
        contribution = _barrier_term(p, obstacle, d_m, f_value, gain, d_max)
        total += saturate(contribution, _huge(max_speed))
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
    return vector / length if length > _TINY else np.array([0.0, 0.0, 1.0])
