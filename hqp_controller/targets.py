"""References the controller follows: a moving target (tracking) or a still goal (attractor)."""

from dataclasses import dataclass, field

import numpy as np


def _vector3(value: object, what: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f'{what} must be 3 finite numbers, got {value!r}')
    return array


@dataclass(frozen=True)
class Target:
    """A trajectory point to track with Eq. 3.4.

    Attributes:
        position: (3,) target position p_t in base_link, m.
        velocity: (3,) target velocity p_t', m/s.
    """

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, 'position', _vector3(self.position, 'target position'))
        object.__setattr__(self, 'velocity', _vector3(self.velocity, 'target velocity'))


@dataclass(frozen=True)
class Goal:
    """A goal point for the attractive fields of Eqs. 4.2-4.5.

    Attributes:
        position: (3,) goal p_goal in base_link, m.
    """

    position: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, 'position', _vector3(self.position, 'goal position'))
