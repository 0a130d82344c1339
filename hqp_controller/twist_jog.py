"""Jogging by twists, MoveIt-Servo style: ``/hqp/twist_cmd`` turned into a tracked reference.

Beyond the thesis. A twist (linear m/s, angular rad/s) in ``base_link`` or ``tool0`` becomes,
each tick, a ``Target`` for the stack's tracking level: its velocity is the twist (in base_link)
and its position (and orientation) a reference point integrated from the tool's pose with it,
so Eq. 3.4 tracks the jog without drift. Every level above the tracking one (bounds, avoidance,
the cone) still applies: a jog into an obstacle stops at the avoidance margin. The reference
is kept within ``lead`` m (``lead_angle`` rad) of the tool, so a blocked jog does not wind up a
reference that would jump away once the obstacle is gone.

A twist older than ``timeout`` by its header stamp is stale: its speed ramps linearly to zero
over ``ramp`` s (the acceleration bounds of the controller shape the stop within that), then
the jog ends and the controller's own reference (``/dmp/target``, or holding still) is back.
A twist stamped in the future by more than ``timeout`` is refused (a clock mismatch), and so is
one already stale when it arrives (an unstamped one included): it would only cut short the ramp
of the twist before it.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence

from hqp_controller import rotations
from hqp_controller.targets import Target
import numpy as np

FRAMES = ('base_link', 'tool0')


@dataclass(frozen=True)
class JogConfig:
    """Limits of the jog.

    Attributes:
        timeout: age (s, by stamp) beyond which a twist is stale.
        ramp: time (s) over which a stale twist's speed falls to zero.
        max_linear: largest linear speed accepted, m/s (faster twists are scaled down).
        max_angular: largest angular speed accepted, rad/s.
        lead: farthest the reference point runs ahead of the tool, m.
        lead_angle: farthest the reference orientation turns ahead of the tool's, rad.
    """

    timeout: float = 0.1
    ramp: float = 0.2
    max_linear: float = 0.5
    max_angular: float = 1.0
    lead: float = 0.02
    lead_angle: float = 0.05

    def __post_init__(self) -> None:
        for name in ('timeout', 'ramp', 'max_linear', 'max_angular', 'lead', 'lead_angle'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'jog {name} must be a finite number > 0, got {value!r}')


def _vector3(value: Sequence[float], what: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f'{what} must be 3 finite numbers, got {value!r}')
    return array


class TwistJog:
    """The jog state: the last twist, its stamp, and the reference integrated from it."""

    def __init__(self, config: JogConfig = JogConfig()) -> None:
        """Start with no twist (no jog)."""
        self.config = config
        self._linear: Optional[np.ndarray] = None
        self._angular = np.zeros(3)
        self._frame = FRAMES[0]
        self._stamp = 0.0
        self._position: Optional[np.ndarray] = None
        self._orientation: Optional[np.ndarray] = None
        #: The speed factor of the last reference: 1 fresh, falling to 0 while stale.
        self.scale = 0.0

    @property
    def active(self) -> bool:
        """Whether a twist is being followed (fresh or ramping down)."""
        return self._linear is not None

    def reset(self) -> None:
        """End the jog at once."""
        self._linear = None
        self._position = None
        self._orientation = None
        self.scale = 0.0

    def command(self, linear: Sequence[float], angular: Sequence[float], frame: str,
                stamp: float, now: float) -> None:
        """Take a twist.

        Args:
            linear: (3,) m/s in ``frame``.
            angular: (3,) rad/s in ``frame``.
            frame: ``base_link`` or ``tool0``.
            stamp: the twist's header stamp, s.
            now: the controller's time, s.

        Raises:
            ValueError: another frame, non-finite values, or a stamp more than ``timeout`` in
                the future or in the past.
        """
        if frame not in FRAMES:
            raise ValueError(f'twist frame must be one of {FRAMES}, got {frame!r}')
        linear = _vector3(linear, 'twist linear')
        angular = _vector3(angular, 'twist angular')
        if not math.isfinite(stamp) or stamp - now > self.config.timeout:
            raise ValueError(f'twist stamped {stamp:.3f} s, {stamp - now:.3f} s ahead of the '
                             f'controller clock')
        if now - stamp > self.config.timeout:
            # Followed, it would only cut short the ramp of the twist before it.
            unstamped = ' (no stamp: a TwistStamped needs one)' if stamp == 0.0 else ''
            raise ValueError(f'twist stamped {stamp:.3f} s is stale on arrival, {now - stamp:.3f} '
                             f's old (> {self.config.timeout:g} s){unstamped}')
        speed = float(np.linalg.norm(linear))
        if speed > self.config.max_linear:
            linear = linear * (self.config.max_linear / speed)
        rate = float(np.linalg.norm(angular))
        if rate > self.config.max_angular:
            angular = angular * (self.config.max_angular / rate)
        self._linear, self._angular, self._frame, self._stamp = linear, angular, frame, stamp

    def speed_scale(self, now: float) -> float:
        """Return the factor of the twist's speed at ``now``: 1 while fresh, ramping to 0."""
        overdue = now - self._stamp - self.config.timeout
        return 1.0 if overdue <= 0.0 else max(0.0, 1.0 - overdue / self.config.ramp)

    def reference(self, now: float, dt: float, position: np.ndarray,
                  orientation: np.ndarray) -> Optional[Target]:
        """Return this tick's jog target, or None when no jog is running.

        Args:
            now: time, s.
            dt: control period, s.
            position: (3,) the tool's position in base_link, m.
            orientation: (4,) its orientation x, y, z, w.
        """
        if self._linear is None:
            return None
        self.scale = self.speed_scale(now)
        if self.scale <= 0.0:
            self.reset()
            return None
        linear, angular = self.scale * self._linear, self.scale * self._angular
        if self._frame == 'tool0':
            rotation = rotations.to_matrix(orientation)
            linear, angular = rotation @ linear, rotation @ angular
        if self._position is None:
            self._position = np.array(position, dtype=float)
            self._orientation = rotations.as_quaternion(orientation)
        self._position = self._position + linear * dt
        offset = self._position - position
        distance = float(np.linalg.norm(offset))
        if distance > self.config.lead:
            self._position = position + offset * (self.config.lead / distance)
        turned = rotations.multiply(rotations.exp(0.5 * dt * angular), self._orientation)
        ahead = 2.0 * rotations.log(rotations.multiply(turned, rotations.conjugate(orientation)))
        angle = float(np.linalg.norm(ahead))
        if angle > self.config.lead_angle:
            turned = rotations.multiply(
                rotations.exp(0.5 * ahead * (self.config.lead_angle / angle)), orientation)
        self._orientation = turned / np.linalg.norm(turned)
        return Target(self._position.copy(), linear, self._orientation.copy(), angular)


def command_from_message(jog: TwistJog, msg: object, now: float, base_frame: str) -> None:
    """Give ``jog`` a ``geometry_msgs/TwistStamped`` (read by attribute: no ROS import here).

    Args:
        jog: the jog.
        msg: the message; its frame ``base_frame`` or ``tool0``.
        now: the controller's time, s.
        base_frame: the controller's frame (``base_link``).

    Raises:
        ValueError: as ``TwistJog.command``.
    """
    frame = 'base_link' if msg.header.frame_id == base_frame else msg.header.frame_id
    linear, angular = msg.twist.linear, msg.twist.angular
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    jog.command((linear.x, linear.y, linear.z), (angular.x, angular.y, angular.z), frame, stamp,
                now)
