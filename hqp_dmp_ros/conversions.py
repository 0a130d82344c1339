"""Conversions between ROS messages and the arrays and obstacles the cores use.

Everything here is pure: no node, no clock. Times are float seconds (sim time or wall time,
whichever clock the calling node uses); positions are metres in base_link; joint values are
radians and rad/s in the UR driver's joint order unless a function says otherwise.
"""

import bisect
import copy
from dataclasses import dataclass, field
import functools
import math
from typing import NamedTuple, Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PointStamped, PoseStamped, Quaternion, Transform, Twist
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.rotations import quaternion_matrix
from hqp_controller.vector3 import as_point
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

END_EFFECTOR_JOINT = 'tool0'


def stamp_to_seconds(stamp: Time) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_stamp(seconds: float) -> Time:
    """``builtin_interfaces/Time`` of non-negative ``seconds``, rounded to the nanosecond."""
    return nanoseconds_to_stamp(int(round(seconds * 1e9)))


def nanoseconds_to_stamp(nanoseconds: int) -> Time:
    """``builtin_interfaces/Time`` of a non-negative integer count of nanoseconds."""
    sec, nanosec = divmod(int(nanoseconds), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def quaternion_to_matrix(quaternion: Quaternion) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion message (``hqp_controller.rotations``)."""
    return quaternion_matrix((quaternion.x, quaternion.y, quaternion.z, quaternion.w))


def matrix_to_quaternion(rotation: np.ndarray) -> Quaternion:
    """Convert a rotation matrix (3, 3) to a unit quaternion with w >= 0."""
    m = np.asarray(rotation, dtype=float)
    trace = np.trace(m)
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, \
            (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, \
            (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, \
            (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, \
            (m[1, 2] + m[2, 1]) / s, 0.25 * s
    sign = -1.0 if w < 0.0 else 1.0
    return Quaternion(w=sign * w, x=sign * x, y=sign * y, z=sign * z)


def check_frame(frame_id: str, expected: str, what: str) -> None:
    """Refuse a header frame other than ``expected`` (an empty frame means ``expected``).

    Raises:
        ValueError: naming ``what`` and both frames.
    """
    if frame_id not in ('', expected):
        raise ValueError(f'{what} is in frame {frame_id!r}, expected {expected!r}')


# --- /joint_states -------------------------------------------------------------------------------

def joint_state_to_arrays(msg: JointState, joint_names: Sequence[str]
                          ) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions and velocities of ``joint_names`` read from ``msg`` by name.

    The UR driver does not guarantee its joint order, so indices are never trusted; extra joints
    (a gripper, say) are ignored.

    Args:
        msg: a joint state.
        joint_names: the joints wanted, in the order wanted (UR driver order).

    Returns:
        ``(q, qdot)``: q (n,) rad; qdot (n,) rad/s, or ``None`` when the message carries no
        velocities.

    Raises:
        ValueError: a wanted joint missing or repeated, lengths that disagree with ``name``, or
            non-finite values.
    """
    names = msg.name
    if len(msg.position) != len(names):
        raise ValueError(f'joint state has {len(names)} names but {len(msg.position)} positions')
    has_velocity = len(msg.velocity) > 0
    if has_velocity and len(msg.velocity) != len(names):
        raise ValueError(f'joint state has {len(names)} names but {len(msg.velocity)} velocities')
    order = _joint_order(tuple(names), tuple(joint_names))
    q = np.asarray(msg.position, dtype=float)[order]
    if not np.isfinite(q).all():
        raise ValueError(f'joint state positions are not finite: {q}')
    if not has_velocity:
        return q, None
    qdot = np.asarray(msg.velocity, dtype=float)[order]
    if not np.isfinite(qdot).all():
        raise ValueError(f'joint state velocities are not finite: {qdot}')
    return q, qdot


@functools.lru_cache(maxsize=64)
def _joint_order(names: tuple[str, ...], wanted: tuple[str, ...]) -> np.ndarray:
    """Return the indices (n,) of the ``wanted`` joints in ``names`` (cached: orders are fixed).

    Raises:
        ValueError: a wanted joint missing or a name repeated (not cached: raised every time).
    """
    if len(set(names)) != len(names):
        raise ValueError(f'joint state repeats joint names: {list(names)}')
    index = {name: i for i, name in enumerate(names)}
    missing = [name for name in wanted if name not in index]
    if missing:
        raise ValueError(f'joint state lacks joints {missing}')
    order = np.array([index[name] for name in wanted], dtype=np.intp)
    order.flags.writeable = False
    return order


def arrays_to_joint_state(joint_names: Sequence[str], q: np.ndarray, qdot: np.ndarray,
                          stamp: Time) -> JointState:
    """Build a JointState of positions q (n,) rad and velocities qdot (n,) rad/s at ``stamp``."""
    return JointState(header=Header(stamp=stamp), name=list(joint_names),
                      position=np.asarray(q, dtype=float).tolist(),
                      velocity=np.asarray(qdot, dtype=float).tolist())


# --- /dmp/target ---------------------------------------------------------------------------------

def target_to_msg(position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                  stamp: Time, frame_id: str = 'base_link',
                  orientation: np.ndarray | None = None,
                  angular_velocity: np.ndarray | None = None,
                  angular_acceleration: np.ndarray | None = None) -> MultiDOFJointTrajectory:
    """One-point MultiDOFJointTrajectory of an end-effector target.

    Args:
        position: (3,) m in ``frame_id``.
        velocity: (3,) m/s.
        acceleration: (3,) m/s².
        stamp: header stamp (the time the target is for).
        frame_id: frame of the vectors.
        orientation: (4,) tool orientation x, y, z, w; None publishes the identity.
        angular_velocity: (3,) rad/s in ``frame_id`` (None: zero).
        angular_acceleration: (3,) rad/s² (None: zero).

    Returns:
        The message: joint ``tool0``, one point with a translation, a linear velocity and a
        linear acceleration; time_from_start zero because the point is for ``stamp``.
    """
    msg = MultiDOFJointTrajectory()
    msg.header = Header(stamp=stamp, frame_id=frame_id)
    msg.joint_names = [END_EFFECTOR_JOINT]
    point = MultiDOFJointTrajectoryPoint()
    transform = Transform()
    transform.translation.x, transform.translation.y, transform.translation.z = (
        float(v) for v in position)
    if orientation is None:
        transform.rotation.w = 1.0
    else:
        r = transform.rotation
        r.x, r.y, r.z, r.w = (float(v) for v in orientation)
    twist = Twist()
    twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in velocity)
    if angular_velocity is not None:
        twist.angular.x, twist.angular.y, twist.angular.z = (float(v) for v in angular_velocity)
    accel = Twist()
    accel.linear.x, accel.linear.y, accel.linear.z = (float(v) for v in acceleration)
    if angular_acceleration is not None:
        accel.angular.x, accel.angular.y, accel.angular.z = (
            float(v) for v in angular_acceleration)
    point.transforms = [transform]
    point.velocities = [twist]
    point.accelerations = [accel]
    point.time_from_start = Duration(sec=0, nanosec=0)
    msg.points = [point]
    return msg


