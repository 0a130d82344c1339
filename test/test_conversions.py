"""Message conversions: joint states by name, targets, poses, obstacle markers."""

from builtin_interfaces.msg import Duration, Time
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp_ros import conversions
from hqp_dmp_ros.input_checks import read_marker_array
from hqp_dmp_ros.obstacle_tracker import ObstacleTracker
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

NAMES = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
         'wrist_2_joint', 'wrist_3_joint']


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def test_joint_state_is_read_by_name_in_any_order() -> None:
    rng = np.random.default_rng(1)
    q = rng.uniform(-3, 3, 6)
    qdot = rng.uniform(-1, 1, 6)
    order = rng.permutation(6)
    msg = JointState(name=[NAMES[i] for i in order] + ['gripper_joint'],
                     position=[float(q[i]) for i in order] + [0.5],
                     velocity=[float(qdot[i]) for i in order] + [0.0])
    got_q, got_qdot = conversions.joint_state_to_arrays(msg, NAMES)
    np.testing.assert_array_equal(got_q, q)
    np.testing.assert_array_equal(got_qdot, qdot)


def test_joint_state_without_velocities() -> None:
    msg = JointState(name=NAMES, position=[0.1 * i for i in range(6)])
    q, qdot = conversions.joint_state_to_arrays(msg, NAMES)
    assert qdot is None
    np.testing.assert_allclose(q, [0.1 * i for i in range(6)])


@pytest.mark.parametrize('msg, message', [
    (JointState(name=NAMES[:5], position=[0.0] * 5), 'lacks joints'),
    (JointState(name=NAMES, position=[0.0] * 5), 'positions'),
    (JointState(name=NAMES, position=[0.0] * 6, velocity=[0.0] * 3), 'velocities'),
    (JointState(name=NAMES, position=[0.0] * 5 + [float('nan')]), 'not finite'),
    (JointState(name=NAMES, position=[0.0] * 6, velocity=[float('inf')] + [0.0] * 5),
     'not finite'),
    (JointState(name=NAMES + [NAMES[0]], position=[0.0] * 7), 'repeats'),
])
def test_bad_joint_states_are_refused(msg: JointState, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        conversions.joint_state_to_arrays(msg, NAMES)


def test_joint_state_round_trip() -> None:
    q = np.linspace(-1, 1, 6)
    msg = conversions.arrays_to_joint_state(NAMES, q, -q, conversions.seconds_to_stamp(1.25))
    assert conversions.stamp_to_seconds(msg.header.stamp) == 1.25
    got_q, got_qdot = conversions.joint_state_to_arrays(msg, NAMES)
    np.testing.assert_array_equal(got_q, q)
    np.testing.assert_array_equal(got_qdot, -q)


def test_stamp_conversion_is_exact_on_control_periods() -> None:
    for k in (0, 1, 7, 100, 12345):
        stamp = conversions.seconds_to_stamp(k * 0.01)
        assert stamp.sec * 1_000_000_000 + stamp.nanosec == k * 10_000_000


def test_target_round_trip_and_checks() -> None:
    p, v, a = np.array([0.5, -0.2, 0.3]), np.array([0.1, 0.0, -0.1]), np.array([0.0, 1.0, 2.0])
    msg = conversions.target_to_msg(p, v, a, conversions.seconds_to_stamp(2.0))
    assert msg.joint_names == ['tool0'] and len(msg.points) == 1
    got = conversions.msg_to_target(msg)
    for want, have in zip((p, v, a), got):
        np.testing.assert_array_equal(have, want)
    msg.points[0].velocities = []
    msg.points[0].accelerations = []
    _, v0, a0 = conversions.msg_to_target(msg)
    assert not v0.any() and not a0.any()
    msg.header.frame_id = 'world'
    with pytest.raises(ValueError, match='frame'):
        conversions.msg_to_target(msg)
    msg.header.frame_id = 'base_link'
    msg.points[0].transforms[0].translation.x = float('nan')
    with pytest.raises(ValueError, match='not finite'):
        conversions.msg_to_target(msg)
    msg.points = []
    with pytest.raises(ValueError, match='no point'):
        conversions.msg_to_target(msg)


def test_rotation_quaternion_round_trip() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        rotation = _random_rotation(rng)
        quaternion = conversions.matrix_to_quaternion(rotation)
        np.testing.assert_allclose(conversions.quaternion_to_matrix(quaternion), rotation,
                                   atol=1e-12)
    zero = conversions.Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    assert np.array_equal(conversions.quaternion_to_matrix(zero), np.eye(3))


def test_pose_and_point_round_trip() -> None:
    rng = np.random.default_rng(3)
    rotation = _random_rotation(rng)
    position = rng.normal(size=3)
    pose = conversions.arrays_to_pose(position, rotation, conversions.seconds_to_stamp(0.5))
    got_p, got_r = conversions.pose_to_arrays(pose)
    np.testing.assert_array_equal(got_p, position)
    np.testing.assert_allclose(got_r, rotation, atol=1e-12)
    point = conversions.array_to_point(position, conversions.seconds_to_stamp(0.5))
    np.testing.assert_array_equal(conversions.point_to_array(point), position)
    point.header.frame_id = 'camera'
    with pytest.raises(ValueError, match='camera'):
        conversions.point_to_array(point)


def _markers(*markers: Marker) -> MarkerArray:
    return MarkerArray(markers=list(markers))


def test_marker_becomes_the_ellipsoid_it_draws() -> None:
    rng = np.random.default_rng(4)
    rotation = _random_rotation(rng)
    obstacle = Ellipsoid(center=[0.1, 0.9, -0.1], semi_axes=[0.3, 0.2, 0.1], rotation=rotation)
    tracker = ObstacleTracker()
    marker = conversions.ellipsoid_to_marker(obstacle, 3, conversions.seconds_to_stamp(0.0),
                                             ns='user')
    assert (marker.scale.x, marker.scale.y, marker.scale.z) == pytest.approx((0.6, 0.4, 0.2))
    assert tracker.apply(_markers(marker), now=0.0) == []
    (got,) = tracker.obstacles(0.0)
    assert got.name == 'user/3'
    np.testing.assert_allclose(got.center, obstacle.center)
    np.testing.assert_allclose(got.semi_axes, obstacle.semi_axes)
    np.testing.assert_allclose(got.rotation, rotation, atol=1e-12)
    assert not got.velocity.any()
    # The same from the serialized message, as the controller reads it.
    records, _ = read_marker_array(serialize_message(_markers(marker)), 1)
    serialized = ObstacleTracker()
    assert serialized.apply_records(records, now=0.0) == []
    (same,) = serialized.obstacles(0.0)
    for field in ('center', 'semi_axes', 'rotation'):
        assert np.array_equal(getattr(same, field), getattr(got, field)), field


def test_marker_velocity_from_successive_poses() -> None:
    tracker = ObstacleTracker(velocity_window=0.5)
    stamp = conversions.seconds_to_stamp(0.0)
    for k in range(5):
        sphere = Ellipsoid.sphere([0.3 * 0.1 * k, 1.0, 0.0], 0.2)
        tracker.apply(_markers(conversions.ellipsoid_to_marker(sphere, 0, stamp)), now=0.1 * k)
    (moving,) = tracker.obstacles(0.4)
    np.testing.assert_allclose(moving.velocity, [0.3, 0.0, 0.0], atol=1e-9)
    # Not refreshed for longer than the window: the publisher has stopped moving it.
    (stopped,) = tracker.obstacles(1.0)
    assert not stopped.velocity.any()
    # Re-published far away after a long gap: a jump, not a velocity.
    far = Ellipsoid.sphere([5.0, 1.0, 0.0], 0.2)
    tracker.apply(_markers(conversions.ellipsoid_to_marker(far, 0, stamp)), now=3.0)
    assert not tracker.obstacles(3.0)[0].velocity.any()


def test_delete_deleteall_and_namespaces() -> None:
    tracker = ObstacleTracker()
    stamp = conversions.seconds_to_stamp(0.0)
    sphere = Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2)
    markers = [conversions.ellipsoid_to_marker(sphere, i, stamp, ns=ns)
               for ns in ('a', 'b') for i in range(3)]
    tracker.apply(_markers(*markers), now=0.0)
    assert [o.name for o in tracker.obstacles(0.0)] == ['a/0', 'a/1', 'a/2', 'b/0', 'b/1', 'b/2']
    tracker.apply(_markers(conversions.delete_marker('a', 1, stamp)), now=0.1)
    assert [o.name for o in tracker.obstacles(0.1)] == ['a/0', 'a/2', 'b/0', 'b/1', 'b/2']
    tracker.apply(_markers(Marker(ns='b', action=Marker.DELETEALL)), now=0.2)
    assert [o.name for o in tracker.obstacles(0.2)] == ['a/0', 'a/2']
    tracker.apply(_markers(Marker(action=Marker.DELETEALL), markers[5]), now=0.3)
    assert [o.name for o in tracker.obstacles(0.3)] == ['b/2']


