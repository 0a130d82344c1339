"""The adaptive stream of §4.3: frame, force, singularities, activation, synchronisation, loop."""

import math

from hqp_controller import fields
from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.stream import AdaptiveStream, angle_at_obstacle, overlap_clusters
from hqp_controller.stream import plane_normal, stream_frame, stream_velocity, StreamConfig
from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

coordinate = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)
points = st.tuples(coordinate, coordinate, coordinate).map(np.array)
ORIGIN = np.zeros(3)
BALL = Ellipsoid.sphere(ORIGIN, 0.2, name='ball')
# The concave trap of Figs. 3.13 / 4.27: two overlapping spheres between start and goal.
TWIN = [Ellipsoid.sphere((0.0, 0.12, 0.0), 0.15, name='upper'),
        Ellipsoid.sphere((0.0, -0.12, 0.0), 0.15, name='lower')]
TRAP_GOAL = np.array([0.5, 0.0, 0.0])


def assert_rotation(frame: np.ndarray) -> None:
    assert np.all(np.isfinite(frame))
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame) == pytest.approx(1.0)


def test_frame_hand_case_eq_4_21():
    frame = stream_frame((-0.5, 0.0, 0.0), ORIGIN, (1.0, 1.0, 0.0))
    np.testing.assert_allclose(frame, np.eye(3), atol=1e-15)
    flipped = stream_frame((-0.5, 0.0, 0.0), ORIGIN, (1.0, -1.0, 0.0))
    np.testing.assert_allclose(flipped[:, 1], [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(flipped[:, 2], [0.0, 0.0, -1.0], atol=1e-15)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(points, points, points, st.booleans())
def test_frame_is_orthonormal_and_contains_the_points(p_e, p_ob, p_g, aligned):
    if aligned:
        p_g = p_ob + 0.7 * (p_ob - p_e)
    frame = stream_frame(p_e, p_ob, p_g)
    assert_rotation(frame)
    offset = p_ob - p_e
    if np.linalg.norm(offset) > 1e-9:
        np.testing.assert_allclose(frame[:, 0], offset / np.linalg.norm(offset), atol=1e-9)
    if plane_normal(p_e, p_ob, p_g) is not None:
        # p_g lies in the stream plane, on the +y_str side.
        p_og = p_g - p_ob
        assert abs(float(frame[:, 2] @ p_og)) <= 1e-9 * (1.0 + np.linalg.norm(p_og))
        assert float(frame[:, 1] @ p_og) >= -1e-12


def test_stream_force_eqs_4_23_4_24_hand_case():
    gain = 0.1
    p_e = np.array([-0.5, 0.0, 0.0])
    frame = stream_frame(p_e, ORIGIN, (1.0, 1.0, 0.0))
    # p_e|str = (-0.5, 0, 0): f_x = K (-0.5) / 0.25 = -0.2, f_y = 0, f = R (f_y, -f_x, 0).
    np.testing.assert_allclose(stream_velocity(p_e, ORIGIN, frame, gain), [0.0, 0.2, 0.0])


@settings(max_examples=200, deadline=None, derandomize=True)
@given(points, points, points)
def test_stream_force_is_a_free_vortex(p_e, p_ob, p_g):
    distance = np.linalg.norm(p_e - p_ob)
    assume(distance > 1e-3)
    frame = stream_frame(p_e, p_ob, p_g)
    velocity = stream_velocity(p_e, p_ob, frame, 0.05)
    assert np.linalg.norm(velocity) == pytest.approx(0.05 / distance)
    assert abs(float(velocity @ (p_e - p_ob))) <= 1e-12 * (1.0 + distance)


@pytest.mark.parametrize('p_e, p_g', [
    ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),     # aligned, obstacle between
    ((-1.0, 0.0, 0.0), (-2.0, 0.0, 0.0)),    # aligned, goal behind the point
    ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),      # point at the obstacle centre
    ((0.5, 0.5, 0.0), (0.5, 0.5, 0.0)),      # point at the goal
    ((-0.25, 0.0, 0.0), (0.0, 0.0, 0.0)),    # goal at the obstacle centre
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),      # everything at one place
])
def test_no_nan_at_singularities(p_e, p_g):
    frame = stream_frame(p_e, ORIGIN, p_g)
    assert_rotation(frame)
    assert np.all(np.isfinite(stream_velocity(np.array(p_e), ORIGIN, frame, 0.1)))
    stream = AdaptiveStream(StreamConfig(gain=0.1, danger_distance=1.0))
    for _ in range(3):
        out = stream.update(p_e, p_g, [BALL])
        assert np.all(np.isfinite(out.velocity))
        assert np.linalg.norm(out.velocity) <= stream.config.max_speed
        for member_frame in out.frames:
            assert_rotation(member_frame)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(points)
