"""Attractive force fields towards a goal (thesis §4.1, Eqs. 4.2-4.5)."""

import math

from hqp_controller.fields.base import DEFAULT_MAX_SPEED, FieldOutput, smooth_step, TINY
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


#: Radius, m, about the base's z axis inside which the azimuth of a point is too ill-defined for
#: :func:`cylindrical_error`: there it blends into the Cartesian error (fully within half of it).
CYLINDER_INNER_RADIUS = 0.15
#: Distances, m, of the straight line to the goal from the base axis (in plan view) over which
#: :func:`cylindrical_error` blends from going around (nearer) to the Cartesian error (farther):
#: a straight line that keeps clear of the base column and the shoulder is left alone.
CHORD_CLEARANCE = (0.25, 0.4)
#: Least radius, m, about the base axis that a detour of :func:`cylindrical_error` aims at while
#: the goal's azimuth is far (``DETOUR_AZIMUTH``): tool0 circling the shoulder closer than this
#: folds the forearm and the wrists onto the upper arm and the shoulder.
DETOUR_RADIUS = 0.5
#: Azimuths, rad, left to turn over which the detour's aim blends from ``DETOUR_RADIUS`` (beyond)
#: to the goal's own radius (within).
DETOUR_AZIMUTH = (0.5, 1.0)
#: Azimuth, rad, short of a half turn beyond which :func:`cylindrical_error` keeps turning the way
#: it turned before (``turn``) rather than taking the shorter way: opposite the goal, the shorter
#: way flips side with every millimetre, and the attractor would dither between the two.
TURN_HYSTERESIS = 0.5


def cylindrical_error(position: np.ndarray, goal: np.ndarray, turn: float = 0.0
                      ) -> tuple[np.ndarray, float]:
    """Return the error towards a goal around the arm's base axis, not through it (no thesis Eq.).

    The straight line of Eq. 4.2's e = p_goal - p between two points on opposite sides of the
    arm runs through the base column (the pedestal, the base and the shoulder), which the
    avoidance rows never let tool0 cross: the attractor then holds the arm against the column,
    a local minimum. Here the error is the tangent at p of the path that interpolates the
    cylindrical coordinates (ρ, φ, z) about the base's z axis, the shoulder pan's:
    e = Δρ ê_ρ + ρ Δφ ê_φ + Δz ê_z, with Δρ towards at least ``DETOUR_RADIUS`` while much of
    the turn is left (``DETOUR_AZIMUTH``), so that tool0 does not circle the shoulder folded
    onto the arm. Its length is about the length of that path, which goes
    around the column, and near the goal it is the Cartesian error to first order (so the
    attractor converges as Eq. 4.4 does). It blends into the Cartesian error with C¹ steps
    where that one keeps clear of the axis (the straight line from p to the goal farther than
    ``CHORD_CLEARANCE`` from it in plan view: evaluated from the current p, the detour ends
    once the rest of the way is clear) and within ``CYLINDER_INNER_RADIUS`` of the axis (tool0
    or the goal), where φ is ill-defined.

    Args:
        position: (3,) p, m in base_link.
        goal: (3,) p_goal, m in base_link.
        turn: the sign of the last Δφ (0: none yet): kept while |Δφ| is within
            ``TURN_HYSTERESIS`` of a half turn.

    Returns:
        (the error (3,) m, the sign of this Δφ, or 0 with no azimuth to turn through).
    """
    position = as_point(position, 'position')
    goal = as_point(goal, 'goal')
    cartesian = goal - position
    px, py, pz = position.tolist()
    gx, gy, gz = goal.tolist()
    rho_p, rho_g = math.hypot(px, py), math.hypot(gx, gy)
    weight = (smooth_step(min(rho_p, rho_g), 0.5 * CYLINDER_INNER_RADIUS, CYLINDER_INNER_RADIUS)
              * (1.0 - smooth_step(_plan_distance_from_axis(px, py, gx, gy), *CHORD_CLEARANCE)))
    if weight <= 0.0:
        return cartesian, 0.0
    dphi = math.remainder(math.atan2(gy, gx) - math.atan2(py, px), 2.0 * math.pi)
    if turn and dphi * turn < 0.0 and abs(dphi) > math.pi - TURN_HYSTERESIS:
        dphi += 2.0 * math.pi * turn
    aim = rho_g + (smooth_step(abs(dphi), *DETOUR_AZIMUTH)
                   * max(0.0, DETOUR_RADIUS - rho_g))
    radial = np.array([px / rho_p, py / rho_p, 0.0])
    tangential = np.array([-py / rho_p, px / rho_p, 0.0])
    around = ((aim - rho_p) * radial + rho_p * dphi * tangential
              + np.array([0.0, 0.0, gz - pz]))
    return weight * around + (1.0 - weight) * cartesian, math.copysign(1.0, dphi)


def _plan_distance_from_axis(px: float, py: float, gx: float, gy: float) -> float:
    """Distance, m, of the segment (px, py)-(gx, gy) from the origin, in the base's xy plane."""
    dx, dy = gx - px, gy - py
    length = dx * dx + dy * dy
    t = 0.0 if length <= TINY else min(1.0, max(0.0, -(px * dx + py * dy) / length))
    return math.hypot(px + t * dx, py + t * dy)
