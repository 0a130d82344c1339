"""ObstacleSet: the same rows and fields as lists of ellipsoids, exact broad phases (issue 17)."""

import dataclasses

from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import UR10Model
from hqp_controller.targets import Target
from hqp_controller.tasks.collision_avoidance import Braking, collision_avoidance, \
    segment_avoidance
import numpy as np
import pytest

ROBOT = UR10Model()


def _random_scene(rng: np.random.Generator, count: int, tool: np.ndarray):
    """``count`` spheres and ellipsoids from 1 mm off the arm to 5 m away, some moving."""
    obstacles = []
    for k in range(count):
        centre = tool + rng.normal(size=3) * rng.choice([0.1, 0.4, 1.5, 4.0])
        if rng.random() < 0.6:
            radius = rng.uniform(0.01, 0.3)
            obstacles.append(Ellipsoid.sphere(centre, radius, velocity=rng.normal(size=3) * 0.2
                                              * (rng.random() < 0.5), name=f's{k}'))
        else:
            rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            rotation *= np.sign(np.linalg.det(rotation))
            obstacles.append(Ellipsoid(centre, rng.uniform(0.02, 0.3, 3), rotation,
                                       rng.normal(size=3) * 0.1, name=f'e{k}'))
    return obstacles


def _pairwise_rows(kinematics, obstacles, kappa, dt, margins, activation, braking=None):
    """Return one ``segment_avoidance`` row per pair, no broad phase (the reference).

    In the order of ``collision_avoidance``: the spheres first, then the other ellipsoids.
    """
    ordered = [o for o in obstacles if o.is_sphere] + [o for o in obstacles if not o.is_sphere]
    rows = []
    for obstacle in ordered:
        for i in range(len(kinematics.capsule_starts)):
            rows.append(segment_avoidance(
                kinematics.capsule_starts[i], kinematics.capsule_ends[i],
                kinematics.capsule_start_jacobians[i], kinematics.capsule_end_jacobians[i],
                obstacle, margins[i], kappa, dt, activation, braking=braking))
    return rows


def test_set_holds_the_ellipsoids_and_their_arrays():
    rng = np.random.default_rng(3)
    obstacles = _random_scene(rng, 12, np.zeros(3))
    obstacle_set = ObstacleSet(obstacles)
    assert list(obstacle_set) == obstacles
    assert len(obstacle_set) == 12 and obstacle_set[3] is obstacles[3]
    np.testing.assert_array_equal(obstacle_set.centers, [o.center for o in obstacles])
    np.testing.assert_array_equal(obstacle_set.rotations, [o.rotation for o in obstacles])
    np.testing.assert_array_equal(obstacle_set.velocities, [o.velocity for o in obstacles])
    np.testing.assert_array_equal(obstacle_set.spheres, [o.is_sphere for o in obstacles])
    np.testing.assert_array_equal(obstacle_set.bounding_radii,
                                  [max(o.semi_axes) for o in obstacles])
    assert obstacle_set.names == tuple(o.name for o in obstacles)
    assert obstacle_set.row_names == tuple(
        [o.name for o in obstacles if o.is_sphere] + [o.name for o in obstacles
                                                      if not o.is_sphere])
    padded = ObstacleSet([dataclasses.replace(o, margin=0.05 * k)
                          for k, o in enumerate(obstacles)])
    np.testing.assert_array_equal(padded.margins, 0.05 * np.arange(12))
    np.testing.assert_array_equal(padded.padded_radii, padded.radii + padded.margins)
    np.testing.assert_array_equal(padded.padded_bounding_radii,
                                  padded.bounding_radii + padded.margins)
    assert ObstacleSet([Ellipsoid.sphere((1.0, 0.0, 0.0), 0.1)]).row_names == ('unnamed',)
    assert ObstacleSet.of(obstacle_set) is obstacle_set
    assert obstacle_set.same_items(list(obstacles))
    assert not obstacle_set.same_items(obstacles[:-1])
    copy = Ellipsoid.sphere(obstacles[0].center, 0.1)
    assert not obstacle_set.same_items([copy] + obstacles[1:])
    with pytest.raises(ValueError, match='Ellipsoid'):
        ObstacleSet(obstacles + ['not an obstacle'])
    empty = ObstacleSet()
    assert len(empty) == 0 and not empty and empty.centers.shape == (0, 3)


@pytest.mark.parametrize('seed', range(12))
def test_broad_phase_rows_equal_the_pairwise_rows(seed):
    """On random scenes every bound equals the exact pair's; rows that can bind are equal too."""
    rng = np.random.default_rng([seed, 17])
    q = rng.uniform(-np.pi, np.pi, 6)
    kinematics = ROBOT.forward(q)
    obstacles = _random_scene(rng, int(rng.integers(1, 40)), kinematics.tool_position)
    margins = np.concatenate(([0.0], kinematics.segment_radii)) + 0.02
    got = collision_avoidance(kinematics, ObstacleSet(obstacles), 0.2, 0.01)
    from_list = collision_avoidance(kinematics, obstacles, 0.2, 0.01)
    reference = _pairwise_rows(kinematics, obstacles, 0.2, 0.01, margins, 0.1)
    lower = np.array([r.lower[0] for r in reference])
    A = np.vstack([r.A for r in reference])
    np.testing.assert_array_equal(got.lower, from_list.lower)
    np.testing.assert_array_equal(got.A, from_list.A)
    np.testing.assert_allclose(got.lower, lower, rtol=1e-12, atol=1e-12)
    binding = np.isfinite(lower)
    np.testing.assert_allclose(got.A[binding], A[binding], atol=1e-12)
    assert np.all(got.upper == np.inf)