def test_lifetime_expires_unrefreshed_markers() -> None:
    tracker = ObstacleTracker()
    marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 0,
                                             conversions.seconds_to_stamp(0.0))
    marker.lifetime = Duration(sec=0, nanosec=500_000_000)
    tracker.apply(_markers(marker), now=1.0)
    assert len(tracker.obstacles(1.4)) == 1
    assert tracker.obstacles(1.6) == []


def test_bad_markers_are_refused_and_counted() -> None:
    tracker = ObstacleTracker()
    stamp = conversions.seconds_to_stamp(0.0)
    good = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 0, stamp)
    cube = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 1, stamp)
    cube.type = Marker.CUBE
    flat = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 2, stamp)
    flat.scale.z = 0.0
    nan = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 3, stamp)
    nan.pose.position.x = float('nan')
    elsewhere = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 4, stamp)
    elsewhere.header.frame_id = 'map'
    problems = tracker.apply(_markers(good, cube, flat, nan, elsewhere), now=0.0)
    assert len(problems) == 4
    assert any('SPHERE' in p for p in problems)
    assert any('scale' in p for p in problems)
    assert any('not finite' in p for p in problems)
    assert any("'map'" in p for p in problems)
    assert sum(tracker.rejected.values()) == 4
    assert [o.name for o in tracker.obstacles(0.0)] == ['obstacles/0']


def test_a_refilled_target_message_equals_a_fresh_one() -> None:
    # The DMP node refills one message a tick: whatever target it held (an orientation and
    # angular rates included), it must serialize as target_to_msg's message of the new target.
    rng = np.random.default_rng(5)
    reused = conversions.target_to_msg(np.zeros(3), np.zeros(3), np.zeros(3), Time(sec=3))
    for k in range(40):
        vectors = [rng.normal(size=3) for _ in range(3)]
        rotation = ((rng.normal(size=4), rng.normal(size=3), rng.normal(size=3)) if k % 2
                    else (None, None, None))
        frame = 'base_link' if k % 3 else 'world'
        when = Time(sec=k, nanosec=11 * k)
        fresh = conversions.target_to_msg(*vectors, when, frame, *rotation)
        refilled = conversions.fill_target_msg(reused, *vectors, when, frame, *rotation)
        assert refilled is reused
        assert serialize_message(refilled) == serialize_message(fresh)
        assert refilled == fresh
