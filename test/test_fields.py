"""Force fields of thesis chapter 4 against their equations, on hand-computed cases."""

import math

from hqp_controller import fields
from hqp_controller.obstacles import Ellipsoid
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

BALL = Ellipsoid.sphere((0.0, 0.0, 0.0), 0.2, name='ball')
EGG = Ellipsoid(center=(0.1, 0.0, 0.0), semi_axes=(0.3, 0.15, 0.1), name='egg')
coordinate = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)
points = st.tuples(coordinate, coordinate, coordinate).map(np.array)


def test_paraboloidal_is_gain_times_error():
    out = fields.paraboloidal_attraction((1.0, 2.0, 3.0), (1.5, 2.0, 2.0), gain=0.4,
                                         max_speed=math.inf)
    np.testing.assert_allclose(out.velocity, [0.2, 0.0, -0.4])
    assert out.active


def test_conical_has_constant_norm_and_zero_at_goal():
    out = fields.conical_attraction((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), gain=0.2)
    np.testing.assert_allclose(out.velocity, [0.12, 0.16, 0.0])
    at_goal = fields.conical_attraction((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), gain=0.2)
    np.testing.assert_array_equal(at_goal.velocity, np.zeros(3))


def test_combined_switches_continuously_at_switch_distance():
    gain, rho = 2.0, 0.3
    origin = (0.0, 0.0, 0.0)
    near = fields.combined_attraction(origin, (0.1, 0.0, 0.0), gain, rho, math.inf)
    np.testing.assert_allclose(near.velocity, [0.2, 0.0, 0.0])
    far = fields.combined_attraction(origin, (0.0, 2.0, 0.0), gain, rho, math.inf)
    np.testing.assert_allclose(far.velocity, [0.0, gain * rho, 0.0])
    below = fields.combined_attraction(origin, (rho - 1e-9, 0.0, 0.0), gain, rho, math.inf)
    above = fields.combined_attraction(origin, (rho + 1e-9, 0.0, 0.0), gain, rho, math.inf)
    np.testing.assert_allclose(below.velocity, above.velocity, atol=1e-8)


def test_attraction_saturates():
    out = fields.paraboloidal_attraction((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), 1.0, max_speed=0.3)
    np.testing.assert_allclose(out.velocity, [0.3, 0.0, 0.0])


def test_repulsive_matches_eq_4_8_on_a_sphere():
    gain, influence = 1e-3, 0.3
    eta = 0.1
    expected = gain / eta ** 2 * (1.0 / eta - 1.0 / influence) * np.array([0.0, 1.0, 0.0])
    out = fields.repulsive_field((0.0, 0.3, 0.0), [BALL], gain, influence, max_speed=math.inf)
    np.testing.assert_allclose(out.velocity, expected)
    assert out.active
    outside = fields.repulsive_field((0.0, 0.6, 0.0), [BALL], gain, influence)
    assert not outside.active
    np.testing.assert_array_equal(outside.velocity, np.zeros(3))


def test_repulsive_with_gamma_three_and_ellipsoid_distance():
    gain, influence, gamma = 1e-4, 0.2, 3.0
    # Along EGG's long axis the surface is at x = 0.4: η = 0.1, ∇η = +x.
    expected = gain / 0.1 ** 2 * (1.0 / 0.1 - 1.0 / influence) ** 2
    out = fields.repulsive_field((0.5, 0.0, 0.0), EGG, gain, influence, gamma, math.inf)
    np.testing.assert_allclose(out.velocity, [expected, 0.0, 0.0])


def test_repulsive_superposes_and_saturates():
    other = Ellipsoid.sphere((0.0, 0.6, 0.0), 0.2)
    between = (0.0, 0.3, 0.0)
    out = fields.repulsive_field(between, [BALL, other], 1e-3, 0.3, max_speed=math.inf)
    np.testing.assert_allclose(out.velocity, np.zeros(3), atol=1e-12)
    near = fields.repulsive_field((0.0, 0.2001, 0.0), [BALL], 1e-3, 0.3, max_speed=0.4)
    np.testing.assert_allclose(near.velocity, [0.0, 0.4, 0.0])
    inside = fields.repulsive_field((0.0, 0.0, -0.1), [BALL], 1e-3, 0.3, max_speed=0.4)
    np.testing.assert_allclose(inside.velocity, [0.0, 0.0, -0.4])


