"""Ellipsoid obstacles shared by the controller, the DMP generator and the simulation."""

from dataclasses import dataclass, field

import numpy as np


def _vector3(value: object, what: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,):
        raise ValueError(f'{what} must have 3 elements, got shape {np.shape(value)}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{what} must be finite, got {array}')
    return np.ascontiguousarray(array)


@dataclass(frozen=True)
class Ellipsoid:
    """An obstacle {p : ||R^T (p - c) / a|| <= 1} (Eq. 4.6 with m = 1).

    Attributes:
        center: (3,) centre c in base_link, m.
        semi_axes: (3,) semi-axes a along the ellipsoid's own axes, m, all > 0.
        rotation: (3, 3) orientation R of the ellipsoid's axes in base_link.
        velocity: (3,) velocity of the centre in base_link, m/s (Eq. 3.12's obstacle term).
        name: identifier, e.g. ``ns/id`` of the marker it came from.
        margin: extra clearance, m, that the collision avoidance keeps from this obstacle's
            surface: how far it may have moved since it was observed
            (``hqp_dmp.conversions.ObstacleTracker``); 0 for an exactly known obstacle.
    """

    center: np.ndarray
    semi_axes: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = ''
    margin: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'center', _vector3(self.center, 'center'))
        object.__setattr__(self, 'semi_axes', _vector3(self.semi_axes, 'semi_axes'))
        object.__setattr__(self, 'velocity', _vector3(self.velocity, 'velocity'))
        rotation = np.asarray(self.rotation, dtype=float)
        orthonormal = (rotation.shape == (3, 3)
                       and np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6))
        if not orthonormal:
            raise ValueError(f'rotation must be a 3x3 rotation matrix, got {rotation}')
        object.__setattr__(self, 'rotation', np.ascontiguousarray(rotation))
        if np.any(self.semi_axes <= 0.0):
            raise ValueError(f'semi_axes must be > 0, got {self.semi_axes}')
        margin = float(self.margin)
        if not (margin >= 0.0 and np.isfinite(margin)):
            raise ValueError(f'margin must be a finite number of m >= 0, got {self.margin!r}')
        object.__setattr__(self, 'margin', margin)
        # Read on every tick by the distance and stream code: computed once here.
        object.__setattr__(self, '_is_sphere', bool(np.ptp(self.semi_axes) == 0.0))
        object.__setattr__(self, '_bounding_radius', float(np.max(self.semi_axes)))

    @classmethod
    def sphere(cls, center: object, radius: float, velocity: object = (0.0, 0.0, 0.0),
               name: str = '') -> 'Ellipsoid':
        """Build a sphere of ``radius`` (m) around ``center`` (3,) m."""
        return cls(center=center, semi_axes=np.full(3, float(radius)), velocity=velocity,
                   name=name)

    @property
    def is_sphere(self) -> bool:
        """Whether all semi-axes are equal."""
        return self._is_sphere

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest sphere about ``center`` containing the ellipsoid, m."""
        return self._bounding_radius
