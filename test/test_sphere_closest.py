"""``sphere_rows``' kernels: each pair's closest approach computed once, its row built from it.

``_sphere_closest`` gives the clearances and the times tau* and keeps each pair's closest
points; ``_closest_rows`` builds the rows from those, no longer from a second pass over the
geometry. Checked pair by pair against plain numpy at the same tau* (Eqs. 3.10-3.11 on the
segment): moving spheres (the horizon's bisection), static ones, one at a segment's end point
and some beyond the arm; ``_sphere_clearances`` (free space's) gives the same clearances.
"""

from hqp_controller.controller import Controller
from hqp_controller.tasks.sphere_rows import _closest_rows, _sphere_clearances, _sphere_closest
import numpy as np
import pytest


def _reference(starts, ends, start_j, end_j, margins, center, radius, velocity, tau, s):
    """Clearance, m, row (n,) and n^T v, m/s, of segment s against the centre at ``tau`` s."""
    c = center + tau * velocity
    d = ends[s] - starts[s]
    length2 = d @ d
    t = 0.0 if length2 <= 1e-18 else min(max(((c - starts[s]) @ d) / length2, 0.0), 1.0)
    offset = starts[s] + t * d - c
    norm = np.linalg.norm(offset)
    normal = offset / norm if norm >= 1e-12 else np.array([0.0, 0.0, 1.0])
    row = normal @ (start_j[s] + t * (end_j[s] - start_j[s]))
    return norm - radius - margins[s], row, normal @ velocity


@pytest.mark.parametrize('horizon', [0.0, 2.5])
def test_rows_from_the_kept_closest_points(horizon):
    """Clearances, times, rows and n^T v of every pair equal numpy's at the kernel's tau*."""
    rng = np.random.default_rng(5)
    robot = Controller('table_4_4').robot
    kinematics = robot.forward(np.array([0.3, -1.2, 1.5, -1.87, -1.57, 0.4]))
    starts, ends = kinematics.capsule_starts, kinematics.capsule_ends
    start_j = kinematics.capsule_start_jacobians
    end_j = kinematics.capsule_end_jacobians
    margins = np.full(len(starts), 0.02) + np.concatenate(([0.0], kinematics.segment_radii))
    near = starts[rng.integers(0, len(starts), 40)] + rng.uniform(-0.4, 0.4, (40, 3))
    far = rng.normal(size=(10, 3))
    far = 8.0 * far / np.linalg.norm(far, axis=1)[:, None]
    centers = np.ascontiguousarray(np.vstack((near, far, [starts[2]])))
    radii = np.full(len(centers), 0.03)
    velocities = rng.uniform(-0.5, 0.5, centers.shape)
    velocities[::3] = 0.0
    velocities[-1] = 0.0
    speeds = np.linalg.norm(velocities, axis=1)
    bound_centers = np.ascontiguousarray(centers + horizon / 2 * velocities)
    geometry = (centers, radii, velocities, bound_centers, radii + horizon / 2 * speeds)
    count_s, count = len(starts), len(centers) * len(starts)
    clearances, times, closest = np.empty(count), np.empty(count), np.empty((count, 5))
    near_pairs = _sphere_closest(starts, ends, margins, *geometry, horizon, 0.6, clearances,
                                 times, closest)
    A, normal_velocity = np.full((count, 6), np.nan), np.full(count, np.nan)
    _closest_rows(start_j, end_j, closest, velocities, A, normal_velocity)
    assert near_pairs == np.sum(clearances <= 0.6) > 10
    for o in range(len(centers)):
        for s in range(count_s):
            k = o * count_s + s
            if 40 <= o < 50:
                # Beyond the arm's bounding sphere: one distance, no pair, a zero row.
                assert clearances[k] == np.inf and times[k] == 0.0
                assert not np.any(A[k]) and normal_velocity[k] == 0.0
                continue
            assert 0.0 <= times[k] <= horizon
            clearance, row, along = _reference(starts, ends, start_j, end_j, margins,
                                               centers[o], radii[o], velocities[o], times[k], s)
            np.testing.assert_allclose(clearances[k], clearance, rtol=0, atol=1e-12)
            np.testing.assert_allclose(A[k], row, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(normal_velocity[k], along, rtol=0, atol=1e-12)
            # tau* is the closest approach: no time of the horizon comes closer.
            grid = [_reference(starts, ends, start_j, end_j, margins, centers[o], radii[o],
                               velocities[o], tau, s)[0]
                    for tau in np.linspace(0.0, horizon, 41)]
            assert min(grid) >= clearances[k] - 1e-6
    again, again_times = np.empty(count), np.empty(count)
    assert _sphere_clearances(starts, ends, margins, *geometry, horizon, 0.6, again,
                              again_times) == near_pairs
    np.testing.assert_array_equal(again, clearances)
    np.testing.assert_array_equal(again_times, times)
