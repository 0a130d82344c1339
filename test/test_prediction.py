"""Moving obstacles avoided where they will be: swept volumes over the horizon (issue 13).

The closest approach over the horizon (compiled sphere kernels, the ellipsoids' bisection)
against dense sampling, the kernels against the pairwise rows, static obstacles unchanged, the
escape gain, and the pincer (two spheres closing on a link from opposite sides) in closed loop.
"""

import copy

from closed_loop import run_loop, still
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import UR10Model
from hqp_controller.rotations import quaternion_matrix
from hqp_controller.segment_distance import segment_distance
from hqp_controller.stack_presets import preset_path
from hqp_controller.tasks.braking import Braking, prediction_gain
from hqp_controller.tasks.collision_avoidance import (capsule_margins, collision_avoidance,
                                                      HORIZON, segment_avoidance,
                                                      swept_segment_distance)
import numpy as np
import pytest
from ros_graph import Q0, START
import yaml

ROBOT = UR10Model()
#: The nodes' default stack (config/controller.yaml), with its prediction level.
DEFAULT_STACK = 'table_4_4_smooth'
DT = 0.01
KAPPA = 0.2


def _braking() -> Braking:
    return Braking(np.zeros(6), ROBOT.qdd_max, DT, 0.06, 0.02, ROBOT.qd_max)


def _random_obstacles(rng: np.random.Generator, count: int, near: np.ndarray) -> list:
    """Spheres and ellipsoids around ``near`` (3,) m, most of them moving at up to 0.5 m/s."""
    obstacles = []
    for k in range(count):
        center = near + rng.normal(size=3) * 0.3
        velocity = rng.normal(size=3) * 0.3 * (rng.random() < 0.8)
        if rng.random() < 0.5:
            obstacles.append(Ellipsoid.sphere(center, rng.uniform(0.05, 0.3), velocity,
                                              name=f's{k}'))
        else:
            rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            rotation *= np.sign(np.linalg.det(rotation))
            obstacles.append(Ellipsoid(center, rng.uniform(0.05, 0.3, 3), rotation, velocity,
                                       name=f'e{k}'))
    return obstacles


def test_closest_approach_is_the_minimum_over_the_horizon() -> None:
    rng = np.random.default_rng(4)
    for obstacle in _random_obstacles(rng, 40, np.zeros(3)):
        start, end = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3
        result, tau = swept_segment_distance(start, end, obstacle, 1.0)
        taus = np.linspace(0.0, 1.0, 401)
        sampled = [segment_distance(start - s * obstacle.velocity, end - s * obstacle.velocity,
                                    obstacle).distance for s in taus]
        speed = float(np.linalg.norm(obstacle.velocity))
        # Below every sample (to the bisection's precision), and at most a sample step above.
        assert result.distance <= min(sampled) + 1e-3 * speed + 1e-9
        assert result.distance >= min(sampled) - speed * (taus[1] - taus[0]) - 1e-9
        assert 0.0 <= tau <= 1.0
        if not speed:
            assert tau == 0.0


def test_sphere_kernels_give_the_pairwise_rows_with_a_horizon() -> None:
    rng = np.random.default_rng(9)
    braking = _braking()
    for trial in range(12):
        q = rng.uniform(-2.5, 2.5, 6)
        kinematics = ROBOT.forward(q)
        tool = kinematics.capsule_ends[-1]
        spheres = [o for o in _random_obstacles(rng, 6, tool) if o.is_sphere]
        rows = collision_avoidance(kinematics, spheres, KAPPA, DT, activation=0.15,
                                   braking=braking, horizon=HORIZON)
        margins = capsule_margins(0.0, kinematics.segment_radii, 0.02, 0,
                                  len(kinematics.capsule_starts))
        k = 0
        moving = [o for o in spheres if np.any(o.velocity)]
        for sphere, horizon in [(o, 0.0) for o in spheres] + [(o, HORIZON) for o in moving]:
            for i in range(len(margins)):
                pair = segment_avoidance(kinematics.capsule_starts[i], kinematics.capsule_ends[i],
                                         kinematics.capsule_start_jacobians[i],
                                         kinematics.capsule_end_jacobians[i], sphere,
                                         margins[i], KAPPA, DT, 0.15, braking=braking,
                                         horizon=horizon)
                if np.isfinite(pair.lower[0]):
                    np.testing.assert_allclose(rows.A[k], pair.A[0], atol=1e-6)
                    assert rows.lower[k] == pytest.approx(pair.lower[0], abs=1e-4), trial
                else:
                    assert rows.lower[k] == -np.inf
                k += 1
        assert k == rows.size


