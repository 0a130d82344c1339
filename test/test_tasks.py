"""Task rows (thesis ch. 3) on hand-computed cases and against finite differences on the UR10."""

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.fields import attractive_field
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import segment_closest_point, UR10Model
from hqp_controller.segment_distance import segment_distance
from hqp_controller.tasks.base import Rows
from hqp_controller.tasks.collision_avoidance import collision_avoidance, segment_avoidance
from hqp_controller.tasks.field import field_task
from hqp_controller.tasks.joint_bounds import joint_bounds
from hqp_controller.tasks.posture import posture
from hqp_controller.tasks.reference import trajectory_tracking
from hqp_controller.tasks.workspace import workspace_box
import numpy as np
import pytest
import task_oracles as oracles

J_XYZ = np.eye(3, 6)  # a point moving with the first three joint velocities


@pytest.fixture(scope='module')
def robot() -> UR10Model:
    return UR10Model()


def test_joint_position_bounds_eq_3_5():
    rows = oracles.joint_position_bounds(np.zeros(6), -np.ones(6), 2.0 * np.ones(6), 0.5, 0.01)
    np.testing.assert_array_equal(rows.A, np.eye(6))
    np.testing.assert_allclose(rows.lower, -50.0)
    np.testing.assert_allclose(rows.upper, 100.0)


def test_velocity_and_acceleration_bounds_eq_3_6_3_7():
    velocity = oracles.joint_velocity_bounds(np.full(6, 2.0))
    np.testing.assert_allclose(velocity.lower, -2.0)
    np.testing.assert_allclose(velocity.upper, 2.0)
    acceleration = oracles.joint_acceleration_bounds(np.ones(6), np.full(6, 5.0), 0.01)
    np.testing.assert_allclose(acceleration.lower, 0.95)
    np.testing.assert_allclose(acceleration.upper, 1.05)


def test_safety_bounds_intersect_and_never_empty():
    dt, q_max = 0.01, np.ones(6)
    acceleration = oracles.joint_acceleration_bounds(np.zeros(6), np.full(6, 5.0), dt)
    velocity = oracles.joint_velocity_bounds(np.full(6, 2.0))
    # Inside the limits: the acceleration window is the tightest.
    inside = oracles.joint_position_bounds(np.zeros(6), -q_max, q_max, 0.5, dt)
    rows = oracles.safety_bounds([acceleration, velocity, inside])
    np.testing.assert_allclose(rows.lower, -0.05)
    np.testing.assert_allclose(rows.upper, 0.05)
    # 0.1 rad beyond q_max: Eq. 3.5 asks for qd <= -5 rad/s, the acceleration allows -0.05.
    outside = oracles.joint_position_bounds(q_max + 0.1, -q_max, q_max, 0.5, dt)
    rows = oracles.safety_bounds([acceleration, velocity, outside])
    np.testing.assert_allclose(rows.lower, -0.05)
    np.testing.assert_allclose(rows.upper, -0.05)
    assert np.all(rows.lower <= rows.upper)
    # Near q_max the position bound is the tightest one above.
    near = oracles.joint_position_bounds(q_max - 1e-4, -q_max, q_max, 0.5, dt)
    rows = oracles.safety_bounds([acceleration, velocity, near])
    np.testing.assert_allclose(rows.upper, 0.005)


def test_joint_bounds_is_safety_bounds_in_one_pass():
    rng = np.random.default_rng(5)
    q_min, q_max = -np.ones(6), np.ones(6)
    qd_max, qdd_max, dt = np.full(6, 2.0), np.full(6, 5.0), 0.01
    for _ in range(50):
        q = rng.uniform(-1.5, 1.5, 6)
        previous = rng.uniform(-2.0, 2.0, 6)
        for flags in [(True, True, True), (True, False, True), (False, True, False)]:
            parts = []
            if flags[2]:
                parts.append(oracles.joint_acceleration_bounds(previous, qdd_max, dt))
            if flags[1]:
                parts.append(oracles.joint_velocity_bounds(qd_max))
            if flags[0]:
                parts.append(oracles.joint_position_bounds(q, q_min, q_max, 0.3, dt))
            expected = oracles.safety_bounds(parts)
            fast = joint_bounds(q, previous, q_min, q_max, qd_max, qdd_max, 0.3, dt,
                                *flags)
            np.testing.assert_allclose(fast.lower, expected.lower)
            np.testing.assert_allclose(fast.upper, expected.upper)
            assert np.all(fast.lower <= fast.upper)
    with pytest.raises(ValueError):
        joint_bounds(q, previous, q_min, q_max, qd_max, qdd_max, 0.3, dt, False, False,
                     False)


