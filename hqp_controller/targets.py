"""References the controller follows: a moving target (tracking) or a still goal (attractor)."""

from dataclasses import dataclass, field

from hqp_controller.vector3 import as_point
import numpy as np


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
        object.__setattr__(self, 'position', as_point(self.position, 'target position'))
        object.__setattr__(self, 'velocity', as_point(self.velocity, 'target velocity'))


@dataclass(frozen=True)
class Goal:
    """A goal point for the attractive fields of Eqs. 4.2-4.5.

    Attributes:
        position: (3,) goal p_goal in base_link, m.
    """

    position: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, 'position', as_point(self.position, 'goal position'))
