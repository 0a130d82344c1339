"""DMP formulations, integration and learning against the thesis's chapter 5 numbers."""

import math

from dmp_generator.basis import GaussianBasis
from dmp_generator.demos import ellipsoid_arc, minimum_jerk
from dmp_generator.dmp import Dmp
from dmp_generator.learning import learn, trajectory_problem
from dmp_generator.transformation import DEFAULT_ALPHA_X, DmpParameters, FORMULATIONS, \
    shape_scale, spring_damper_transition
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.linalg import expm

# Table 5.1 and §5.3: minimum jerk from 0 to 2 m in 10 s.
Y0, G, TAU = 0.0, 2.0, 10.0


@pytest.fixture(scope='module')
def min_jerk():
    return minimum_jerk(Y0, G, TAU)


@pytest.fixture(scope='module')
def table_5_1(min_jerk):
    """Learn the DMPs of Table 5.1 with the thesis's fit (Eq. 5.10 - 5.15)."""
    return {name: learn(min_jerk, DmpParameters(formulation=name))
            for name in ('schaal', 'modified')}


@pytest.fixture(scope='module')
def arc():
    return ellipsoid_arc()


@pytest.fixture(scope='module')
def arc_dmp(arc):
    return learn(arc, DmpParameters(formulation='modified'), fit='trajectory')


def test_table_5_1_gains():
    assert DmpParameters(formulation='schaal').damping == 25.0
    assert DmpParameters(formulation='schaal').stiffness == pytest.approx(25.0 * 25.0 / 4.0)
    assert DmpParameters(formulation='modified').stiffness == pytest.approx(200.0)
    assert DmpParameters(formulation='modified').damping == pytest.approx(2.0 * math.sqrt(200))
    assert DEFAULT_ALPHA_X == pytest.approx(-math.log(0.001))


@settings(max_examples=30, deadline=None, derandomize=True)
@given(h=st.floats(1e-4, 0.1), tau=st.floats(0.2, 20.0), stiffness=st.floats(1.0, 1e4),
       damping_ratio=st.floats(0.0, 3.0))
def test_transition_is_the_exact_matrix_exponential(h, tau, stiffness, damping_ratio):
    damping = 2.0 * damping_ratio * math.sqrt(stiffness)
    augmented = np.array([[0.0, 1.0, 0.0], [-stiffness, -damping, 1.0], [0.0, 0.0, 0.0]])
    exact = expm(augmented * h / tau)
    ours = spring_damper_transition(h, tau, stiffness, damping)
    reference = (exact[0, 0], exact[0, 1], exact[1, 0], exact[1, 1], exact[0, 2], exact[1, 2])
    scale = np.abs(reference).max()
    np.testing.assert_allclose(ours, reference, atol=1e-9 * scale, rtol=1e-7)


def test_basis_follows_eq_5_13():
    basis = GaussianBasis(100, DEFAULT_ALPHA_X)
    grid = np.exp(-DEFAULT_ALPHA_X * np.linspace(0.0, 1.0, 101))
    np.testing.assert_allclose(basis.centres, grid[1:])
    np.testing.assert_allclose(basis.widths, np.abs(np.diff(grid)))
    assert basis.centres[-1] == pytest.approx(0.001)
    rows = basis.normalised(np.geomspace(1e-6, 1.0, 50))
    np.testing.assert_allclose(rows.sum(axis=1), 1.0)
    # The squared form: symmetric about each centre, unlike the printed Eq. 5.4.
    c, s = basis.centres[50], basis.widths[50]
    left, right = basis.activations(np.array([c - s, c + s]))[:, 50]
    assert left == pytest.approx(right) == pytest.approx(math.exp(-0.5))


@pytest.mark.parametrize('name', ['schaal', 'modified'])
def test_table_5_1_reproduction(min_jerk, table_5_1, name):
    rollout = table_5_1[name].rollout(Y0, G, TAU)
    rms = np.sqrt(np.mean((rollout.positions - min_jerk.positions) ** 2))
    assert rms < 0.005 * abs(G - Y0)


@pytest.mark.parametrize('name', ['schaal', 'modified'])
def test_timescales_stretch_the_same_shape(min_jerk, table_5_1, name):
    dmp = table_5_1[name]
    reference = dmp.rollout(Y0, G, TAU)
    for tau in (8.0, 9.0, 10.0, 11.0, 12.0):
        rollout = dmp.rollout(Y0, G, tau, dt=tau / 1000.0)
        assert abs(rollout.positions[-1, 0] - G) < 0.01 * abs(G - Y0)
        # Same number of steps over tau: sample k is at the same fraction of the motion.
        np.testing.assert_allclose(rollout.positions, reference.positions,
                                   atol=0.005 * abs(G - Y0))
    slow = dmp.rollout(Y0, G, 12.0)
    assert slow.positions[500, 0] < reference.positions[500, 0] - 0.1


