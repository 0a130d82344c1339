"""Scenario files: loading, validation with the place of the error, obstacle motion, parameters."""

import glob
import os

from conftest import ROOT
from hqp_dmp.scenario import config_parameters, node_parameters, resolve, Scenario
from hqp_dmp.scenario import ScenarioError
from hqp_dmp_ros.package_files import package_path
import numpy as np
import pytest
import yaml

MINIMAL = {'duration': 2.0}


def _with(**changes: object) -> dict:
    data = dict(MINIMAL)
    data.update(changes)
    return data


def test_every_shipped_scenario_loads() -> None:
    paths = sorted(glob.glob(os.path.join(ROOT, 'config', 'scenarios', '*.yaml')))
    assert paths
    for path in paths:
        scenario = Scenario.load(path)
        assert scenario.duration > 0.0
        assert scenario.name


def test_avoid_vortex_is_the_thesis_case() -> None:
    scenario = Scenario.load(resolve('avoid_vortex'))
    # Table 4.4's levels, with the stream steering towards the movement's goal (§6.3.3).
    assert scenario.parameters['controller']['stack'] == 'table_4_4_smooth'
    with open(os.path.join(ROOT, 'config', 'stacks', 'table_4_4_smooth.yaml')) as stream:
        levels = [level['name'] for level in yaml.safe_load(stream)['levels']]
    # Table 4.4's levels, with the default stack's self-avoidance level above the obstacles',
    # its prediction level (moving obstacles where they will be) after the avoidance and its
    # posture level against joint wind-up.
    assert levels == ['safety_bounds', 'self_avoidance', 'collision_avoidance', 'prediction',
                      'obstacle_avoidance', 'tracking', 'posture']
    assert scenario.parameters['dmp_generator']['formulation'] == 'modified'
    assert 'base_link' in scenario.frame
    (sphere,) = scenario.obstacles_at(1.0)
    np.testing.assert_allclose(sphere.center, [0.0, 1.0, -0.1])
    np.testing.assert_allclose(sphere.semi_axes, [0.3, 0.3, 0.3])
    # The goal is the end of the Table 6.1 arc (p = 0.5: half a turn, c_z * pi above the start).
    start = np.array([0.53, 0.57, -0.47])
    end = start + np.array([0.6 * np.cos(np.pi) - 0.6, 0.5 * np.sin(np.pi), 0.3 * np.pi])
    np.testing.assert_allclose(scenario.goals[-1].position, end, atol=1e-6)


def test_initial_q_puts_tool0_at_the_arc_start() -> None:
    from hqp_controller.robot import UR10Model
    scenario = Scenario.load(resolve('avoid_vortex'))
    q = np.array(scenario.parameters['sim_bridge']['initial_q'])
    np.testing.assert_allclose(UR10Model().tool_position(q), [0.53, 0.57, -0.47], atol=2e-3)


def test_top_level_keys_map_to_node_parameters() -> None:
    scenario = Scenario.from_dict(_with(
        initial_q=[0.0, -1.0, 1.0, 0.0, 0.0, 0.0], stack='collision_avoidance', mode='attractor',
        dmp={'tau': 5.0}, sim={'mode': 'kinematic'},
        parameters={'controller': {'state_timeout': 0.2}}))
    assert scenario.parameters['sim_bridge'] == {'mode': 'kinematic',
                                                 'initial_q': [0.0, -1.0, 1.0, 0.0, 0.0, 0.0]}
    assert scenario.parameters['controller'] == {'state_timeout': 0.2,
                                                 'stack': 'collision_avoidance',
                                                 'mode': 'attractor'}
    assert scenario.parameters['dmp_generator'] == {'tau': 5.0}
    merged = node_parameters(scenario, 'controller')
    assert merged['state_timeout'] == 0.2 and merged['rate'] == 100.0
    assert merged.keys() >= config_parameters('controller').keys()


def test_goals_are_sorted_by_time() -> None:
    scenario = Scenario.from_dict(_with(goals=[{'t': 1.0, 'position': [1, 2, 3]},
                                               {'t': 0.5, 'position': [0, 0, 1]}]))
    assert [g.t for g in scenario.goals] == [0.5, 1.0]


