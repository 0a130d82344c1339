"""Obstacle coupling terms p(y, v) added to the transformation system (Eq. 5.18, 5.20).

Two terms, summed over every obstacle:

* ``steering`` (Hoffmann et al. 2009, Eq. 5.19): p = gamma R_u(pi/2) v phi exp(-beta phi). The
  velocity is turned by 90 degrees about u = r x v, with r = o - y the direction *to* the
  obstacle and phi = atan2(|r x v|, r^T v) the angle between heading and obstacle. The thesis
  prints r = y - o; with that sign phi is the angle *away* from the obstacle, so phi exp(-beta
  phi) would vanish when heading straight at it. Hoffmann's sign is used. Hoffmann's term
  does not depend on distance; the factor exp(-k d), d the distance to the obstacle's surface,
  limits its reach (``distance_decay`` k, 1/m; 0 gives the printed form).
* ``dynamic_potential`` (Park et al. 2008, Eq. 4.13 / 4.14): p = -grad_y U with
  U = lambda (-cos theta)^beta |v| / p(x) while moving towards the obstacle (cos theta < 0),
  x the position relative to the obstacle and p(x) the distance to its surface.

Ellipsoids (the controller's ``Ellipsoid``, Eq. 4.6 with m = 1) are handled in their
normalised frame x~ = A^-1 R^T (y - c), where they are the unit sphere: the steering term is
computed there and mapped back as a vector (R A p~), the potential's gradient as a covector
(R A^-1 p~). For a sphere of radius a both reduce exactly to the formulas above, with the
surface distance |y - c| - a. Velocities are the scaled v = tau y' of Eq. 5.7 (as Hoffmann
uses), relative to the obstacle's own velocity, so avoidance scales with tau like the DMP.

Written in scalar arithmetic on 3-vectors: for three components numpy's per-call overhead costs
several times the arithmetic itself (docs/measurements.md).
"""

from dataclasses import dataclass
import math

from hqp_controller.obstacles import Ellipsoid

COUPLINGS = ('none', 'steering', 'dynamic_potential')


