"""The ``link_escape`` task: a link held at an obstacle while tool0 stalls slides round it."""

from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import load
from hqp_controller.segment_distance import segment_distance
from hqp_controller.targets import Goal
from hqp_controller.tasks import TASK_TYPES
from hqp_controller.tasks.base import TickState
import numpy as np
import pytest

Q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
GOAL = np.array([0.5, 0.5, 0.5])


def _state(model: RobotModel, obstacles: ObstacleSet, t: float) -> TickState:
    return TickState(model, model.forward(Q), np.zeros(model.dof), Goal(GOAL), obstacles, t,
                     0.01, 0.2)


def _forearm_obstacle(model: RobotModel, gap: float) -> Ellipsoid:
    kin = model.forward(Q)
    start, end, radius = kin.segment_starts[1], kin.segment_ends[1], kin.segment_radii[1]
    side = np.cross(end - start, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    return Ellipsoid(center=0.5 * (start + end) + side * (radius + gap + 0.1),
                     semi_axes=np.full(3, 0.1), rotation=np.eye(3), name='scenario/0')


def test_a_stalled_arm_with_a_link_at_an_obstacle_slides_it_tangentially() -> None:
    model = RobotModel(load('ur10'))
    obstacle = _forearm_obstacle(model, 0.02)
    obstacles = ObstacleSet([obstacle])
    task = TASK_TYPES['link_escape'](stall_time=1.0, escape_time=2.0, speed=0.1)
    # Tool0 never moves: for the first second it is only stalling, its rows constrain nothing.
    for k in range(100):
        rows = task.rows(_state(model, obstacles, 0.01 * k))
        assert not task.active and np.all(np.isinf(rows.lower))
    rows = task.rows(_state(model, obstacles, 1.0))
    assert task.active
    kin = model.forward(Q)
    closest = segment_distance(kin.segment_starts[1], kin.segment_ends[1], obstacle)
    velocity = rows.lower
    assert np.allclose(rows.lower, rows.upper)
    assert np.linalg.norm(velocity) == pytest.approx(0.1)
    assert abs(velocity @ closest.normal) < 1e-9
    pull = GOAL - kin.tool_position
    assert velocity @ pull > 0.0
    # An escape that brings no progress ends after escape_time; the next goes the other way.
    for k in range(1, 200):
        task.rows(_state(model, obstacles, 1.0 + 0.01 * k))
    task.rows(_state(model, obstacles, 3.0))
    assert not task.active
    for k in range(1, 101):
        rows = task.rows(_state(model, obstacles, 3.0 + 0.01 * k))
    assert task.active and rows.lower @ pull < 0.0


def test_no_escape_without_a_link_near_an_obstacle() -> None:
    model = RobotModel(load('ur10'))
    obstacles = ObstacleSet([_forearm_obstacle(model, 0.3)])
    task = TASK_TYPES['link_escape']()
    for k in range(300):
        rows = task.rows(_state(model, obstacles, 0.01 * k))
        assert not task.active and np.all(np.isinf(rows.upper))
    with pytest.raises(ValueError):
        TASK_TYPES['link_escape'](speed=0.0)