def test_obstacle_appears_moves_and_vanishes() -> None:
    scenario = Scenario.from_dict(_with(obstacles=[
        {'center': [0, 1, 0], 'radius': 0.2, 'appear': 0.5, 'vanish': 1.5,
         'velocity': [0.3, 0, 0]},
        {'center': [0, 0, 1], 'semi_axes': [0.1, 0.2, 0.3], 'appear': 0.0,
         'moves': [{'t': 1.0, 'center': [1, 0, 1]}, {'t': 2.0, 'center': [1, 1, 1]}]},
    ]))
    assert [o.name for o in scenario.obstacles_at(0.2)] == ['scenario/1']
    moving = scenario.obstacles[0]
    assert not moving.present(0.4) and moving.present(0.5) and not moving.present(1.5)
    at = moving.at(1.0)
    np.testing.assert_allclose(at.center, [0.15, 1.0, 0.0])
    np.testing.assert_allclose(at.velocity, [0.3, 0.0, 0.0])
    keyed = scenario.obstacles[1]
    np.testing.assert_allclose(keyed.at(0.5).center, [0.5, 0.0, 1.0])
    np.testing.assert_allclose(keyed.at(0.5).velocity, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(keyed.at(1.5).center, [1.0, 0.5, 1.0])
    np.testing.assert_allclose(keyed.at(1.5).velocity, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(keyed.at(5.0).center, [1.0, 1.0, 1.0])
    assert not keyed.at(5.0).velocity.any()
    assert keyed.moving and moving.moving


def test_obstacle_orientation_is_a_quaternion_xyzw() -> None:
    half = np.sqrt(0.5)
    scenario = Scenario.from_dict(_with(obstacles=[
        {'center': [0, 0, 0], 'semi_axes': [0.3, 0.1, 0.1], 'orientation': [0, 0, half, half]}]))
    rotation = scenario.obstacles[0].rotation
    np.testing.assert_allclose(rotation @ [1, 0, 0], [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize('data, where', [
    ({}, 'duration'),
    (_with(duration=-1.0), 'duration'),
    (_with(durations=3.0), 'unknown keys'),
    (_with(initial_q=[0.0] * 5), 'initial_q'),
    (_with(initial_q=[0.0] * 5 + [float('nan')]), 'initial_q'),
    (_with(mode='teleport'), 'mode'),
    (_with(stack=3), 'stack'),
    (_with(parameters={'planner': {}}), 'parameters'),
    (_with(goals=[{'t': 1.0}]), 'goals[0]'),
    (_with(goals=[{'t': 1.0, 'position': [0, 0]}]), 'goals[0].position'),
    (_with(obstacles=[{'radius': 0.2}]), 'obstacles[0].center'),
    (_with(obstacles=[{'center': [0, 0, 0]}]), 'radius and semi_axes'),
    (_with(obstacles=[{'center': [0, 0, 0], 'radius': -0.2}]), 'sizes must be > 0'),
    (_with(obstacles=[{'center': [0, 0, 0], 'radius': 0.2, 'appear': 2.0, 'vanish': 1.0}]),
     'obstacles[0].vanish'),
    (_with(obstacles=[{'center': [0, 0, 0], 'radius': 0.2, 'colour': 'red'}]), 'colour'),
    (_with(obstacles=[{'center': [0, 0, 0], 'radius': 0.2, 'velocity': [1, 0, 0],
                       'moves': [{'t': 1.0, 'center': [1, 0, 0]}]}]), 'not both'),
    (_with(obstacles=[{'center': [0, 0, 0], 'radius': 0.2,
                       'moves': [{'t': 0.0, 'center': [1, 0, 0]}]}]), 'moves[0].t'),
])
def test_bad_scenarios_name_the_problem(data: dict, where: str) -> None:
    with pytest.raises(ScenarioError, match=where.replace('[', r'\[').replace(']', r'\]')):
        Scenario.from_dict(data)


def test_load_names_the_file(tmp_path: object) -> None:
    path = os.path.join(str(tmp_path), 'broken.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('duration: 1.0\ngoals: [{t: 1.0, position: [1, 2]}]\n')
    with pytest.raises(ScenarioError, match='broken.yaml: goals'):
        Scenario.load(path)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('duration: [1.0\n')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        Scenario.load(path)


def test_name_defaults_to_the_file_name(tmp_path: object) -> None:
    path = os.path.join(str(tmp_path), 'my_case.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('duration: 1.0\n')
    assert Scenario.load(path).name == 'my_case'


@pytest.mark.parametrize('node', ['controller', 'dmp_generator', 'sim_bridge'])
def test_config_parameters_read_what_pyyaml_reads(node: str) -> None:
    # config_parameters parses with libyaml (hqp_controller.yaml_files): the same values and
    # types as PyYAML's own parser of the package's parameter files.
    path = package_path('config', node + '.yaml')
    with open(path, encoding='utf-8') as stream:
        expected = yaml.safe_load(stream)[node]['ros__parameters']
    read = config_parameters(node)
    assert read == expected
    assert [type(v) for v in read.values()] == [type(v) for v in expected.values()]
