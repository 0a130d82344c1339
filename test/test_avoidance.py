"""Obstacle coupling terms: Hoffmann's steering (Eq. 5.19), Park's dynamic potential (4.14)."""

import math

from dmp_generator.avoidance import CouplingParameters, ObstacleCoupling
from hqp_controller.obstacles import Ellipsoid
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

TAU = 10.0
vectors = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array)


def _rotation_about(u: np.ndarray, theta: float) -> np.ndarray:
    """R_u(theta) exactly as printed under Eq. 5.19."""
    ux, uy, uz = u
    c, s = math.cos(theta), math.sin(theta)
    return np.array([
        [c + ux * ux * (1 - c), ux * uy * (1 - c) - uz * s, ux * uz * (1 - c) + uy * s],
        [ux * uy * (1 - c) + uz * s, c + uy * uy * (1 - c), uy * uz * (1 - c) - ux * s],
        [uz * ux * (1 - c) - uy * s, uz * uy * (1 - c) + ux * s, c + uz * uz * (1 - c)]])


def _steering_reference(y, v, centre, radius, gamma, beta, decay):
    to_obstacle = centre - y
    cross = np.cross(to_obstacle, v)
    u = cross / np.linalg.norm(cross)
    phi = math.atan2(np.linalg.norm(cross), to_obstacle @ v)
    reach = math.exp(-decay * (np.linalg.norm(y - centre) - radius))
    return gamma * (_rotation_about(u, math.pi / 2) @ v) * phi * math.exp(-beta * phi) * reach


def _potential(y, v, centre, radius, strength, beta):
    """U of Eq. 4.13 with p the distance to the sphere's surface."""
    x = y - centre
    cos_theta = v @ x / (np.linalg.norm(v) * np.linalg.norm(x))
    if cos_theta >= 0.0:
        return 0.0
    return strength * (-cos_theta) ** beta * np.linalg.norm(v) / (np.linalg.norm(x) - radius)


def _coupling(kind: str, obstacles: list, **gains) -> ObstacleCoupling:
    coupling = ObstacleCoupling(CouplingParameters(kind=kind, **gains))
    coupling.set_obstacles(obstacles)
    return coupling


