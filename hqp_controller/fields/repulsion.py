"""The repulsive potential field of Khatib (thesis §4.2, Eqs. 4.7-4.8).

η is the exact distance to the ellipsoid surface (:mod:`hqp_controller.ellipsoid_distance`);
the field tends to infinity at the surface by design, so each obstacle's contribution is capped
and the sum saturated at ``max_speed``: a saturated direction keeps the intent, finitely.
"""

import math
from typing import Sequence

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.fields.base import DEFAULT_MAX_SPEED, FieldOutput, huge, obstacle_list
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.validation import positive
from hqp_controller.vector3 import as_point, saturate
import numpy as np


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
    for obstacle in obstacle_list(obstacles):
        where = ellipsoid_distance(p, obstacle)
        eta = where.distance
        if eta >= influence:
            continue
        active = True
        if eta <= 0.0:
            total += max_speed * where.normal if math.isfinite(max_speed) else where.normal
            continue
        magnitude = gain / eta ** 2 * (1.0 / eta - 1.0 / influence) ** (gamma - 1.0)
        total += min(magnitude, huge(max_speed)) * where.normal
    return FieldOutput(saturate(total, max_speed), active)
