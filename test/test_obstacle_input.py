"""The nearest-obstacle pick a tick reuses, and the CDR marker reader's two tail paths."""

from hqp_controller.nearest_obstacles import arm_points, nearest_obstacles
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import UR10Model
from hqp_dmp_ros import conversions
from hqp_dmp_ros import marker_cdr
from hqp_dmp_ros.marker_cdr import read_marker_array
from hqp_dmp_ros.obstacle_input import NearestSelection
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from visualization_msgs.msg import MarkerArray, UVCoordinate

ROBOT = UR10Model()


def _obstacles(rng: np.random.Generator, count: int) -> list[Ellipsoid]:
    return [Ellipsoid.sphere(rng.normal(size=3) * rng.choice([0.3, 1.0, 3.0]),
                             float(rng.uniform(0.01, 0.3)), name=str(k)) for k in range(count)]


@pytest.mark.parametrize('seed', range(4))
def test_the_reused_pick_is_exactly_the_nearest_obstacles_on_a_random_walk(seed: int) -> None:
    rng = np.random.default_rng(seed)
    selection = NearestSelection(20)
    obstacles = _obstacles(rng, 100)
    q = rng.uniform(-np.pi, np.pi, 6)
    for step in range(600):
        if step % 150 == 149:
            obstacles = _obstacles(rng, int(rng.integers(5, 120)))  # a new set: a new list
        # Mostly small steps (a 100 Hz tick moves a joint by at most 0.03 rad), some jumps.
        q = q + rng.normal(size=6) * (0.5 if rng.random() < 0.02 else 0.003)
        points = arm_points(ROBOT, q)
        picked = selection.select(obstacles, points)
        assert picked == nearest_obstacles(obstacles, points, 20), step
    assert 0 < selection.computed < 400, 'the pick is never reused, or never recomputed'


def test_tied_distances_are_always_picked_again() -> None:
    points = arm_points(ROBOT, np.zeros(6))
    # 30 copies of one sphere: every distance ties, so no slack allows a reuse.
    obstacles = [Ellipsoid.sphere([2.0, 0.0, 0.0], 0.1, name=str(k)) for k in range(30)]
    selection = NearestSelection(20)
    for _ in range(3):
        assert selection.select(obstacles, points) == nearest_obstacles(obstacles, points, 20)
    assert selection.computed == 3


def _marker(rng: np.random.Generator, k: int, plain: bool) -> conversions.Marker:
    marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere(rng.normal(size=3), 0.1), k,
                                             conversions.Time(sec=k), ns='n' * (k % 5),
                                             frame_id='base_link'[:k % 10])
    if not plain:
        marker.points = [conversions.Point(x=float(i)) for i in range(int(rng.integers(0, 3)))]
        marker.colors = [marker.color] * int(rng.integers(0, 3))
        marker.texture.header.stamp.sec = int(rng.integers(0, 2))
        marker.texture.format = 'p' * int(rng.integers(0, 3))
        marker.texture.data = bytes(int(rng.integers(0, 5)))
        marker.uv_coordinates = [UVCoordinate()] * int(rng.integers(0, 3))
        marker.text = 't' * int(rng.integers(0, 9))
        marker.mesh_resource = 'r' * int(rng.integers(0, 4))
        marker.mesh_file.data = bytes(int(rng.integers(0, 7)))
        marker.mesh_use_embedded_materials = bool(rng.integers(2))
    marker.frame_locked = bool(rng.integers(2))
    return marker


def test_markers_with_and_without_a_plain_tail_read_as_deserialised_and_cuts_are_refused(
        ) -> None:
    rng = np.random.default_rng(7)
    for trial in range(60):
        markers = [_marker(rng, k, bool(rng.random() < 0.5))
                   for k in range(int(rng.integers(1, 12)))]
        data = serialize_message(MarkerArray(markers=markers))
        expected = conversions.marker_records(MarkerArray(markers=markers))
        records, total = read_marker_array(data, 100)
        assert total == len(markers)
        assert repr(records) == repr(expected), trial
        # A buffer cut inside the markers read is refused, never read past its end.
        cut = int(rng.integers(8, len(data)))
        with pytest.raises(ValueError):
            read_marker_array(data[:cut], 100)


def test_plain_tails_are_matched_at_once_whatever_the_padding_holds(monkeypatch) -> None:
    # Fast DDS leaves CDR padding uninitialised: a plain tail must still match without being
    # read field by field (it never did while the padding was compared).
    rng = np.random.default_rng(11)
    markers = [_marker(rng, k, plain=True) for k in range(40)]
    data = bytearray(serialize_message(MarkerArray(markers=markers)))
    expected = repr(conversions.marker_records(MarkerArray(markers=markers)))
    assert repr(read_marker_array(bytes(data), 100)[0]) == expected

    def field_by_field(*args: object) -> int:
        raise AssertionError('a plain tail was read field by field')

    monkeypatch.setattr(marker_cdr, 'skip_tail', field_by_field)
    assert repr(read_marker_array(bytes(data), 100)[0]) == expected