def test_update_of_one_sphere_is_the_eq_4_24_vortex(direction):
    assume(np.linalg.norm(direction) > 1e-2)
    goal = np.array([1.0, 0.2, -0.1])
    p = 0.25 * direction / np.linalg.norm(direction)
    assume(angle_at_obstacle(p, ORIGIN, goal) >= math.pi / 4.0)
    out = AdaptiveStream(StreamConfig(gain=0.02, danger_distance=0.1)).update(p, goal, [BALL])
    assert out.active
    (frame,) = out.frames
    assert_rotation(frame)
    np.testing.assert_allclose(out.velocity, stream_velocity(p, ORIGIN, frame, 0.02), atol=1e-12)
    np.testing.assert_allclose(frame, stream_frame(p, ORIGIN, goal), atol=1e-9)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(points, min_size=1, max_size=30), points, st.sampled_from(['center', 'surface']))
def test_stream_is_finite_and_bounded_along_any_path(path, goal, anchor):
    egg = Ellipsoid(center=(0.3, 0.2, 0.0), semi_axes=(0.3, 0.1, 0.15), name='egg')
    config = StreamConfig(gain=0.05, danger_distance=0.3, anchor=anchor, max_speed=0.4)
    stream = AdaptiveStream(config)
    for p in path:
        out = stream.update(p, goal, TWIN + [egg])
        assert np.all(np.isfinite(out.velocity))
        assert np.linalg.norm(out.velocity) <= config.max_speed * (1 + 1e-12)
        assert out.active == bool(out.active_obstacles)
        for frame in out.frames:
            assert_rotation(frame)


def test_aligned_points_keep_the_previous_plane():
    previous = np.array([0.0, 0.6, 0.8])
    frame = stream_frame((-1.0, 0.0, 0.0), ORIGIN, (1.0, 0.0, 0.0), previous_normal=previous)
    np.testing.assert_allclose(frame[:, 2], previous)
    np.testing.assert_allclose(frame[:, 0], [1.0, 0.0, 0.0])


def test_stream_plane_is_continuous_through_alignment():
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.2))
    goal = np.array([1.0, 0.0, 0.0])
    normals = []
    # The point slides across the obstacle-goal line (z = 0.01 -> -0.01) while y stays small.
    for z in np.linspace(0.01, -0.01, 41):
        out = stream.update((-0.3, 1e-4, z), goal, [BALL])
        assert out.active
        normals.append(out.frames[0][:, 2])
    steps = [np.linalg.norm(a - b) for a, b in zip(normals, normals[1:])]
    assert max(steps) < 0.2
    # Without the state the geometric normal flips when the line is crossed.
    before = plane_normal(np.array([-0.3, 1e-4, 0.01]), ORIGIN, goal)
    after = plane_normal(np.array([-0.3, 1e-4, -0.01]), ORIGIN, goal)
    assert float(before @ after) < 0.0


def test_angle_at_obstacle():
    assert angle_at_obstacle(np.array([-1.0, 0, 0]), ORIGIN, np.array([2.0, 0, 0])) == \
        pytest.approx(math.pi)
    assert angle_at_obstacle(np.array([0.0, 1.0, 0]), ORIGIN, np.array([1.0, 1.0, 0])) == \
        pytest.approx(math.pi / 4.0)


def circle(angle: float, radius: float = 0.25) -> np.ndarray:
    """Return the point at ``angle`` from +x (towards the goal) around BALL, in the xy plane."""
    return radius * np.array([math.cos(angle), math.sin(angle), 0.0])


def test_activation_and_release_follow_figs_4_16_to_4_19():
    goal = np.array([1.0, 0.0, 0.0])
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.1,
                                         release_distance=0.2))
    far = stream.update(circle(math.radians(150), 0.5), goal, [BALL])
    assert not far.active                                        # Fig. 4.16
    np.testing.assert_array_equal(far.velocity, np.zeros(3))
    entered = stream.update(circle(math.radians(150)), goal, [BALL])
    assert entered.active                                        # Fig. 4.17
    assert entered.active_obstacles == ('ball',)
    assert float(entered.velocity @ np.array([0.0, 1.0, 0.0])) > 0.0
    outside = stream.update(circle(math.radians(100), 0.35), goal, [BALL])
    assert outside.active          # left the danger distance, angle still > π/4 (Fig. 4.18)
    still = stream.update(circle(math.radians(46)), goal, [BALL])
    assert still.active
    released = stream.update(circle(math.radians(44)), goal, [BALL])
    assert not released.active                                   # Fig. 4.19
    again = stream.update(circle(math.radians(30)), goal, [BALL])
    assert not again.active        # in danger, but the goal is in sight: no activation


