"""Force fields of thesis chapter 4 against their equations, on hand-computed cases."""

import math

from hqp_controller import fields
from hqp_controller.obstacles import Ellipsoid
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

SPHERE = Ellipsoid.sphere((0.0, 0.0, 0.0), 0.2, name='ball')
finite = st.floats(min_value=-2.0, max_value=2.0, allow_nan=False)
points = st.tuples(finite, finite, finite).map(np.array)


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
    near = fields.combined_attraction((0.0, 0.0, 0.0), (0.1, 0.0, 0.0), gain, rho, math.inf)
    np.testing.assert_allclose(near.velocity, [0.2, 0.0, 0.0])
    far = fields.combined_attraction((0.0, 0.0, 0.0), (0.0, 2.0, 0.0), gain, rho, math.inf)
    np.testing.assert_allclose(far.velocity, [0.0, gain * rho, 0.0])
    below = fields.combined_attraction((0.0, 0.0, 0.0), (rho - 1e-9, 0, 0), gain, rho, math.inf)
    above = fields.combined_attraction((0.0, 0.0, 0.0), (rho + 1e-9, 0, 0), gain, rho, math.inf)
    np.testing.assert_allclose(below.velocity, above.velocity, atol=1e-8)


def test_repulsive_matches_eq_4_8_on_a_sphere():
    gain, influence = 1e-3, 0.3
    p = np.array([0.0, 0.3, 0.0])
    eta = 0.1
    expected = gain / eta ** 2 * (1.0 / eta - 1.0 / influence) * np.array([0.0, 1.0, 0.0])
    out = fields.repulsive_field(p, [SPHERE], gain, influence, max_speed=math.inf)
    np.testing.assert_allclose(out.velocity, expected)
    assert out.active
    outside = fields.repulsive_field((0.0, 0.6, 0.0), [SPHERE], gain, influence)
    assert not outside.active
    np.testing.assert_array_equal(outside.velocity, np.zeros(3))


def test_eq_4_9_is_eq_4_10_with_lambda_one():
    r = np.array([0.3, -0.7, 0.0])
    phi = 0.4
    px, py = math.cos(phi), math.sin(phi)
    x, y = r[0], r[1]
    printed = [py * x * y - px * y ** 2, px * x * y - py * x ** 2, 0.0]
    np.testing.assert_allclose(fields.dipole_field(r, np.array([px, py, 0.0]), 1.0), printed)


@settings(max_examples=200, deadline=None)
@given(points, points)
def test_vortex_is_orthogonal_to_radial(r, direction):
    norm = np.linalg.norm(direction)
    if norm < 1e-3:
        return
    f = fields.dipole_field(r, direction / norm, 1.0)
    assert abs(float(f @ r)) <= 1e-9 * (1.0 + float(r @ r)) ** 1.5


def test_stream_frame_is_orthonormal_on_a_regular_case():
    from hqp_controller.stream import stream_frame
    frame = stream_frame((-1.0, 0.1, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)


@pytest.mark.parametrize('bad', [(0.0, 0.0), (np.nan, 0.0, 0.0)])
def test_bad_points_raise(bad):
    with pytest.raises(ValueError):
        fields.paraboloidal_attraction(bad, (0.0, 0.0, 0.0), 1.0)
