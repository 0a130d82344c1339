"""Attractive force fields towards a goal (thesis §4.1, Eqs. 4.2-4.5)."""

from hqp_controller.fields.base import DEFAULT_MAX_SPEED, FieldOutput, TINY
from hqp_controller.validation import positive
from hqp_controller.vector3 import as_point, norm, saturate
import numpy as np

#: The shapes of :func:`attractive_field`.
ATTRACTOR_SHAPES = ('paraboloidal', 'conical', 'combined')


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
    velocity = gain * error / length if length > TINY else np.zeros(3)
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