def test_workspace_box_eq_3_9():
    rows = workspace_box(np.array([0.1, 0.0, 0.0]), J_XYZ, -np.ones(3), np.ones(3), 0.1,
                         0.01)
    np.testing.assert_allclose(rows.lower, [-11.0, -10.0, -10.0])
    np.testing.assert_allclose(rows.upper, [9.0, 10.0, 10.0])
    with pytest.raises(ValueError):
        workspace_box(np.zeros(3), J_XYZ, np.ones(3), -np.ones(3), 0.1, 0.01)


def test_trajectory_tracking_eq_3_4():
    rows = trajectory_tracking(np.zeros(3), J_XYZ, np.array([1.0, 0.0, -2.0]),
                               np.array([0.0, 0.5, 0.0]), 4.0)
    np.testing.assert_allclose(rows.lower, [2.0, 0.5, -4.0])
    np.testing.assert_array_equal(rows.lower, rows.upper)
    with pytest.raises(ValueError):
        trajectory_tracking(np.zeros(3), J_XYZ, np.zeros(3), np.zeros(3), -1.0)


def test_attractive_fields_eq_4_4_4_5():
    error = np.array([3.0, 4.0, 0.0])
    np.testing.assert_allclose(attractive_field(error, 2.0, 'paraboloidal'), 2.0 * error)
    np.testing.assert_allclose(attractive_field(error, 2.0, 'conical'), 2.0 * error / 5.0)
    # Combined: conical beyond the radius, scaled to meet the paraboloid continuously.
    np.testing.assert_allclose(attractive_field(error, 2.0, 'combined', radius=1.0),
                               2.0 * error / 5.0)
    small = np.array([0.0, 0.3, 0.0])
    np.testing.assert_allclose(attractive_field(small, 2.0, 'combined', radius=0.5),
                               2.0 * small)
    radius = 0.5
    on_either_side = [attractive_field(np.array([radius + s, 0.0, 0.0]), 2.0, 'combined',
                                       radius) for s in (-1e-9, 1e-9)]
    np.testing.assert_allclose(on_either_side[0], on_either_side[1], atol=1e-8)
    np.testing.assert_array_equal(attractive_field(np.zeros(3), 1.0, 'conical'),
                                  np.zeros(3))
    with pytest.raises(ValueError):
        attractive_field(error, 1.0, 'hyperbolic')


def test_point_avoidance_eq_3_11_with_moving_obstacle():
    sphere = Ellipsoid.sphere((0.0, 0.0, 0.0), 0.5, velocity=(0.2, 0.0, 0.0))
    rows = oracles.point_avoidance(np.array([1.0, 0.0, 0.0]), J_XYZ, sphere, margin=0.1,
                                   kappa=0.1, dt=0.01, activation=1.0)
    np.testing.assert_allclose(rows.A, [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    # kappa/dt (d0 - d) + n^T v_o with d = |p - c| = 1, d0 = R + margin = 0.6.
    assert rows.lower[0] == pytest.approx(10.0 * (0.6 - 1.0) + 0.2)
    assert rows.upper[0] == np.inf
    far = oracles.point_avoidance(np.array([3.0, 0.0, 0.0]), J_XYZ, sphere, 0.1, 0.1, 0.01, 1.0)
    assert far.lower[0] == -np.inf and far.size == 1


def test_segment_avoidance_three_cases_of_algorithm_2():
    sphere = Ellipsoid.sphere((0.0, 0.0, 0.0), 0.5)
    j1, j2 = np.eye(3, 6), np.eye(3, 6, k=3)
    gain = 0.1 / 0.01
    # The perpendicular from the centre meets the segment at its middle: Eq. 3.12.
    middle = segment_avoidance(np.array([-1.0, 1.0, 0.0]), np.array([1.0, 1.0, 0.0]), j1,
                               j2, sphere, 0.1, 0.1, 0.01, 1.0)
    np.testing.assert_allclose(middle.A, [[0.0, 0.5, 0.0, 0.0, 0.5, 0.0]])
    assert middle.lower[0] == pytest.approx(gain * (0.1 - 0.5))
    # Beyond p2 (t > 1): Eq. 3.11 on p2, which moves with J2 only.
    after = segment_avoidance(np.array([-2.0, 1.0, 0.0]), np.array([-1.0, 1.0, 0.0]), j1,
                              j2, sphere, 0.1, 0.1, 0.01, 1.0)
    normal = np.array([-1.0, 1.0, 0.0]) / np.sqrt(2.0)
    np.testing.assert_allclose(after.A[0], normal @ j2)
    assert after.lower[0] == pytest.approx(gain * (0.1 - (np.sqrt(2.0) - 0.5)))
    # Before p1 (t < 0): Eq. 3.11 on p1.
    before = segment_avoidance(np.array([1.0, 1.0, 0.0]), np.array([2.0, 1.0, 0.0]), j1,
                               j2, sphere, 0.1, 0.1, 0.01, 1.0)
    np.testing.assert_allclose(before.A[0], np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0) @ j1)


def _random_scene(robot: UR10Model, seed: int):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, 6)
    kin = robot.forward(q)
    index = int(rng.integers(len(kin.segment_radii)))
    middle = 0.5 * (kin.segment_starts[index] + kin.segment_ends[index])
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation *= np.sign(np.linalg.det(rotation))
    obstacle = Ellipsoid(middle + rng.normal(scale=0.3, size=3), rng.uniform(0.05, 0.3, 3),
                         rotation)
    return q, index, obstacle


