"""Obstacles far from the arm change nothing: the commands are those of no obstacles, bit for bit.

The collision avoidance skips a set whose every bounding sphere is beyond the arm's
(``ObstacleSet.beyond_arm``); these tests check that the shortcut gives what the full rows gave
(the commands of an empty scene), that it is conservative, and that near obstacles still bind.
"""

from hqp_controller.controller import Controller
from hqp_controller.controller_kernels import braking_reach
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.targets import Target
from hqp_controller.tasks.braking import Braking, BRAKING_SHARE
from hqp_controller.tasks.collision_avoidance import collision_avoidance
from hqp_controller.tasks.sphere_rows import sphere_rows
import numpy as np
import pytest

START = np.array([0.8, -0.3, 0.3])
SEED = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
SPHERES = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15, name='outer'),
           Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15, name='inner')]


def far_obstacles(seed: int = 17) -> ObstacleSet:
    """200 obstacles 2.5-4 m from the base: spheres, some moving outwards, and ellipsoids."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    distances = rng.uniform(2.5, 4.0, 200)
    obstacles = []
    for k, (d, r) in enumerate(zip(directions, distances)):
        if k % 10 == 0:
            obstacles.append(Ellipsoid(d * r, (0.1, 0.05, 0.08), name=f'ellipsoid_{k}'))
        else:
            velocity = 0.3 * d if k % 4 == 0 else np.zeros(3)
            obstacles.append(Ellipsoid.sphere(d * r, 0.05, velocity=velocity, name=f'far_{k}'))
    return ObstacleSet(obstacles)


def target_at(t: float) -> Target:
    """Return a target sweeping y in [-0.3, 0.5] m through the two spheres, period 8 s."""
    phase = 2.0 * np.pi * t / 8.0
    position = START + np.array([0.0, 0.4 * (1.0 - np.cos(phase)), 0.0])
    velocity = np.array([0.0, 0.4 * np.sin(phase) * 2.0 * np.pi / 8.0, 0.0])
    return Target(position, velocity)


@pytest.mark.parametrize('stack', ['table_4_4', 'table_4_4_smooth'])
def test_far_obstacles_give_the_commands_of_none_bit_for_bit(stack: str) -> None:
    far = far_obstacles()
    plain, with_far = Controller(stack), Controller(stack)
    q = plain.robot.inverse_position(START, SEED)
    shortcut_taken = 0
    for k in range(400):
        t = k * plain.dt
        # The two near spheres drive the arm through avoidance and the stream; the far
        # obstacles come after them.
        near = SPHERES if k < 200 else []
        expected = plain.step(q, target_at(t), near, t)
        got = with_far.step(q, target_at(t), list(near) + list(far), t)
        np.testing.assert_array_equal(got.command, expected.command)
        for key in ('safe_exit', 'converged', 'active_fields', 'blocked_by', 'iterations'):
            assert got.diagnostics[key] == expected.diagnostics[key], (k, key)
        kinematics = plain.robot.forward(q)
        shortcut_taken += far.beyond_arm(kinematics.capsule_starts, kinematics.capsule_ends,
                                         np.full(len(kinematics.capsule_starts), 0.1), 0.2, 1.0)
        q = q + expected.command * plain.dt
    assert shortcut_taken == 400


def test_far_rows_equal_the_full_rows() -> None:
    far = far_obstacles()
    controller = Controller('table_4_4')
    q = controller.robot.inverse_position(START, SEED)
    kinematics = controller.robot.forward(q)
    rows = collision_avoidance(kinematics, far, 0.5, 0.01)
    # The full computation, pair by pair: every far pair is unbounded.
    starts, ends = kinematics.capsule_starts, kinematics.capsule_ends
    spheres = far.spheres
    full = sphere_rows(starts, ends, kinematics.capsule_start_jacobians,
                       kinematics.capsule_end_jacobians,
                       np.full(len(starts), 0.02) + np.concatenate(([0.0],
                                                                    kinematics.segment_radii)),
                       (far.centers[spheres], far.padded_radii[spheres],
                        far.velocities[spheres]), 50.0, 0.1, 0.1, None)
    assert rows.A.shape == (len(far) * len(starts), 6)
    assert np.all(rows.lower == -np.inf) and np.all(rows.upper == np.inf)
    assert not np.any(rows.A)
    assert np.all(full.lower == -np.inf)


@pytest.mark.parametrize('seed', range(5))
def test_beyond_arm_is_conservative(seed: int) -> None:
    """Whenever the broad phase says beyond, every pair's clearance exceeds the reach."""
    rng = np.random.default_rng(seed)
    controller = Controller('table_4_4')
    starts_q = rng.uniform(-np.pi, np.pi, (20, 6))
    for q in starts_q:
        kinematics = controller.robot.forward(q)
        starts, ends = kinematics.capsule_starts, kinematics.capsule_ends
        margins = rng.uniform(0.0, 0.1, len(starts))
        centers = rng.uniform(-2.5, 2.5, (30, 3))
        radii = rng.uniform(0.01, 0.3, 30)
        velocities = rng.normal(scale=0.3, size=(30, 3))
        horizon, reach = float(rng.uniform(0.0, 1.0)), float(rng.uniform(0.0, 0.5))
        for center, radius, velocity in zip(centers, radii, velocities):
            one = ObstacleSet([Ellipsoid.sphere(center, radius, velocity=velocity)])
            if not one.beyond_arm(starts, ends, margins, reach, horizon):
                continue
            # The swept sphere sampled along its path: no pair comes within reach.
            for tau in np.linspace(0.0, horizon, 11):
                c = center + tau * velocity
                d12 = ends - starts
                length2 = np.maximum(np.einsum('sk,sk->s', d12, d12), 1e-18)
                t = np.clip(np.einsum('sk,sk->s', c - starts, d12) / length2, 0.0, 1.0)
                gap = np.linalg.norm(starts + t[:, None] * d12 - c, axis=1)
                assert np.all(gap - radius - margins > reach)