def test_release_distance_ends_a_stream():
    goal = np.array([1.0, 0.0, 0.0])
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.1))
    assert stream.update(circle(math.radians(150)), goal, [BALL]).active
    assert not stream.update(circle(math.radians(150), 0.45), goal, [BALL]).active


def test_no_stream_round_an_obstacle_that_contains_the_goal():
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.1))
    assert stream.update(circle(math.radians(150)), (1.0, 0.0, 0.0), [BALL]).active
    inside = stream.update(circle(math.radians(150)), (0.1, 0.05, 0.0), [BALL])
    assert not inside.active
    np.testing.assert_array_equal(inside.velocity, np.zeros(3))
    egg = Ellipsoid(center=(0.0, 0.0, 0.0), semi_axes=(0.4, 0.1, 0.1), name='egg')
    assert not stream.update((-0.45, 0.05, 0.0), (0.35, 0.0, 0.0), [egg]).active
    assert stream.update((-0.45, 0.05, 0.0), (0.45, 0.0, 0.0), [egg]).active


def test_reset_forgets_the_state():
    goal = np.array([1.0, 0.0, 0.0])
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.1))
    assert stream.update(circle(math.radians(150)), goal, [BALL]).active
    assert stream.update(circle(math.radians(100), 0.35), goal, [BALL]).active
    stream.reset()
    assert not stream.update(circle(math.radians(100), 0.35), goal, [BALL]).active


def test_sense_of_rotation_is_kept_while_active():
    goal = np.array([1.0, 0.0, 0.0])
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.1))
    first = stream.update(circle(math.radians(170)), goal, [BALL])
    # Jump to the mirror side: the geometry alone would now turn the other way.
    mirrored = stream.update(circle(math.radians(-170)), goal, [BALL])
    np.testing.assert_allclose(mirrored.frames[0][:, 2], first.frames[0][:, 2])


def test_overlap_clusters():
    far = Ellipsoid.sphere((2.0, 0.0, 0.0), 0.1, name='far')
    touching = Ellipsoid(center=(0.0, 0.42, 0.0), semi_axes=(0.05, 0.25, 0.05))
    apart = Ellipsoid(center=(0.0, 0.5, 0.0), semi_axes=(0.05, 0.25, 0.05))
    assert overlap_clusters(TWIN + [far]) == [[0, 1], [2]]
    assert overlap_clusters([BALL, touching]) == [[0, 1]]
    assert overlap_clusters([BALL, apart]) == [[0], [1]]
    assert overlap_clusters([BALL, far], gap=1.75) == [[0, 1]]


def test_synchronised_streams_of_overlapping_spheres_do_not_oppose():
    """Fig. 4.20: one sense of rotation for both spheres, no cancellation in the concavity."""
    axis = np.array([0.0, 1.0, 0.0])  # from the lower centre to the upper one
    stream = AdaptiveStream(StreamConfig(gain=0.05, danger_distance=0.15))
    for p in ([-0.2, 0.01, 0.0], [-0.15, -0.03, 0.02], [-0.25, 0.08, -0.05]):
        p = np.array(p)
        out = stream.update(p, TRAP_GOAL, TWIN)
        assert out.active and set(out.active_obstacles) == {'upper', 'lower'}
        upper, lower = out.frames
        # One cluster normal, projected into each member's frame: the same sense of rotation.
        assert float(upper[:, 2] @ lower[:, 2]) > 0.0
        v_upper = stream_velocity(p, TWIN[0].center, upper, 0.05)
        v_lower = stream_velocity(p, TWIN[1].center, lower, 0.05)
        assert float(v_upper @ axis) * float(v_lower @ axis) > 0.0
        assert abs(float(out.velocity @ axis)) > 0.5 * np.linalg.norm(out.velocity)
        # Each obstacle's own stream (Eq. 4.21 alone) turns the other way round in the pocket:
        # the along-axis parts cancel and what is left pushes into the crease.
        own = [stream_velocity(p, o.center, stream_frame(p, o.center, TRAP_GOAL), 0.05)
               for o in TWIN]
        assert float(own[0] @ axis) * float(own[1] @ axis) < 0.0
        assert float(own[0] @ own[1]) < 0.0
        stream.reset()


