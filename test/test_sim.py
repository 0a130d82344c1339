"""UR10Sim: the joint-velocity interface, limits, ground-truth clearance, contacts, determinism."""

import math
from typing import List, Tuple

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import load
import mujoco
import numpy as np
import pytest
from ur10_sim_bridge.model import OBSTACLE_SLOTS
from ur10_sim_bridge.sim import UR10Sim

JOINT_NAMES = load().joint_names

DT = 0.002
# A pose with the arm bent in front of the base, tool0 about 0.9 m away, clear of everything.
Q_WORK = np.array([0.3, -1.2, 1.4, -0.7, -1.5, 0.4])


def _run(sim: UR10Sim, seconds: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step ``sim`` for ``seconds`` in 2 ms steps; return times (n,), q (n, 6), qdot (n, 6)."""
    times, positions, velocities = [], [], []
    for _ in range(round(seconds / DT)):
        sim.step(DT)
        t, q, qdot = sim.state()
        times.append(t)
        positions.append(q)
        velocities.append(qdot)
    return np.array(times), np.array(positions), np.array(velocities)


def _brute_force(sim: UR10Sim) -> Tuple[float, int]:
    """Return (min distance, pairs <= 0) over every robot geom and every used obstacle slot."""
    model, data = sim.model, sim.data
    robot = [g for g in range(model.ngeom) if model.geom_contype[g] == 1]
    obstacles = [model.geom(f'obstacle_{slot}').id for slot in range(len(sim.obstacles()))]
    distances = [mujoco.mj_geomDistance(model, data, r, o, 100.0, None)
                 for r in robot for o in obstacles]
    return min(distances), sum(d <= 0.0 for d in distances)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Return a (3, 3) random rotation matrix."""
    quaternion = rng.normal(size=4)
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, quaternion / np.linalg.norm(quaternion))
    return matrix.reshape(3, 3)