def _evaluate(coupling: ObstacleCoupling, y: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.array(coupling(y.tolist(), v.tolist(), TAU))


def test_steering_matches_eq_5_19_for_a_sphere():
    rng = np.random.default_rng(7)
    centre, radius = np.array([0.2, 0.95, -0.2]), 0.15
    coupling = _coupling('steering', [Ellipsoid.sphere(centre, radius)], gamma=800.0,
                         beta=3.0, distance_decay=2.0)
    for _ in range(50):
        y = centre + rng.normal(0.0, 0.6, 3)
        v = rng.normal(0.0, 1.0, 3)
        if np.linalg.norm(y - centre) < radius:
            continue
        expected = _steering_reference(y, v, centre, radius, 800.0, 3.0, 2.0)
        np.testing.assert_allclose(_evaluate(coupling, y, v), expected, rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(y=vectors, v=vectors)
def test_steering_turns_away_from_the_obstacle(y, v):
    centre = np.array([0.1, -0.2, 0.3])
    coupling = _coupling('steering', [Ellipsoid.sphere(centre, 0.2)], distance_decay=0.0)
    p = _evaluate(coupling, y, v)
    assert abs(p @ v) <= 1e-9 * (1.0 + np.linalg.norm(p) * np.linalg.norm(v))
    assert p @ (centre - y) <= 1e-9 * (1.0 + np.linalg.norm(p))


def test_steering_fades_with_distance():
    centre = np.zeros(3)
    obstacle = [Ellipsoid.sphere(centre, 0.1)]
    near, far = np.array([-0.3, 0.05, 0.0]), np.array([-3.0, 0.5, 0.0])
    v = np.array([1.0, 0.0, 0.0])
    reaching = _coupling('steering', obstacle, distance_decay=5.0)
    unlimited = _coupling('steering', obstacle, distance_decay=0.0)
    assert np.linalg.norm(_evaluate(reaching, near, v)) > 1.0
    assert np.linalg.norm(_evaluate(unlimited, far, v)) > 1.0
    assert np.linalg.norm(_evaluate(reaching, far, v)) < 1e-3 * np.linalg.norm(
        _evaluate(unlimited, far, v))


def test_dynamic_potential_is_minus_the_gradient_of_eq_4_13():
    rng = np.random.default_rng(11)
    centre, radius, strength, beta = np.array([0.5, 0.0, 0.2]), 0.25, 0.7, 2.0
    coupling = _coupling('dynamic_potential', [Ellipsoid.sphere(centre, radius)],
                         strength=strength, potential_beta=beta)
    checked = 0
    for _ in range(100):
        y = centre + rng.normal(0.0, 0.7, 3)
        v = rng.normal(0.0, 1.0, 3)
        if np.linalg.norm(y - centre) < radius + 0.05:
            continue
        step = 1e-6
        gradient = np.array([
            (_potential(y + step * e, v, centre, radius, strength, beta)
             - _potential(y - step * e, v, centre, radius, strength, beta)) / (2.0 * step)
            for e in np.eye(3)])
        np.testing.assert_allclose(_evaluate(coupling, y, v), -gradient, rtol=1e-5,
                                   atol=1e-6)
        checked += np.linalg.norm(gradient) > 0.0
    assert checked > 20


def test_dynamic_potential_is_zero_moving_away():
    coupling = _coupling('dynamic_potential', [Ellipsoid.sphere((0.0, 0.0, 0.0), 0.2)])
    y = np.array([0.5, 0.1, 0.0])
    assert np.all(_evaluate(coupling, y, np.array([1.0, 0.3, 0.0])) == 0.0)
    approaching = _evaluate(coupling, y, np.array([-1.0, 0.0, 0.0]))
    assert approaching @ y > 0.0


@pytest.mark.parametrize('kind', ['steering', 'dynamic_potential'])
def test_rotated_ellipsoid_rotates_the_term(kind):
    """Turning the whole scene turns the coupling with it: the frame mapping is consistent."""
    rng = np.random.default_rng(3)
    angle = 0.7
    turn = np.array([[math.cos(angle), -math.sin(angle), 0.0],
                     [math.sin(angle), math.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    axes, centre = np.array([0.3, 0.1, 0.2]), np.array([0.1, 0.2, 0.3])
    upright = _coupling(kind, [Ellipsoid(centre, axes)], distance_decay=1.0)
    turned = _coupling(kind, [Ellipsoid(turn @ centre, axes, rotation=turn)],
                       distance_decay=1.0)
    for _ in range(20):
        y = centre + rng.normal(0.0, 0.5, 3)
        v = rng.normal(0.0, 1.0, 3)
        expected = turn @ _evaluate(upright, y, v)
        np.testing.assert_allclose(_evaluate(turned, turn @ y, turn @ v), expected,
                                   rtol=1e-9, atol=1e-9)


def test_elongated_ellipsoid_repels_further_along_its_long_axis():
    long_axis = _coupling('dynamic_potential', [Ellipsoid((0.0, 0.0, 0.0), (0.6, 0.1, 0.1))])
    y, v = np.array([-0.9, 0.05, 0.0]), np.array([1.0, 0.0, 0.0])
    sphere = _coupling('dynamic_potential', [Ellipsoid.sphere((0.0, 0.0, 0.0), 0.1)])
    assert np.linalg.norm(_evaluate(long_axis, y, v)) > 2.0 * np.linalg.norm(
        _evaluate(sphere, y, v))


@pytest.mark.parametrize('kind', ['steering', 'dynamic_potential'])
def test_obstacle_moving_with_the_point_does_not_couple(kind):
    velocity = np.array([0.1, -0.05, 0.02])
    coupling = _coupling(kind, [Ellipsoid.sphere((0.4, 0.0, 0.0), 0.2, velocity=velocity)])
    y = np.array([0.0, 0.05, 0.0])
    np.testing.assert_allclose(_evaluate(coupling, y, TAU * velocity), 0.0, atol=1e-12)
    assert np.linalg.norm(_evaluate(coupling, y, np.array([2.0, 0.0, 0.0]))) > 0.0


def test_several_obstacles_add_up():
    first, second = Ellipsoid.sphere((0.5, 0.1, 0.0), 0.1), Ellipsoid.sphere((0.4, -0.2, 0.1), 0.2)
    y, v = np.zeros(3), np.array([1.0, 0.0, 0.0])
    for kind in ('steering', 'dynamic_potential'):
        both = _evaluate(_coupling(kind, [first, second]), y, v)
        apart = _evaluate(_coupling(kind, [first]), y, v) + \
            _evaluate(_coupling(kind, [second]), y, v)
        np.testing.assert_allclose(both, apart)


def test_none_and_empty_are_inactive():
    assert not _coupling('none', [Ellipsoid.sphere((0.0, 0.0, 0.0), 0.1)]).active
    empty = _coupling('steering', [])
    assert not empty.active
    assert empty([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], TAU) == [0.0, 0.0, 0.0]


def test_bad_input_raises():
    with pytest.raises(ValueError, match='kind'):
        CouplingParameters(kind='vortex')
    with pytest.raises(ValueError, match='gamma'):
        CouplingParameters(gamma=-1.0)
    with pytest.raises(ValueError, match='potential_beta'):
        CouplingParameters(potential_beta=0.5)
    with pytest.raises(ValueError, match='Ellipsoid'):
        ObstacleCoupling().set_obstacles([(0.0, 0.0, 0.0)])