def integrate(field, start, goal, steps=1500, dt=0.01):
    """Integrate ṗ = field(p) with explicit Euler; return the end point and the clearance."""
    p = np.array(start, dtype=float)
    clearance = math.inf
    for _ in range(steps):
        p = p + dt * field(p)
        clearance = min(clearance, min(ellipsoid_distance(p, o).distance for o in TWIN))
        if np.linalg.norm(p - goal) < 1e-4:
            break
    return p, clearance


def attractor(p: np.ndarray) -> np.ndarray:
    return fields.combined_attraction(p, TRAP_GOAL, 1.0, 0.1, max_speed=0.1).velocity


@pytest.mark.parametrize('start', [(-0.5, 0.01, 0.0), (-0.5, -0.04, 0.0), (-0.45, 0.06, 0.0)])
def test_attractor_and_repulsion_get_stuck_in_the_concave_trap(start):
    """Fig. 3.13 in the plane of the two centres, where the union is concave."""
    def field(p):
        return attractor(p) + fields.repulsive_field(p, TWIN, 1e-4, 0.1).velocity

    end, clearance = integrate(field, start, TRAP_GOAL)
    assert np.linalg.norm(end - TRAP_GOAL) > 0.5
    assert np.linalg.norm(field(end)) < 1e-3          # a local minimum, not a slow passage
    assert clearance > 0.0


@pytest.mark.parametrize('anchor, gain', [('center', 0.1), ('surface', 0.05)])
@pytest.mark.parametrize('start', [(-0.5, 0.01, 0.0), (-0.5, -0.04, 0.0), (-0.45, 0.06, 0.0),
                                   (-0.45, 0.0, -0.06)])
def test_attractor_and_stream_escape_the_concave_trap(start, anchor, gain):
    """Fig. 4.27: from the same starts, the stream takes the point around the union.

    The stream is summed with the attractor rather than stacked above it, so it must dominate
    the attractor (0.1 m/s) near the obstacles: K_s / d is 0.3-0.5 m/s there.
    """
    stream = AdaptiveStream(StreamConfig(gain=gain, danger_distance=0.15, anchor=anchor))
    used = []

    def field(p):
        out = stream.update(p, TRAP_GOAL, TWIN)
        used.append(out.active)
        return attractor(p) + out.velocity

    end, clearance = integrate(field, start, TRAP_GOAL)
    assert np.linalg.norm(end - TRAP_GOAL) < 1e-3
    assert clearance > 0.0
    assert any(used)


@pytest.mark.parametrize('anchor, gain', [('center', 0.05), ('surface', 0.02)])
@pytest.mark.parametrize('start', [(-0.5, 0.01, 0.0), (-0.45, 0.0, -0.06)])
def test_stream_stacked_above_the_attractor_escapes_the_trap(start, anchor, gain):
    """Table 4.4 for a point (J = I): while the stream level is active it sets ṗ alone."""
    stream = AdaptiveStream(StreamConfig(gain=gain, danger_distance=0.1, anchor=anchor))

    def field(p):
        out = stream.update(p, TRAP_GOAL, TWIN)
        return out.velocity if out.active else attractor(p)

    end, clearance = integrate(field, start, TRAP_GOAL, steps=2500)
    assert np.linalg.norm(end - TRAP_GOAL) < 1e-3
    assert clearance > 0.05


def test_surface_anchor_variant_of_4_3_3():
    stream = AdaptiveStream(StreamConfig(gain=0.01, danger_distance=0.1, anchor='surface'))
    goal = np.array([1.0, 0.0, 0.0])
    first = stream.update(circle(math.radians(160)), goal, [BALL])
    assert first.active
    normal = first.frames[0][:, 2]
    p = circle(math.radians(130), 0.24)
    out = stream.update(p, goal, [BALL])
    # The plane is frozen; the vortex about the closest surface point is tangent to the surface.
    np.testing.assert_allclose(out.frames[0][:, 2], normal, atol=1e-12)
    assert float(out.velocity @ p) == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(out.velocity) == pytest.approx(0.01 / 0.04)


@pytest.mark.parametrize('kwargs', [
    {'gain': 0.0}, {'danger_distance': -0.1}, {'release_angle': 0.0}, {'anchor': 'middle'},
    {'merge_gap': -1.0}, {'release_distance': 0.01}, {'max_speed': math.inf},
])
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError):
        StreamConfig(**kwargs)


def test_bad_update_input_raises():
    stream = AdaptiveStream()
    with pytest.raises(ValueError):
        stream.update((0.0, 0.0), (1.0, 0.0, 0.0), [BALL])
    with pytest.raises(ValueError):
        stream.update((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), ['ball'])