@dataclass(frozen=True)
class CouplingParameters:
    """Gains of the coupling terms.

    Attributes:
        kind: one of ``COUPLINGS``.
        gamma: steering gain gamma of Eq. 5.19, dimensionless (p has the units of K (g - y), m).
        beta: steering decay beta of Eq. 5.19, 1/rad.
        distance_decay: steering reach k, 1/m (factor exp(-k d)); 0 disables it.
        strength: lambda of Eq. 4.13, m^2 (p has the units of K (g - y), m).
        potential_beta: beta of Eq. 4.13 (the thesis sets 2).
        min_distance: floor on the surface distance in Eq. 4.14, m, so the term stays finite
            at and inside the surface.
    """

    kind: str = 'none'
    gamma: float = 5000.0
    beta: float = 20.0 / math.pi
    distance_decay: float = 5.0
    strength: float = 0.3
    potential_beta: float = 2.0
    min_distance: float = 1e-3

    def __post_init__(self) -> None:
        if self.kind not in COUPLINGS:
            raise ValueError(f'coupling kind must be one of {COUPLINGS}, got {self.kind!r}')
        for name in ('gamma', 'beta', 'distance_decay', 'strength'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {value}')
        if not (math.isfinite(self.potential_beta) and self.potential_beta >= 1.0):
            raise ValueError(f'potential_beta must be >= 1, got {self.potential_beta}')
        if not (math.isfinite(self.min_distance) and self.min_distance > 0.0):
            raise ValueError(f'min_distance must be > 0 m, got {self.min_distance}')


class _Frame:
    """An ellipsoid's normalised frame as plain floats: x~ = A^-1 R^T (y - c)."""

    __slots__ = ('centre', 'rows', 'axes', 'velocity')

    def __init__(self, obstacle: Ellipsoid) -> None:
        self.centre = tuple(obstacle.center.tolist())
        # Rows of R^T are the ellipsoid's axes expressed in the base frame.
        self.rows = tuple(tuple(column) for column in obstacle.rotation.T.tolist())
        self.axes = tuple(obstacle.semi_axes.tolist())
        self.velocity = tuple(obstacle.velocity.tolist())

    def to_local(self, vector: tuple, scale: bool) -> tuple:
        """R^T vector, divided by the semi-axes when ``scale``."""
        r0, r1, r2 = self.rows
        a0, a1, a2 = self.axes if scale else (1.0, 1.0, 1.0)
        v0, v1, v2 = vector
        return ((r0[0] * v0 + r0[1] * v1 + r0[2] * v2) / a0,
                (r1[0] * v0 + r1[1] * v1 + r1[2] * v2) / a1,
                (r2[0] * v0 + r2[1] * v1 + r2[2] * v2) / a2)

    def to_base(self, local: tuple, power: int) -> tuple:
        """R A^power local: power 1 maps a vector back, power -1 a gradient."""
        a0, a1, a2 = self.axes
        if power > 0:
            w0, w1, w2 = local[0] * a0, local[1] * a1, local[2] * a2
        else:
            w0, w1, w2 = local[0] / a0, local[1] / a1, local[2] / a2
        r0, r1, r2 = self.rows
        return (r0[0] * w0 + r1[0] * w1 + r2[0] * w2,
                r0[1] * w0 + r1[1] * w1 + r2[1] * w2,
                r0[2] * w0 + r1[2] * w1 + r2[2] * w2)


class ObstacleCoupling:
    """The summed coupling term of all obstacles, p(y, v), in the units of tau v' (m)."""

    def __init__(self, parameters: CouplingParameters = CouplingParameters()) -> None:
        """Create the coupling with no obstacles.

        Args:
            parameters: which term and its gains.
        """
        self.parameters = parameters
        self._frames = []

    @property
    def active(self) -> bool:
        """Whether the term can be non-zero: a kind other than ``none`` and some obstacles."""
        return self.parameters.kind != 'none' and bool(self._frames)

    def set_obstacles(self, obstacles: list) -> None:
        """Replace the obstacles.

        Args:
            obstacles: list of ``Ellipsoid``.

        Raises:
            ValueError: on an element that is not an ``Ellipsoid``.
        """
        for obstacle in obstacles:
            if not isinstance(obstacle, Ellipsoid):
                raise ValueError(f'obstacles must be Ellipsoid, got {type(obstacle).__name__}')
        self._frames = [_Frame(obstacle) for obstacle in obstacles]

    def __call__(self, position: list, scaled_velocity: list, tau: float) -> list:
        """Evaluate p(y, v) summed over the obstacles.

        Args:
            position: 3 floats, y in m.
            scaled_velocity: 3 floats, v = tau y' in m.
            tau: timescale, s (to scale the obstacles' own velocities alike).

        Returns:
            3 floats, added to tau v' (Eq. 5.18 / 5.20).
        """
        total = [0.0, 0.0, 0.0]
        if not self.active:
            return total
        term = self._steering if self.parameters.kind == 'steering' else self._potential
        for frame in self._frames:
            relative = (position[0] - frame.centre[0], position[1] - frame.centre[1],
                        position[2] - frame.centre[2])
            velocity = (scaled_velocity[0] - tau * frame.velocity[0],
                        scaled_velocity[1] - tau * frame.velocity[1],
                        scaled_velocity[2] - tau * frame.velocity[2])
            p = term(frame, relative, velocity)
            total[0] += p[0]
            total[1] += p[1]
            total[2] += p[2]
        return total

    def _steering(self, frame: _Frame, relative: tuple, velocity: tuple) -> tuple:
        """Eq. 5.19 in the normalised frame, mapped back as a vector."""
        p = self.parameters
        x0, x1, x2 = frame.to_local(relative, True)
        v0, v1, v2 = frame.to_local(velocity, True)
        # u = r x v with r = -x~, the direction to the obstacle's centre.
        c0, c1, c2 = x2 * v1 - x1 * v2, x0 * v2 - x2 * v0, x1 * v0 - x0 * v1
        cross = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        if cross < 1e-12:
            # Heading straight at the centre or away from it (phi = 0 or pi): the term is 0.
            return (0.0, 0.0, 0.0)
        phi = math.atan2(cross, -(x0 * v0 + x1 * v1 + x2 * v2))
        magnitude = p.gamma * phi * math.exp(-p.beta * phi) / cross
        if p.distance_decay > 0.0:
            norm_local = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            norm = math.sqrt(relative[0] ** 2 + relative[1] ** 2 + relative[2] ** 2)
            distance = max(0.0, norm * (1.0 - 1.0 / norm_local)) if norm_local > 0.0 else 0.0
            magnitude *= math.exp(-p.distance_decay * distance)
        # R_u(pi/2) v = u x v for v orthogonal to u.
        local = (magnitude * (c1 * v2 - c2 * v1), magnitude * (c2 * v0 - c0 * v2),
                 magnitude * (c0 * v1 - c1 * v0))
        return frame.to_base(local, 1)

    def _potential(self, frame: _Frame, relative: tuple, velocity: tuple) -> tuple:
        """Eq. 4.14 in the normalised frame, mapped back as a gradient."""
        p = self.parameters
        x0, x1, x2 = frame.to_local(relative, True)
        v0, v1, v2 = frame.to_local(velocity, True)
        norm_x = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if norm_x < 1e-12 or speed < 1e-12:
            return (0.0, 0.0, 0.0)
        cos_theta = (x0 * v0 + x1 * v1 + x2 * v2) / (norm_x * speed)
        if cos_theta >= 0.0:
            return (0.0, 0.0, 0.0)
        # Surface distance in the normalised frame, floored so the field stays finite.
        norm = math.sqrt(relative[0] ** 2 + relative[1] ** 2 + relative[2] ** 2)
        floor = p.min_distance * norm_x / norm
        distance = max(norm_x - 1.0, floor)
        # grad cos(theta) = v / (|v||x|) - cos(theta) x / |x|^2, grad p = x / |x|.
        inv_vx = 1.0 / (speed * norm_x)
        inv_xx = cos_theta / (norm_x * norm_x)
        scale = p.strength * (-cos_theta) ** (p.potential_beta - 1.0) * speed / distance
        radial = cos_theta / (distance * norm_x)
        b = p.potential_beta
        local = (scale * (b * (v0 * inv_vx - x0 * inv_xx) - radial * x0),
                 scale * (b * (v1 * inv_vx - x1 * inv_xx) - radial * x1),
                 scale * (b * (v2 * inv_vx - x2 * inv_xx) - radial * x2))
        return frame.to_base(local, -1)
