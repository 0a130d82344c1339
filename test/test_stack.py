"""Stacks built from configuration: presets, validation, levels per tick, fields as equalities."""

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import UR10Model
from hqp_controller.stack import Stack
from hqp_controller.stack_presets import load_stack, presets
from hqp_controller.stream import AdaptiveStream, StreamConfig
from hqp_controller.targets import Goal, Target
from hqp_controller.tasks.base import TickState
import numpy as np
import pytest

Q = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])


@pytest.fixture(scope='module')
def robot() -> UR10Model:
    return UR10Model()


def tick(robot: UR10Model, target=None, obstacles=(), q: np.ndarray = Q) -> TickState:
    return TickState(robot, robot.forward(q), np.zeros(6), target, list(obstacles), 0.0, 0.01,
                     0.2)


def test_presets_exist_and_load():
    assert {'table_4_3', 'table_4_4', 'collision_avoidance', 'goal_attractor'} <= set(presets())
    names = [level.name for level in load_stack('table_4_4').levels]
    assert names == ['safety_bounds', 'collision_avoidance', 'obstacle_avoidance', 'tracking']
    for preset in presets():
        assert load_stack(preset).levels[0].name == 'safety_bounds'


def test_table_4_4_levels_have_the_table_dimensions(robot):
    """Table 4.4: n_dof bounds, n_links n_obstacles avoidance rows, 3 stream rows, 3 tracking.

    The avoidance level also has n_links rows per environment shape (the pedestal, the floor),
    and one per end of each link segment.
    """
    stack = load_stack('table_4_4')
    tool = robot.tool_position(Q)
    obstacles = [Ellipsoid.sphere(tool + [0.5, 0.0, 0.0], 0.1),
                 Ellipsoid.sphere(tool + [0.5, 0.2, 0.0], 0.1)]
    state = tick(robot, Target(tool), obstacles)
    levels = [out.level for out in stack.build(state, skip_unconstrained=False)]
    segments = len(robot.segments) + 1  # the link segments and tool0
    shapes = 2
    per_shape = segments + 2 * len(robot.segments)
    assert [level.m for level in levels] == [6, segments * len(obstacles) + shapes * per_shape,
                                             3, 3]
    sources = stack.build(state, skip_unconstrained=False)[1].sources
    assert sources == (['unnamed'] * segments * len(obstacles)
                       + ['environment/pedestal'] * per_shape + ['environment/floor'] * per_shape)
    skipped = [out.name for out in stack.build(state) if out.level is None]
    assert skipped == ['collision_avoidance', 'obstacle_avoidance']
    bounds = levels[0]
    assert np.all(bounds.lower <= bounds.upper)
    # Far obstacles and an inactive stream constrain nothing.
    assert np.all(levels[1].lower == -np.inf)
    assert np.all(levels[2].lower == -np.inf) and np.all(levels[2].upper == np.inf)
    np.testing.assert_array_equal(levels[3].lower, levels[3].upper)


def test_stream_becomes_an_equality_near_an_obstacle(robot):
    stack = load_stack('table_4_4')
    tool = robot.tool_position(Q)
    goal = Goal(tool + [0.6, 0.0, 0.0])
    obstacle = Ellipsoid.sphere(tool + [0.2, 0.01, 0.0], 0.15, name='ball')
    outputs = stack.build(tick(robot, goal, [obstacle]))
    stream = outputs[2]
    assert stream.active_fields == ['stream']
    np.testing.assert_array_equal(stream.level.lower, stream.level.upper)
    # The stream's velocity is tangent to the circle about the obstacle (Eq. 4.24).
    desired = stream.level.lower
    radial = tool - obstacle.center
    assert abs(desired @ radial) < 1e-9 * np.linalg.norm(radial) + 1e-12
    assert np.linalg.norm(desired) > 0.0


def test_stream_task_matches_the_adaptive_stream_along_a_path(robot):
    """Skipping the stream far from the obstacles changes nothing (same activity, same f)."""
    parameters = {'gain': 0.05, 'danger_distance': 0.1}
    stack = Stack.from_config({'levels': [{'name': 'stream', 'tasks': [
        dict(type='field', kind='stream', **parameters)]}]})
    reference = AdaptiveStream(StreamConfig(**parameters))
    path = np.linspace(Q, Q + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0]), 120)
    middle = robot.tool_position(path[60])
    obstacle = Ellipsoid.sphere(middle + [0.0, 0.0, -0.12], 0.08)
    goal = Goal(robot.tool_position(path[-1]))
    activity = []
    for q in path:
        output = stack.build(tick(robot, goal, [obstacle], q), skip_unconstrained=False)[0]
        expected = reference.update(robot.tool_position(q), goal.position, [obstacle])
        active = output.active_fields == ['stream']
        assert active == expected.active
        if active:
            np.testing.assert_allclose(output.level.lower, expected.velocity, atol=1e-12)
        activity.append(active)
    assert any(activity) and not all(activity)


