"""Artificial force fields of thesis chapter 4, used as equality tasks J_v q̇ = f (Eq. 4.1).

Every field maps a control point p (3,) m (the end-effector or any point of the robot), plus goal
and obstacle data, to a desired Cartesian velocity f (3,) m/s and says whether it is active
(:class:`FieldOutput`). One module per family: :mod:`.attraction` (Eqs. 4.2-4.5),
:mod:`.repulsion` (4.7-4.8), :mod:`.vortex` (4.9-4.11), :mod:`.dynamic` (4.13-4.15) and
:mod:`.log_barrier` (4.17-4.18), their shared output type and helpers in :mod:`.base`. The
stateful adaptive stream of §4.3 lives in :mod:`hqp_controller.stream`.

Obstacles are :class:`~hqp_controller.obstacles.Ellipsoid`; the distance η used by the avoidance
fields is the exact distance to the ellipsoid surface (:mod:`hqp_controller.ellipsoid_distance`).
Fields over several obstacles are superposed (Eq. 4.1). Each field's magnitude is saturated at
``max_speed`` (m/s) so that the controller never receives an unbounded velocity: the repulsive
and barrier fields tend to infinity at the surface by design, and a saturated direction keeps
their intent while keeping the command finite.
"""

from hqp_controller.fields.attraction import (attractive_field, ATTRACTOR_SHAPES,
                                              combined_attraction, conical_attraction,
                                              cylindrical_error, paraboloidal_attraction)
from hqp_controller.fields.base import DEFAULT_MAX_SPEED, FieldOutput, smooth_step
from hqp_controller.fields.dynamic import dynamic_potential_field
from hqp_controller.fields.log_barrier import log_barrier_field
from hqp_controller.fields.repulsion import repulsive_field
from hqp_controller.fields.vortex import dipole_field, vortex_field
# The saturation every field applies (and what this module gave before its split).
from hqp_controller.vector3 import saturate

__all__ = ['ATTRACTOR_SHAPES', 'attractive_field', 'combined_attraction', 'conical_attraction',
           'cylindrical_error', 'DEFAULT_MAX_SPEED', 'dipole_field', 'dynamic_potential_field',
           'FieldOutput', 'log_barrier_field', 'paraboloidal_attraction', 'repulsive_field',
           'saturate', 'smooth_step', 'vortex_field']
