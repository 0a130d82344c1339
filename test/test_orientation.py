"""Orientation in the stack: log map, angular Jacobian, orientation and pose tasks, cone limit."""

import math

from hqp_controller import rotations
from hqp_controller.controller import Controller
from hqp_controller.robot import UR10Model
from hqp_controller.stack_presets import load_stack
from hqp_controller.targets import Target
from hqp_controller.tasks.base import TickState
from hqp_controller.tasks.orientation import angular_jacobian, cone_angle, cone_limit, \
    OrientationConeTask, OrientationTask, PoseTask
import numpy as np
import pytest

Q = np.array([0.3, -1.2, 1.5, -1.87, -1.57, 0.4])
DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # tool0 z along base -z: a half turn about x


@pytest.fixture(scope='module')
def robot() -> UR10Model:
    return UR10Model()


def tick(robot: UR10Model, q: np.ndarray, target=None) -> TickState:
    return TickState(robot, robot.forward(q), np.zeros(6), target, [], 0.0, 0.01, 0.2)


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_log_and_exp_are_inverse_and_identify_q_with_minus_q():
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = random_quaternion(rng)
        r = rotations.log(q)
        assert np.linalg.norm(r) <= math.pi / 2 + 1e-12
        np.testing.assert_allclose(rotations.log(-q), r, atol=1e-12)
        back = rotations.exp(r)
        assert abs(abs(back @ q) - 1.0) < 1e-12
        np.testing.assert_allclose(rotations.to_matrix(back), rotations.to_matrix(q),
                                   atol=1e-12)
        assert abs(abs(rotations.from_matrix(rotations.to_matrix(q)) @ q) - 1.0) < 1e-12


@pytest.mark.parametrize('angle', [1e-9, 0.3, 2.0, math.pi - 1e-6, math.pi])
def test_rotation_error_is_the_rotation_vector_up_to_a_half_turn(angle):
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    current = rotations.to_matrix(rotations.exp(0.2 * np.array([0.3, 0.1, -0.4])))
    step = rotations.to_matrix(rotations.exp(0.5 * angle * axis))
    error = rotations.rotation_error(step @ current, current)
    assert abs(np.linalg.norm(error) - angle) < 1e-7
    if angle < math.pi:
        np.testing.assert_allclose(error, angle * axis, atol=1e-7)
    else:
        assert abs(abs(error @ axis) - angle) < 1e-7