@pytest.mark.parametrize('seed', range(12))
def test_braking_rows_with_obstacle_margins_equal_the_pairwise_rows(seed):
    """With the braking bound and obstacle margins the kernels' rows equal the exact pairs'."""
    rng = np.random.default_rng([seed, 19])
    q = rng.uniform(-np.pi, np.pi, 6)
    kinematics = ROBOT.forward(q)
    obstacles = [dataclasses.replace(o, margin=float(rng.choice([0.0, 0.03, 0.2])))
                 for o in _random_scene(rng, int(rng.integers(1, 40)), kinematics.tool_position)]
    qd_previous = rng.normal(size=6) * 0.8
    braking = Braking(qd_previous, ROBOT.qdd_max, 0.01, 0.06, 0.02)
    margins = np.concatenate(([0.0], kinematics.segment_radii)) + 0.02
    got = collision_avoidance(kinematics, ObstacleSet(obstacles), 0.2, 0.01,
                              braking=braking)
    reference = _pairwise_rows(kinematics, obstacles, 0.2, 0.01, margins, 0.1, braking)
    lower = np.array([r.lower[0] for r in reference])
    A = np.vstack([r.A for r in reference])
    np.testing.assert_array_equal(np.isfinite(got.lower), np.isfinite(lower))
    binding = np.isfinite(lower)
    np.testing.assert_allclose(got.lower[binding], lower[binding], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got.A[binding], A[binding], atol=1e-12)
    assert np.all(got.upper == np.inf)
    # The margins count: without them some bounded row is lower, or fewer rows are bounded.
    if binding.any() and any(o.margin for o in obstacles):
        bare = collision_avoidance(
            kinematics, ObstacleSet([dataclasses.replace(o, margin=0.0) for o in obstacles]),
            0.2, 0.01, braking=braking)
        assert np.isfinite(bare.lower).sum() < binding.sum() or np.any(
            bare.lower[binding] < got.lower[binding] - 1e-12)


@pytest.mark.parametrize('seed', range(8))
def test_ellipsoid_rows_equal_the_pairs_rows_bit_for_bit(seed):
    """The ellipsoids' rows, built in one block, equal ``segment_avoidance``'s exactly.

    With the braking bound and a prediction horizon (late rows' gains) their bounds are taken in
    one ``avoidance_lower`` pass: it must round as the one-row calls do.
    """
    rng = np.random.default_rng([seed, 23])
    q = rng.uniform(-np.pi, np.pi, 6)
    kinematics = ROBOT.forward(q)
    obstacles = []
    for k in range(int(rng.integers(1, 8))):
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rotation *= np.sign(np.linalg.det(rotation))
        centre = kinematics.capsule_starts[rng.integers(6)] + rng.normal(size=3) * 0.2
        obstacles.append(Ellipsoid(centre, rng.uniform(0.03, 0.2, 3), rotation,
                                   rng.normal(size=3) * 0.4 * (rng.random() < 0.7),
                                   name=f'e{k}', margin=float(rng.choice([0.0, 0.01]))))
    braking = Braking(rng.normal(size=6) * 0.8, ROBOT.qdd_max, 0.01, 0.06, 0.02, ROBOT.qd_max)
    margins = np.concatenate(([0.0], kinematics.segment_radii)) + 0.02
    for horizon in (0.0, 1.0):
        got = collision_avoidance(kinematics, ObstacleSet(obstacles), 0.5, 0.01,
                                  braking=braking, horizon=horizon, present=horizon == 0.0)
        reference = [segment_avoidance(
            kinematics.capsule_starts[i], kinematics.capsule_ends[i],
            kinematics.capsule_start_jacobians[i], kinematics.capsule_end_jacobians[i],
            obstacle, margins[i], 0.5, 0.01, 0.1, braking=braking, horizon=horizon)
            for obstacle in (obstacles if horizon == 0.0 else ObstacleSet(obstacles).moving)
            for i in range(6)]
        lower = np.array([r.lower[0] for r in reference])
        binding = np.isfinite(lower)
        np.testing.assert_array_equal(np.isfinite(got.lower), binding)
        np.testing.assert_array_equal(got.lower[binding], lower[binding])
        np.testing.assert_array_equal(got.A[binding], np.vstack([r.A for r in reference])[binding])
        assert np.all(got.upper == np.inf)


