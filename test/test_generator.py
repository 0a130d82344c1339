"""Generator: the 100 Hz contract the DMP node relies on, avoidance, feedback, goal changes."""

import math

from dmp_generator.demos import ellipsoid_arc
from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.obstacles import Ellipsoid
import numpy as np
import pytest

DT = 0.01
# §5.5, Fig. 5.11: the obstacle beside the Table 5.2 arc; the radius is ours.
OBSTACLE_CENTRE, OBSTACLE_RADIUS = np.array([0.2, 0.95, -0.2]), 0.15


def _run(generator: Generator, steps: int, feedback=None, t0: float = 0.0) -> tuple:
    positions, velocities, accelerations = [], [], []
    for k in range(steps):
        position, velocity, acceleration = generator.step(feedback, t0 + DT * k)
        positions.append(position)
        velocities.append(velocity)
        accelerations.append(acceleration)
    return np.array(positions), np.array(velocities), np.array(accelerations)


@pytest.fixture(scope='module')
def arc():
    return ellipsoid_arc()


def _arc_generator(**overrides) -> Generator:
    return Generator(GeneratorConfig(arc_table='5.2', **overrides))


def test_from_dict_converts_ros_parameters():
    config = GeneratorConfig.from_dict({
        'formulation': 'schaal', 'tau': 8, 'n_basis': 50, 'closed_loop': True,
        'demo': 'minimum_jerk', 'demo_goal': [1, 2, 3], 'coupling': 'steering'})
    assert config.tau == 8.0 and isinstance(config.tau, float)
    assert config.demo_goal == (1.0, 2.0, 3.0)
    assert config.closed_loop is True and config.n_basis == 50
    assert config.dmp_parameters().formulation == 'schaal'
    assert config.dmp_parameters().damping == 25.0
    with pytest.raises(ValueError, match='unknown'):
        GeneratorConfig.from_dict({'tua': 8.0})
    with pytest.raises(ValueError, match='closed_loop'):
        GeneratorConfig.from_dict({'closed_loop': 'yes'})
    with pytest.raises(ValueError, match='formulation'):
        GeneratorConfig.from_dict({'formulation': 'ijspeert'})
    with pytest.raises(ValueError, match='coupling'):
        GeneratorConfig.from_dict({'coupling': 'vortex'})
    with pytest.raises(ValueError, match='demo_path'):
        GeneratorConfig.from_dict({'demo': 'mcap'})
    with pytest.raises(ValueError, match='tau'):
        GeneratorConfig.from_dict({'tau': -1.0})


def test_contract_and_finished_flag(arc):
    generator = _arc_generator()
    assert not generator.active
    with pytest.raises(ValueError, match='set_goal'):
        generator.step(None, 0.0)
    with pytest.raises(ValueError, match='start'):
        generator.set_goal(arc.end)
    generator.set_goal(arc.end, arc.start)
    assert generator.active and not generator.finished
    position, velocity, acceleration = generator.step(None, 0.0)
    assert position.shape == velocity.shape == acceleration.shape == (3,)
    np.testing.assert_allclose(position, arc.start)
    positions, _, _ = _run(generator, 1500, t0=DT)
    assert generator.finished
    assert np.linalg.norm(positions[-1] - arc.end) < 1e-2
    np.testing.assert_allclose(generator.demonstration.positions, arc.positions)
    nominal = generator.nominal_path()
    np.testing.assert_allclose(nominal.positions[1:], positions[:1000], atol=1e-9)


def test_finished_only_after_tau(arc):
    generator = _arc_generator()
    generator.set_goal(arc.end, arc.start)
    flags = []
    for k in range(1201):
        generator.step(None, DT * k)
        flags.append(generator.finished)
    assert not any(flags[:1000])
    assert flags[-1]


def test_time_that_does_not_advance_or_jumps(arc):
    generator = _arc_generator(max_dt=0.05)
    generator.set_goal(arc.end, arc.start)
    _run(generator, 200)
    first = generator.step(None, 2.0)
    again = generator.step(None, 2.0)
    phase = generator.phase
    backwards = generator.step(None, 1.0)
    for a, b, c in zip(first, again, backwards):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert generator.phase == phase
    generator.step(None, 31.0)
    alpha_x = generator.config.alpha_x
    assert generator.phase == pytest.approx(phase * math.exp(-alpha_x * 0.05 / 10.0))
    with pytest.raises(ValueError, match='finite'):
        generator.step(None, float('nan'))
    with pytest.raises(ValueError, match='feedback'):
        generator.step([0.0, 1.0], 32.0)