@pytest.mark.parametrize('seed', range(8))
def test_avoidance_rows_are_the_distance_gradient(robot, seed):
    """n^T J of each row equals d(distance)/dq by finite differences (ellipsoids and spheres)."""
    q, index, obstacle = _random_scene(robot, seed)
    sphere = Ellipsoid.sphere(obstacle.center, float(obstacle.semi_axes[0]))
    for shape in (obstacle, sphere):
        def segment_clearance(x: np.ndarray, shape: Ellipsoid = shape) -> float:
            k = robot.forward(x)
            return segment_distance(k.segment_starts[index], k.segment_ends[index],
                                    shape).distance

        def tool_clearance(x: np.ndarray, shape: Ellipsoid = shape) -> float:
            return ellipsoid_distance(robot.tool_position(x), shape).distance

        kin = robot.forward(q)
        segment_row = segment_avoidance(
            kin.segment_starts[index], kin.segment_ends[index], kin.start_jacobians[index],
            kin.end_jacobians[index], shape, 0.0, 0.1, 0.01, np.inf).A[0]
        tool_row = oracles.point_avoidance(kin.tool_position, kin.tool_jacobian, shape, 0.0, 0.1,
                                           0.01, np.inf).A[0]
        for row, clearance in ((segment_row, segment_clearance), (tool_row, tool_clearance)):
            numeric = np.array([(clearance(q + h) - clearance(q - h)) / 2e-6
                                for h in 1e-6 * np.eye(6)])
            np.testing.assert_allclose(row, numeric, atol=2e-4)


@pytest.mark.parametrize('seed', range(6))
def test_segment_row_is_the_normal_times_the_eq_3_13_jacobian(robot, seed):
    """Inside the segment, n^T J_cl (Eq. 3.13, full) is the row used: the dt terms vanish."""
    rng = np.random.default_rng(100 + seed)
    q = rng.uniform(-np.pi, np.pi, 6)
    kin = robot.forward(q)
    index = int(rng.integers(len(kin.segment_radii)))
    p1, p2 = kin.segment_starts[index], kin.segment_ends[index]
    normal_offset = np.cross(p2 - p1, rng.normal(size=3))
    center = 0.5 * (p1 + p2) + 0.3 * normal_offset / np.linalg.norm(normal_offset)
    sphere = Ellipsoid.sphere(center, 0.1, velocity=rng.normal(size=3))
    closest = segment_closest_point(p1, p2, kin.start_jacobians[index],
                                    kin.end_jacobians[index], center)
    assert closest.case == 'inside'
    rows = segment_avoidance(p1, p2, kin.start_jacobians[index], kin.end_jacobians[index],
                             sphere, 0.05, 0.2, 0.01, np.inf)
    normal = (closest.point - center) / np.linalg.norm(closest.point - center)
    np.testing.assert_allclose(rows.A[0], normal @ closest.jacobian, atol=1e-9)
    # Eq. 3.12's obstacle term: n^T (I - d12 d12^T / |d12|^2) p_o' = n^T p_o' here.
    moving = normal @ (np.eye(3) - closest.point_jacobian) @ sphere.velocity
    distance = np.linalg.norm(closest.point - center) - 0.1
    assert rows.lower[0] == pytest.approx(20.0 * (0.05 - distance) + moving)