def test_angular_jacobian_matches_finite_differences(robot):
    """Column j of J_w is the rotation vector of R(q + h e_j) R(q)^T / h (central differences).

    R comes from the compiled kinematics (``UR10Model.forward``), J_w from Pinocchio: this also
    checks that both describe the same tool frame.
    """
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(-3.0, 3.0, 6)
        jacobian = angular_jacobian(robot, q)
        numeric = np.empty((3, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            ahead = robot.forward(q + dq).tool_rotation
            behind = robot.forward(q - dq).tool_rotation
            numeric[:, j] = rotations.rotation_error(ahead, behind) / (2.0 * h)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-8)


def test_cone_row_is_the_angle_rate_and_matches_finite_differences(robot):
    rng = np.random.default_rng(3)
    axis, direction = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(-3.0, 3.0, 6)
        rotation = robot.forward(q).tool_rotation
        theta = cone_angle(rotation, axis, direction)
        if theta < 0.05 or theta > math.pi - 0.05:
            continue
        rows = cone_limit(rotation, angular_jacobian(robot, q), axis, direction,
                          half_angle=theta + 0.01, kappa=0.2, dt=0.01, activation=0.1)
        gradient = np.empty(6)
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            gradient[j] = (cone_angle(robot.forward(q + dq).tool_rotation, axis, direction)
                           - cone_angle(robot.forward(q - dq).tool_rotation, axis,
                                        direction)) / (2.0 * h)
        # The row is n^T J_w = -d theta / dq; its bound lets theta close at kappa / dt * margin.
        np.testing.assert_allclose(rows.A[0], -gradient, atol=1e-7)
        assert rows.lower[0] == pytest.approx(-0.2 / 0.01 * 0.01)
        assert rows.upper[0] == np.inf


def test_cone_row_is_unbounded_far_inside_the_cone(robot):
    task = OrientationConeTask(half_angle=60.0, activation=5.0)
    state = tick(robot, Q)
    task_angle = cone_angle(state.kinematics.tool_rotation, task.axis, task.direction)
    assert task_angle < math.radians(55.0)
    rows = task.rows(state)
    assert rows.size == 1 and rows.lower[0] == -np.inf


@pytest.mark.parametrize('params', [{'half_angle': 0.0}, {'half_angle': 200.0},
                                    {'axis': [0.0, 0.0, 0.0]}, {'activation': -1.0},
                                    {'bogus': 1}])
def test_cone_refuses_bad_parameters(params):
    with pytest.raises(ValueError):
        OrientationConeTask(**params)


def test_orientation_task_refuses_bad_parameters():
    with pytest.raises(ValueError, match='gain'):
        OrientationTask(gain=0.0)
    with pytest.raises(ValueError, match='orientation'):
        OrientationTask(orientation=[0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='orientation'):
        Target(np.zeros(3), orientation=[1.0, 2.0])


def test_orientation_task_follows_the_target_then_holds(robot):
    task = OrientationTask(gain=10.0)
    q = Q.copy()
    target = Target(robot.forward(q).tool_position, orientation=DOWN,
                    angular_velocity=[0.0, 0.0, 0.1])
    rows = task.rows(tick(robot, q, target))
    expected = np.array([0.0, 0.0, 0.1]) + 5.0 * rotations.rotation_error(
        rotations.to_matrix(DOWN), robot.forward(q).tool_rotation)
    np.testing.assert_allclose(rows.lower, expected)
    np.testing.assert_array_equal(rows.lower, rows.upper)
    # Without an orientation in the reference: hold the orientation of that moment.
    held = task.rows(tick(robot, q, Target(target.position)))
    np.testing.assert_allclose(held.lower, 0.0, atol=1e-12)
    moved = q + np.array([0.0, 0.0, 0.0, 0.1, 0.0, 0.0])
    again = task.rows(tick(robot, moved, None))
    assert np.linalg.norm(again.lower) == pytest.approx(5.0 * 0.1, rel=1e-6)


def test_pose_task_is_six_rows_position_first(robot):
    task = PoseTask()
    state = tick(robot, Q, Target(robot.forward(Q).tool_position + [0.1, 0.0, 0.0],
                                  orientation=DOWN))
    rows = task.rows(state)
    assert rows.size == 6
    np.testing.assert_allclose(rows.A[:3], state.kinematics.tool_jacobian)
    np.testing.assert_allclose(rows.A[3:], angular_jacobian(robot, Q))
    np.testing.assert_allclose(rows.lower[:3], [0.5, 0.0, 0.0])
    assert PoseTask().rows(tick(robot, Q)).size == 0


def test_presets_build(robot):
    for preset, levels in (('pose_tracking', ['safety_bounds', 'collision_avoidance',
                                              'obstacle_avoidance', 'tracking', 'posture']),
                           ('pick_down', ['safety_bounds', 'collision_avoidance',
                                          'orientation_limit', 'orientation', 'tracking',
                                          'posture'])):
        stack = load_stack(preset)
        assert [level.name for level in stack.levels] == levels
        state = tick(robot, Q, Target(robot.forward(Q).tool_position, orientation=DOWN))
        sizes = {out.name: out.level.m for out in stack.build(state, skip_unconstrained=False)}
        assert sizes.get('tracking') == (6 if preset == 'pose_tracking' else 3)


def closed_loop(controller: Controller, q: np.ndarray, target: Target, ticks: int) -> tuple:
    """Integrate the commands kinematically; returns the last q and the cone angles seen."""
    angles = []
    for _ in range(ticks):
        output = controller.step(q, target)
        q = q + output.command * controller.dt
        rotation = controller.robot.forward(q).tool_rotation
        angles.append(cone_angle(rotation, np.array([0.0, 0.0, 1.0]),
                                 np.array([0.0, 0.0, -1.0])))
    return q, np.array(angles)


def test_pose_tracking_reaches_a_pose(robot):
    controller = Controller('pose_tracking')
    start = robot.forward(Q)
    goal_q = rotations.multiply(rotations.exp(np.array([0.2, -0.1, 0.15])),
                                start.tool_quaternion)
    target = Target(start.tool_position + [0.05, -0.05, 0.05], orientation=goal_q)
    q, _ = closed_loop(controller, Q.copy(), target, 300)
    end = robot.forward(q)
    assert np.linalg.norm(end.tool_position - target.position) < 1e-3
    assert rotations.angle_between(end.tool_quaternion, goal_q) < math.radians(0.1)


def test_cone_holds_while_the_target_orientation_is_outside_it(robot):
    """pick_down: a target tilted 30 deg from down is followed up to the 10 deg cone, no further.

    The start is inside the cone (gripper down); the tracked orientation asks for 30 deg of tilt.
    """
    q0 = robot.inverse_position([0.6, 0.3, 0.3], Q)
    controller = Controller('pick_down')
    # Orient the gripper down first (a fixed down target), then ask for a 30 deg tilt.
    down = Target(robot.forward(q0).tool_position, orientation=DOWN)
    q, angles = closed_loop(controller, q0, down, 300)
    assert angles[-1] < math.radians(0.5)
    tilted = rotations.multiply(rotations.exp(np.array([0.0, 0.5 * math.radians(30.0), 0.0])),
                                DOWN)
    q, angles = closed_loop(controller, q, Target(robot.forward(q).tool_position,
                                                  orientation=tilted), 300)
    assert angles.max() <= math.radians(10.0) + 1e-6
    assert angles[-1] > math.radians(9.5)
