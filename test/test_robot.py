"""UR10 kinematics: joint order, limits, Jacobians against finite differences.

The link girths are checked against the meshes for every robot in test_robot_description.py.
"""

from hqp_controller.robot import segment_closest_point, UR10Model
from hqp_controller.shipped_robots import UR10_SEGMENTS as LINK_SEGMENTS
import numpy as np
import pytest

EPS = 1e-6


@pytest.fixture(scope='module')
def robot() -> UR10Model:
    return UR10Model()


def random_configurations(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, size=(count, 6))


def finite_difference(function, q: np.ndarray) -> np.ndarray:
    columns = []
    for i in range(len(q)):
        step = np.zeros(len(q))
        step[i] = EPS
        columns.append((function(q + step) - function(q - step)) / (2.0 * EPS))
    return np.stack(columns, axis=-1)


def test_joint_order_and_limits(robot):
    assert robot.joint_names == ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint',
                                 'wrist_1_joint', 'wrist_2_joint', 'wrist_3_joint')
    np.testing.assert_allclose(robot.q_max[[0, 1, 3, 4, 5]], 2.0 * np.pi, rtol=1e-9)
    assert robot.q_max[2] == pytest.approx(np.pi)
    np.testing.assert_allclose(robot.q_min, -robot.q_max)
    # The real UR10 CB3's speed limits, not the faster ones of example-robot-data's URDF.
    np.testing.assert_array_equal(robot.qd_max, [2.094, 2.094, 3.1416, 3.1416, 3.1416, 3.1416])
    assert np.all(robot.qd_max <= np.array(robot.model.velocityLimit))


def test_limits_are_overridable_and_validated():
    robot = UR10Model(qd_max=[1.0] * 6, qdd_max=2.0)
    np.testing.assert_array_equal(robot.qd_max, np.ones(6))
    np.testing.assert_array_equal(robot.qdd_max, np.full(6, 2.0))
    with pytest.raises(ValueError):
        UR10Model(qd_max=[1.0] * 5)
    with pytest.raises(ValueError):
        UR10Model(q_min=[1.0] * 6, q_max=[0.0] * 6)
    with pytest.raises(ValueError):
        UR10Model().forward([0.0] * 5)
    with pytest.raises(ValueError):
        UR10Model().forward([np.nan] * 6)


def test_zero_configuration_matches_the_urdf_chain(robot):
    # At q = 0 the arm is stretched along +x: base 0.1273 up, wrist 2 0.1157 down, and the
    # upper arm (0.612) plus forearm (0.5723) out (URDF joint origins).
    kin = robot.forward(np.zeros(6))
    upper, forearm = 0.612, 0.5723
    assert kin.tool_position[2] == pytest.approx(0.1273 - 0.1157, abs=1e-6)
    assert kin.tool_position[0] == pytest.approx(upper + forearm, abs=1e-6)
    np.testing.assert_allclose(kin.tool_position, robot.tool_position(np.zeros(6)))


@pytest.mark.parametrize('q', random_configurations(5, seed=3))
def test_tool_jacobian_matches_finite_differences(robot, q):
    numeric = finite_difference(robot.tool_position, q)
    np.testing.assert_allclose(robot.forward(q).tool_jacobian, numeric, atol=1e-6)
    np.testing.assert_allclose(robot.tool_jacobian(q), numeric, atol=1e-6)


@pytest.mark.parametrize('q', random_configurations(5, seed=4))
def test_segment_point_jacobians_match_finite_differences(robot, q):
    kin = robot.forward(q)
    starts = finite_difference(lambda x: robot.forward(x).segment_starts, q)
    ends = finite_difference(lambda x: robot.forward(x).segment_ends, q)
    np.testing.assert_allclose(kin.start_jacobians, starts, atol=1e-6)
    np.testing.assert_allclose(kin.end_jacobians, ends, atol=1e-6)


def test_wrist_3_segment_ends_at_tool0(robot):
    for q in random_configurations(5, seed=5):
        kin = robot.forward(q)
        np.testing.assert_allclose(kin.segment_ends[-1], kin.tool_position, atol=1e-9)


def test_quaternion_is_unit_and_matches_rotation(robot):
    kin = robot.forward(random_configurations(1, seed=6)[0])
    x, y, z, w = kin.tool_quaternion
    assert np.linalg.norm(kin.tool_quaternion) == pytest.approx(1.0)
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(rotation, kin.tool_rotation, atol=1e-9)


@pytest.mark.parametrize('q', random_configurations(6, seed=7))
def test_closest_point_jacobian_matches_finite_differences(robot, q):
    """Eq. 3.13 (corrected) against the numerical derivative of p_cl in q and in p_0."""
    rng = np.random.default_rng(int(abs(q[0]) * 1e6))
    index = int(rng.integers(len(LINK_SEGMENTS)))
    kin = robot.forward(q)
    middle = 0.5 * (kin.segment_starts[index] + kin.segment_ends[index])
    p0 = middle + rng.normal(scale=0.2, size=3)

    def closest(x: np.ndarray, point: np.ndarray = p0) -> np.ndarray:
        k = robot.forward(x)
        return segment_closest_point(k.segment_starts[index], k.segment_ends[index],
                                     k.start_jacobians[index], k.end_jacobians[index],
                                     point).point

    result = segment_closest_point(kin.segment_starts[index], kin.segment_ends[index],
                                   kin.start_jacobians[index], kin.end_jacobians[index], p0)
    np.testing.assert_allclose(result.jacobian, finite_difference(closest, q), atol=1e-5)
    numeric_p0 = finite_difference(lambda point: closest(q, point), p0)
    np.testing.assert_allclose(result.point_jacobian, numeric_p0, atol=1e-5)


def test_closest_point_cases_of_algorithm_2():
    p1, p2 = np.zeros(3), np.array([1.0, 0.0, 0.0])
    j1, j2 = np.zeros((3, 6)), np.eye(3, 6)
    inside = segment_closest_point(p1, p2, j1, j2, np.array([0.25, 1.0, 0.0]))
    assert inside.case == 'inside' and inside.t == pytest.approx(0.25)
    np.testing.assert_allclose(inside.point, [0.25, 0.0, 0.0])
    before = segment_closest_point(p1, p2, j1, j2, np.array([-0.5, 1.0, 0.0]))
    assert before.case == 'before'
    np.testing.assert_array_equal(before.point, p1)
    np.testing.assert_array_equal(before.jacobian, j1)
    after = segment_closest_point(p1, p2, j1, j2, np.array([1.5, 1.0, 0.0]))
    assert after.case == 'after'
    np.testing.assert_array_equal(after.jacobian, j2)


def test_inverse_position_reaches_the_thesis_points(robot):
    """The thesis's start, goal and obstacle (ch. 6) are within the UR10's reach."""
    q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    for point in [(0.5, 0.5, -0.5), (-0.5, 0.5, 0.5), (0.0, 1.0, -0.1)]:
        q = robot.inverse_position(point, q0)
        np.testing.assert_allclose(robot.tool_position(q), point, atol=1e-5)
