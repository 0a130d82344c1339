"""The escape bound of the sweep's classifier is sound: its reach and depth bounds hold (issue 13).

``hqp_dmp.escape_bound`` calls a contact unavoidable only when an obstacle contains all that a
point of the arm can reach from rest within the joint bounds. These tests check each bound
against the real thing (MuJoCo kinematics under random admissible joint motions, the exact
ellipsoid distance), and that the classifier flags a sphere running over the shoulder and not
a slow one the arm can step away from.
"""

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp.escape_bound import _depth_lower_bound, arm_points, joint_travel
from hqp_dmp.scene_model import Scene, SceneObstacle
from hqp_dmp.scenes import classify, Workspace
import mujoco
import numpy as np
import pytest
from ur10_sim_bridge.model import PEDESTAL_HEIGHT

Q_START = (0.3, -1.2, 1.4, -1.8, -1.57, 0.2)


@pytest.fixture(scope='module')
def workspace() -> Workspace:
    return Workspace()


def test_joint_travel_is_the_bang_bang_angle() -> None:
    t = np.array([0.0, 0.1, 0.5, 1.0])
    travel = joint_travel(t, np.array([2.0]), np.array([5.0]))[:, 0]
    # Accelerating until 0.4 s, then at 2 rad/s.
    np.testing.assert_allclose(travel, [0.0, 0.025, 2.0 * 0.5 - 0.4, 2.0 - 0.4])


def test_no_admissible_motion_moves_a_point_farther_than_its_reach(workspace) -> None:
    """Random joint accelerations within the bounds, 0.6 s from rest: every vertex within R(t)."""
    rng = np.random.default_rng(31)
    sim = workspace.sim
    model, data = sim.model, sim.data
    description = sim.description
    qd_max, qdd_max = np.array(description.qd_max), np.array(description.qdd_max)
    dt, steps = 0.005, 120
    times = dt * np.arange(1, steps + 1)
    for trial in range(6):
        q = np.array(Q_START) + rng.uniform(-1.0, 1.0, 6)
        workspace.set_q(q)
        start, levers = arm_points(model, data, workspace._robot, 6)
        reach = levers @ joint_travel(times, qd_max, qdd_max).T
        qd = np.zeros(6)
        # Bang-bang per joint with random switching: the motions that go farthest.
        signs = rng.choice([-1.0, 1.0], size=6)
        for k in range(steps):
            if rng.random() < 0.05:
                signs[rng.integers(6)] *= -1.0
            previous, qd = qd, np.clip(qd + signs * qdd_max * dt, -qd_max, qd_max)
            # The mean speed of the step: exact for a constant acceleration within the step.
            q = q + 0.5 * (previous + qd) * dt
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            now, _ = arm_points(model, data, workspace._robot, 6)
            moved = np.linalg.norm(now - start, axis=1)
            excess = float(np.max(moved - reach[:, k]))
            assert excess <= 1e-9, (trial, k, excess)


def test_depth_bound_is_below_the_exact_depth() -> None:
    rng = np.random.default_rng(5)
    for _ in range(40):
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rotation *= np.sign(np.linalg.det(rotation))
        semi_axes = rng.uniform(0.05, 0.35, 3)
        center = rng.normal(size=3)
        ellipsoid = Ellipsoid(center, semi_axes, rotation)
        points = center + rng.normal(size=(50, 3)) * semi_axes.max()
        bound = _depth_lower_bound(points, center, rotation, semi_axes)
        exact = np.array([-ellipsoid_distance(p, ellipsoid).distance for p in points])
        inside = exact > 0.0
        assert np.all(bound[inside] <= exact[inside] + 1e-9)
        assert np.all(bound[~inside] <= 0.0)
        # Not vacuous: the bound is positive for some inside points.
        assert np.any(bound > 0.0) == np.any(inside)


def _scene(obstacle: SceneObstacle) -> Scene:
    return Scene(name='escape', seed=0, index=0, mode='attractor', duration=4.0,
                 initial_q=Q_START, goal_q=Q_START, goal=(0.5, 0.5, 0.5),
                 obstacles=(obstacle,), goal_inside=False, demo='minimum_jerk', tau=2.0,
                 stack='', robot='ur10')


def _towards(workspace: Workspace, target: np.ndarray, radius: float, speed: float,
             gap: float) -> SceneObstacle:
    """Return a sphere ``gap`` m clear of the arm at t = 0, moving at ``speed`` to ``target``."""
    workspace.set_q(Q_START)
    direction = np.array([1.0, 0.0, 0.0])
    center = np.asarray(target, dtype=float) - direction * (radius + 0.5)
    for _ in range(200):
        obstacle = SceneObstacle(center=tuple(center), semi_axes=(radius,) * 3,
                                 orientation=(0.0, 0.0, 0.0, 1.0),
                                 velocity=tuple(speed * direction))
        if workspace.obstacle_distance([obstacle.at(0.0)]) <= gap:
            return obstacle
        center = center + 0.005 * direction
    raise AssertionError('no placement found')


def test_a_fast_sphere_over_the_shoulder_is_unavoidable(workspace) -> None:
    obstacle = _towards(workspace, np.array([0.0, 0.0, 0.2]), 0.3, 0.5, 0.03)
    reasons = classify(_scene(obstacle), workspace).reasons
    assert 'outruns_the_arm:obstacle_0' in reasons


def test_a_slow_sphere_at_the_forearm_is_not_called_unavoidable(workspace) -> None:
    workspace.set_q(Q_START)
    # The elbow joint's anchor, in base_link.
    elbow = workspace.sim.data.xanchor[2] - np.array([0.0, 0.0, PEDESTAL_HEIGHT])
    obstacle = _towards(workspace, elbow, 0.1, 0.05, 0.03)
    classification = classify(_scene(obstacle), workspace)
    assert not any(r.startswith('outruns_the_arm') for r in classification.reasons)