def test_eq_4_9_is_eq_4_10_with_lambda_one():
    r = np.array([0.3, -0.7, 0.0])
    phi = 0.4
    px, py = math.cos(phi), math.sin(phi)
    x, y = r[0], r[1]
    printed = [py * x * y - px * y ** 2, px * x * y - py * x ** 2, 0.0]
    np.testing.assert_allclose(fields.dipole_field(r, np.array([px, py, 0.0]), 1.0), printed)


def test_dipole_family_shapes():
    r = np.array([0.2, 0.5, -0.1])
    p = np.array([0.0, 0.6, 0.8])
    np.testing.assert_allclose(fields.dipole_field(r, p, 0.0), -p * float(r @ r))
    attractive = fields.dipole_field(r, p, 2.0)
    np.testing.assert_allclose(attractive, 2.0 * float(p @ r) * r - p * float(r @ r))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(points, points)
def test_vortex_is_orthogonal_to_radial(r, direction):
    length = np.linalg.norm(direction)
    if length < 1e-3:
        return
    f = fields.dipole_field(r, direction / length, 1.0)
    assert abs(float(f @ r)) <= 1e-9 * (1.0 + float(r @ r)) ** 1.5


def test_vortex_field_blend_of_eq_4_11():
    goal = np.array([2.0, 0.0, 0.0])
    attraction = np.array([0.1, 0.0, 0.0])
    far = fields.vortex_field((-1.0, 0.3, 0.0), goal, [BALL], 0.2, 0.3, attraction)
    assert not far.active
    np.testing.assert_allclose(far.velocity, attraction)
    # Inside the safety distance σ = 0: the pure vortex, of norm `speed`, tangential.
    p = np.array([-0.15, 0.15, 0.0])
    close = fields.vortex_field(p, goal, [BALL], 0.2, 0.3, attraction, safety=0.05)
    assert close.active
    assert np.linalg.norm(close.velocity) == pytest.approx(0.2)
    assert float(close.velocity @ p) == pytest.approx(0.0, abs=1e-12)
    # It circulates around the obstacle towards the goal, not back.
    assert float(close.velocity @ (goal - BALL.center)) > 0.0
    # Half way through the blend both parts contribute with weights σ and 1 - σ.
    mid = np.array([0.0, 0.2 + 0.15, 0.0])
    out = fields.vortex_field(mid, goal, [BALL], 0.2, 0.3, attraction, safety=0.0)
    sigma = 0.5
    vortex = 0.2 * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(out.velocity, sigma * attraction + (1 - sigma) * vortex)


def hoffmann_potential(x: np.ndarray, v: np.ndarray, lam: float, beta: float) -> float:
    """U_o of Eq. 4.13 as a function of x, for finite differences."""
    cos_theta = float(v @ x) / (np.linalg.norm(v) * np.linalg.norm(x))
    if cos_theta >= 0.0:
        return 0.0
    return lam * (-cos_theta) ** beta * np.linalg.norm(v) / np.linalg.norm(x)


def test_dynamic_potential_field_hand_case():
    # η = 0.1 straight in front of the ball, moving towards it and sideways.
    p = np.array([-0.3, 0.0, 0.0])
    v = np.array([0.2, 0.1, 0.0])
    lam = 0.01
    speed = math.hypot(0.2, 0.1)
    cos_theta = -0.2 / speed
    x_hat = np.array([-1.0, 0.0, 0.0])
    grad_cos = (v / speed - cos_theta * x_hat) / 0.1
    expected = lam * (-cos_theta) * speed / 0.1 * (2.0 * grad_cos - cos_theta / 0.1 * x_hat)
    out = fields.dynamic_potential_field(p, v, [BALL], lam, max_speed=math.inf)
    assert out.active
    np.testing.assert_allclose(out.velocity, expected)


