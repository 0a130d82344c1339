"""The shared obstacle type validates its input."""

from hqp_controller.obstacles import Ellipsoid
import numpy as np
import pytest


def test_sphere_fields():
    s = Ellipsoid.sphere((0.0, 1.0, -0.1), 0.3, name='ob/0')
    assert s.is_sphere
    assert s.bounding_radius == pytest.approx(0.3)
    np.testing.assert_array_equal(s.velocity, np.zeros(3))


@pytest.mark.parametrize('kwargs', [
    {'center': (0.0, 0.0), 'semi_axes': (1.0, 1.0, 1.0)},
    {'center': (0.0, 0.0, np.nan), 'semi_axes': (1.0, 1.0, 1.0)},
    {'center': (0.0, 0.0, 0.0), 'semi_axes': (1.0, 0.0, 1.0)},
    {'center': (0.0, 0.0, 0.0), 'semi_axes': (1.0, -1.0, 1.0)},
    {'center': (0.0, 0.0, 0.0), 'semi_axes': (1.0, 1.0, 1.0), 'rotation': 2.0 * np.eye(3)},
])
def test_bad_input_raises(kwargs):
    with pytest.raises(ValueError):
        Ellipsoid(**kwargs)