@pytest.mark.parametrize('seed', range(6))
def test_segment_ellipsoid_distance_is_the_minimum_along_the_segment(robot, seed):
    _, index, obstacle = _random_scene(robot, seed)
    kin = robot.forward(np.random.default_rng(seed).uniform(-np.pi, np.pi, 6))
    p1, p2 = kin.segment_starts[index], kin.segment_ends[index]
    result = segment_distance(p1, p2, obstacle)
    sampled = min(ellipsoid_distance(p1 + t * (p2 - p1), obstacle).distance
                  for t in np.linspace(0.0, 1.0, 2001))
    assert result.distance <= sampled + 1e-12
    assert result.distance == pytest.approx(sampled, abs=1e-5)
    np.testing.assert_allclose(result.point, p1 + result.t * (p2 - p1))


def test_collision_avoidance_batch_equals_pairwise_rows(robot):
    rng = np.random.default_rng(11)
    q = rng.uniform(-np.pi, np.pi, 6)
    kin = robot.forward(q)
    spheres = [Ellipsoid.sphere(kin.segment_starts[i] + rng.normal(scale=0.2, size=3),
                                rng.uniform(0.05, 0.2), velocity=rng.normal(size=3))
               for i in (0, 3)]
    batch = collision_avoidance(kin, spheres, 0.2, 0.01, safety_distance=0.02,
                                activation=0.5, tool_radius=0.01)
    expected = []
    for sphere in spheres:
        expected.append(oracles.point_avoidance(kin.tool_position, kin.tool_jacobian, sphere,
                                                0.03, 0.2, 0.01, 0.5))
        for i, radius in enumerate(kin.segment_radii):
            expected.append(segment_avoidance(
                kin.segment_starts[i], kin.segment_ends[i], kin.start_jacobians[i],
                kin.end_jacobians[i], sphere, radius + 0.02, 0.2, 0.01, 0.5))
    pairwise = Rows.concatenate(expected)
    assert batch.size == 2 * (1 + len(kin.segment_radii))
    np.testing.assert_allclose(batch.A, pairwise.A, atol=1e-12)
    np.testing.assert_allclose(batch.lower, pairwise.lower, atol=1e-12)
    far = collision_avoidance(kin, [Ellipsoid.sphere((5.0, 5.0, 5.0), 0.1)], 0.2, 0.01)
    assert far.size == 6 and np.all(far.lower == -np.inf)


def test_collision_avoidance_with_ellipsoids_equals_pairwise_rows(robot):
    """Far pairs skipped by the bounding-sphere test are exactly the -inf rows of the pairs."""
    rng = np.random.default_rng(12)
    kin = robot.forward(rng.uniform(-np.pi, np.pi, 6))
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation *= np.sign(np.linalg.det(rotation))
    near = Ellipsoid(kin.segment_ends[1] + [0.0, 0.0, 0.25], (0.3, 0.1, 0.15), rotation)
    far = Ellipsoid(kin.tool_position + [1.0, 1.0, 1.0], (0.3, 0.1, 0.15))
    batch = collision_avoidance(kin, [near, far], 0.2, 0.01, activation=0.1)
    pairwise = []
    for obstacle in (near, far):
        for i, margin in enumerate(np.concatenate(([0.0], kin.segment_radii)) + 0.02):
            pairwise.append(segment_avoidance(
                kin.capsule_starts[i], kin.capsule_ends[i], kin.capsule_start_jacobians[i],
                kin.capsule_end_jacobians[i], obstacle, margin, 0.2, 0.01, 0.1))
    expected = Rows.concatenate(pairwise)
    np.testing.assert_array_equal(batch.lower, expected.lower)
    bound = np.isfinite(expected.lower)
    assert 0 < bound.sum() < bound.size
    np.testing.assert_allclose(batch.A[bound], expected.A[bound], atol=1e-12)


def test_posture_and_field_task():
    rows = posture(np.zeros(6), np.ones(6), 2.0)
    np.testing.assert_allclose(rows.lower, 2.0)
    np.testing.assert_array_equal(rows.lower, rows.upper)
    field = field_task(J_XYZ, [0.1, 0.0, 0.0], 'vortex')
    np.testing.assert_allclose(field.upper, [0.1, 0.0, 0.0])
    with pytest.raises(ValueError):
        field_task(J_XYZ, [np.nan, 0.0, 0.0], 'vortex')
    with pytest.raises(ValueError):
        posture(np.zeros(6), np.ones(6), -1.0)
    with pytest.raises(ValueError):
        oracles.joint_position_bounds(np.zeros(6), -np.ones(6), np.ones(6), 0.5, 0.0)