def msg_to_target(msg: MultiDOFJointTrajectory, frame_id: str = 'base_link'
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of the first point of a target message.

    Missing velocities or accelerations read as zero (a bare pose is a valid target).

    Args:
        msg: the target.
        frame_id: the frame the controller works in.

    Returns:
        ``(position (3,) m, velocity (3,) m/s, acceleration (3,) m/s²)``.

    Raises:
        ValueError: no point, no transform, another frame, or non-finite values.
    """
    check_frame(msg.header.frame_id, frame_id, 'target')
    if not msg.points or not msg.points[0].transforms:
        raise ValueError('target has no point with a transform')
    point = msg.points[0]
    t = point.transforms[0].translation
    position = as_point((t.x, t.y, t.z), 'target position')
    velocity = np.zeros(3)
    if point.velocities:
        v = point.velocities[0].linear
        velocity = as_point((v.x, v.y, v.z), 'target velocity')
    acceleration = np.zeros(3)
    if point.accelerations:
        a = point.accelerations[0].linear
        acceleration = as_point((a.x, a.y, a.z), 'target acceleration')
    return position, velocity, acceleration


def msg_to_target_orientation(msg: MultiDOFJointTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """Orientation and angular velocity of the first point of a target message.

    Call after ``msg_to_target`` (which checks the frame and the point). A zero rotation (an
    unset field) reads as the identity, as ``quaternion_to_matrix`` does.

    Returns:
        ``(quaternion (4,) x, y, z, w normalised, angular velocity (3,) rad/s)``.

    Raises:
        ValueError: non-finite values.
    """
    point = msg.points[0]
    r = point.transforms[0].rotation
    q = np.array([r.x, r.y, r.z, r.w], dtype=float)
    norm = float(np.linalg.norm(q))
    if not np.isfinite(norm):
        raise ValueError(f'target rotation is not finite: {q}')
    q = np.array([0.0, 0.0, 0.0, 1.0]) if norm < 1e-9 else q / norm
    omega = np.zeros(3)
    if point.velocities:
        w = point.velocities[0].angular
        omega = as_point((w.x, w.y, w.z), 'target angular velocity')
    return q, omega


# --- /goal, /hqp/end_effector --------------------------------------------------------------------

def point_to_array(msg: PointStamped, frame_id: str = 'base_link') -> np.ndarray:
    """Position (3,) m of a PointStamped in ``frame_id``.

    Raises:
        ValueError: another frame or non-finite coordinates.
    """
    check_frame(msg.header.frame_id, frame_id, 'point')
    return as_point((msg.point.x, msg.point.y, msg.point.z), 'point')


def array_to_point(position: np.ndarray, stamp: Time, frame_id: str = 'base_link'
                   ) -> PointStamped:
    """Build a PointStamped of a position (3,) m."""
    msg = PointStamped()
    msg.header = Header(stamp=stamp, frame_id=frame_id)
    msg.point = Point(x=float(position[0]), y=float(position[1]), z=float(position[2]))
    return msg


def pose_to_arrays(msg: PoseStamped, frame_id: str = 'base_link'
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and rotation (3, 3) of a PoseStamped in ``frame_id``.

    Raises:
        ValueError: another frame or non-finite values.
    """
    check_frame(msg.header.frame_id, frame_id, 'pose')
    p = msg.pose.position
    return as_point((p.x, p.y, p.z), 'pose position'), quaternion_to_matrix(msg.pose.orientation)


def arrays_to_pose(position: np.ndarray, rotation: np.ndarray | None, stamp: Time,
                   frame_id: str = 'base_link') -> PoseStamped:
    """Build a PoseStamped of a position (3,) m and a rotation (3, 3) (identity if ``None``)."""
    msg = PoseStamped()
    msg.header = Header(stamp=stamp, frame_id=frame_id)
    msg.pose.position = Point(x=float(position[0]), y=float(position[1]),
                              z=float(position[2]))
    msg.pose.orientation = matrix_to_quaternion(np.eye(3) if rotation is None else rotation)
    return msg


# --- /obstacles ----------------------------------------------------------------------------------

def ellipsoid_to_marker(obstacle: Ellipsoid, marker_id: int, stamp: Time, ns: str = 'obstacles',
                        frame_id: str = 'base_link') -> Marker:
    """SPHERE marker (ADD) drawing ``obstacle``: pose = centre, scale = diameters."""
    marker = Marker()
    marker.header = Header(stamp=stamp, frame_id=frame_id)
    marker.ns = ns
    marker.id = int(marker_id)
    marker.type = Marker.SPHERE
    marker.action = Marker.ADD
    marker.pose.position = Point(x=float(obstacle.center[0]), y=float(obstacle.center[1]),
                                 z=float(obstacle.center[2]))
    marker.pose.orientation = matrix_to_quaternion(obstacle.rotation)
    marker.scale.x, marker.scale.y, marker.scale.z = (float(2.0 * a) for a in obstacle.semi_axes)
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = 0.9, 0.2, 0.2, 0.6
    return marker


def delete_marker(ns: str, marker_id: int, stamp: Time, frame_id: str = 'base_link') -> Marker:
    """DELETE marker for ``ns``/``marker_id``."""
    marker = Marker()
    marker.header = Header(stamp=stamp, frame_id=frame_id)
    marker.ns = ns
    marker.id = int(marker_id)
    marker.action = Marker.DELETE
    return marker


class MarkerRecord(NamedTuple):
    """The fields of a Marker that ``ObstacleTracker`` reads, as plain Python values.

    Read from a message (:func:`marker_records`) or straight from its serialized bytes
    (``hqp_dmp.input_checks.read_marker_array``): building the rclpy message objects costs more
    than everything the tracker does with them.

    Attributes:
        ns: the marker's namespace.
        marker_id: its id; ``ns/id`` is the obstacle's key.
        frame_id: ``header.frame_id``.
        stamp: ``header.stamp``, s.
        marker_type: ``Marker.type``.
        action: ``Marker.action``.
        geometry: ``pose.position`` x, y, z (m), ``pose.orientation`` x, y, z, w, ``scale`` x,
            y, z (m), in the order they are serialized: 10 floats, compared as a whole to tell
            an unchanged obstacle.
        lifetime: ``lifetime``, s.
    """

    ns: str
    marker_id: int
    frame_id: str
    stamp: float
    marker_type: int
    action: int
    geometry: tuple[float, ...]
    lifetime: float


def marker_records(msg: MarkerArray) -> list[MarkerRecord]:
    """Return the markers of ``msg`` as ``MarkerRecord`` values, in order."""
    records = []
    for m in msg.markers:
        p, o, s = m.pose.position, m.pose.orientation, m.scale
        geometry = tuple(float(v) for v in (p.x, p.y, p.z, o.x, o.y, o.z, o.w, s.x, s.y, s.z))
        records.append(MarkerRecord(m.ns, m.id, m.header.frame_id,
                                    stamp_to_seconds(m.header.stamp), m.type, m.action,
                                    geometry, stamp_to_seconds(m.lifetime)))
    return records


#: Fewest stamped poses, and shortest stamp span, s, over which a velocity is estimated.
MIN_SAMPLES = 3
MIN_SPAN = 0.1
#: Longest age, s, an untrusted obstacle's margin covers at ``max_obstacle_speed``: a 20 Hz
#: stream with 50 ms of latency. Older, it is taken to have stopped, as any unrefreshed obstacle.
UNTRUSTED_AGE = 0.1


def _derived(obstacle: Ellipsoid, **values: object) -> Ellipsoid:
    """Return ``obstacle`` with some of centre (3,) m, velocity (3,) m/s, margin m replaced.

    The values come from poses ``Ellipsoid`` has already validated, so its checks (which cost
    more than the rest of a tick's obstacle handling) are not run again.
    """
    derived = copy.copy(obstacle)
    for name, value in values.items():
        object.__setattr__(derived, name, np.ascontiguousarray(value, dtype=float)
                           if name != 'margin' else float(value))
    return derived


@dataclass
class _Tracked:
    """One marker's state: its shape, its stamped centres and the velocity estimate."""

    obstacle: Ellipsoid
    received: float
    expires: float | None
    times: list[float] = field(default_factory=list)
    centers: list[np.ndarray] = field(default_factory=list)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    untrusted_until: float = -math.inf
    static: Ellipsoid | None = None
    #: The ``MarkerRecord.geometry`` that ``obstacle`` was built from.
    geometry: tuple[float, ...] = ()
    #: No velocity, and every centre in the window is the last one: a further pose of that same
    #: centre changes nothing but the window (the fit of equal centres is zero).
    still: bool = True

    @property
    def stamp(self) -> float:
        """Stamp of the newest pose, s."""
        return self.times[-1]


@dataclass
class ObstacleTracker:
    """The current set of ellipsoid obstacles, kept from a stream of MarkerArray messages.

    Markers are keyed by ``ns/id`` as RViz keys them: ADD (= MODIFY) inserts or replaces, DELETE
    removes one, DELETEALL removes every marker (only those of its ``ns`` when one is given; an
    empty ns clears all). Only SPHERE markers describe obstacles (centre = pose, scale = diameters,
    so semi-axes = scale / 2, orientation = the ellipsoid's axes). A marker with a non-zero
    ``lifetime`` vanishes when it has not been received again within it (counted from receipt,
    as RViz does, so that a publisher on another clock does not make obstacles vanish).

    Time comes from the marker's ``header.stamp``, not from when it arrived: transport and
    executor delays say nothing about how the obstacle moves. **A zero stamp means "now"** (the
    ``now`` of ``apply``), for publishers that do not stamp. A marker stamped before the newest
    pose of its key is refused (out of order).

    The model is static: an obstacle is held where it was seen, at the mean of the poses in its
    window (detector noise averages out; a displacement too small to be a motion enters over the
    window, and a jump restarts the window at once). A velocity is estimated only from
    a window of stamped poses (``velocity_window`` s, at least ``MIN_SAMPLES`` poses over
    ``MIN_SPAN`` s) by a least-squares line, with noise rejected twice: a fitted displacement over
    the window below ``deadband`` is no motion, and the estimate changes by at most
    ``max_acceleration`` per second of stamps. The velocity is used in Eq. 3.12's obstacle term,
    and the pose of a moving obstacle is its last one, never extrapolated: instead it carries a
    ``margin`` of its speed times its age (``now`` less its stamp), the distance it may have
    travelled since it was seen. An estimate that cannot be trusted (faster than
    ``max_obstacle_speed``, or a pose that jumps farther from the prediction than ``deadband``
    plus ``max_obstacle_speed`` times the stamp step) falls back to static, for
    ``velocity_window`` after it, with a margin of ``deadband`` plus ``max_obstacle_speed`` times
    its age (at most ``UNTRUSTED_AGE``). An obstacle not refreshed within ``velocity_window`` is
    taken to have stopped (publishers of static obstacles often publish only on change): its
    velocity is dropped and its margin stays at what it had grown to.

    With ``estimate_velocity`` off (the simulation's ground truth) obstacles are exactly where
    the markers put them, held between updates, with no velocity and no margin.

    Attributes:
        frame_id: the frame obstacles must be given in (an empty frame means this one).
        velocity_window: span of stamps, s, over which a velocity is estimated.
        estimate_velocity: estimate velocities and margins (off: poses only).
        max_obstacle_speed: fastest obstacle believed, m/s.
        max_acceleration: largest change of the velocity estimate, m/s^2.
        deadband: displacement over the window, m, below which an obstacle is static.
        rejected: counts of refused markers by reason (shown in ``/hqp/status``).
    """

    frame_id: str = 'base_link'
    velocity_window: float = 0.5
    estimate_velocity: bool = True
    max_obstacle_speed: float = 1.0
    max_acceleration: float = 3.0
    deadband: float = 0.02
    rejected: dict[str, int] = field(default_factory=dict)
    _tracked: dict[str, _Tracked] = field(default_factory=dict)
    #: Bumped by every message applied; ``obstacles`` reuses its last list while it holds.
    _version: int = 0
    _cache: tuple[int, float, float, list[Ellipsoid]] | None = None

    def __post_init__(self) -> None:
        for name in ('velocity_window', 'max_obstacle_speed', 'max_acceleration', 'deadband'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')

    def _reject(self, reason: str) -> str:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return reason

    def apply(self, msg: MarkerArray, now: float) -> list[str]:
        """Update the obstacle set from one MarkerArray received at ``now``.

        Args:
            msg: the markers, applied in order.
            now: receive time, s, on the caller's clock: the time of zero-stamped markers, and
                the start of lifetimes.

        Returns:
            One reason per refused marker (empty when all were applied).
        """
        return self.apply_records(marker_records(msg), now)

    def apply_records(self, records: Sequence[MarkerRecord], now: float) -> list[str]:
        """Update the obstacle set from the markers of one message, as ``apply`` does.

        Args:
            records: the markers (:func:`marker_records`), applied in order.
            now: receive time, s (see ``apply``).

        Returns:
            One reason per refused marker (empty when all were applied).
        """
        self._version += 1
        problems: list[str] = []
        for marker in records:
            key = f'{marker.ns}/{marker.marker_id}'
            if marker.action == Marker.DELETEALL:
                self._tracked = {k: v for k, v in self._tracked.items()
                                 if marker.ns and not k.startswith(marker.ns + '/')}
                continue
            if marker.action == Marker.DELETE:
                self._tracked.pop(key, None)
                continue
            if marker.action != Marker.ADD:
                problems.append(self._reject(f'marker {key}: unknown action {marker.action}'))
                continue
            if marker.marker_type != Marker.SPHERE:
                problems.append(self._reject(
                    f'marker {key}: type {marker.marker_type} is not SPHERE ({Marker.SPHERE})'))
                continue
            try:
                check_frame(marker.frame_id, self.frame_id, f'marker {key}')
                entry = self._tracked.get(key)
                # An unchanged pose and scale is the obstacle already built (and checked).
                obstacle = (entry.obstacle if entry is not None
                            and entry.geometry == marker.geometry
                            else self._ellipsoid(marker.geometry, key))
                self._update(key, obstacle, marker.stamp or now, now, marker.lifetime,
                             marker.geometry)
            except ValueError as error:
                problems.append(self._reject(str(error)))
        return problems

    @staticmethod
    def _ellipsoid(geometry: tuple[float, ...], key: str) -> Ellipsoid:
        center = as_point(geometry[0:3], f'marker {key} position')
        scale = as_point(geometry[7:10], f'marker {key} scale')
        if np.any(scale <= 0.0):
            raise ValueError(f'marker {key}: scale must be > 0, got {scale}')
        rotation = quaternion_matrix(geometry[3:7])
        return Ellipsoid(center=center, semi_axes=scale / 2.0, rotation=rotation, name=key)

    def _update(self, key: str, obstacle: Ellipsoid, stamp: float, now: float,
                lifetime: float, geometry: tuple[float, ...] = ()) -> None:
        """Add the pose of ``key`` stamped ``stamp`` (s) and re-estimate its velocity."""
        expires = now + lifetime if lifetime > 0.0 else None
        entry = self._tracked.get(key)
        if entry is not None and stamp < entry.stamp:
            raise ValueError(f'marker {key}: stamped {stamp:.6f} s, before its last pose at '
                             f'{entry.stamp:.6f} s (out of order)')
        if entry is None or stamp - entry.stamp > self.velocity_window:
            # New, or back after a gap: nothing is known of how it moved meanwhile.
            self._tracked[key] = _Tracked(obstacle, now, expires, [stamp], [obstacle.center],
                                          geometry=geometry)
            return
        same = obstacle is entry.obstacle
        entry.obstacle, entry.received, entry.expires = obstacle, now, expires
        entry.geometry = geometry
        if same and entry.still and self.estimate_velocity:
            # The same centre again, at rest: the fit below would give zero once more; only the
            # window moves on (and the window's mean, ``static``, stays what it is).
            if stamp != entry.stamp:
                entry.times.append(stamp)
                entry.centers.append(obstacle.center)
                start = bisect.bisect_left(entry.times, stamp - self.velocity_window)
                del entry.times[:start], entry.centers[:start]
            return
        entry.static = None
        entry.still = False
        if stamp == entry.stamp:
            entry.centers[-1] = obstacle.center
            return
        if not self.estimate_velocity:
            entry.times, entry.centers = [stamp], [obstacle.center]
            return
        step = stamp - entry.stamp
        predicted = entry.centers[-1] + entry.velocity * step
        if np.linalg.norm(obstacle.center - predicted) > (self.deadband
                                                          + self.max_obstacle_speed * step):
            # Faster than any obstacle believed: a re-detection elsewhere, not a velocity.
            entry.times, entry.centers = [stamp], [obstacle.center]
            entry.velocity = np.zeros(3)
            entry.untrusted_until = stamp + self.velocity_window
            entry.still = True
            return
        entry.times.append(stamp)
        entry.centers.append(obstacle.center)
        start = bisect.bisect_left(entry.times, stamp - self.velocity_window)
        del entry.times[:start], entry.centers[:start]
        fitted = self._fit(entry.times, entry.centers)
        if float(np.linalg.norm(fitted)) > self.max_obstacle_speed:
            entry.velocity = np.zeros(3)
            entry.untrusted_until = stamp + self.velocity_window
        else:
            change = fitted - entry.velocity
            limit = self.max_acceleration * step
            norm = float(np.linalg.norm(change))
            entry.velocity = entry.velocity + (change if norm <= limit
                                               else change * (limit / norm))
        last = entry.centers[-1]
        entry.still = not entry.velocity.any() and all(
            c is last or np.array_equal(c, last) for c in entry.centers)

    def _fit(self, times: list[float], centers: list[np.ndarray]) -> np.ndarray:
        """Least-squares velocity (3,) m/s of stamped centres, zero within the deadband."""
        span = times[-1] - times[0]
        if len(times) < MIN_SAMPLES or span < MIN_SPAN:
            return np.zeros(3)
        t = np.asarray(times) - times[0]
        t -= t.mean()
        c = np.asarray(centers)
        velocity = (t @ (c - c.mean(axis=0))) / float(t @ t)
        if float(np.linalg.norm(velocity)) * span < self.deadband:
            return np.zeros(3)
        return velocity

    def obstacles(self, now: float) -> list[Ellipsoid]:
        """Return the obstacles in effect at ``now`` (expired lifetimes dropped), by name.

        Each is at its last pose, with its velocity estimate and the margin its age calls for
        (see the class). While no message is applied and nothing in the set depends on ``now``
        (no velocity, margin or lifetime running out), the same list is returned again, so that
        the caller can tell an unchanged set by identity: do not modify it.
        """
        cache = self._cache
        if cache is not None and cache[0] == self._version and cache[1] <= now < cache[2]:
            return cache[3]
        self._tracked = {k: v for k, v in self._tracked.items()
                         if v.expires is None or v.expires >= now}
        result = []
        # Until when the result stays what it is: the next lifetime to run out, or now when an
        # obstacle's velocity or margin depends on the time.
        valid_until = math.inf
        for key in sorted(self._tracked):
            entry = self._tracked[key]
            if entry.expires is not None:
                valid_until = min(valid_until, entry.expires)
            if not self.estimate_velocity:
                result.append(entry.obstacle)
                continue
            age = min(max(now - entry.stamp, 0.0), self.velocity_window)
            stopped = now - entry.stamp > self.velocity_window
            if now <= entry.untrusted_until:
                velocity = np.zeros(3)
                margin = self.deadband + self.max_obstacle_speed * min(age, UNTRUSTED_AGE)
                valid_until = now
            elif not entry.velocity.any():
                # Static: the window's mean pose, so that detector noise averages out; the same
                # object until the next pose, as the obstacle does not change in between.
                if entry.static is None:
                    entry.static = (entry.obstacle if len(entry.centers) == 1 or entry.still
                                    else _derived(entry.obstacle,
                                                  center=np.mean(entry.centers, axis=0)))
                result.append(entry.static)
                continue
            else:
                velocity = np.zeros(3) if stopped else entry.velocity
                margin = float(np.linalg.norm(entry.velocity)) * age
                valid_until = now
            result.append(_derived(entry.obstacle, velocity=velocity, margin=margin))
        self._cache = (self._version, now, valid_until, result)
        return result

    def __len__(self) -> int:
        """Count the obstacles held (including ones whose lifetime may have run out)."""
        return len(self._tracked)