def test_tracking_and_attractor_rows_follow_the_reference_type(robot):
    stack = load_stack('table_4_4')
    tool = robot.tool_position(Q)
    target = Target(tool + [0.1, 0.0, 0.0], velocity=[0.0, 0.2, 0.0])
    tracking = stack.build(tick(robot, target))[3].level
    np.testing.assert_allclose(tracking.lower, [0.5 * 10.0 * 0.1, 0.2, 0.0], atol=1e-12)
    attractor = stack.build(tick(robot, Goal(tool + [0.1, 0.0, 0.0])))[3].level
    np.testing.assert_allclose(attractor.lower, [0.1, 0.0, 0.0], atol=1e-12)
    assert stack.build(tick(robot, None))[3].level is None


def test_field_kinds_of_table_4_3(robot):
    tool = robot.tool_position(Q)
    obstacle = Ellipsoid.sphere(tool + [0.12, 0.0, 0.0], 0.1)
    goal = Goal(tool + [0.5, 0.0, 0.0])
    kinds = {
        'repulsive': {'gain': 0.01, 'influence': 0.1},
        'vortex': {'speed': 0.2, 'influence': 0.15},
        'dynamic': {'gain': 0.05},
        'log_barrier': {'gain': 0.1, 'd_max': 0.5},
    }
    for kind, params in kinds.items():
        config = {'levels': [{'name': 'field', 'tasks': [{'type': 'field', 'kind': kind,
                                                          **params}]}]}
        state = tick(robot, goal, [obstacle])
        level = Stack.from_config(config).build(state, skip_unconstrained=False)[0].level
        assert level.m == 3
        assert np.all(np.isfinite(level.A))


def test_vortex_blends_the_attraction_of_eq_4_11(robot):
    tool = robot.tool_position(Q)
    goal = Goal(tool + [0.5, 0.0, 0.0])
    obstacle = Ellipsoid.sphere(tool + [0.2, 0.05, 0.0], 0.1)
    plain = {'type': 'field', 'kind': 'vortex', 'speed': 0.2, 'influence': 0.3, 'safety': 0.0}
    blended = dict(plain, attraction_gain=1.0, attraction_radius=0.3)
    values = []
    for spec in (plain, blended):
        stack = Stack.from_config({'levels': [{'name': 'field', 'tasks': [spec]}]})
        values.append(stack.build(tick(robot, goal, [obstacle]))[0].level.lower)
    # Between safety and influence, sigma in (0, 1): the blend adds sigma f_a, along the goal.
    difference = values[1] - values[0]
    assert difference[0] > 0.0
    np.testing.assert_allclose(difference[1:], 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        Stack.from_config({'levels': [{'name': 'f', 'tasks': [
            {'type': 'field', 'kind': 'repulsive', 'gain': 0.01, 'influence': 0.1,
             'attraction_gain': 1.0}]}]})


def test_overrides_replace_preset_parameters(robot):
    stack = load_stack('collision_avoidance', {'reference': {'tracking_gain': 2.0}})
    tool = robot.tool_position(Q)
    level = stack.build(tick(robot, Target(tool + [1.0, 0.0, 0.0])))[2].level
    np.testing.assert_allclose(level.lower, [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize('config', [
    {},
    {'levels': []},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'no_such_task'}]}]},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'safety_bounds', 'kapa': 0.1}]}]},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'field', 'kind': 'whirlpool'}]}]},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'field', 'kind': 'vortex', 'sped': 1.0}]}]},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'reference', 'mode': 'sideways'}]}]},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'workspace'}]}]},
    {'levels': [{'name': 'a', 'tasks': [{'type': 'posture'}]},
                {'name': 'a', 'tasks': [{'type': 'posture'}]}]},
])
def test_bad_configuration_raises(config):
    with pytest.raises(ValueError):
        Stack.from_config(config)


def test_overrides_by_kind_and_unknown_override_keys():
    stack = load_stack('table_4_4', {'stream': {'danger_distance': 0.3},
                                     'vortex': {'speed': 1.0}})
    assert stack.levels[2].tasks[0].kind == 'stream'
    with pytest.raises(ValueError, match='strem'):
        load_stack('table_4_4', {'strem': {'danger_distance': 0.3}})
    with pytest.raises(ValueError):
        load_stack('table_4_4', {'stream': {'danger_distanse': 0.3}})


def test_unknown_preset_raises():
    with pytest.raises(ValueError, match='presets'):
        load_stack('table_9_9')