@pytest.mark.parametrize('coupling', ['steering', 'dynamic_potential'])
def test_avoidance_on_the_table_5_2_arc(arc, coupling):
    obstacle = Ellipsoid.sphere(OBSTACLE_CENTRE, OBSTACLE_RADIUS)
    plain = _arc_generator()
    plain.set_goal(arc.end, arc.start)
    plain.set_obstacles([obstacle])
    unavoided, _, _ = _run(plain, 1501)
    assert (np.linalg.norm(unavoided - OBSTACLE_CENTRE, axis=1) < OBSTACLE_RADIUS).any()

    generator = _arc_generator(coupling=coupling)
    generator.set_goal(arc.end, arc.start)
    generator.set_obstacles([obstacle])
    positions, velocities, _ = _run(generator, 1501)
    clearance = np.linalg.norm(positions - OBSTACLE_CENTRE, axis=1) - OBSTACLE_RADIUS
    assert clearance.min() > 0.0
    assert np.linalg.norm(positions[-1] - arc.end) < 1e-2
    assert np.all(np.isfinite(velocities))
    # Plots compare against the plan without obstacles, which stays retrievable.
    nominal = generator.nominal_path().positions
    assert (np.linalg.norm(nominal - OBSTACLE_CENTRE, axis=1) < OBSTACLE_RADIUS).any()


def test_phase_stopping_holds_and_resumes(arc):
    generator = _arc_generator(alpha_c=1e4)
    generator.set_goal(arc.end, arc.start)
    tracked = arc.start
    t = 0.0
    for _ in range(300):
        tracked, _, _ = generator.step(tracked, t)
        t += DT
    held_at, phase_held = tracked.copy(), generator.phase
    for _ in range(300):
        plan, _, _ = generator.step(held_at, t)
        t += DT
    # Eq. 5.8 slows the phase only; the transformation system still settles towards the
    # attractor of the frozen phase, so the plan itself moves on by some decimetres.
    assert generator.phase > 0.85 * phase_held
    assert np.linalg.norm(plan - held_at) < 1.0
    free_decay = math.exp(-generator.config.alpha_x * 3.0 / generator.config.tau)
    assert free_decay < 0.2
    tracked = plan
    for _ in range(1500):
        tracked, _, _ = generator.step(tracked, t)
        t += DT
    assert generator.phase < 0.01 * phase_held
    assert np.linalg.norm(tracked - arc.end) < 1e-2


def _goal_change_run(limit: float) -> tuple:
    generator = Generator(GeneratorConfig(demo='minimum_jerk', demo_goal=(0.4, 0.2, 0.0),
                                          demo_duration=2.0, tau=2.0,
                                          goal_velocity_limit=limit))
    generator.set_goal((0.4, 0.2, 0.0), (0.0, 0.0, 0.0))
    new_goal = np.array([0.4, 1.0, 0.3])
    velocities, positions = [], []
    for k in range(601):
        if k == 80:
            generator.set_goal(new_goal, start=(5.0, 5.0, 5.0))
        position, velocity, _ = generator.step(None, DT * k)
        velocities.append(velocity)
        positions.append(position)
    jumps = np.linalg.norm(np.diff(velocities, axis=0), axis=1)
    return jumps, np.array(positions), new_goal, generator


def test_goal_change_mid_motion_is_smooth():
    limit = 0.25
    jumps, positions, new_goal, generator = _goal_change_run(limit)
    assert jumps[79:].max() <= limit
    assert jumps[79:].max() < 2.0 * jumps[:79].max()
    # The start given mid-motion is ignored: the motion carries on from where it is.
    assert np.linalg.norm(positions[81] - positions[80]) < 0.05
    assert np.linalg.norm(positions[-1] - new_goal) < 1e-2
    assert generator.finished
    np.testing.assert_allclose(generator.goal, new_goal)
    unlimited, _, _, _ = _goal_change_run(1e3)
    assert unlimited[79:].max() > limit


def test_new_goal_after_finishing_plans_from_the_given_start(arc):
    generator = _arc_generator(tau=5.0)
    generator.set_goal(arc.end, arc.start)
    _run(generator, 800)
    assert generator.finished
    start, goal = arc.end + 0.01, arc.start
    generator.set_goal(goal, start)
    assert not generator.finished
    position, _, _ = generator.step(None, 8.0)
    assert np.linalg.norm(position - start) < 2e-3
    positions, _, _ = _run(generator, 800, t0=8.0 + DT)
    assert np.linalg.norm(positions[-1] - goal) < 1e-2