def test_static_obstacles_give_the_same_rows_whatever_the_horizon() -> None:
    rng = np.random.default_rng(5)
    braking = _braking()
    for _ in range(10):
        kinematics = ROBOT.forward(rng.uniform(-2.5, 2.5, 6))
        obstacles = [Ellipsoid(o.center, o.semi_axes, o.rotation, name=o.name)
                     for o in _random_obstacles(rng, 5, kinematics.capsule_ends[-1])]
        now = collision_avoidance(kinematics, obstacles, KAPPA, DT, braking=braking)
        ahead = collision_avoidance(kinematics, obstacles, KAPPA, DT, braking=braking,
                                    horizon=HORIZON)
        np.testing.assert_array_equal(now.A, ahead.A)
        np.testing.assert_array_equal(now.lower, ahead.lower)


def test_a_point_in_the_path_is_asked_to_step_aside_in_time() -> None:
    # A sphere r = 0.1 at 0.5 m/s along -x, 0.5 m from the point, whose path passes 5 cm from it.
    sphere = Ellipsoid.sphere((0.5, 0.05, 0.0), 0.1, velocity=(-0.5, 0.0, 0.0))
    point = np.zeros(3)
    result, tau = swept_segment_distance(point, point, sphere, 1.0)
    assert tau == pytest.approx(1.0, abs=1e-3)
    assert result.distance == pytest.approx(-0.05, abs=1e-3)
    # The way out is sideways (-y), not ahead of the sphere (-x).
    np.testing.assert_allclose(result.normal, [0.0, -1.0, 0.0], atol=1e-3)
    # A point moved by three joints of its own (J = I): 5 m/s^2 and 2 m/s along each axis.
    braking = Braking(np.zeros(3), np.full(3, 5.0), DT, 0.06, 0.02, np.full(3, 2.0))
    gains = prediction_gain(np.array([-0.05, 0.02, -0.05]), np.array([tau, tau, 0.0]),
                            KAPPA / DT, braking)
    assert gains[0] == pytest.approx(1.0 / (tau - braking.reaction_time))
    assert gains[1] == gains[2] == KAPPA / DT
    # The pairwise row asks for that escape speed along -y.
    rows = segment_avoidance(point, point, np.eye(3), np.eye(3), sphere, 0.0, KAPPA, DT, 0.1,
                             braking=braking, horizon=1.0)
    np.testing.assert_allclose(rows.A[0], [0.0, -1.0, 0.0], atol=1e-3)
    assert rows.lower[0] == pytest.approx(0.05 * gains[0], rel=0.02)


def _pincer(segment: int, speed: float = 0.3, radius: float = 0.1, start: float = 0.6):
    """Two spheres closing on the middle of link ``segment`` at Q0 from opposite sides.

    Their common path runs 3 cm off the link's axis, square to it and level; they pass each
    other at the link about 1.7 s in and are gone at 3.5 s.
    """
    kinematics = ROBOT.forward(np.array(Q0))
    a, b = kinematics.capsule_starts[segment + 1], kinematics.capsule_ends[segment + 1]
    axis = (b - a) / np.linalg.norm(b - a)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    middle = 0.5 * (a + b) + 0.03 * np.cross(side, axis)

    def scene(t: float) -> list[Ellipsoid]:
        if t > 3.5:
            return []
        gap = start - speed * t
        return [Ellipsoid.sphere(middle + gap * side, radius, -speed * side, name='left'),
                Ellipsoid.sphere(middle - gap * side, radius, speed * side, name='right')]
    return scene


@pytest.mark.parametrize('segment', [0, 1, 2])
def test_a_pincer_on_a_link_is_escaped(segment: int) -> None:
    # Upper arm, forearm, wrist 1; the tool is held still meanwhile. 1.5 s after the spheres
    # have gone the tool is back (a certified pinch escape, followed exactly, takes the upper
    # arm farther out than the one the hard rows bent: 2.1 cm short at 4 s, 0.1 mm at 5 s).
    result = run_loop(Controller(DEFAULT_STACK), Q0, still(START), _pincer(segment), 5.0,
                      marker_rate=20.0, latency=0.05, noise=0.003, seed=1)
    assert result.contact_steps == 0
    assert result.min_clearance > 0.0
    assert np.linalg.norm(result.tool[-1] - START) < 0.01


def test_the_prediction_level_is_what_escapes_the_pincer() -> None:
    # Table 4.4 (the thesis's rows of where the obstacles are): the forearm is pinched. The
    # same stack with the default stack's prediction level under its avoidance level: clear.
    with open(preset_path('table_4_4'), encoding='utf-8') as stream:
        thesis = yaml.safe_load(stream)
    predicting = copy.deepcopy(thesis)
    names = [level['name'] for level in thesis['levels']]
    level = names.index('collision_avoidance')
    (avoidance,) = [task for task in thesis['levels'][level]['tasks']
                    if task['type'] == 'collision_avoidance']
    predicting['levels'].insert(level + 1, {'name': 'prediction', 'tasks': [
        dict(avoidance, horizon=HORIZON, present=False)]})
    touched = run_loop(Controller(stack=thesis), Q0, still(START), _pincer(1), 4.0,
                       marker_rate=20.0, latency=0.05, noise=0.003, seed=1)
    assert touched.contact_steps > 0
    escaped = run_loop(Controller(stack=predicting), Q0, still(START), _pincer(1), 4.0,
                       marker_rate=20.0, latency=0.05, noise=0.003, seed=1)
    assert escaped.contact_steps == 0 and escaped.min_clearance > 0.0


