"""The quaternion DMP: reproduction, convergence, the double cover, the shared phase, demos."""

import math

from dmp_generator.demos import Demonstration, load_csv, minimum_jerk, with_orientation
from dmp_generator.dmp import DmpParameters
from dmp_generator.generator import Generator, GeneratorConfig
from dmp_generator.quaternion_dmp import QuaternionDmp
from hqp_controller import rotations
import numpy as np
import pytest

DOWN = np.array([1.0, 0.0, 0.0, 0.0])
# The gripper tilted 40 deg from down about base y: a pick approach's start.
TILTED = rotations.multiply(rotations.exp(np.array([0.0, 0.5 * math.radians(40.0), 0.0])), DOWN)


def demonstrated_path(duration: float = 4.0, samples: int = 401) -> tuple:
    """Return a curved orientation path: its rotation vector sweeps a loop while it grows."""
    times = np.linspace(0.0, duration, samples)
    s = times / duration
    smooth = 10.0 * s ** 3 - 15.0 * s ** 4 + 6.0 * s ** 5
    vectors = np.column_stack((1.2 * smooth, 0.6 * np.sin(math.pi * smooth),
                               0.4 * np.sin(2.0 * math.pi * smooth)))
    start = rotations.as_quaternion([0.2, -0.1, 0.3, 0.9])
    quaternions = np.array([rotations.multiply(rotations.exp(0.5 * v), start) for v in vectors])
    # Store every other sample with the opposite sign: the same orientations (q ~ -q).
    quaternions[1::2] *= -1.0
    return times, quaternions


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([rotations.angle_between(p, q) for p, q in zip(a, b)])


def test_reproduces_a_demonstrated_orientation_path_within_1_deg_rms():
    times, demo = demonstrated_path()
    dmp = QuaternionDmp.learn(times, demo, DmpParameters(n_basis=50))
    t, q, _ = dmp.rollout(demo[0], demo[-1], dt=0.01)
    reference = demo[np.searchsorted(times, t - 1e-9)]
    error = angles(q, reference)
    rms = math.degrees(math.sqrt(np.mean(error ** 2)))
    assert rms < 1.0, rms
    assert math.degrees(rotations.angle_between(q[-1], demo[-1])) < 0.5


def test_converges_to_a_new_goal_and_a_goal_given_as_minus_g_is_the_same_motion():
    times, demo = demonstrated_path()
    dmp = QuaternionDmp.learn(times, demo, DmpParameters(n_basis=50))
    goal = rotations.multiply(rotations.exp(np.array([0.0, 0.6, -0.3])), demo[-1])
    _, q, omega = dmp.rollout(demo[0], goal, dt=0.01, duration=6.0)
    assert math.degrees(rotations.angle_between(q[-1], goal)) < 0.5
    assert np.linalg.norm(omega[-1]) < 1e-2
    _, flipped, _ = dmp.rollout(demo[0], -goal, dt=0.01, duration=6.0)
    np.testing.assert_allclose(flipped, q, atol=1e-12)
    # Unit norm kept by the exponential integration, and the sign never jumps.
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0.99)


def test_goal_change_mid_motion_is_reached_without_a_flip_through_the_double_cover():
    """A new goal 160 deg away, sent as -g, at mid-motion: reached within 0.5 deg, the short way.

    Through the double cover the long way round would turn 200 deg: the orientation would pass
    through the antipode of its goal. The path turns at most the rotation angles involved.
    """
    demo = with_orientation(minimum_jerk([0.5, 0.2, 0.3], [0.6, 0.0, 0.1], 4.0, 401), TILTED,
                            DOWN)
    generator = Generator(GeneratorConfig(demo='minimum_jerk', demo_start=(0.5, 0.2, 0.3),
                                          demo_goal=(0.6, 0.0, 0.1), demo_duration=4.0,
                                          demo_samples=401, tau=4.0, fit='forcing',
                                          orientation=True, demo_goal_orientation=tuple(DOWN),
                                          demo_start_orientation=tuple(TILTED),
                                          goal_angular_velocity_limit=2.0))
    np.testing.assert_allclose(generator.demonstration.orientations, demo.orientations)
    generator.set_goal([0.6, 0.0, 0.1], [0.5, 0.2, 0.3])
    new_goal = rotations.multiply(rotations.exp(np.array([0.0, 0.0, 0.5 * math.radians(160.0)])),
                                  DOWN)
    path = []
    for k in range(1, 801):
        if k == 200:
            generator.set_goal([0.6, 0.0, 0.1], orientation=-new_goal)
        generator.step(None, 0.01 * k)
        path.append(generator.orientation_target[0])
    path = np.array(path)
    assert math.degrees(rotations.angle_between(path[-1], new_goal)) < 0.5
    assert np.all(np.sum(path[1:] * path[:-1], axis=1) > 0.99)
    turned = np.sum(angles(path[1:], path[:-1]))
    # At most: the 40 deg tilt towards down and then the 160 deg to the new goal.
    assert math.degrees(turned) < 40.0 + 160.0 + 5.0
    # Every orientation on the way is within 180 deg of the goal: never past its antipode.
    assert math.degrees(angles(path, np.tile(new_goal, (len(path), 1))).max()) < 180.0
    assert generator.finished