def test_resending_a_reached_goal_keeps_still(arc):
    generator = _arc_generator(tau=5.0)
    generator.set_goal(arc.end, arc.start)
    positions, _, _ = _run(generator, 800)
    assert generator.finished
    generator.set_goal(arc.end + 1e-3, positions[-1])
    later, _, _ = _run(generator, 300, t0=8.0)
    assert generator.finished
    assert np.linalg.norm(later - arc.end, axis=1).max() < generator.config.goal_tolerance


def test_demonstration_from_csv(tmp_path, arc):
    path = tmp_path / 'demo.csv'
    np.savetxt(path, np.column_stack((arc.times, arc.positions)), delimiter=',',
               header='t,x,y,z', comments='')
    generator = Generator(GeneratorConfig.from_dict({'demo': 'csv', 'demo_path': str(path)}))
    np.testing.assert_allclose(generator.demonstration.positions, arc.positions)
    generator.set_goal(arc.end, arc.start)
    positions, _, _ = _run(generator, 1001)
    error = np.linalg.norm(positions - arc.positions, axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 2e-3


def test_closed_loop_restarts_from_the_feedback(arc):
    generator = _arc_generator(closed_loop=True)
    generator.set_goal(arc.end, arc.start)
    tracked = arc.start
    for k in range(400):
        target, velocity, _ = generator.step(tracked, DT * k)
        # A robot lagging by 2 cm along x feeds back where it really is.
        lagging = target - np.array([0.02, 0.0, 0.0])
        if k > 0:
            assert np.linalg.norm(target - (tracked + velocity * DT)) < 2e-3
        tracked = lagging
    open_loop = _arc_generator()
    open_loop.set_goal(arc.end, arc.start)
    perfect = _arc_generator(closed_loop=True)
    perfect.set_goal(arc.end, arc.start)
    followed = arc.start
    for k in range(300):
        expected = open_loop.step(None, DT * k)[0]
        followed = perfect.step(followed, DT * k)[0]
        np.testing.assert_allclose(followed, expected, atol=1e-12)


def test_set_tau_mid_motion_keeps_velocity(arc):
    generator = _arc_generator()
    generator.set_goal(arc.end, arc.start)
    _, velocities, _ = _run(generator, 300)
    generator.set_tau(5.0)
    _, after, _ = generator.step(None, 2.99 + 1e-4)
    np.testing.assert_allclose(after, velocities[-1], atol=0.01 * np.linalg.norm(after))
    with pytest.raises(ValueError, match='tau'):
        generator.set_tau(0.0)


def test_goal_shift_along_the_constant_axis(arc):
    generator = _arc_generator()
    goal = arc.end + np.array([0.0, 0.3, 0.0])
    generator.set_goal(goal, arc.start)
    positions, _, _ = _run(generator, 1501)
    assert np.abs(positions).max() < 3.0
    assert np.linalg.norm(positions[1000:] - goal, axis=1).max() < 1e-2


def test_substeps_converge_to_the_same_motion(arc):
    """The linear part is exact and the input second order: sub-stepping changes little."""
    results = []
    for substeps in (1, 4):
        generator = _arc_generator(substeps=substeps, coupling='dynamic_potential')
        generator.set_goal(arc.end, arc.start)
        generator.set_obstacles([Ellipsoid.sphere(OBSTACLE_CENTRE, OBSTACLE_RADIUS)])
        results.append(_run(generator, 1001)[0])
    assert np.abs(results[0] - results[1]).max() < 2e-3


def test_schaal_refuses_goals_that_blow_up_its_shape(arc):
    """§5.1: along y the arc ends where it starts, so Eq. 5.1 learned 1 / (g - y0) weights."""
    shifted = arc.end + np.array([0.0, 0.3, 0.0])
    schaal = _arc_generator(formulation='schaal')
    with pytest.raises(ValueError, match='modified'):
        schaal.set_goal(shifted, arc.start)
    schaal.set_goal(arc.end + np.array([0.1, 0.0, 0.0]), arc.start)
    _run(schaal, 100)
    with pytest.raises(ValueError, match='scale the learned shape'):
        schaal.set_goal(shifted)
    modified = _arc_generator()
    modified.set_goal(shifted, arc.start)
    assert modified.active
