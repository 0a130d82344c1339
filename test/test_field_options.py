"""Field task options for tracking a DMP (``goal: movement``, ``onset``); the attractor's frame."""

from hqp_controller import fields
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import UR10Model
from hqp_controller.targets import Goal, Target
from hqp_controller.tasks.base import TickState
from hqp_controller.tasks.field import FieldTask
from hqp_controller.tasks.reference import ReferenceTask, trajectory_tracking
import numpy as np
import pytest

Q = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
DT = 0.01


@pytest.fixture(scope='module')
def robot() -> UR10Model:
    return UR10Model()


def scene(robot: UR10Model) -> tuple:
    """Tool0 8 cm from a sphere, a tracked target 1 cm ahead of it, the goal behind the sphere."""
    tool = robot.tool_position(Q)
    sphere = Ellipsoid.sphere(tool + [0.18, 0.0, 0.0], 0.1)
    target = Target(tool + [0.01, 0.0, 0.0], [0.2, 0.0, 0.0])
    goal = tool + [0.5, 0.05, 0.0]
    return sphere, target, goal


def tick(robot: UR10Model, target: Target, obstacles: list, goal: np.ndarray | None,
         t: float = 0.0) -> TickState:
    return TickState(robot, robot.forward(Q), np.zeros(6), target, obstacles, t, DT, 0.2, goal)


def stream(**options: object) -> FieldTask:
    return FieldTask(kind='stream', gain=0.05, danger_distance=0.1, **options)


def test_the_tracked_target_never_opens_the_angle_but_the_movement_goal_does(robot):
    sphere, target, goal = scene(robot)
    as_printed = stream()
    rows = as_printed.rows(tick(robot, target, [sphere], goal))
    assert not as_printed.active and np.all(np.isinf(rows.lower))
    towards_goal = stream(goal='movement')
    rows = towards_goal.rows(tick(robot, target, [sphere], goal))
    assert towards_goal.active
    np.testing.assert_array_equal(rows.lower, rows.upper)
    # Without a movement goal the option falls back to the reference.
    fallback = stream(goal='movement')
    fallback.rows(tick(robot, target, [sphere], None))
    assert not fallback.active


def test_onset_blends_the_field_in_and_out_with_the_tracking_law(robot):
    sphere, target, goal = scene(robot)
    kin = robot.forward(Q)
    law = trajectory_tracking(kin.tool_position, kin.tool_jacobian, target.position,
                              target.velocity, 10.0).lower
    sudden, blended = stream(goal='movement'), stream(goal='movement', onset=0.05)
    state = tick(robot, target, [sphere], goal)
    full = sudden.rows(state).lower
    weights = []
    for _ in range(7):
        desired = blended.rows(state).lower
        # desired = w full + (1 - w) law, one w for the three rows.
        weights.append(float((desired - law) @ (full - law) / ((full - law) @ (full - law))))
        np.testing.assert_allclose(desired, weights[-1] * full + (1 - weights[-1]) * law,
                                   atol=1e-12)
    np.testing.assert_allclose(weights, [0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0], atol=1e-9)
    # Released (the obstacle is gone), it fades out over the same time, then frees the rows.
    fading = []
    for _ in range(6):
        rows = blended.rows(tick(robot, target, [], goal))
        fading.append(np.isfinite(rows.lower).all())
    assert fading == [True, True, True, True, False, False]
    assert not blended.active


def test_options_off_leave_the_printed_field_unchanged(robot):
    sphere, _, goal = scene(robot)
    # A reference beyond the sphere opens the angle: the printed stream is active.
    state = tick(robot, Target(goal), [sphere], goal + [0.0, 0.3, 0.0])
    plain, explicit = stream(), stream(goal='reference', onset=0.0)
    for _ in range(3):
        expected = plain.rows(state).lower
        np.testing.assert_array_equal(explicit.rows(state).lower, expected)
    assert plain.active and np.all(np.isfinite(expected))


@pytest.mark.parametrize('options', [{'goal': 'target'}, {'onset': -0.1},
                                     {'onset': float('nan')}])
def test_bad_options_raise(options):
    with pytest.raises(ValueError):
        stream(**options)


def test_the_cylindrical_attractor_goes_round_the_base_and_keeps_its_way(robot):
    kin = robot.forward(Q)
    tool = kin.tool_position
    # The goal mirrored through the base axis: the straight line runs through the column.
    goal = Goal(np.array([-tool[0], -tool[1], tool[2]]))
    state = tick(robot, goal, [], None)
    cartesian = ReferenceTask(attractor_gain=3.0, attractor_radius=0.1).rows(state)
    around = ReferenceTask(attractor_gain=3.0, attractor_radius=0.1,
                           attractor_frame='cylindrical')
    rows = around.rows(state)
    np.testing.assert_allclose(cartesian.lower,
                               fields.attractive_field(goal.position - tool, 3.0, 'combined', 0.1))
    error, turn = fields.cylindrical_error(tool, goal.position)
    np.testing.assert_allclose(rows.lower, fields.attractive_field(error, 3.0, 'combined', 0.1))
    np.testing.assert_array_equal(rows.lower, rows.upper)
    radial = np.array([tool[0], tool[1], 0.0]) / np.hypot(tool[0], tool[1])
    assert abs(rows.lower @ radial) < 1e-9 < abs(cartesian.lower @ radial)
    # The way round is kept for the next ticks towards this goal.
    assert around.turn == turn != 0.0
    with pytest.raises(ValueError, match='attractor_frame'):
        ReferenceTask(attractor_frame='polar')