def test_joint_names_are_the_ur_driver_order() -> None:
    assert UR10Sim(mode='kinematic').joint_names == (
        'shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
        'wrist_2_joint', 'wrist_3_joint')


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_servo_step_response_settles_within_50_ms(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q0 = Q_WORK + rng.uniform(-0.5, 0.5, 6)
    command = rng.choice([-1.0, 1.0], 6) * rng.uniform(0.1, 0.5, 6)
    sim = UR10Sim(q0=q0)
    sim.set_command(command)
    times, _, velocities = _run(sim, 0.3)
    relative_error = np.abs(velocities - command) / np.abs(command)
    for joint in range(6):
        outside = np.nonzero(relative_error[:, joint] > 0.02)[0]
        settle = times[outside[-1]] if len(outside) else 0.0
        assert settle < 0.05, f'{JOINT_NAMES[joint]} settles after {settle} s'
    assert np.all(relative_error[times > 0.2] < 0.01)
    # A real lag, not a jump: the first step covers only part of the way (joints couple
    # through the inertia, so some move faster than their own servo's lag alone would allow).
    assert np.median(relative_error[0]) > 0.5 and np.all(relative_error[0] > 0.05)


def test_kinematic_mode_integrates_exactly() -> None:
    command = np.array([0.4, -0.3, 0.2, 0.5, -0.6, 1.0])
    sim = UR10Sim(mode='kinematic', q0=Q_WORK)
    sim.set_command(command)
    times, positions, velocities = _run(sim, 0.5)
    np.testing.assert_allclose(positions, Q_WORK + np.outer(times, command), atol=1e-12)
    np.testing.assert_allclose(velocities, np.tile(command, (len(times), 1)), atol=1e-9)
    np.testing.assert_allclose(times[-1], 0.5, atol=1e-12)


@pytest.mark.parametrize('mode', ['servo', 'kinematic'])
def test_last_command_is_held_without_a_timeout(mode: str) -> None:
    command = np.array([0.2, 0.1, -0.1, 0.2, 0.3, -0.3])
    sim = UR10Sim(mode=mode, q0=Q_WORK)
    sim.set_command(command)
    _, _, velocities = _run(sim, 2.0)
    np.testing.assert_allclose(velocities[-1], command, rtol=1e-3)


@pytest.mark.parametrize('mode', ['servo', 'kinematic'])
def test_command_timeout_decelerates_to_zero(mode: str) -> None:
    timeout, deceleration, speed = 0.1, 5.0, 1.0
    sim = UR10Sim(mode=mode, q0=Q_WORK, command_timeout=timeout,
                  timeout_deceleration=deceleration)
    sim.set_command([speed, 0.0, 0.0, 0.0, 0.0, 0.0])
    times, _, velocities = _run(sim, 0.6)
    pan = velocities[:, 0]
    lag = 0.05 if mode == 'servo' else DT
    assert np.all(np.abs(pan[(times > lag) & (times <= timeout)] - speed) < 0.02)
    ramp = (times > timeout + lag) & (times < timeout + speed / deceleration - lag)
    expected = speed - deceleration * (times[ramp] - timeout)
    np.testing.assert_allclose(pan[ramp], expected, atol=0.05)
    assert np.all(np.abs(velocities[times > timeout + speed / deceleration + lag]) < 1e-3)
    # A new command ends the ramp.
    sim.set_command([speed, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, _, velocities = _run(sim, 0.08)
    assert abs(velocities[-1, 0] - speed) < 0.02


@pytest.mark.parametrize('bad', [[math.nan, 0, 0, 0, 0, 0], [0, 0, math.inf, 0, 0, 0],
                                 [0.1] * 5, [0.1] * 7, 'fast', None, [[0.1] * 6]])
def test_a_bad_command_is_refused_and_the_previous_one_kept(bad: object) -> None:
    command = np.array([0.1, -0.2, 0.3, -0.1, 0.2, 0.1])
    sim = UR10Sim(mode='kinematic', q0=Q_WORK)
    sim.set_command(command)
    sim.step(0.01)
    with pytest.raises(ValueError, match='command'):
        sim.set_command(bad)
    np.testing.assert_array_equal(sim.command, command)
    _, q_before, _ = sim.state()
    sim.step(0.1)
    _, q_after, qdot = sim.state()
    np.testing.assert_allclose(q_after - q_before, 0.1 * command, atol=1e-12)
    np.testing.assert_allclose(qdot, command)


@pytest.mark.parametrize('dt', [0.003, 0.0, -0.002, math.nan, math.inf, 0.0021])
def test_step_refuses_a_duration_that_is_not_a_multiple_of_the_timestep(dt: float) -> None:
    sim = UR10Sim(mode='kinematic')
    with pytest.raises(ValueError, match='multiple'):
        sim.step(dt)
    assert sim.state()[0] == 0.0


def test_a_long_step_equals_the_same_number_of_short_ones() -> None:
    command = [0.3, -0.2, 0.4, 0.1, -0.5, 0.6]
    long, short = UR10Sim(q0=Q_WORK), UR10Sim(q0=Q_WORK)
    long.set_command(command)
    short.set_command(command)
    for _ in range(10):
        long.step(4 * DT)
        for _ in range(4):
            short.step(DT)
        for a, b in zip(long.state(), short.state()):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('mode', ['servo', 'kinematic'])
@pytest.mark.parametrize('joint, direction', [(2, 1.0), (2, -1.0), (0, 1.0)])
def test_the_arm_stops_at_a_joint_limit(mode: str, joint: int, direction: float) -> None:
    sim = UR10Sim(mode=mode, q0=Q_WORK)
    limit = (sim.q_max if direction > 0 else sim.q_min)[joint]
    q0 = Q_WORK.copy()
    q0[joint] = limit - direction * 0.3
    sim.reset(q0)
    command = np.zeros(6)
    command[joint] = direction * 2.0
    sim.set_command(command)
    _, positions, velocities = _run(sim, 0.5)
    past = direction * (positions[:, joint] - limit)
    assert np.max(past) <= 1e-3
    assert abs(positions[-1, joint] - limit) < 1e-3
    assert abs(velocities[-1, joint]) < 1e-2
    # Reversing the command leaves the limit at once.
    sim.set_command(-command)
    _, positions, _ = _run(sim, 0.1)
    assert direction * (limit - positions[-1, joint]) > 0.1


def test_clearance_equals_the_sphere_to_tool0_distance() -> None:
    sim = UR10Sim(mode='kinematic', q0=Q_WORK)
    position, rotation = sim.tool0_pose()
    radius = 0.1
    # Along tool0's z axis the nearest robot point is the flange face, i.e. tool0 itself.
    for gap in (0.01, 0.05, 0.2):
        sim.set_obstacles([Ellipsoid.sphere(position + rotation[:, 2] * (radius + gap), radius)])
        assert sim.clearance() == pytest.approx(gap, abs=1e-3)
        assert sim.contacts() == 0


def test_clearance_and_contacts_equal_a_brute_force_over_all_pairs() -> None:
    rng = np.random.default_rng(11)
    sim = UR10Sim(mode='kinematic')
    penetrating = 0
    for _ in range(40):
        sim.reset(rng.uniform(-math.pi, math.pi, 6))
        obstacles = [Ellipsoid(center=rng.uniform([-1.0, -1.0, -0.8], [1.0, 1.0, 1.0]),
                               semi_axes=rng.uniform(0.05, 0.4, 3),
                               rotation=_random_rotation(rng)) for _ in range(3)]
        sim.set_obstacles(obstacles)
        expected_clearance, expected_contacts = _brute_force(sim)
        assert sim.clearance() == pytest.approx(expected_clearance, abs=1e-9)
        assert sim.contacts() == expected_contacts
        penetrating += expected_contacts > 0
    # The sample covers both cases.
    assert 0 < penetrating < 40


def test_driving_into_an_obstacle_gives_contacts_and_is_not_pushed_back() -> None:
    command = [0.8, 0.0, 0.0, 0.0, 0.0, 0.0]
    free, blocked = UR10Sim(q0=Q_WORK), UR10Sim(q0=Q_WORK)
    position, _ = blocked.tool0_pose()
    angle = 0.4
    turn = np.array([[math.cos(angle), -math.sin(angle), 0.0],
                     [math.sin(angle), math.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    blocked.set_obstacles([Ellipsoid.sphere(turn @ position, 0.1)])
    assert blocked.clearance() > 0.1
    free.set_command(command)
    blocked.set_command(command)
    clearances: List[float] = []
    contacts: List[int] = []
    for _ in range(500):
        free.step(DT)
        blocked.step(DT)
        clearances.append(blocked.clearance())
        contacts.append(blocked.contacts())
        for a, b in zip(free.state(), blocked.state()):
            np.testing.assert_array_equal(a, b)
    assert min(clearances) <= 0.0
    assert max(contacts) > 0
    assert contacts[-1] == 0 and clearances[-1] > 0.0


def test_obstacles_move_with_their_velocity() -> None:
    velocity = np.array([0.3, -0.1, 0.05])
    center = np.array([0.6, 0.6, -0.3])
    moving = UR10Sim(mode='kinematic', q0=Q_WORK)
    moving.set_obstacles([Ellipsoid.sphere(center, 0.2, velocity=velocity, name='m')])
    moving.step(1.0)
    now = moving.obstacles()[0]
    np.testing.assert_allclose(now.center, center + velocity, atol=1e-12)
    assert now.name == 'm'
    placed = UR10Sim(mode='kinematic', q0=Q_WORK)
    placed.set_obstacles([Ellipsoid.sphere(center + velocity, 0.2)])
    assert moving.clearance() == pytest.approx(placed.clearance(), abs=1e-12)
    placed.set_obstacles([Ellipsoid.sphere(center, 0.2)])
    assert abs(moving.clearance() - placed.clearance()) > 0.01


def test_obstacle_slots_are_reused_and_their_number_is_checked() -> None:
    sim = UR10Sim(mode='kinematic', q0=Q_WORK)
    assert sim.clearance() == math.inf and sim.contacts() == 0
    near = Ellipsoid.sphere(sim.tool0_pose()[0], 0.05)
    far = [Ellipsoid.sphere((2.0, 2.0, float(z)), 0.1) for z in range(OBSTACLE_SLOTS - 1)]
    sim.set_obstacles(far + [near])
    assert sim.contacts() > 0
    with pytest.raises(ValueError, match=str(OBSTACLE_SLOTS)):
        sim.set_obstacles(far + [near, near])
    with pytest.raises(ValueError, match='Ellipsoid'):
        sim.set_obstacles([(0.0, 0.0, 0.0)])
    assert len(sim.obstacles()) == OBSTACLE_SLOTS and sim.contacts() > 0
    sim.set_obstacles(far[:1])
    assert sim.contacts() == 0 and sim.clearance() > 1.0
    sim.set_obstacles([])
    assert sim.clearance() == math.inf


def test_same_commands_give_bit_identical_trajectories() -> None:
    rng = np.random.default_rng(3)
    commands = rng.uniform(-1.0, 1.0, (100, 6))
    obstacles = [Ellipsoid.sphere((0.0, 1.0, -0.1), 0.3),
                 Ellipsoid.sphere((0.5, 0.5, -0.5), 0.1, velocity=(0.0, 0.1, 0.0))]

    def record(sim: UR10Sim) -> np.ndarray:
        sim.set_obstacles(obstacles)
        rows = []
        for command in commands:
            sim.set_command(command)
            sim.step(4 * DT)
            t, q, qdot = sim.state()
            rows.append(np.concatenate([[t, sim.clearance(), sim.contacts()], q, qdot]))
        return np.array(rows)

    first, second = UR10Sim(q0=Q_WORK), UR10Sim(q0=Q_WORK)
    reference = record(first)
    np.testing.assert_array_equal(reference, record(second))
    first.reset(Q_WORK)
    np.testing.assert_array_equal(reference, record(first))
    assert np.ptp(reference[:, 3:9], axis=0).min() > 0.01


@pytest.mark.parametrize('kwargs', [{'mode': 'position'}, {'q0': [0.0] * 5},
                                    {'q0': [0.0, 0.0, 4.0, 0.0, 0.0, 0.0]},
                                    {'command_timeout': 0.0}, {'timeout_deceleration': -1.0}])
def test_bad_construction_arguments_are_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        UR10Sim(**kwargs)


def test_robot_description_is_the_urdf() -> None:
    text = UR10Sim(mode='kinematic').robot_description()
    assert '<robot name="ur10"' in text
    assert all(f'name="{name}"' in text for name in JOINT_NAMES)
    assert 'package://' in text
    assert 'package://' not in UR10Sim(mode='kinematic').robot_description(True)


@pytest.mark.parametrize('mode', ['servo', 'kinematic'])
def test_environment_contacts_report_the_pedestal(mode: str) -> None:
    sim = UR10Sim(mode=mode, q0=Q_WORK)
    assert sim.environment_contacts() == 0
    # Arm hanging straight down along the column.
    sim.reset([0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0])
    assert sim.environment_contacts() > 0
    names = {sim.model.geom(int(g)).name for g in sim.data.contact.geom[:sim.data.ncon].ravel()}
    assert 'pedestal' in names and 'floor' not in names


def test_set_obstacles_refuses_a_non_list() -> None:
    sim = UR10Sim(mode='kinematic')
    with pytest.raises(ValueError, match='list of Ellipsoid'):
        sim.set_obstacles(Ellipsoid.sphere((0.0, 0.0, 0.0), 0.1))
