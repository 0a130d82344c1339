"""Margins derived, not tuned (issue 13, item 2): braking bound, activation, closed loop.

The avoidance rows (Eqs. 3.11-3.12) with ``Braking`` bound the closing speed to what the
acceleration bounds can stop within the clearance after the latency, and turn on at
max(activation, v^2 / (2 a) + v L) + safety distance. Checked on a point mass with the HQP's
priorities written out (acceleration box over the row over the tracking wish), then in closed loop
with the real controller and the MuJoCo UR10, obstacles arriving as stamped markers.
"""

from closed_loop import run_loop, still
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
from hqp_controller.tasks.braking import avoidance_lower, Braking, BRAKING_SHARE
import numpy as np
import pytest
from ros_graph import Q0, START
import task_oracles as oracles
from ur10_sim_bridge.sim import UR10Sim

DT = 0.01
ACCELERATION = 5.0
RADIUS = 0.1
MARGIN = 0.02


def _point_mass(speed: float, latency: float, braking: bool, start: float = 1.0) -> float:
    """Drive a point at ``speed`` m/s at a sphere; return its least clearance beyond MARGIN, m.

    The point is its own joint space (J = I); each tick the command is the wish (keep closing at
    ``speed``) raised to the row's bound, then held in the acceleration box, which has priority.
    The controller sees the position ``latency`` s late.
    """
    sphere = Ellipsoid.sphere([0.0, 0.0, 0.0], RADIUS)
    qdd_max = np.full(3, ACCELERATION)
    x = np.array([RADIUS + MARGIN + start, 0.0, 0.0])
    command = np.array([-speed, 0.0, 0.0])
    delay = int(round(latency / DT))
    history = [x.copy()] * (delay + 1)
    least = np.inf
    for _ in range(int(2.0 * start / max(speed, 0.05) / DT) + 200):
        seen = history[0]
        rule = Braking(command, qdd_max, DT, latency, 0.0) if braking else None
        row = oracles.point_avoidance(seen, np.eye(3), sphere, MARGIN, 0.2, DT, 0.1,
                                      braking=rule)
        wish = max(-speed, float(row.lower[0])) if np.isfinite(row.lower[0]) else -speed
        command = np.array([np.clip(wish, command[0] - ACCELERATION * DT,
                                    command[0] + ACCELERATION * DT), 0.0, 0.0])
        x = x + command * DT
        history = history[1:] + [x.copy()]
        least = min(least, float(np.linalg.norm(x)) - RADIUS - MARGIN)
    return least


@pytest.mark.parametrize('latency', [0.0, 0.05, 0.1])
@pytest.mark.parametrize('speed', [0.2, 0.5, 1.0, 1.5])
def test_braking_bound_stops_before_the_margin_whatever_the_speed(
        speed: float, latency: float) -> None:
    assert _point_mass(speed, latency, braking=True) >= -1e-3


def test_the_thesis_row_alone_brakes_too_late() -> None:
    # What the braking bound fixes: the linear row asks for more than Eq. 3.7 allows.
    assert _point_mass(1.0, 0.05, braking=False) < -0.01


def test_activation_covers_the_stopping_distance() -> None:
    sphere = Ellipsoid.sphere([0.0, 0.0, 0.0], RADIUS)
    qdd_max = np.full(3, ACCELERATION)
    speed, latency, safety = 0.8, 0.06, 0.02
    rule = Braking(np.array([-speed, 0.0, 0.0]), qdd_max, DT, latency, safety)
    deceleration = BRAKING_SHARE * ACCELERATION
    stopping = speed * rule.reaction_time + speed ** 2 / (2.0 * deceleration) + safety

    def lower(clearance: float) -> float:
        point = np.array([RADIUS + MARGIN + clearance, 0.0, 0.0])
        return float(oracles.point_avoidance(point, np.eye(3), sphere, MARGIN, 0.2, DT, 0.1,
                                             braking=rule).lower[0])

    assert stopping > 0.1 + safety, 'the case must need more than the configured activation'
    assert np.isfinite(lower(0.999 * stopping))
    assert lower(2.0 * stopping) == -np.inf
    # Far within the stopping distance the bound asks to close no faster than the braking curve.
    assert lower(0.05) > -speed


