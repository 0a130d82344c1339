"""What every force field of thesis chapter 4 returns, and the helpers they share.

A field maps a control point p (3,) m, plus goal and obstacle data, to a desired Cartesian
velocity f (3,) m/s (used as the equality task J_v q̇ = f of Eq. 4.1) and says whether it is
active. Each field's magnitude is saturated at ``max_speed`` (m/s) so that the controller never
receives an unbounded velocity.
"""

import math
from typing import NamedTuple, Sequence

from hqp_controller.obstacles import Ellipsoid
import numpy as np

DEFAULT_MAX_SPEED = 0.5
"""Default saturation of every field, m/s."""

TINY = 1e-12
"""Lengths below this count as zero (directions are undefined there)."""


class FieldOutput(NamedTuple):
    """A field's value at a point.

    Attributes:
        velocity: (3,) desired Cartesian velocity f, m/s, finite and at most ``max_speed``.
        active: whether the field acts here (outside its influence region it is exactly zero).
    """

    velocity: np.ndarray
    active: bool


def obstacle_list(obstacles: Sequence[Ellipsoid]) -> Sequence[Ellipsoid]:
    """Return ``obstacles`` as a sequence of Ellipsoids (one Ellipsoid is a sequence of one).

    Raises:
        ValueError: if an element is not an Ellipsoid.
    """
    if isinstance(obstacles, Ellipsoid):
        return [obstacles]
    for obstacle in obstacles:
        if not isinstance(obstacle, Ellipsoid):
            raise ValueError(f'obstacles must be Ellipsoid instances, got {obstacle!r}')
    return obstacles


def huge(max_speed: float) -> float:
    """Return a finite cap, m/s, on one obstacle's contribution before superposition.

    The sum of capped contributions stays finite before its saturation.
    """
    return 1e3 * max_speed if math.isfinite(max_speed) else 1e12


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
