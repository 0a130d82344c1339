"""Segment and point distances to ellipsoids of every shape, thin and huge ones included."""

from hqp_controller.ellipsoid_distance import ellipsoid_distance, implicit_value
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.segment_distance import segment_distance, segment_normal
import numpy as np
import pytest

SHAPES = {
    'round': lambda rng: rng.uniform(0.05, 0.5, 3),
    'needle': lambda rng: np.array([rng.uniform(0.1, 1.0), rng.uniform(1e-3, 1e-2),
                                    rng.uniform(1e-3, 1e-2)]),
    'disc': lambda rng: np.array([rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0),
                                  rng.uniform(1e-3, 5e-3)]),
    'huge': lambda rng: np.array([rng.uniform(5.0, 50.0), rng.uniform(0.01, 1.0),
                                  rng.uniform(0.01, 5.0)]),
    'spheroid': lambda rng: np.array([0.2, 0.2, rng.choice([0.1, 0.3])]),
}


def _random_ellipsoid(rng: np.random.Generator, shape: str) -> Ellipsoid:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Ellipsoid(center=rng.uniform(-1.0, 1.0, 3), semi_axes=SHAPES[shape](rng),
                     rotation=q * np.sign(np.linalg.det(q)))


@pytest.mark.parametrize('shape', sorted(SHAPES))
def test_closest_point_is_on_the_surface_along_the_normal(shape: str) -> None:
    rng = np.random.default_rng(len(shape))
    for _ in range(300):
        ellipsoid = _random_ellipsoid(rng, shape)
        point = rng.uniform(-1.5, 1.5, 3)
        result = ellipsoid_distance(point, ellipsoid)
        assert implicit_value(result.closest_point, ellipsoid) == pytest.approx(1.0, abs=1e-9)
        assert np.linalg.norm(result.normal) == pytest.approx(1.0)
        offset = point - result.closest_point
        assert abs(np.linalg.norm(offset) - abs(result.distance)) < 1e-9
        # The offset is along the normal, outwards outside and inwards inside.
        assert np.linalg.norm(offset - result.distance * result.normal) < 1e-7
        assert (result.distance < 0.0) == (implicit_value(point, ellipsoid) < 1.0)


@pytest.mark.parametrize('shape', sorted(SHAPES))
def test_segment_distance_is_the_minimum_along_the_segment(shape: str) -> None:
    rng = np.random.default_rng(100 + len(shape))
    samples = np.linspace(0.0, 1.0, 2001)
    for _ in range(60):
        ellipsoid = _random_ellipsoid(rng, shape)
        p1, p2 = rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3)
        result = segment_distance(p1, p2, ellipsoid)
        assert 0.0 <= result.t <= 1.0
        np.testing.assert_allclose(result.point, p1 + result.t * (p2 - p1), atol=1e-12)
        sampled = min(ellipsoid_distance(p1 + t * (p2 - p1), ellipsoid).distance
                      for t in samples)
        # Never above the sampled minimum; below it by at most what the sampling misses.
        assert result.distance <= sampled + 1e-9
        assert result.distance >= sampled - np.linalg.norm(p2 - p1) / 2000.0


def test_any_array_like_point_is_accepted() -> None:
    ellipsoid = Ellipsoid(center=[0.1, 0.0, 0.0], semi_axes=[0.3, 0.2, 0.1])
    points = np.arange(9.0).reshape(3, 3) / 10.0
    expected = ellipsoid_distance(points[:, 0].copy(), ellipsoid).distance
    # A strided column, a list, float32 and ints give the same answer as a plain copy.
    for point in (points[:, 0], points[:, 0].tolist(), points[:, 0].astype(np.float32)):
        assert ellipsoid_distance(point, ellipsoid).distance == pytest.approx(expected)
    assert ellipsoid_distance([1, 2, 3], ellipsoid).distance > 0.0
    strided = segment_distance(points[:, 0], points[:, 1], ellipsoid)
    copied = segment_distance(points[:, 0].copy(), points[:, 1].copy(), ellipsoid)
    assert strided.distance == copied.distance and strided.t == copied.t


@pytest.mark.parametrize('shape', sorted(SHAPES) + ['sphere'])
def test_segment_normal_is_segment_distances_normal_bit_for_bit(shape: str) -> None:
    # segment_normal stands in for segment_distance in the swept rows' bisection: any other
    # rounding would change the controller's commands.
    rng = np.random.default_rng(300 + len(shape))
    for _ in range(500):
        if shape == 'sphere':
            ellipsoid = Ellipsoid(center=rng.uniform(-1.0, 1.0, 3),
                                  semi_axes=np.full(3, rng.uniform(0.05, 0.5)))
        else:
            ellipsoid = _random_ellipsoid(rng, shape)
        p1 = rng.uniform(-1.5, 1.5, 3)
        # Some segments of length zero (tool0) and some through the centre.
        p2 = p1.copy() if rng.random() < 0.1 else rng.uniform(-1.5, 1.5, 3)
        if rng.random() < 0.05:
            p1, p2 = 2.0 * ellipsoid.center - p2, p2
        expected = segment_distance(p1, p2, ellipsoid).normal
        assert segment_normal(p1, p2, ellipsoid).tobytes() == expected.tobytes()
    centre = Ellipsoid(center=np.zeros(3), semi_axes=np.full(3, 0.2))
    assert segment_normal(np.zeros(3), np.zeros(3), centre).tobytes() == segment_distance(
        np.zeros(3), np.zeros(3), centre).normal.tobytes()
