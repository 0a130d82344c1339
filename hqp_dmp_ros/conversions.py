"""Conversions between ROS messages and the arrays and obstacles the cores use.

Everything here is a function of its arguments: no node, no clock, no state (the obstacle
tracker, which keeps state, is ``hqp_dmp_ros.obstacle_tracker``). Times are float seconds (sim
time or wall time, whichever clock the calling node uses); positions are metres in base_link;
joint values are radians and rad/s in the UR driver's joint order unless a function says
otherwise.
"""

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
    msg.header = Header(frame_id=frame_id)
    msg.joint_names = [END_EFFECTOR_JOINT]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform()]
    point.velocities = [Twist()]
    point.accelerations = [Twist()]
    point.time_from_start = Duration(sec=0, nanosec=0)
    msg.points = [point]
    return fill_target_msg(msg, position, velocity, acceleration, stamp, frame_id, orientation,
                           angular_velocity, angular_acceleration)


def fill_target_msg(msg: MultiDOFJointTrajectory, position: np.ndarray, velocity: np.ndarray,
                    acceleration: np.ndarray, stamp: Time, frame_id: str = 'base_link',
                    orientation: np.ndarray | None = None,
                    angular_velocity: np.ndarray | None = None,
                    angular_acceleration: np.ndarray | None = None) -> MultiDOFJointTrajectory:
    """Write a target into ``msg``, a message of ``target_to_msg``'s, and return it.

    The message then equals what ``target_to_msg`` returns for the same arguments, whatever
    target it held: a publisher that sends one target a tick keeps one message instead of
    building seven (its subscribers read each message within the tick it is published in).

    Args:
        msg: a message ``target_to_msg`` returned (one point, one transform, twist and accel).
        position: (3,) m in ``frame_id``.
        velocity: (3,) m/s.
        acceleration: (3,) m/s².
        stamp: header stamp (the time the target is for).
        frame_id: frame of the vectors.
        orientation: (4,) tool orientation x, y, z, w; None writes the identity.
        angular_velocity: (3,) rad/s in ``frame_id`` (None: zero).
        angular_acceleration: (3,) rad/s² (None: zero).

    Returns:
        ``msg``.
    """
    header = msg.header
    header.stamp = stamp
    header.frame_id = frame_id
    point = msg.points[0]
    transform = point.transforms[0]
    t = transform.translation
    t.x, t.y, t.z = (float(v) for v in position)
    r = transform.rotation
    r.x, r.y, r.z, r.w = ((0.0, 0.0, 0.0, 1.0) if orientation is None
                          else (float(v) for v in orientation))
    for twist, linear, angular in ((point.velocities[0], velocity, angular_velocity),
                                   (point.accelerations[0], acceleration,
                                    angular_acceleration)):
        lin = twist.linear
        lin.x, lin.y, lin.z = (float(v) for v in linear)
        ang = twist.angular
        ang.x, ang.y, ang.z = ((0.0, 0.0, 0.0) if angular is None
                               else (float(v) for v in angular))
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
    (``hqp_dmp_ros.marker_cdr.read_marker_array``): building the rclpy message objects costs more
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


def marker_records(msg: MarkerArray, limit: int | None = None) -> list[MarkerRecord]:
    """Return the markers of ``msg`` (the first ``limit``, if given) as ``MarkerRecord`` values.

    Every field of an rclpy message is a Python property: each is read once, and the stamps'
    seconds are ``stamp_to_seconds``'s sum written out, since this runs for every marker of
    every message in the controller and the DMP node.
    """
    records = []
    for m in msg.markers[:limit]:
        header, pose, s = m.header, m.pose, m.scale
        p, o, stamp, lifetime = pose.position, pose.orientation, header.stamp, m.lifetime
        records.append(MarkerRecord(
            m.ns, m.id, header.frame_id, stamp.sec + stamp.nanosec * 1e-9, m.type, m.action,
            (float(p.x), float(p.y), float(p.z), float(o.x), float(o.y), float(o.z),
             float(o.w), float(s.x), float(s.y), float(s.z)),
            lifetime.sec + lifetime.nanosec * 1e-9))
    return records