@pytest.mark.parametrize('name', ['schaal', 'modified'])
def test_new_goals_are_reached(table_5_1, name):
    """Fig. 5.5 / 5.6: every rollout ends (at 1.5 tau) within 1e-2 of its goal."""
    for goal in (-4.0, -3.0, -2.0, -1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0):
        rollout = table_5_1[name].rollout(Y0, goal, TAU, duration=1.5 * TAU)
        assert abs(rollout.positions[-1, 0] - goal) < 1e-2
        if name == 'schaal':
            # 5.1 scales the whole motion with g - y0, so it is there at t = tau already.
            assert abs(rollout.positions[1000, 0] - goal) < 1e-2


def test_schaal_goal_scaling_is_exact_but_modified_changes_shape(table_5_1):
    """Fig. 5.5 / 5.6: 5.1 scales the demonstration; 5.7 reaches g with another shape."""
    reference = table_5_1['schaal'].rollout(Y0, G, TAU).positions
    scaled = table_5_1['schaal'].rollout(Y0, -4.0, TAU).positions
    np.testing.assert_allclose(scaled, reference * (-4.0 / G), atol=1e-6)
    modified = table_5_1['modified'].rollout(Y0, -4.0, TAU).positions
    assert np.abs(modified - reference * (-4.0 / G)).max() > 0.05


def test_goal_equal_to_start(table_5_1):
    """§5.1: with y0 == g, 5.1 generates no movement; 5.7 still produces the learned shape."""
    schaal = table_5_1['schaal'].rollout(Y0, Y0, TAU, duration=1.5 * TAU).positions
    modified = table_5_1['modified'].rollout(Y0, Y0, TAU, duration=1.5 * TAU).positions
    assert np.abs(schaal - Y0).max() < 1e-9
    assert 0.25 * abs(G - Y0) < np.abs(modified - Y0).max() < 2.0 * abs(G - Y0)
    assert abs(modified[-1, 0] - Y0) < 1e-2


def test_goal_close_to_start_blows_up_5_1_but_not_5_7():
    """§5.1: the forcing terms of 5.1 are unstable for y0 close to g; 5.7's are not."""
    times = np.linspace(0.0, TAU, 1001)
    out_and_back = 0.5 * np.sin(np.pi * times / TAU) ** 2 + 1e-6 * times / TAU
    demo = minimum_jerk(0.0, 1.0, TAU)
    demo = type(demo)(times, out_and_back)
    schaal = learn(demo, DmpParameters(formulation='schaal'))
    modified = learn(demo, DmpParameters(formulation='modified'))
    assert np.abs(schaal.weights).max() > 1e5
    assert np.abs(modified.weights).max() < 1e3
    assert np.abs(schaal.rollout(0.0, 1.0, TAU).positions).max() > 1e3
    bounded = modified.rollout(0.0, 1.0, TAU, duration=1.5 * TAU).positions
    assert np.abs(bounded).max() < 3.0
    assert abs(bounded[-1, 0] - 1.0) < 1e-2


def test_goal_separated_is_schaal_with_k_and_d(min_jerk):
    """Eq. 5.5 is Eq. 5.1 with K = alpha_z beta_z, D = alpha_z: same gains, same rollout."""
    gains = {'alpha_z': 20.0, 'beta_z': 5.0}
    a = learn(min_jerk, DmpParameters(formulation='schaal', **gains)).rollout(Y0, 3.0, TAU)
    b = learn(min_jerk, DmpParameters(formulation='goal_separated', **gains)).rollout(
        Y0, 3.0, TAU)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-9)


def test_prada_reproduces_and_switches_to_the_goal(min_jerk):
    dmp = learn(min_jerk, DmpParameters(formulation='prada'))
    rollout = dmp.rollout(Y0, G, TAU, duration=1.5 * TAU)
    rms = np.sqrt(np.mean((rollout.positions[:1001] - min_jerk.positions) ** 2))
    assert rms < 0.005 * abs(G - Y0)
    assert abs(rollout.positions[-1, 0] - G) < 1e-2


@pytest.mark.parametrize('name', FORMULATIONS)
def test_trajectory_fit_models_the_integrated_rollout(name):
    """The fit's affine model of the rollout in w is the rollout ``Dmp.step`` integrates."""
    rng = np.random.default_rng(4)
    parameters = DmpParameters(formulation=name, n_basis=20)
    demo = ellipsoid_arc(duration=TAU, n_samples=501)
    sensitivity, residual = trajectory_problem(demo, parameters, settle=0.5)
    weights = rng.normal(0.0, 0.5, (20, 3))
    scale = shape_scale(parameters, demo.end, demo.start)
    targets = np.vstack((demo.positions[1:], np.tile(demo.end, (250, 1))))
    predicted = targets - residual + sensitivity @ (weights * scale)
    rollout = Dmp(parameters, weights, TAU).rollout(demo.start, demo.end, TAU, dt=0.02,
                                                    duration=1.5 * TAU)
    np.testing.assert_allclose(predicted, rollout.positions[1:], atol=1e-9)