def test_a_near_obstacle_among_far_ones_still_binds() -> None:
    far = far_obstacles()
    controller = Controller('table_4_4')
    q = controller.robot.inverse_position(START, SEED)
    kinematics = controller.robot.forward(q)
    touching = Ellipsoid.sphere(kinematics.tool_position + np.array([0.0, 0.0, 0.1]), 0.05)
    rows = collision_avoidance(kinematics, ObstacleSet(list(far) + [touching]), 0.5, 0.01)
    assert np.isfinite(rows.lower).any()
    assert not ObstacleSet([touching]).beyond_arm(kinematics.capsule_starts,
                                                  kinematics.capsule_ends,
                                                  np.full(len(kinematics.capsule_starts), 0.02),
                                                  0.1, 0.0)


@pytest.mark.parametrize('seed', range(3))
def test_braking_reach_kernel_is_braking_reach_to_the_bit(seed: int) -> None:
    """The broad phase's reach is ``Braking.reach``'s, so the shortcut is never too eager."""
    rng = np.random.default_rng(seed)
    for _ in range(200):
        qdd_max = rng.uniform(0.5, 10.0, 6)
        qd_max = None if rng.uniform() < 0.3 else rng.uniform(0.5, 3.0, 6)
        braking = Braking(rng.uniform(-3.0, 3.0, 6), qdd_max, 0.01,
                          float(rng.uniform(0.0, 0.1)), float(rng.uniform(0.0, 0.05)), qd_max)
        activation, speed = float(rng.uniform(0.0, 0.3)), float(rng.uniform(0.0, 3.0))
        obstacle_speed = 0.0 if rng.uniform() < 0.5 else float(rng.uniform(0.0, 1.0))
        expected = braking.reach(activation, speed, obstacle_speed)
        got = braking_reach(braking.qd_previous, qdd_max,
                            np.zeros(0) if qd_max is None else qd_max, braking.dt,
                            BRAKING_SHARE, braking.reaction_time, activation,
                            braking.safety_distance, speed, obstacle_speed)
        assert got == expected