def test_a_bad_horizon_is_refused() -> None:
    with pytest.raises(ValueError, match='horizon'):
        Controller(DEFAULT_STACK, task_parameters={'collision_avoidance': {'horizon': -1.0}})


def test_the_swept_rows_alone_are_the_second_block() -> None:
    rng = np.random.default_rng(2)
    braking = _braking()
    kinematics = ROBOT.forward(rng.uniform(-2.5, 2.5, 6))
    obstacles = _random_obstacles(rng, 5, kinematics.capsule_ends[-1])
    both = collision_avoidance(kinematics, obstacles, KAPPA, DT, braking=braking,
                               horizon=HORIZON)
    swept = collision_avoidance(kinematics, obstacles, KAPPA, DT, braking=braking,
                                horizon=HORIZON, present=False)
    moving = sum(bool(np.any(o.velocity)) for o in obstacles)
    assert moving and swept.size == moving * len(kinematics.capsule_starts)
    np.testing.assert_array_equal(both.A[-swept.size:], swept.A)
    np.testing.assert_array_equal(both.lower[-swept.size:], swept.lower)
    with pytest.raises(ValueError, match='present'):
        Controller(DEFAULT_STACK, task_parameters={
            'collision_avoidance': {'horizon': 0.0, 'present': False}})


#: Seed 67's scene 234 (bench/results/moving67.md): the upper arm raised, six obstacles at
#: 0.22-0.49 m/s whose paths cross the base's axis 0.3-0.6 m above the shoulder 4-5 s in,
#: from different sides: (centre, semi-axes or radius, quaternion x y z w or None, velocity).
CROSSING_Q0 = [2.234107, -1.104031, 2.491664, -2.197678, 2.228681, 2.942319]
CROSSING = [
    ((-0.4618, -1.1808, 0.4706), (0.1271, 0.0669, 0.2268), (0.249642, 0.143672, -0.62726,
                                                            -0.723589), (0.1019, 0.2868, 0.0528)),
    ((1.3245, -0.3775, -0.5698), 0.0947, None, (-0.3555, 0.1337, 0.3111)),
    ((-0.5375, 1.7106, 1.7406), 0.1675, None, (0.1282, -0.3886, -0.2608)),
    ((0.4438, 1.2095, 0.2746), (0.2803, 0.2982, 0.1675), (0.622972, -0.259055, -0.737685,
                                                          -0.024851), (-0.2763, -0.4108, 0.0172)),
    ((0.1235, -1.0235, 0.4233), (0.0945, 0.1605, 0.2611), (-0.779726, -0.56019, -0.273442,
                                                           0.058691), (0.0115, 0.2076, 0.0825)),
    ((1.4438, -0.2971, -0.3721), 0.139, None, (-0.2849, 0.0708, 0.2335)),
]


def _crossing(t: float) -> list[Ellipsoid]:
    """Return the obstacles of ``CROSSING`` at ``t`` s, moving on their lines."""
    obstacles = []
    for k, (center, size, quaternion, velocity) in enumerate(CROSSING):
        at = np.asarray(center) + t * np.asarray(velocity)
        if quaternion is None:
            obstacles.append(Ellipsoid.sphere(at, size, velocity, name=f'o{k}'))
        else:
            rotation = quaternion_matrix(np.asarray(quaternion))
            obstacles.append(Ellipsoid(at, np.asarray(size), rotation, velocity, name=f'o{k}'))
    return obstacles


def test_obstacles_crossing_above_the_shoulder_are_seen_in_time() -> None:
    # The upper arm's points near the shoulder move at 0.06-0.25 m/s at most: the way out is to
    # lower or turn the whole link, seconds before the obstacles cross the space above the
    # shoulder. The default stack's prediction level looks that far ahead; with 1 s it sees
    # them when the upper arm can no longer leave (-12.6 cm there, the tool held still).
    with open(preset_path(DEFAULT_STACK), encoding='utf-8') as stream:
        stack = yaml.safe_load(stream)
    tool = ROBOT.forward(np.array(CROSSING_Q0)).capsule_ends[-1]
    clear = run_loop(Controller(stack=stack), CROSSING_Q0, still(tool), _crossing, 4.5,
                     marker_rate=20.0, latency=0.05)
    assert clear.contact_steps == 0 and clear.min_clearance > 0.0
    short = copy.deepcopy(stack)
    (prediction,) = [level for level in short['levels'] if level['name'] == 'prediction']
    prediction['tasks'][0]['horizon'] = 1.0
    touched = run_loop(Controller(stack=short), CROSSING_Q0, still(tool), _crossing, 4.5,
                       marker_rate=20.0, latency=0.05)
    assert touched.contact_steps > 0
