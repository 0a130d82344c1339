"""The stream's clusters of overlapping obstacles, kept per ``ObstacleSet``, change nothing."""

from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.stream import _overlap, AdaptiveStream, overlap_clusters, StreamConfig
import numpy as np
import pytest


def test_stream_of_a_set_is_the_stream_of_its_list_and_clusters_are_kept() -> None:
    rng = np.random.default_rng(5)
    obstacles = [Ellipsoid.sphere(rng.uniform(-0.3, 0.3, 3) + (0.6, 0.0, 0.4),
                                  float(rng.uniform(0.03, 0.1)), name=f's{k}')
                 for k in range(30)]
    obstacles.append(Ellipsoid((0.6, 0.1, 0.5), (0.1, 0.05, 0.08), name='e'))
    given = ObstacleSet(obstacles)
    config = StreamConfig(danger_distance=0.3)
    from_set, from_list = AdaptiveStream(config), AdaptiveStream(config)
    goal = np.array([0.6, 0.0, 1.1])
    active = 0
    for k in range(60):
        point = np.array([0.6 + 0.3 * np.cos(0.1 * k), 0.3 * np.sin(0.1 * k), 0.0 + 0.01 * k])
        a = from_set.update(point, goal, given)
        b = from_list.update(point, goal, obstacles)
        np.testing.assert_array_equal(a.velocity, b.velocity)
        assert a.active == b.active and a.active_obstacles == b.active_obstacles
        active += a.active
    assert active > 0
    kept = given.derived(('overlap_clusters', config.merge_gap), lambda: None)
    assert kept == tuple(map(tuple, overlap_clusters(obstacles, config.merge_gap)))
    assert len(kept) < len(obstacles)  # some obstacles overlap: real clusters


def test_derived_is_built_once_per_key() -> None:
    given = ObstacleSet([Ellipsoid.sphere((1.0, 0.0, 0.0), 0.1)])
    calls = []
    for _ in range(3):
        assert given.derived('k', lambda: calls.append(1) or 'value') == 'value'
    assert calls == [1]
    assert ObstacleSet(list(given)).derived('k', lambda: 'other') == 'other'


def _clusters_pair_by_pair(obstacles, gap):
    """Return the clusters by testing every pair with ``_overlap`` (the former code)."""
    parent = list(range(len(obstacles)))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(obstacles)):
        for j in range(i + 1, len(obstacles)):
            if _overlap(obstacles[i], obstacles[j], gap):
                parent[root(j)] = root(i)
    groups = {}
    for i in range(len(obstacles)):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda members: members[0])


@pytest.mark.parametrize('seed', range(6))
def test_clusters_at_once_are_those_pair_by_pair(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obstacles = []
    for k in range(int(rng.integers(0, 60))):
        center = rng.uniform(-0.5, 0.5, 3)
        if rng.uniform() < 0.2:
            obstacles.append(Ellipsoid(center, rng.uniform(0.02, 0.12, 3)))
        else:
            obstacles.append(Ellipsoid.sphere(center, float(rng.uniform(0.02, 0.12))))
    # Two spheres exactly touching (spacing equal to the sum of radii plus the gap).
    obstacles += [Ellipsoid.sphere((2.0, 0.0, 0.0), 0.25), Ellipsoid.sphere((2.5, 0.0, 0.0), 0.25)]
    for gap in (0.0, 0.05):
        assert overlap_clusters(obstacles, gap) == _clusters_pair_by_pair(obstacles, gap)
