"""Obstacle state from marker stamps, not arrival (issue 13, item 1).

``ObstacleTracker`` holds each obstacle at its last stamped pose, estimates a velocity only from a
window of stamped poses with noise rejection, and covers the age of a pose with a margin; the sim
bridge's ground truth follows the markers and never invents motion.
"""

import math

from closed_loop import run_loop, still
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp_ros import conversions
from hqp_dmp_ros.obstacle_tracker import HOLD_FRACTION, ObstacleTracker
import numpy as np
import pytest
from rclpy.node import Node
from ros_graph import Q0, RosGraph
from ur10_sim_bridge.sim import UR10Sim
from visualization_msgs.msg import MarkerArray

CENTER = np.array([0.2, 1.0, 0.3])


def _send(tracker: ObstacleTracker, center: np.ndarray, stamp: float, now: float,
          marker_id: int = 0) -> list[str]:
    marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere(center, 0.12), marker_id,
                                             conversions.seconds_to_stamp(stamp))
    return tracker.apply(MarkerArray(markers=[marker]), now)


def _send_moving(tracker: ObstacleTracker, velocity: np.ndarray) -> float:
    """Send a sphere moving at ``velocity`` (m/s) from CENTER, 1 s at 20 Hz; return the last stamp.

    Each marker is stamped when it arrives (no transport delay).
    """
    for k in range(20):
        stamp = 1.0 + k / 20.0
        _send(tracker, CENTER + velocity * (stamp - 1.0), stamp, stamp)
    return stamp


def _static_history(tracker: ObstacleTracker, until: float,
                    rate: float = 10.0) -> None:
    for k in range(int(until * rate)):
        _send(tracker, CENTER, 1.0 + k / rate, 1.0 + k / rate + 0.03)


def test_static_sphere_nudged_by_two_close_markers_does_not_become_fast() -> None:
    tracker = ObstacleTracker()
    _static_history(tracker, 1.0)
    nudged = CENTER + [0.01, 0.0, 0.0]
    # Two markers 10 ms apart, received 1 ms apart: the arrival times would say 10 m/s.
    _send(tracker, nudged, 2.0, 2.05)
    _send(tracker, nudged, 2.01, 2.051)
    (held,) = tracker.obstacles(2.06)
    assert np.linalg.norm(held.center - nudged) < 0.01
    assert np.linalg.norm(held.velocity) < 0.02
    assert held.margin < 0.01


def test_arrival_times_do_not_change_the_estimate() -> None:
    rng = np.random.default_rng(3)
    prompt, late = ObstacleTracker(), ObstacleTracker()
    velocity = np.array([0.0, -0.3, 0.1])
    arrival = 1.0
    for k in range(30):
        stamp = 1.0 + k * 0.05
        center = CENTER + velocity * (stamp - 1.0)
        _send(prompt, center, stamp, stamp)
        arrival = max(arrival, stamp + rng.uniform(0.0, 0.04))
        _send(late, center, stamp, arrival)
    now = arrival + 0.01
    (a,), (b,) = prompt.obstacles(now), late.obstacles(now)
    np.testing.assert_array_equal(a.velocity, b.velocity)
    np.testing.assert_allclose(a.velocity, velocity, atol=1e-9)


def test_detector_noise_on_a_static_sphere_gives_zero_velocity() -> None:
    rng = np.random.default_rng(0)
    tracker = ObstacleTracker()
    speeds, margins = [], []
    for k in range(300):
        stamp = 1.0 + k / 30.0
        _send(tracker, CENTER + rng.normal(0.0, 0.003, 3), stamp, stamp + 0.02)
        (obstacle,) = tracker.obstacles(stamp + 0.03)
        speeds.append(np.linalg.norm(obstacle.velocity))
        margins.append(obstacle.margin)
    assert max(speeds) < 0.01
    assert max(margins) < 0.001
    # The held pose is a window's mean: the noise averages out.
    assert np.linalg.norm(obstacle.center - CENTER) < 0.003


