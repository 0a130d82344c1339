"""The static environment: one description for the controller and the sim; every link avoids it.

config/environment.yaml is read by ``hqp_controller.environment`` (the ``environment_avoidance``
task) and by the simulation model; the sim names every robot contact, environment included.
"""

import copy
import itertools
import math
import os
from typing import Set

from hqp_controller import environment as env
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel, UR10Model
from hqp_controller.robot_description import load
from hqp_controller.stack import Stack
from hqp_controller.stack_presets import load_stack, PRESET_DIRECTORY
from hqp_controller.targets import Goal
from hqp_controller.tasks.base import LATENCY, TickState
from hqp_controller.tasks.collision_avoidance import Braking
from hqp_controller.tasks.environment_avoidance import environment_avoidance
from hqp_controller.tasks.environment_avoidance import EnvironmentAvoidanceTask
from hqp_dmp.run import format_summary, run
from hqp_dmp.scenario import Scenario
import mujoco
import numpy as np
import pytest
from ros_graph import RosGraph
from ur10_sim_bridge.model import PEDESTAL_HEIGHT
from ur10_sim_bridge.sim import Contact, UR10Sim
import yaml

HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
# A start low in front of the arm and a goal low behind it, both reachable and clear: without the
# pedestal's rows the forearm sweeps through the column on the way (found by a seeded search of
# random start-goal pairs; about one in six such pairs crosses it).
START = np.array([0.71, -0.18, -0.36])
GOAL = np.array([-0.21, 0.29, -0.45])


@pytest.fixture(scope='module')
def robot() -> UR10Model:
    return UR10Model()


def test_the_default_environment_is_the_pedestal_and_the_floor() -> None:
    environment = env.load()
    pedestal = environment.shape('pedestal')
    assert isinstance(pedestal, env.Cylinder) and pedestal.radius == 0.08
    assert (pedestal.z_min, pedestal.z_max) == (-1.2, 0.0)
    assert environment.floor_height() == -1.2
    assert [s.name for s in environment.shapes] == ['pedestal', 'floor']