@pytest.mark.parametrize('beta', [2.0, 3.0])
def test_dynamic_potential_field_is_minus_gradient_of_eq_4_13(beta):
    rng = np.random.default_rng(3)
    h = 1e-7
    for _ in range(10):
        x = rng.normal(size=3) * 0.1
        v = -x * 2.0 + rng.normal(size=3) * 0.05
        p = BALL.center + (0.2 + np.linalg.norm(x)) * x / np.linalg.norm(x)
        out = fields.dynamic_potential_field(p, v, [BALL], 0.01, beta, max_speed=math.inf)
        numeric = -np.array([
            (hoffmann_potential(x + h * e, v, 0.01, beta)
             - hoffmann_potential(x - h * e, v, 0.01, beta)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(out.velocity, numeric, rtol=1e-5, atol=1e-9)


def test_dynamic_potential_field_off_when_moving_away_or_with_the_obstacle():
    p = np.array([-0.3, 0.0, 0.0])
    away = fields.dynamic_potential_field(p, (-0.2, 0.1, 0.0), [BALL], 0.01)
    assert not away.active
    np.testing.assert_array_equal(away.velocity, np.zeros(3))
    moving = Ellipsoid.sphere((0.0, 0.0, 0.0), 0.2, velocity=(0.2, 0.0, 0.0))
    together = fields.dynamic_potential_field(p, (0.2, 0.0, 0.0), [moving], 0.01)
    assert not together.active


def test_log_barrier_hand_case_on_a_sphere():
    # d = 0.3, d_m = 1, d_min = d_m - R = 0.8, σ = -0.7, ξ = radial for a sphere.
    gain, d_max = 0.01, 1.0
    sigma, d_min = -0.7, 0.8
    t_value = math.log((1 + sigma / d_min) / (1 - sigma / d_max))
    dt = 1 / (d_min + sigma) + 1 / (d_max - sigma)
    expected = -gain * dt * t_value * np.array([-1.0, 0.0, 0.0])
    out = fields.log_barrier_field((-0.3, 0.0, 0.0), (1.0, 0.0, 0.0), [BALL], gain, d_max,
                                   max_speed=math.inf)
    assert out.active
    np.testing.assert_allclose(out.velocity, expected)
    assert out.velocity[0] < 0.0


def test_log_barrier_is_a_barrier_and_repels_on_an_ellipsoid():
    goal = np.array([1.5, 0.0, 0.0])
    direction = np.array([-0.6, 0.8, 0.0])
    speeds = []
    for gap in (0.2, 0.1, 0.05, 0.01, 0.001):
        start = EGG.center + direction * 0.1
        from hqp_controller.ellipsoid_distance import ellipsoid_distance
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if ellipsoid_distance(start + mid * direction, EGG).distance < gap:
                lo = mid
            else:
                hi = mid
        p = start + hi * direction
        out = fields.log_barrier_field(p, goal, [EGG], 0.01, 2.0, max_speed=math.inf)
        normal = ellipsoid_distance(p, EGG).normal
        assert float(out.velocity @ normal) > 0.0
        speeds.append(np.linalg.norm(out.velocity))
    assert all(a < b for a, b in zip(speeds, speeds[1:]))


def test_log_barrier_branches_and_bad_goal():
    goal = np.array([0.5, 0.0, 0.0])
    beyond = (-0.8, 0.0, 0.0)
    off = fields.log_barrier_field(beyond, goal, [BALL], 0.01, 1.0)
    assert not off.active
    both = fields.log_barrier_field(beyond, goal, [BALL], 0.01, 1.0, repel_only=False)
    assert both.active
    assert both.velocity[0] > 0.0
    with pytest.raises(ValueError):
        fields.log_barrier_field(beyond, (0.1, 0.0, 0.0), [BALL], 0.01, 1.0)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(points, points)
def test_every_field_is_finite_and_bounded_everywhere(p, v):
    goal = np.array([0.9, 0.1, 0.0])
    obstacles = [BALL, EGG]
    limit = 0.3
    outputs = [
        fields.combined_attraction(p, goal, 1.0, 0.2, limit),
        fields.repulsive_field(p, obstacles, 1e-3, 0.2, max_speed=limit),
        fields.vortex_field(p, goal, obstacles, 0.2, 0.2, max_speed=limit),
        fields.dynamic_potential_field(p, v, obstacles, 0.01, max_speed=limit),
        fields.log_barrier_field(p, goal, obstacles, 0.01, 1.0, max_speed=limit),
    ]
    for out in outputs:
        assert np.all(np.isfinite(out.velocity))
        assert np.linalg.norm(out.velocity) <= limit * (1 + 1e-12)


def test_fields_at_the_obstacle_centre_are_finite():
    centre = BALL.center
    goal = np.array([1.0, 0.0, 0.0])
    for out in (fields.repulsive_field(centre, [BALL], 1e-3, 0.2),
                fields.vortex_field(centre, goal, [BALL], 0.2, 0.2),
                fields.dynamic_potential_field(centre, (0.1, 0.0, 0.0), [BALL], 0.01),
                fields.log_barrier_field(centre, goal, [BALL], 0.01, 1.0)):
        assert np.all(np.isfinite(out.velocity))


@pytest.mark.parametrize('call', [
    lambda: fields.paraboloidal_attraction((0.0, 0.0), (0.0, 0.0, 0.0), 1.0),
    lambda: fields.paraboloidal_attraction((np.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0),
    lambda: fields.conical_attraction((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -1.0),
    lambda: fields.combined_attraction((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0, 0.0),
    lambda: fields.repulsive_field((0.0, 0.0, 1.0), [BALL], 1.0, 0.0),
    lambda: fields.repulsive_field((0.0, 0.0, 1.0), [BALL], 1.0, 0.1, gamma=0.5),
    lambda: fields.repulsive_field((0.0, 0.0, 1.0), ['ball'], 1.0, 0.1),
    lambda: fields.vortex_field((0.0, 0.0, 1.0), (1.0, 0, 0), [BALL], 0.1, 0.1, safety=0.2),
    lambda: fields.dynamic_potential_field((0.0, 0.0, 1.0), (0.0, 0, 0), [BALL], 1.0, 1.0),
    lambda: fields.saturate(np.ones(3), 0.0),
])
def test_bad_input_raises(call):
    with pytest.raises(ValueError):
        call()


def test_cylindrical_error_goes_around_the_base_axis_not_through_it():
    # Opposite sides of the arm at the same radius and height: the Cartesian error runs through
    # the base axis; the cylindrical one is tangential, about the half circle long.
    p, goal = np.array([0.5, 0.0, 0.4]), np.array([-0.5, 0.0, 0.4])
    error, turn = fields.cylindrical_error(p, goal)
    assert abs(error[0]) < 1e-12 and abs(error[2]) < 1e-12
    assert math.isclose(abs(error[1]), 0.5 * math.pi, rel_tol=1e-9)
    assert turn == math.copysign(1.0, error[1])


def test_cylindrical_error_near_the_goal_is_the_cartesian_one():
    p = np.array([0.6, 0.3, 0.2])
    for offset in ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.003, -0.004, 0.005)):
        goal = p + np.array(offset)
        error, _ = fields.cylindrical_error(p, goal)
        assert np.linalg.norm(error - (goal - p)) < 0.05 * np.linalg.norm(goal - p)


def test_cylindrical_error_near_the_axis_is_cartesian():
    p, goal = np.array([0.05, 0.0, 0.9]), np.array([-0.6, 0.2, 0.3])
    error, turn = fields.cylindrical_error(p, goal)
    np.testing.assert_allclose(error, goal - p)
    assert turn == 0.0


def test_cylindrical_error_keeps_its_way_round_opposite_the_goal():
    goal = np.array([-0.5, 0.0, 0.4])
    # Just past the half turn the shorter way is clockwise; having turned anticlockwise, keep on.
    p = 0.5 * np.array([math.cos(-0.1), math.sin(-0.1), 0.0]) + np.array([0.0, 0.0, 0.4])
    free, _ = fields.cylindrical_error(p, goal)
    kept, turn = fields.cylindrical_error(p, goal, turn=1.0)
    tangential = np.array([-p[1], p[0], 0.0]) / 0.5
    assert free @ tangential < 0.0 < kept @ tangential
    assert turn == 1.0


def test_cylindrical_attraction_reaches_the_goal_around_the_axis():
    # Euler steps of the combined attractor along the cylindrical error: tool0 keeps clear of
    # the axis (the straight line passes 3 cm from it) and arrives.
    p, goal = np.array([0.55, 0.1, -0.2]), np.array([-0.5, -0.15, 0.6])
    turn, closest = 0.0, math.inf
    for _ in range(3000):
        error, turn = fields.cylindrical_error(p, goal, turn)
        p = p + 0.01 * fields.attractive_field(error, 3.0, 'combined', 0.1)
        closest = min(closest, math.hypot(p[0], p[1]))
    assert np.linalg.norm(goal - p) < 1e-3
    assert closest > fields.attraction.CHORD_CLEARANCE[0]


def test_cylindrical_error_leaves_a_straight_line_clear_of_the_axis_alone():
    p, goal = np.array([0.8, -0.3, 0.2]), np.array([0.7, 0.4, 0.5])
    error, _ = fields.cylindrical_error(p, goal)
    np.testing.assert_allclose(error, goal - p)


def test_cylindrical_error_swings_out_to_the_detour_radius_while_far_round():
    p, goal = np.array([0.3, 0.0, 0.3]), np.array([-0.3, 0.05, 0.5])
    error, _ = fields.cylindrical_error(p, goal)
    assert math.isclose(error[0], fields.attraction.DETOUR_RADIUS - 0.3, rel_tol=1e-9)
