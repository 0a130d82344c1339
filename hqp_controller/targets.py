"""References the controller follows: a moving target (tracking) or a still goal (attractor)."""

from dataclasses import dataclass, field
from typing import Optional

from hqp_controller.vector3 import as_point
import numpy as np


@dataclass(frozen=True)
class Target:
    """A trajectory point to track with Eq. 3.4.

    Attributes:
        position: (3,) target position p_t in base_link, m.
        velocity: (3,) target velocity p_t', m/s.
        orientation: (4,) target orientation of tool0, a unit quaternion x, y, z, w, or None
            (position only); followed by the orientation tasks
            (``hqp_controller.tasks.orientation``).
        angular_velocity: (3,) target angular velocity in base_link, rad/s.
    """

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: Optional[np.ndarray] = None
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, 'position', as_point(self.position, 'target position'))
        object.__setattr__(self, 'velocity', as_point(self.velocity, 'target velocity'))
        object.__setattr__(self, 'angular_velocity',
                           as_point(self.angular_velocity, 'target angular velocity'))
        if self.orientation is not None:
            q = np.asarray(self.orientation, dtype=float).reshape(-1)
            norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
            if not (np.isfinite(norm) and norm > 1e-9):
                raise ValueError(f'target orientation must be a non-zero quaternion x, y, z, w, '
                                 f'got {self.orientation!r}')
            object.__setattr__(self, 'orientation', q / norm)


@dataclass(frozen=True)
class Goal:
    """A goal point for the attractive fields of Eqs. 4.2-4.5.

    Attributes:
        position: (3,) goal p_goal in base_link, m.
    """

    position: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, 'position', as_point(self.position, 'goal position'))


@dataclass(frozen=True)
class JointTarget:
    """A joint-space reference (beyond the thesis): the point of a detour to follow.

    The reference task tracks it with ``qd = qd_t + K_q (q_t - q)`` (``joint_tracking``); the
    Cartesian fields and the orientation tasks have no reference while it is followed.

    Attributes:
        q: (n,) joint positions q_t, rad.
        qd: (n,) their velocity qd_t, rad/s.
    """

    q: np.ndarray
    qd: np.ndarray

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=float).reshape(-1)
        qd = np.array(self.qd, dtype=float).reshape(-1)
        if q.shape != qd.shape or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ValueError(f'a joint target needs finite q and qd of one length, got '
                             f'{self.q!r} and {self.qd!r}')
        object.__setattr__(self, 'q', q)
        object.__setattr__(self, 'qd', qd)