@pytest.mark.parametrize('rate', [20.0, 30.0])
@pytest.mark.parametrize('seed', range(10))
def test_detector_noise_on_a_static_sphere_moves_nothing(rate: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    tracker = ObstacleTracker()
    held = set()
    for k in range(int(10 * rate)):
        stamp = 1.0 + k / rate
        _send(tracker, CENTER + rng.normal(0.0, 0.003, 3), stamp, stamp + 0.02)
        (obstacle,) = tracker.obstacles(stamp + 0.03)
        if k > 2 * rate:
            held.add(tuple(obstacle.center))
    # 8 s of 3 mm noise move the held pose at most once (a new mean per pose: ~200 poses).
    assert len(held) <= 2
    assert np.linalg.norm(obstacle.center - CENTER) < HOLD_FRACTION * tracker.deadband


def test_sphere_moving_at_0_3_m_s_stamped_at_20_hz_is_estimated() -> None:
    rng = np.random.default_rng(1)
    tracker = ObstacleTracker()
    velocity = np.array([0.3, 0.0, 0.0])
    errors = []
    for k in range(60):
        stamp = 1.0 + k / 20.0
        center = CENTER + velocity * (stamp - 1.0)
        _send(tracker, center + rng.normal(0.0, 0.003, 3), stamp, stamp + 0.05)
        now = stamp + 0.06
        (obstacle,) = tracker.obstacles(now)
        if stamp - 1.0 >= 0.5:
            errors.append(np.linalg.norm(obstacle.velocity - velocity))
            # Held at its last pose, never extrapolated; the margin covers its travel since.
            assert obstacle.margin == pytest.approx(np.linalg.norm(obstacle.velocity) * 0.06)
            assert np.linalg.norm(obstacle.center - center) < 0.015
    assert max(errors) < 0.03


@pytest.mark.parametrize('rate, latency', [(100.0, 0.01), (30.0, 0.03), (20.0, 0.05)])
@pytest.mark.parametrize('speed', [0.1, 0.3, 1.0])
def test_a_start_of_motion_is_covered_before_the_fit_takes_it(
        rate: float, latency: float, speed: float) -> None:
    # At rest for 1 s, then off at ``speed``: the fit needs its displacement over the window
    # past the deadband and lags; the pose handed out meanwhile is the window's mean. Every
    # tick (100 Hz) the true centre lies within the handed-out sphere grown by its margin, up
    # to the deadband (a drift below it is no motion) and the travel since the newest pose.
    tracker = ObstacleTracker()
    velocity = np.array([0.0, -speed, 0.0])
    start = 2.0
    uncovered = []
    for k in range(int(3.0 * rate)):
        stamp = 1.0 + k / rate
        _send(tracker, CENTER + velocity * max(stamp - start, 0.0), stamp, stamp + latency)
        for now in stamp + latency + np.arange(0.0, 1.0 / rate - 1e-9, 0.01):
            (obstacle,) = tracker.obstacles(now)
            truth = CENTER + velocity * max(now - start, 0.0)
            travel = speed * max(now - max(stamp, start), 0.0)
            uncovered.append(float(np.linalg.norm(truth - obstacle.center)) - obstacle.margin
                             - travel)
    # (Before: up to 3.3 cm at 0.3 m/s and 5.0 cm at 1 m/s, 100 Hz: the mean, no margin.)
    assert max(uncovered) <= tracker.deadband + 1e-9


def test_zero_stamp_is_now_and_out_of_order_markers_are_refused() -> None:
    tracker = ObstacleTracker()
    assert _send(tracker, CENTER, 0.0, 5.0) == []
    (obstacle,) = tracker.obstacles(5.0)
    assert obstacle.margin == 0.0
    assert _send(tracker, CENTER, 5.2, 5.3) == []
    (problem,) = _send(tracker, CENTER + 0.1, 5.1, 5.4)
    assert 'out of order' in problem
    np.testing.assert_allclose(tracker.obstacles(5.4)[0].center, CENTER)
    assert sum(tracker.rejected.values()) == 1


def test_a_jump_is_untrusted_static_with_a_larger_margin() -> None:
    tracker = ObstacleTracker(max_obstacle_speed=1.0)
    _static_history(tracker, 1.0, rate=20.0)
    far = CENTER + [0.3, 0.0, 0.0]
    _send(tracker, far, 2.0, 2.0)
    (obstacle,) = tracker.obstacles(2.05)
    np.testing.assert_allclose(obstacle.center, far)
    assert not obstacle.velocity.any()
    assert obstacle.margin == pytest.approx(tracker.deadband + 1.0 * 0.05)
    # Still untrusted while its poses stand still, then static without a margin.
    for k in range(1, 12):
        _send(tracker, far, 2.0 + k * 0.05, 2.0 + k * 0.05)
    (settled,) = tracker.obstacles(2.56)
    assert settled.margin == 0.0 and not settled.velocity.any()


def test_faster_than_max_obstacle_speed_is_untrusted() -> None:
    tracker = ObstacleTracker(max_obstacle_speed=0.5)
    stamp = _send_moving(tracker, np.array([0.0, 0.0, 0.8]))
    (obstacle,) = tracker.obstacles(stamp + 0.04)
    assert not obstacle.velocity.any()
    assert obstacle.margin == pytest.approx(tracker.deadband + 0.5 * 0.04)


def test_unrefreshed_moving_obstacle_stops_with_the_margin_it_grew() -> None:
    tracker = ObstacleTracker(velocity_window=0.5)
    stamp = _send_moving(tracker, np.array([0.2, 0.0, 0.0]))
    (stopped,) = tracker.obstacles(stamp + 2.0)
    assert not stopped.velocity.any()
    assert stopped.margin == pytest.approx(0.2 * 0.5)


def test_pose_only_tracker_never_invents_motion() -> None:
    tracker = ObstacleTracker(estimate_velocity=False)
    for k in range(10):
        _send(tracker, CENTER + [0.03 * k, 0.0, 0.0], 1.0 + 0.05 * k, 1.0 + 0.05 * k)
    (obstacle,) = tracker.obstacles(3.0)
    np.testing.assert_allclose(obstacle.center, CENTER + [0.27, 0.0, 0.0])
    assert not obstacle.velocity.any() and obstacle.margin == 0.0


def _sphere_at_clearance(sim: UR10Sim, direction: np.ndarray, radius: float,
                         clearance: float) -> Ellipsoid:
    """Place a sphere along ``direction`` from tool0 at ground-truth ``clearance`` (m)."""
    tool = sim.tool0_pose()[0]
    low, high = 0.0, 1.0
    for _ in range(40):
        middle = 0.5 * (low + high)
        sim.set_obstacles([Ellipsoid.sphere(tool + direction * middle, radius)])
        low, high = (middle, high) if sim.clearance() < clearance else (low, middle)
    sphere = Ellipsoid.sphere(tool + direction * high, radius)
    sim.set_obstacles([])
    return sphere


@pytest.mark.parametrize('clearance', [0.036, 0.05])
def test_static_sphere_with_detector_noise_causes_no_motion_in_closed_loop(
        clearance: float) -> None:
    sim = UR10Sim(mode='servo', q0=Q0)
    tool = sim.tool0_pose()[0]
    sphere = _sphere_at_clearance(sim, np.array([0.0, 0.0, -1.0]), 0.1, clearance)
    runs = [run_loop(Controller(), Q0, still(tool), lambda t: [sphere], 3.0, marker_rate=30.0,
                     latency=0.02, noise=noise, seed=5) for noise in (0.0, 0.003)]
    exact, noisy = (math.sqrt(np.mean(r.commands ** 2)) for r in runs)
    # At 3.6 cm of mesh clearance the controller's capsules (which bound the meshes) are inside
    # their safety distance: the arm moves away once, noise or not. At 5 cm it stays still.
    assert exact < (0.05 if clearance < 0.04 else 1e-9)
    assert noisy < exact + 1e-3
    # Once settled the noise moves nothing (the mean pose's jitter drove 0.03 rad/s at 3.6 cm).
    settled = runs[1].commands[len(runs[1].commands) // 2:]
    assert np.max(np.abs(settled)) < 1e-3
    assert runs[1].min_clearance >= runs[0].min_clearance - 1e-3
    assert runs[1].min_clearance >= clearance - 1e-3 and runs[1].contact_steps == 0


def test_sim_bridge_ground_truth_holds_marker_poses_and_scripts_exact_motion() -> None:
    graph = RosGraph()
    try:
        sim = graph.sim(lockstep=False)
        user = graph.add(Node('marker_user', context=graph.context))
        user.pub = user.create_publisher(MarkerArray, '/obstacles', 10)
        stamp = user.get_clock().now().to_msg()
        for k in range(3):
            sphere = Ellipsoid.sphere(CENTER + [0.05 * k, 0.0, 0.0], 0.1)
            marker = conversions.ellipsoid_to_marker(sphere, 0, stamp)
            user.pub.publish(MarkerArray(markers=[marker]))
            assert graph.spin_until(lambda: sim.sim.obstacles() and np.allclose(
                sim.sim.obstacles()[0].center, sphere.center), 30.0)
        before = sim.sim.obstacles()[0]
        assert graph.spin_until(lambda: sim.sim_time > 0.2, 30.0)
        (held,) = sim.sim.obstacles()
        np.testing.assert_array_equal(held.center, before.center)
        assert not held.velocity.any()
        with pytest.raises(ValueError, match='scripted'):
            sim.set_scripted_obstacles([])

        scripted = graph.sim(lockstep=False, obstacle_source='scripted')
        moving = Ellipsoid.sphere(CENTER, 0.1, velocity=[0.0, 0.2, 0.0])
        scripted.set_scripted_obstacles([moving])
        start = scripted.sim.state()[0]
        user.pub.publish(MarkerArray(markers=[conversions.ellipsoid_to_marker(
            Ellipsoid.sphere([0.0, 0.0, 2.0], 0.1), 0, stamp)]))
        assert graph.spin_until(lambda: scripted.sim.state()[0] - start > 0.2, 30.0)
        (exact,) = scripted.sim.obstacles()
        elapsed = scripted.sim.state()[0] - start
        np.testing.assert_allclose(exact.center, CENTER + [0.0, 0.2 * elapsed, 0.0], atol=1e-9)
    finally:
        graph.close()


def _random_map(rng: np.random.Generator, held: dict[int, conversions.Marker], t: float
                ) -> list[conversions.Marker]:
    """One message of a stream that mostly repeats its markers, as a static map does."""
    markers = []
    for marker_id in range(5):
        event = rng.random()
        if marker_id not in held or event < 0.05:
            center = rng.uniform(-1.0, 1.0, size=3)
            obstacle = Ellipsoid(center, rng.uniform(0.05, 0.3, size=3))
            marker = conversions.ellipsoid_to_marker(obstacle, marker_id, conversions.Time())
            marker.lifetime = conversions.Duration(sec=int(rng.integers(2)),
                                                   nanosec=int(rng.integers(10**9)))
            held[marker_id] = marker
        elif event < 0.15:
            # A slow motion, so that velocities are fitted and margins grow.
            held[marker_id].pose.position.x += float(rng.normal(scale=0.01))
        elif event < 0.18:
            markers.append(conversions.delete_marker('obstacles', marker_id, conversions.Time()))
            del held[marker_id]
            continue
        marker = held[marker_id]
        if rng.random() < 0.5:
            marker.header.stamp = conversions.seconds_to_stamp(t - float(rng.uniform(0.0, 0.05)))
        else:
            marker.header.stamp = conversions.Time()  # zero: "now"
        markers.append(marker)
    return markers


def test_shortcuts_for_repeated_markers_give_exactly_what_refitting_gives() -> None:
    # Unchanged markers reuse the obstacle built for them, a still obstacle skips the refit,
    # and an unchanged set returns the same list: none of it may change a single obstacle.
    rng = np.random.default_rng(20261217)
    fast, general = ObstacleTracker(), ObstacleTracker(shortcuts=False)
    held: dict[int, conversions.Marker] = {}
    t = 1.0
    reused = moving = 0
    for _ in range(200):
        t += float(rng.choice([0.01, 0.05, 0.1, 0.7]))
        msg = MarkerArray(markers=_random_map(rng, held, t))
        assert fast.apply(msg, t) == general.apply(msg, t)
        for now in (t, t + 0.005, t + 0.3):
            first = fast.obstacles(now)
            again = fast.obstacles(now)
            reused += first is again
            expected = general.obstacles(now)
            moving += any(o.velocity.any() or o.margin > 0.0 for o in expected)
            assert [o.name for o in first] == [o.name for o in expected] == [
                o.name for o in again]
            for a, b in zip(first, expected):
                for field in ('center', 'semi_axes', 'rotation', 'velocity'):
                    np.testing.assert_allclose(getattr(a, field), getattr(b, field),
                                               rtol=0.0, atol=1e-12)
                assert a.margin == pytest.approx(b.margin, abs=1e-12)
    assert reused > 100, 'the unchanged set was rebuilt every time'
    assert moving > 50, 'the stream hardly ever gave a velocity or a margin'
    print(f'{reused} lists reused, {moving} of 600 sets with a velocity or a margin')


def test_a_moving_set_asked_again_at_the_same_time_is_the_same_list() -> None:
    # The controller node builds its list when a message arrives and asks again at its tick,
    # in lockstep at the same time: the second ask returns that list (no rebuild), and it is
    # exactly what a tracker without shortcuts gives at that time.
    tracker, reference = ObstacleTracker(), ObstacleTracker(shortcuts=False)
    velocity = np.array([0.3, -0.1, 0.0])
    for k in range(20):
        stamp = 1.0 + k / 20.0
        for each in (tracker, reference):
            _send(each, CENTER + velocity * (stamp - 1.0), stamp, stamp)
        for now in (stamp, stamp + 0.005):
            first = tracker.obstacles(now)
            assert tracker.obstacles(now) is first
            (expected,) = reference.obstacles(now)
            for field in ('center', 'semi_axes', 'rotation', 'velocity'):
                assert np.array_equal(getattr(first[0], field), getattr(expected, field))
            assert first[0].margin == expected.margin
    assert first[0].velocity.any() and first[0].margin > 0.0