@pytest.mark.parametrize('config, message', [
    ({'shapes': [{'name': 'a', 'type': 'sphere'}]}, 'type must be one of'),
    ({'shapes': [{'name': 'a', 'type': 'box', 'lower': [0, 0, 0]}]}, 'exactly the keys'),
    ({'shapes': [{'name': 'a', 'type': 'box', 'lower': [0, 0, 0], 'upper': [1, -1, 1]}]},
     'upper > lower'),
    ({'shapes': [{'name': 'a', 'type': 'cylinder', 'center': [0, 0], 'radius': -1.0,
                  'z_min': 0.0, 'z_max': 1.0}]}, 'radius > 0'),
    ({'shapes': [{'name': 'a', 'type': 'half_space', 'normal': [0, 0, 0], 'offset': 0}]},
     'must not be zero'),
    ({'shapes': [{'type': 'half_space', 'normal': [0, 0, 1], 'offset': 0}]}, 'needs a name'),
    ({'frame': 'world', 'shapes': []}, 'base_link'),
    ({'shapes': [], 'tables': []}, 'unknown environment key'),
    ({'shapes': [{'name': 'a', 'type': 'half_space', 'normal': [0, 0, 1], 'offset': 0}] * 2},
     'unique'),
])
def test_bad_environments_are_refused(config: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        env.from_config(config)


def test_the_sim_builds_the_same_pedestal_and_floor() -> None:
    """One source of truth: the MuJoCo geoms are the shapes of config/environment.yaml."""
    environment = env.load()
    model = UR10Sim(mode='kinematic').model
    pedestal = environment.shape('pedestal')
    geom = model.geom('pedestal')
    assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(geom.size[:2], [pedestal.radius,
                                               0.5 * (pedestal.z_max - pedestal.z_min)])
    np.testing.assert_allclose(geom.pos - [0.0, 0.0, PEDESTAL_HEIGHT],
                               [*pedestal.center, 0.5 * (pedestal.z_min + pedestal.z_max)])
    floor = model.geom('floor')
    assert floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    assert floor.pos[2] - PEDESTAL_HEIGHT == pytest.approx(environment.floor_height())
    assert PEDESTAL_HEIGHT == 1.2


@pytest.mark.parametrize('shape', [
    env.Cylinder('c', (0.1, -0.2), 0.08, -1.2, 0.0),
    env.Box('b', (0.3, -0.5, -0.8), (1.1, 0.5, -0.75)),
    env.HalfSpace('h', (0.0, 0.6, 0.8), -0.5),
], ids=['cylinder', 'box', 'half_space'])
def test_segment_distances_are_the_minimum_along_the_segment(shape: env.Shape) -> None:
    rng = np.random.default_rng(7)
    starts = rng.uniform(-1.5, 1.5, size=(200, 3))
    ends = starts + rng.uniform(-1.0, 1.0, size=(200, 3))
    t, distance, normal = env.segment_distances(shape, starts, ends)
    samples = np.linspace(0.0, 1.0, 2001)
    for i in range(len(starts)):
        dense = [env.signed_distance(shape, starts[i] + s * (ends[i] - starts[i]))[0]
                 for s in samples]
        assert distance[i] <= min(dense) + 1e-9
        assert distance[i] >= min(dense) - 1e-3
        point = starts[i] + t[i] * (ends[i] - starts[i])
        assert env.signed_distance(shape, point)[0] == pytest.approx(distance[i], abs=1e-12)
        assert np.linalg.norm(normal[i]) == pytest.approx(1.0)


@pytest.mark.parametrize('shape', [
    env.Cylinder('c', (0.0, 0.0), 0.08, -1.2, 0.0),
    env.Box('b', (-0.2, -0.3, -0.4), (0.2, 0.3, 0.4)),
], ids=['cylinder', 'box'])
def test_the_normal_is_the_gradient_of_the_signed_distance(shape: env.Shape) -> None:
    rng = np.random.default_rng(11)
    step = 1e-6
    for point in rng.uniform(-1.0, 1.0, size=(300, 3)):
        distance, normal = env.signed_distance(shape, point)
        gradient = [(env.signed_distance(shape, point + step * e)[0]
                     - env.signed_distance(shape, point - step * e)[0]) / (2 * step)
                    for e in np.eye(3)]
        np.testing.assert_allclose(gradient, normal, atol=1e-5)


def test_rows_bound_the_rate_of_the_capsule_distance(robot: UR10Model) -> None:
    """n^T J qd is d' of the capsule axis, and the bound is kappa / dt (d_0 - d) (Eq. 3.11)."""
    environment = env.load()
    q = robot.inverse_position([0.2, 0.15, -0.5], HOME)
    kinematics = robot.forward(q)
    rows, sources = environment_avoidance(kinematics, environment, 0.2, 0.01,
                                          activation=10.0)
    capsules = len(robot.segments) + 1
    # Per shape: tool0 and the segments, then each segment's start and end as points.
    per_shape = capsules + 2 * len(robot.segments)
    assert rows.size == 2 * per_shape
    assert sources == ['environment/pedestal'] * per_shape + ['environment/floor'] * per_shape
    rng = np.random.default_rng(3)
    qd = rng.normal(size=6) * 0.1
    dt = 1e-6
    later = robot.forward(q + qd * dt)

    def segments(kin):
        links = slice(1, None)
        return (np.concatenate((kin.capsule_starts, kin.capsule_starts[links],
                                kin.capsule_ends[links])),
                np.concatenate((kin.capsule_ends, kin.capsule_starts[links],
                                kin.capsule_ends[links])))

    radii = np.concatenate(([0.0], robot.segment_radii))
    margins = np.concatenate((radii, radii[1:], radii[1:])) + 0.02
    for index, shape in enumerate(environment.shapes):
        _, now, _ = env.segment_distances(shape, *segments(kinematics))
        _, then, _ = env.segment_distances(shape, *segments(later))
        block = slice(index * per_shape, (index + 1) * per_shape)
        np.testing.assert_allclose(rows.A[block] @ qd, (then - now) / dt, atol=1e-4)
        np.testing.assert_allclose(rows.lower[block], 20.0 * (margins - now))
    far, _ = environment_avoidance(robot.forward(HOME), environment, 0.2, 0.01,
                                   exclude={'pedestal': ['upper_arm']})
    assert np.all(far.lower == -np.inf)


def test_braking_bounds_a_fast_approach_and_turns_rows_on_early(robot: UR10Model) -> None:
    """Pedestal rows carry the braking bound: kappa / dt alone would let tool0 close at 3 m/s."""
    environment = env.load()
    kinematics = robot.forward(robot.inverse_position([0.2, 0.15, -0.5], HOME))
    plain, _ = environment_avoidance(kinematics, environment, 0.2, 0.01, activation=10.0)
    row = plain.A[0]
    # The last command closes tool0 on the pedestal at 2 m/s.
    closing = -2.0 * row / float(row @ row)
    braking = Braking(closing, robot.qdd_max, 0.01, LATENCY, 0.02)
    braked, _ = environment_avoidance(kinematics, environment, 0.2, 0.01, activation=10.0,
                                      braking=braking)
    clearance = 0.02 - plain.lower[0] / 20.0
    assert 0.05 < clearance < 0.3
    assert braked.lower[0] > plain.lower[0] + 0.5
    # With no activation distance of its own the row is still on: the stopping distance is.
    early, _ = environment_avoidance(kinematics, environment, 0.2, 0.01, activation=0.0,
                                     braking=braking)
    late, _ = environment_avoidance(kinematics, environment, 0.2, 0.01, activation=0.0)
    assert math.isfinite(early.lower[0]) and late.lower[0] == -np.inf


@pytest.mark.parametrize('robot', ['ur10', 'ur5', 'ur3', 'panda'])
def test_exclude_robot_skips_exactly_the_descriptions_pairs(robot: str) -> None:
    """``exclude: robot`` (every preset) drops the rows of the arm's own excluded pairs only.

    The UR10's upper arm has no pedestal row (its mesh never comes near the pedestal), nor have
    the UR5's and UR3's shoulder housings (their distance from it is fixed: see below); their
    other upper arm capsules and every Panda link keep their rows.
    """
    model = RobotModel(load(robot))
    q = np.array(model.description.rest)
    state = TickState(model, model.forward(q), np.zeros(model.dof), None, [], 0.0, 0.01, 0.2)
    rows = {}
    for exclude in ('robot', None):
        task = EnvironmentAvoidanceTask(activation=10.0, braking=False, exclude=exclude)
        rows[exclude] = task.rows(state)
    off = {key: np.isinf(value.lower) for key, value in rows.items()}
    assert not off[None].any()
    expected = model.description.environment_excluded
    assert expected == {'ur10': (('pedestal', 'upper_arm'),), 'panda': ()}.get(
        robot, (('pedestal', 'upper_arm_housing'),))
    # Each excluded (shape, capsule) pair loses its closest-point row and its two end rows.
    assert np.count_nonzero(off['robot']) == 3 * len(expected)
    np.testing.assert_array_equal(rows['robot'].A, rows[None].A)


@pytest.mark.parametrize('robot', ['ur10', 'ur5', 'ur3', 'panda'])
def test_no_environment_row_is_violated_at_the_start_or_rest(robot: str) -> None:
    """Every capsule with a row starts clear of its margin (girth + safety distance).

    A row violated where the arm starts would demand a motion away at once; for a capsule whose
    clearance no joint changes (a shoulder housing on its axis, see below) it could never be met.
    """
    model = RobotModel(load(robot))
    task = EnvironmentAvoidanceTask(activation=10.0, braking=False, exclude='robot')
    for q in (model.description.initial, model.description.rest):
        state = TickState(model, model.forward(np.array(q)), np.zeros(model.dof), None, [], 0.0,
                          0.01, 0.2)
        lower = task.rows(state).lower
        # kappa / dt (d_0 - d) < 0: each capsule is farther than d_0 from each shape.
        assert np.all(lower[np.isfinite(lower)] < 0.0)


@pytest.mark.parametrize('robot', ['ur5', 'ur3'])
def test_the_shoulder_housing_keeps_one_clearance_from_the_pedestal(robot: str) -> None:
    """The UR5's and UR3's shoulder housing capsules lie on the shoulder-lift axis.

    The pan turns about the pedestal's axis and the lift about the housing's own: its distance
    from the pedestal is the same in every posture, and beyond its margin (the one capsule that
    covered the whole upper arm was inside it in every posture).
    """
    model = RobotModel(load(robot))
    pedestal = env.load().shape('pedestal')
    index = model.segment_names.index('upper_arm_housing') + 1
    rng = np.random.default_rng(11)
    distances = []
    for q in rng.uniform(model.q_min, model.q_max, size=(200, model.dof)):
        kinematics = model.forward(q)
        piece = slice(index, index + 1)
        _, distance, _ = env.segment_distances(pedestal, kinematics.capsule_starts[piece],
                                               kinematics.capsule_ends[piece])
        distances.append(float(distance[0]))
    margin = model.segment_radii[index - 1] + 0.02
    assert max(distances) - min(distances) < 1e-6
    assert min(distances) > margin


def test_the_upper_arm_never_reaches_the_pedestal() -> None:
    """Why the UR10's upper arm has no pedestal row (its capsule would dip into it)."""
    sim = UR10Sim(mode='kinematic')
    model, data = sim.model, sim.data
    pedestal = model.geom('pedestal').id
    geoms = [g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name ==
             'upper_arm_link']
    rng = np.random.default_rng(5)
    closest = math.inf
    for q in rng.uniform(sim.q_min, sim.q_max, size=(500, 6)):
        sim.reset(q)
        closest = min(closest, *(mujoco.mj_geomDistance(model, data, g, pedestal, 1.0, None)
                                 for g in geoms))
    assert closest > 0.005


def test_the_task_is_in_the_collision_level_of_the_protective_presets() -> None:
    for preset in ('table_4_4', 'table_4_4_smooth', 'link_avoidance', 'collision_avoidance'):
        levels = {level.name: [task.type_name for task in level.tasks]
                  for level in load_stack(preset).levels}
        assert 'environment_avoidance' in levels['collision_avoidance'], preset
        # The arm's own exclusions, never a list written for the UR10 that other arms would get.
        excludes = [task.params['exclude'] for level in load_stack(preset).levels
                    for task in level.tasks if task.type_name == 'environment_avoidance']
        assert excludes == ['robot'], preset
    with pytest.raises(ValueError, match='no environment shape'):
        Stack.from_config({'levels': [{'tasks': [
            {'type': 'environment_avoidance', 'exclude': {'table': ['tool0']}}]}]})
    with pytest.raises(ValueError, match='unknown parameter'):
        Stack.from_config({'levels': [{'tasks': [{'type': 'environment_avoidance',
                                                  'margin': 0.1}]}]})


def _without_environment(preset: str) -> dict:
    with open(os.path.join(PRESET_DIRECTORY, f'{preset}.yaml')) as stream:
        config = yaml.safe_load(stream)
    stripped = copy.deepcopy(config)
    for level in stripped['levels']:
        level['tasks'] = [t for t in level['tasks'] if t['type'] != 'environment_avoidance']
    return stripped


def _closed_loop(stack: object, seconds: float = 8.0):
    """Run Controller + servo UR10Sim in process from START to GOAL.

    Returns:
        The contacts seen, the ticks with any, the final error (m), max |qd| / limit.
    """
    robot = UR10Model()
    q0 = robot.inverse_position(START, HOME)
    controller = Controller({'stack': stack})
    sim = UR10Sim(mode='servo', q0=q0)
    contacts: Set[Contact] = set()
    contact_ticks = 0
    speed = 0.0
    for _ in range(int(seconds * 100)):
        t, q, qd = sim.state()
        output = controller.step(q, Goal(GOAL), [], t, goal=GOAL)
        sim.set_command(output.command)
        sim.step(0.01)
        pairs = sim.contact_pairs()
        contacts.update(pairs)
        contact_ticks += bool(pairs)
        speed = max(speed, float(np.max(np.abs(sim.state()[2]) / robot.qd_max)))
    error = float(np.linalg.norm(sim.tool0_pose()[0] - GOAL))
    return contacts, contact_ticks, error, speed


def test_without_the_task_the_forearm_runs_into_the_pedestal() -> None:
    contacts, ticks, _, _ = _closed_loop(_without_environment('table_4_4'))
    assert Contact('forearm_link', 'pedestal', 'environment') in contacts
    assert ticks > 50


def test_with_the_default_stack_no_link_touches_anything_and_the_goal_is_reached() -> None:
    contacts, ticks, error, speed = _closed_loop('table_4_4')
    assert contacts == set() and ticks == 0
    assert error < 0.01
    assert speed <= 1.0 + 1e-6


def test_contact_pairs_name_obstacles_environment_and_self() -> None:
    sim = UR10Sim(mode='servo', q0=HOME)
    assert sim.contact_pairs() == []
    tool, _ = sim.tool0_pose()
    sim.set_obstacles([Ellipsoid.sphere(tool, 0.05, name='scenario/7'),
                       Ellipsoid.sphere([2.0, 2.0, 2.0], 0.1)])
    assert {c.other for c in sim.contact_pairs()} == {'scenario/7'}
    assert all(c.kind == 'obstacle' and c.robot.startswith('wrist') for c in sim.contact_pairs())
    sim.set_obstacles([])
    # Hanging straight down along the column: the forearm is in the pedestal.
    sim.reset([0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0])
    assert Contact('forearm_link', 'pedestal', 'environment') in sim.contact_pairs()
    # Wrist 1 turned to fold wrist 2 back onto the forearm: a self contact, named by both.
    sim.reset([0.0, -math.pi / 2, math.pi / 2, math.pi / 2, 0.0, 0.0])
    assert sim.contact_pairs() == [Contact('forearm_link', 'wrist_2_link', 'self')]
    sim.reset(HOME)
    assert sim.contact_pairs() == []


def test_contacts_during_a_step_are_seen_even_if_gone_at_its_end() -> None:
    """Checked every physics step: an obstacle swept through within one step is reported."""
    sim = UR10Sim(mode='servo', q0=HOME)
    tool, _ = sim.tool0_pose()

    def panned(angle: float) -> np.ndarray:
        c, s = math.cos(angle), math.sin(angle)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ tool

    # tool0 ~0.17 m off the grain before the step and past it after: the pan sweeps the wrist
    # through it within the step.
    sim.set_obstacles([Ellipsoid.sphere(panned(0.25), 0.01, name='grain')])
    assert sim.contact_pairs() == [] and sim.contacts() == 0
    sim.set_command([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    sim.step(1.0)
    assert sim.contacts() == 0 and sim.clearance() > 0.05
    assert {c.other for c in sim.contact_pairs()} == {'grain'}
    sim.step(0.01)
    assert sim.contact_pairs() == []


def test_the_bridge_publishes_the_count_and_the_names() -> None:
    graph = RosGraph()
    try:
        # Hanging down along the column: in contact from the first state on.
        bridge = graph.sim(initial_q=[0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0])
        listener = graph.user(sim_time=False, name='contact_listener')
        assert graph.spin_until(lambda: listener.contact_pairs and listener.contacts and
                                listener.contacts[-1] > 0, 30.0)
        pairs = listener.contact_pairs[-1]
        assert {'robot': 'forearm_link', 'other': 'pedestal', 'kind': 'environment'} in pairs
        assert listener.contacts[-1] == len(pairs)
        assert bridge.sim.contact_pairs()
    finally:
        graph.close()


def test_every_pair_of_non_adjacent_links_is_checked_but_the_shoulder_one() -> None:
    from hqp_controller.arm_spec import robot_bodies
    from hqp_controller.robot_description import load
    from ur10_sim_bridge.model import build_detector_model
    bodies = robot_bodies(load())
    excluded = load().self_contact_excluded
    assert excluded == (('base_link', 'upper_arm_link'),)
    model = build_detector_model()
    assert model.nexclude == len(excluded)
    checked = {(bodies[i], bodies[j])
               for i, j in itertools.combinations(range(len(bodies)), 2) if j - i >= 2}
    assert set(excluded) < checked


def test_the_run_summary_counts_contacts_by_pair_and_kind() -> None:
    """``hqp-dmp run``: a start with the forearm in the pedestal and wrist 2 on the forearm."""
    scenario = Scenario.from_dict({
        'name': 'in_contact', 'duration': 0.3, 'stack': 'table_4_3', 'mode': 'tracking',
        'initial_q': [0.0, math.pi / 2, 0.0, math.pi / 2, 0.0, 0.0], 'sim': {'mode': 'kinematic'},
        'goals': []})
    summary = run(scenario, record=False)
    assert summary['contacts_by_pair']['forearm_link|pedestal'] >= 25
    assert summary['environment_contact_steps'] >= 25
    assert summary['contacts_by_pair']['forearm_link|wrist_2_link'] >= 25
    assert summary['self_contact_steps'] >= 25
    assert summary['contact_steps'] == summary['environment_contact_steps']
    assert summary['max_contacts'] == len(summary['contacts_by_pair']) == 2
    assert 'forearm_link|pedestal' in format_summary(summary)
