"""Point to ellipsoid-surface distance: hand cases, optimality conditions, gradient."""

import math

from hqp_controller.ellipsoid_distance import ellipsoid_distance, implicit_gradient
from hqp_controller.ellipsoid_distance import implicit_value
from hqp_controller.obstacles import Ellipsoid
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

BOX = Ellipsoid(center=(0.0, 0.0, 0.0), semi_axes=(0.3, 0.2, 0.1))


def rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_sphere_outside_and_inside():
    ball = Ellipsoid.sphere((1.0, 2.0, 3.0), 0.5)
    out = ellipsoid_distance((1.0, 2.0, 4.0), ball)
    assert out.distance == pytest.approx(0.5)
    np.testing.assert_allclose(out.closest_point, [1.0, 2.0, 3.5])
    np.testing.assert_allclose(out.normal, [0.0, 0.0, 1.0])
    inside = ellipsoid_distance((1.0, 2.0, 3.2), ball)
    assert inside.distance == pytest.approx(-0.3)
    np.testing.assert_allclose(inside.normal, [0.0, 0.0, 1.0])


@pytest.mark.parametrize('point, distance, closest', [
    ((0.5, 0.0, 0.0), 0.2, (0.3, 0.0, 0.0)),
    ((0.0, -0.5, 0.0), 0.3, (0.0, -0.2, 0.0)),
    ((0.0, 0.0, 0.5), 0.4, (0.0, 0.0, 0.1)),
    ((0.0, 0.0, -0.05), -0.05, (0.0, 0.0, -0.1)),
])
def test_axis_aligned_hand_cases(point, distance, closest):
    out = ellipsoid_distance(point, BOX)
    assert out.distance == pytest.approx(distance)
    np.testing.assert_allclose(out.closest_point, closest, atol=1e-12)


def test_centre_is_at_minus_smallest_semi_axis():
    out = ellipsoid_distance((0.0, 0.0, 0.0), BOX)
    assert out.distance == pytest.approx(-0.1)
    assert abs(out.closest_point[2]) == pytest.approx(0.1)


def test_rotation_is_applied():
    turned = Ellipsoid(center=(1.0, 0.0, 0.0), semi_axes=(0.3, 0.2, 0.1),
                       rotation=rotation_z(math.pi / 2.0))
    # The long axis now points along base y.
    assert ellipsoid_distance((1.0, 0.5, 0.0), turned).distance == pytest.approx(0.2)
    assert ellipsoid_distance((1.5, 0.0, 0.0), turned).distance == pytest.approx(0.3)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(min_value=0, max_value=2 ** 31 - 1))
def test_optimality_conditions_on_random_ellipsoids(seed):
    rng = np.random.default_rng(seed)
    axes = rng.uniform(0.05, 0.5, 3)
    obstacle = Ellipsoid(center=rng.normal(size=3), semi_axes=axes,
                         rotation=random_rotation(rng))
    point = obstacle.center + rng.normal(size=3) * rng.choice([0.05, 0.3, 1.0])
    out = ellipsoid_distance(point, obstacle)
    assert implicit_value(out.closest_point, obstacle) == pytest.approx(1.0, abs=1e-9)
    offset = point - out.closest_point
    np.testing.assert_allclose(np.cross(offset, out.normal), np.zeros(3), atol=1e-9)
    assert float(offset @ out.normal) == pytest.approx(out.distance, abs=1e-12)
    assert np.linalg.norm(out.normal) == pytest.approx(1.0)
    # Global optimality: no surface sample is strictly closer than the returned point.
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    samples = obstacle.center + (u * axes) @ obstacle.rotation.T
    assert abs(out.distance) <= np.min(np.linalg.norm(samples - point, axis=1)) + 1e-12
    assert (out.distance < 0.0) == (implicit_value(point, obstacle) < 1.0)


def test_normal_is_the_gradient_of_the_distance():
    rng = np.random.default_rng(7)
    obstacle = Ellipsoid(center=(0.2, -0.1, 0.3), semi_axes=(0.4, 0.25, 0.15),
                         rotation=random_rotation(rng))
    h = 1e-6
    for _ in range(20):
        point = obstacle.center + rng.normal(size=3) * 0.6
        out = ellipsoid_distance(point, obstacle)
        numeric = [(ellipsoid_distance(point + h * e, obstacle).distance
                    - ellipsoid_distance(point - h * e, obstacle).distance) / (2 * h)
                   for e in np.eye(3)]
        np.testing.assert_allclose(numeric, out.normal, atol=1e-5)


def test_implicit_gradient_is_the_gradient_of_h():
    obstacle = Ellipsoid(center=(0.1, 0.0, 0.0), semi_axes=(0.4, 0.25, 0.15),
                         rotation=rotation_z(0.3))
    point = np.array([0.4, 0.3, -0.2])
    h = 1e-6
    numeric = [(implicit_value(point + h * e, obstacle) ** 2
                - implicit_value(point - h * e, obstacle) ** 2) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(implicit_gradient(point, obstacle), numeric, atol=1e-6)


@pytest.mark.parametrize('bad', [(0.0, 0.0), (0.0, math.inf, 0.0), 'abc'])
def test_bad_point_raises(bad):
    with pytest.raises(ValueError):
        ellipsoid_distance(bad, BOX)