@pytest.mark.parametrize('seed', range(6))
def test_controller_commands_from_a_set_equal_those_from_a_list(seed):
    """Stepping with an ObstacleSet or with the list of its ellipsoids gives the same commands."""
    rng = np.random.default_rng([seed, 18])
    by_set, by_list = Controller('table_4_4'), Controller('table_4_4')
    q = ROBOT.inverse_position((0.8, -0.3, 0.3), (0.0, -1.2, 1.5, -1.87, -1.57, 0.0))
    tool = ROBOT.tool_position(q)
    obstacles = _random_scene(rng, 10, tool)
    obstacle_set = ObstacleSet(obstacles)
    for tick in range(60):
        if tick == 30:
            obstacles = obstacles[:5]  # a new list: the controller rebuilds its set
            obstacle_set = ObstacleSet(obstacles)
        target = Target(tool + np.array([0.0, 0.005 * tick, 0.0]), np.array([0.0, 0.5, 0.0]))
        a = by_set.step(q, target, obstacle_set, tick * 0.01)
        b = by_list.step(q, target, list(obstacles), tick * 0.01)
        np.testing.assert_array_equal(a.command, b.command)
        # The level also holds the environment's rows (pedestal and floor), 32 of them: per
        # shape tool0 and the 5 segments, and the 2 ends of each segment.
        environment = [task for level in by_set.stack.levels for task in level.tasks
                       if task.type_name == 'environment_avoidance'][0]
        assert len(environment.sources) == 32
        assert a.diagnostics['rows_collision_avoidance'] == len(obstacles) * 6 + 32 or \
            a.diagnostics['rows_collision_avoidance'] == 0
        q = q + a.command * 0.01


def test_huge_coordinates_are_far_without_overflow():
    """A marker at x = 1e300 is beyond every reach: no OverflowError, no warning, no row."""
    huge = [Ellipsoid.sphere((1e300, 0.0, 0.0), 0.1, name='huge'),
            Ellipsoid.sphere((-1e308, 1e308, 1e308), 1e300, name='huger'),
            Ellipsoid((1e300, -1e300, 0.0), (1.0, 2.0, 3.0), name='ellipsoid')]
    kinematics = ROBOT.forward(np.zeros(6))
    with np.errstate(all='raise'):
        # The field task's pre-check (ObstacleSet.of(obstacles).beyond), and through it the
        # Table 4.4 stack's step below.
        assert ObstacleSet.of(huge[:1]).beyond(np.zeros(3), 0.3)
        assert ObstacleSet(huge[:1]).beyond(np.array([1e300, 0.0, 0.0]), 0.0) is False
        assert ObstacleSet.of([Ellipsoid.sphere((0.0, 0.0, 0.0), 1.0)]).beyond(
            np.array([1e300, 1e300, 1e300]), 0.3)
        rows = collision_avoidance(kinematics, huge[:1], 0.2, 0.01)
    assert rows.size == 6 and np.all(rows.lower == -np.inf)
    controller = Controller('table_4_4')
    target = Target(ROBOT.tool_position(np.zeros(6)), np.zeros(3))
    output = controller.step(np.zeros(6), target, huge, 0.0)
    assert output.diagnostics['error'] == '' and not output.diagnostics['safe_exit']
    assert np.all(np.isfinite(output.command))


ARRAYS = ('centers', 'semi_axes', 'rotations', 'velocities', 'spheres', 'radii',
          'bounding_radii', 'margins', 'padded_radii', 'padded_bounding_radii', 'speeds')


@pytest.mark.parametrize('seed', range(6))
def test_the_moving_subset_equals_a_set_built_of_the_moving_obstacles(seed):
    # ObstacleSet.moving takes its rows out of the whole set's arrays: they must be what a set
    # of the moving ellipsoids computes itself, bit for bit, or the swept rows would change.
    rng = np.random.default_rng(40 + seed)
    for count in range(7):
        obstacles = []
        for k in range(count):
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            axes = np.full(3, rng.uniform(0.05, 0.3)) if rng.random() < 0.4 else \
                rng.uniform(0.02, 0.4, 3)
            velocity = np.zeros(3) if rng.random() < 0.4 else rng.normal(0.0, 0.3, 3)
            obstacles.append(Ellipsoid(center=rng.uniform(-1.5, 1.5, 3), semi_axes=axes,
                                       rotation=q * np.sign(np.linalg.det(q)),
                                       velocity=velocity, margin=rng.uniform(0.0, 0.02),
                                       name=f'o{k}' if k % 3 else ''))
        moving = ObstacleSet(obstacles).moving
        fresh = ObstacleSet([o for o in obstacles if np.any(o.velocity)])
        assert all(a is b for a, b in zip(moving, fresh)) and len(moving) == len(fresh)
        for name in ARRAYS:
            got, expected = getattr(moving, name), getattr(fresh, name)
            assert got.shape == expected.shape and got.dtype == expected.dtype, name
            assert got.tobytes() == expected.tobytes(), name
            assert got.flags.c_contiguous, name
        assert (moving.all_spheres, moving.names, moving.row_names, moving.max_speed) == (
            fresh.all_spheres, fresh.names, fresh.row_names, fresh.max_speed)
        assert moving.moving is moving