def test_position_and_orientation_share_the_phase_and_stop_together():
    """Phase stopping (Eq. 5.8): a held-back end-effector stops the orientation too."""
    config = GeneratorConfig(demo='minimum_jerk', demo_start=(0.5, 0.2, 0.3),
                             demo_goal=(0.6, 0.0, 0.1), demo_duration=4.0, demo_samples=401,
                             tau=4.0, fit='forcing', alpha_c=1e5, orientation=True,
                             demo_goal_orientation=tuple(DOWN),
                             demo_start_orientation=tuple(TILTED))
    free, held = Generator(config), Generator(config)
    for generator in (free, held):
        generator.set_goal([0.6, 0.0, 0.1], [0.5, 0.2, 0.3])
    start = held.orientation_target[0]
    for k in range(1, 201):
        free.step(None, 0.01 * k)
        # The arm stuck at the start: the growing error stops the phase.
        held.step([0.5, 0.2, 0.3], 0.01 * k)
        if k == 150:
            at_150 = held.orientation_target[0]
    assert held.phase > 0.4 > 0.1 > free.phase
    assert rotations.angle_between(held.orientation_target[0], start) < \
        0.25 * rotations.angle_between(free.orientation_target[0], start)
    assert math.degrees(rotations.angle_between(held.orientation_target[0], at_150)) < 0.5


def test_csv_with_orientations(tmp_path):
    times, demo = demonstrated_path(samples=50)
    positions = np.column_stack((times, np.zeros_like(times), np.ones_like(times)))
    path = tmp_path / 'pose.csv'
    rows = ['t,x,y,z,qx,qy,qz,qw'] + [','.join(f'{v:.12g}' for v in (t, *p, *q))
                                      for t, p, q in zip(times, positions, demo)]
    path.write_text('\n'.join(rows) + '\n')
    loaded = load_csv(str(path))
    np.testing.assert_allclose(loaded.positions, positions)
    assert np.all(np.sum(loaded.orientations[1:] * loaded.orientations[:-1], axis=1) > 0.0)
    assert np.all(angles(loaded.orientations, demo) < 1e-6)
    path.write_text('0,0,0,0,0,0,0,1\n1,0,0,0\n2,0,0,0\n')
    with pytest.raises(ValueError, match='8'):
        load_csv(str(path))


def test_bad_orientation_inputs_are_refused(tmp_path):
    with pytest.raises(ValueError, match='orientations'):
        Demonstration(np.arange(3.0), np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match='modified'):
        QuaternionDmp(DmpParameters(formulation='schaal', n_basis=5), np.zeros((5, 3)), 1.0)
    with pytest.raises(ValueError, match='demo_goal_orientation'):
        GeneratorConfig(orientation=True, demo_goal_orientation=(0.0, 0.0, 0.0, 0.0))
    positions_only = tmp_path / 'positions.csv'
    positions_only.write_text('0,0,0,0\n1,0.1,0,0\n2,0.2,0,0\n')
    with pytest.raises(ValueError, match='no orientations'):
        Generator(GeneratorConfig(demo='csv', demo_path=str(positions_only), orientation=True,
                                  n_basis=5))