def test_arc_reproduction_from_rest(arc, arc_dmp):
    """Table 5.2 arc in 3-D: the DMP starts at rest although the demonstration starts moving."""
    rollout = arc_dmp.rollout(arc.start, arc.end, TAU)
    error = np.linalg.norm(rollout.positions - arc.positions, axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 2e-3
    assert np.all(rollout.velocities[0] == 0.0)
    assert np.linalg.norm(arc.velocity_at_start()) > 0.1


def test_arc_forcing_fit_needs_the_demonstrated_start_velocity(arc):
    """The thesis's fit reproduces the arc only when started with the arc's velocity."""
    dmp = learn(arc, DmpParameters(formulation='modified'), fit='forcing')
    moving = dmp.rollout(arc.start, arc.end, TAU, velocity=arc.velocity_at_start())
    resting = dmp.rollout(arc.start, arc.end, TAU)
    assert np.sqrt(np.mean(np.sum((moving.positions - arc.positions) ** 2, 1))) < 2e-3
    assert np.sqrt(np.mean(np.sum((resting.positions - arc.positions) ** 2, 1))) > 1e-2


def test_arc_stays_at_its_goal_after_tau(arc, arc_dmp):
    rollout = arc_dmp.rollout(arc.start, arc.end, TAU, duration=3.0 * TAU)
    distance = np.linalg.norm(rollout.positions - arc.end, axis=1)
    assert distance[1000:1501].max() < 1e-2
    assert distance[1500:].max() < 1e-2
    assert distance[-1] < 1e-3


def test_arc_goal_shift_along_an_axis_with_start_equal_to_end(arc, arc_dmp):
    """Shift the goal along y, where the arc ends where it starts: 5.7 adapts, 5.1 explodes."""
    assert arc.end[1] == pytest.approx(arc.start[1])
    goal = arc.end + np.array([0.0, 0.3, 0.0])
    rollout = arc_dmp.rollout(arc.start, goal, TAU, duration=1.5 * TAU)
    assert np.abs(rollout.positions).max() < 3.0
    assert np.linalg.norm(rollout.positions[1000:] - goal, axis=1).max() < 1e-2
    schaal = learn(arc, DmpParameters(formulation='schaal'), fit='trajectory')
    exploded = schaal.rollout(arc.start, goal, TAU).positions
    assert np.abs(exploded).max() > 1e3


def test_retime_keeps_velocity_continuous(arc_dmp, arc):
    state = arc_dmp.start(arc.start, arc.end, TAU)
    for _ in range(300):
        arc_dmp.step(state, 0.01)
    before = state.velocity
    state.retime(5.0)
    np.testing.assert_allclose(state.velocity, before)
    assert state.tau == 5.0


def test_phase_stopping_slows_the_phase(table_5_1):
    dmp = Dmp(DmpParameters(formulation='modified', alpha_c=1e4),
              table_5_1['modified'].weights, TAU)
    free, held = dmp.start([Y0], [G], TAU), dmp.start([Y0], [G], TAU)
    dmp.step(free, 1.0)
    dmp.step(held, 1.0, tracking_error_sq=0.1 ** 2)
    assert free.phase == pytest.approx(math.exp(-DEFAULT_ALPHA_X / TAU))
    assert held.phase == pytest.approx(math.exp(-DEFAULT_ALPHA_X / TAU / 101.0))


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match='formulation'):
        DmpParameters(formulation='ijspeert')
    with pytest.raises(ValueError, match='n_basis'):
        DmpParameters(n_basis=1)
    with pytest.raises(ValueError, match='alpha_c'):
        DmpParameters(alpha_c=-1.0)
    dmp = Dmp(DmpParameters(n_basis=5), np.zeros((5, 3)), TAU)
    with pytest.raises(ValueError, match='goal'):
        dmp.start(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match='tau'):
        dmp.start(np.zeros(3), np.zeros(3), tau=0.0)
    with pytest.raises(ValueError, match='weights'):
        Dmp(DmpParameters(n_basis=5), np.zeros((4, 3)), TAU)
    with pytest.raises(ValueError, match='fit'):
        learn(minimum_jerk(0.0, 1.0, 1.0), fit='locally_weighted')


def test_output_acceleration_is_the_derivative_of_the_velocity(arc_dmp, arc, table_5_1):
    # The output is the acceleration at the end of each step under that step's held input;
    # within a step it drifts with the spring-damper, so it differs from the step's mean
    # (v_k - v_k-1) / h by a few percent of the largest acceleration, an O(h) effect.
    for dmp, start, goal in ((arc_dmp, arc.start, arc.end), (table_5_1['schaal'], [Y0], [G])):
        rollout = dmp.rollout(start, goal, TAU)
        mean = np.diff(rollout.velocities, axis=0) / np.diff(rollout.times)[:, None]
        scale = np.abs(rollout.accelerations).max()
        np.testing.assert_allclose(rollout.accelerations[1:], mean, atol=0.05 * scale)