def test_a_weak_row_turns_on_as_early_as_its_own_deceleration_needs() -> None:
    # The upper arm at the shoulder: 0.09 m/rad of shoulder pan, an obstacle closing at 0.43 m/s
    # (sweep_7_0010). It plans with a quarter of 0.09 x 5 m/s^2 and its top speed 0.19 m/s.
    row = np.array([[0.09, 0.0, 0.0, 0.0, 0.0, 0.0]])
    qd_max = np.full(6, 2.094)
    rule = Braking(np.zeros(6), np.full(6, ACCELERATION), DT, 0.06, MARGIN, qd_max)
    deceleration = BRAKING_SHARE * 0.09 * ACCELERATION
    closing = 0.43 + 0.09 * ACCELERATION * DT
    # Its stopping distance, planned over at most the broad phase's horizon (2.094 / 5 / 0.25 s).
    planning = min(closing / (2.0 * deceleration), rule.planning_time)
    on = closing * (rule.reaction_time + planning)

    def lower(x: float) -> float:
        return float(avoidance_lower(np.array([x]), row, np.array([0.43]), 20.0, 0.15,
                                     rule)[0])

    # A 0.5 m/s^2 floor would have turned it on only at 0.29 m.
    assert on > 0.5
    assert np.isfinite(lower(0.99 * on + MARGIN))
    assert lower(on + MARGIN + 0.01) == -np.inf
    # Within reach of the broad phase of every task.
    assert rule.reach(0.15, closing, 0.43) >= on + MARGIN - 1e-12
    # A row that moves nothing is left unbounded: nothing can be done about it.
    assert float(avoidance_lower(np.array([0.01]), np.zeros((1, 6)), np.array([0.43]), 20.0,
                                 0.15, rule)[0]) == -np.inf


def test_obstacle_margin_adds_to_the_clearance() -> None:
    sphere = Ellipsoid.sphere([0.0, 0.0, 0.0], RADIUS)
    point = np.array([RADIUS + 0.05, 0.0, 0.0])
    plain = oracles.point_avoidance(point, np.eye(3), sphere, MARGIN, 0.2, DT, 0.1)
    seen_late = Ellipsoid(center=sphere.center, semi_axes=sphere.semi_axes, margin=0.04)
    uncertain = oracles.point_avoidance(point, np.eye(3), seen_late, MARGIN, 0.2, DT, 0.1)
    assert uncertain.lower[0] == pytest.approx(plain.lower[0] + 20.0 * 0.04)


def _head_on(direction: tuple, speed: float = 0.3, radius: float = 0.1, start: float = 0.6,
             vanish: float = 3.0):
    unit = np.asarray(direction, dtype=float) / np.linalg.norm(direction)

    def scene(t: float) -> list[Ellipsoid]:
        if t >= vanish:
            return []
        return [Ellipsoid.sphere(START + unit * (start + radius - speed * t), radius,
                                 velocity=-speed * unit)]
    return scene


@pytest.mark.parametrize('direction', [(1, 0, 0), (0, 1, 0), (0, 0, -1), (1, 1, 0)])
def test_sphere_flying_at_the_still_tool_at_0_3_m_s_markers_at_20_hz(direction: tuple) -> None:
    result = run_loop(Controller(), Q0, still(START), _head_on(direction), 3.5,
                      marker_rate=20.0, latency=0.05, noise=0.003, seed=2)
    assert result.contact_steps == 0
    assert result.min_clearance > 0.0


def _random_scene(rng: np.random.Generator):
    """Draw a moving-sphere scene nobody tuned for; None when it is unavoidable by construction.

    The tool tracks a straight line (3 s, minimum jerk) from START to a goal within 0.3 m; one or
    two spheres of r = 0.08-0.2 m cross that path at 0.1-0.4 m/s. Refused: a start closer than
    5 cm to a sphere, and spheres sweeping the base column (within r + 0.3 m of the z axis).
    """
    goal = START + rng.uniform(-0.3, 0.3, 3)
    spheres = []
    for _ in range(rng.integers(1, 3)):
        radius = rng.uniform(0.08, 0.2)
        speed = rng.uniform(0.1, 0.4)
        meet = rng.uniform(0.5, 2.5)
        s = meet / 3.0
        crossing = START + (goal - START) * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
        heading = rng.normal(size=3)
        heading /= np.linalg.norm(heading)
        spheres.append((crossing - heading * speed * meet, heading * speed, radius))
    times = np.linspace(0.0, 4.0, 81)
    for center, velocity, radius in spheres:
        path = center + times[:, None] * velocity
        if np.min(np.linalg.norm(path[:, :2], axis=1)) < radius + 0.3:
            return None
    sim = UR10Sim(mode='kinematic', q0=Q0)
    sim.set_obstacles([Ellipsoid.sphere(c, r) for c, _, r in spheres])
    if sim.clearance() < 0.05:
        return None

    def reference(t: float, tool: np.ndarray) -> Target:
        s = min(t / 3.0, 1.0)
        shape = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        rate = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / 3.0 if t < 3.0 else 0.0
        return Target(START + (goal - START) * shape, (goal - START) * rate)

    def scene(t: float) -> list[Ellipsoid]:
        return [Ellipsoid.sphere(c + v * t, r, velocity=v) for c, v, r in spheres]
    return reference, scene


def test_seeded_random_moving_sphere_scenes_have_no_contact() -> None:
    rng = np.random.default_rng(13)
    scenes = []
    while len(scenes) < 6:
        scene = _random_scene(rng)
        if scene is not None:
            scenes.append(scene)
    for number, (reference, scene) in enumerate(scenes):
        result = run_loop(Controller(), Q0, reference, scene, 4.0, marker_rate=20.0,
                          latency=0.05, noise=0.003, seed=number)
        assert result.contact_steps == 0, f'scene {number}: {result.min_clearance:.4f} m'
        assert result.min_clearance > 0.0


#: The UR10's joint speed bounds, rad/s.
UR10_QD_MAX = np.array([2.094, 2.094, 3.1416, 3.1416, 3.1416, 3.1416])


@pytest.mark.parametrize('approach', [0.05, 0.1, 0.2, 0.3])
def test_a_row_never_turns_on_asking_more_than_one_tick_of_acceleration(approach: float) -> None:
    # Seed 61's scene 70: a point of the upper arm near the shoulder (0.057 m/rad of shoulder
    # pan: top speed 0.12 m/s) and an obstacle approaching it at up to 0.3 m/s, faster than the
    # point can ever move. At the largest clearance where its row is on, the row must ask no
    # more than the command gives plus one tick of the acceleration bounds: a row that turns on
    # already beyond that is infeasible the tick it appears, and stays so (the contact of that
    # scene). The stopping distance of the closing speed gives exactly the command's value.
    row = np.array([[0.057, 0.0, 0.0, 0.0, 0.0, 0.0]])
    qdd_max = np.full(6, ACCELERATION)
    rule = Braking(np.zeros(6), qdd_max, DT, 0.06, MARGIN, UR10_QD_MAX)
    capability = float(np.abs(row[0]) @ qdd_max)

    def lower(x: float) -> float:
        return float(avoidance_lower(np.array([x]), row, np.array([approach]), 20.0, 0.15,
                                     rule)[0])

    clearances = np.arange(0.0, 2.0, 0.0005)
    on = clearances[np.isfinite([lower(x) for x in clearances])]
    assert len(on)
    assert lower(float(on.max())) <= capability * DT + 1e-9
    # And within the broad phase of every task.
    assert rule.reach(0.15, approach + capability * DT, approach) >= on.max()
