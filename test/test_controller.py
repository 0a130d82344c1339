"""The controller in closed loop on kinematic integration q += qd dt of the UR10 (no MuJoCo).

Every run checks the command invariants at every tick: finite, within the velocity bounds
(Eq. 3.6) and within the acceleration bound (Eq. 3.7) of the previous command.
"""

import copy

from hqp_controller.controller import Controller, ControllerConfig
from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.segment_distance import segment_distance
from hqp_controller.stack_presets import PRESET_DIRECTORY
from hqp_controller.targets import Goal, Target
import numpy as np
import pytest
import yaml

DT = 0.01
SEED = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])  # elbow up, tool pointing down
TOLERANCE = 1e-9


def preset(name: str) -> dict:
    with open(f'{PRESET_DIRECTORY}/{name}.yaml') as stream:
        return yaml.safe_load(stream)


def check_command(controller: Controller, command: np.ndarray, previous: np.ndarray) -> None:
    robot = controller.robot
    assert command.shape == (6,) and np.all(np.isfinite(command))
    assert np.all(np.abs(command) <= robot.qd_max + TOLERANCE)
    assert np.all(np.abs(command - previous) <= robot.qdd_max * controller.dt + TOLERANCE)


def run(controller: Controller, q: np.ndarray, reference, obstacles, seconds: float,
        reference_at=None) -> dict:
    """Integrate the closed loop; return the tool positions, commands, q and diagnostics."""
    q = np.array(q, dtype=float)
    previous = controller.previous_command
    history = {'tool': [], 'command': [], 'q': [], 'diagnostics': [], 'clearance': []}
    for k in range(int(round(seconds / controller.dt))):
        t = k * controller.dt
        current = reference_at(t) if reference_at is not None else reference
        output = controller.step(q, current, obstacles, t)
        check_command(controller, output.command, previous)
        previous = output.command
        history['tool'].append(output.end_effector.position)
        history['command'].append(output.command)
        history['q'].append(q.copy())
        history['diagnostics'].append(output.diagnostics)
        history['clearance'].append(clearance(controller, q, obstacles))
        q = q + output.command * controller.dt
    history['final_q'] = q
    history['final_tool'] = controller.robot.tool_position(q)
    return {key: np.array(value) if key not in ('diagnostics',) else value
            for key, value in history.items()}


def clearance(controller: Controller, q: np.ndarray, obstacles) -> float:
    """Smallest surface distance of tool0 and of the link capsules to the obstacles, m."""
    if not obstacles:
        return np.inf
    kin = controller.robot.forward(q)
    gaps = [ellipsoid_distance(kin.tool_position, o).distance for o in obstacles]
    for i, radius in enumerate(kin.segment_radii):
        gaps += [segment_distance(kin.segment_starts[i], kin.segment_ends[i], o).distance - radius
                 for o in obstacles]
    return float(min(gaps))


def start_at(controller: Controller, point) -> np.ndarray:
    return controller.robot.inverse_position(point, SEED)


def test_tracks_a_still_target():
    controller = Controller('collision_avoidance')
    q = start_at(controller, (0.6, 0.2, 0.3))
    target = Target((0.5, 0.4, 0.2))
    history = run(controller, q, target, [], 3.0)
    assert np.linalg.norm(history['final_tool'] - target.position) < 1e-3
    assert all(d['converged'] and not d['safe_exit'] for d in history['diagnostics'])


def test_workspace_limit_stops_tracking_at_the_border():
    """Fig. 3.4: a circle half outside the box is followed inside it and stops at its border."""
    border = 0.65
    config = {'name': 'workspace', 'levels': [
        {'name': 'bounds', 'tasks': [
            {'type': 'safety_bounds'},
            {'type': 'workspace', 'p_min': [-2.0, -2.0, -2.0], 'p_max': [border, 2.0, 2.0]}]},
        {'name': 'tracking', 'tasks': [{'type': 'reference'}]}]}
    controller = Controller(stack=config)
    centre, radius, period = np.array([0.6, 0.2, 0.3]), 0.15, 5.0
    q = start_at(controller, centre + [-radius, 0.0, 0.0])

    def circle(t: float) -> Target:
        angle = np.pi + 2.0 * np.pi * t / period
        offset = radius * np.array([np.cos(angle), np.sin(angle), 0.0])
        velocity = radius * 2.0 * np.pi / period * np.array([-np.sin(angle), np.cos(angle), 0.0])
        return Target(centre + offset, velocity)

    history = run(controller, q, None, [], period, reference_at=circle)
    tool = history['tool']
    targets = np.array([circle(k * DT).position for k in range(len(tool))])
    assert np.max(tool[:, 0]) <= border + 1e-3
    outside = targets[:, 0] > border + 0.03
    assert outside.sum() > 50
    np.testing.assert_allclose(tool[outside, 0], border, atol=5e-3)
    # The other directions are still tracked at the border, and everything well inside.
    np.testing.assert_allclose(tool[outside, 1:], targets[outside, 1:], atol=0.02)
    inside = targets[:, 0] < border - 0.05
    inside[:50] = False  # the first half second accelerates from rest
    assert np.max(np.linalg.norm(tool[inside] - targets[inside], axis=1)) < 0.02


@pytest.mark.parametrize('stack, reference', [('goal_attractor', Goal), ('table_4_4', Target)])
def test_target_inside_an_obstacle_leaves_the_end_effector_at_its_surface(stack, reference):
    """Sec. 6.1: the goal is in a sphere; tool0 stops at the surface and keeps trying."""
    controller = Controller(stack)
    goal = np.array([-0.5, 0.5, 0.5])
    sphere = Ellipsoid.sphere(goal, 0.15)
    q = start_at(controller, (0.5, 0.5, -0.5))
    history = run(controller, q, reference(goal), [sphere], 10.0)
    assert history['clearance'].min() > -1e-3
    surface_gap = np.linalg.norm(history['final_tool'] - goal) - 0.15
    # The wrist 3 capsule ends at tool0: tool0 stops its girth plus the safety distance away.
    avoidance = controller.stack.levels[1].tasks[0].params
    expected = controller.robot.segment_radii[-1] + avoidance['safety_distance']
    assert surface_gap == pytest.approx(expected, abs=0.005)
    last = history['diagnostics'][-1]
    assert last[f'slack_{controller.stack.levels[-1].name}'] > 0.01
    assert last['active_collision_avoidance'] >= 1
    assert np.max(np.abs(history['command'][-50:])) < 1e-2


def _planar(name: str, height: float) -> dict:
    """Return a preset with tool0 held in the plane z = height (workspace task, Eq. 3.9)."""
    config = copy.deepcopy(preset(name))
    config['levels'][0]['tasks'].append(
        {'type': 'workspace', 'p_min': [-2.0, -2.0, height - 0.005],
         'p_max': [2.0, 2.0, height + 0.005]})
    return config


CONCAVE_START = np.array([0.8, -0.3, 0.2])
CONCAVE_GOAL = np.array([0.8, 0.5, 0.2])
CONCAVE_SPHERES = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15, name='outer'),
                   Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15, name='inner')]


@pytest.mark.parametrize('stack, planar, escapes', [
    ('goal_attractor', True, False), ('table_4_4', True, True), ('table_4_4', False, True)])
def test_concave_trap(stack, planar, escapes):
    """Fig. 3.13 and Fig. 4.27: two overlapping spheres between start and goal.

    The thesis's trap is planar. In 3D the notch of two spheres is a saddle (tool0 can slide
    along the groove where they meet), so the comparison confines tool0 to the plane of the
    start, goal and centres with a workspace task in the first level, as in the 2D figures; the
    stream also escapes without that plane.
    """
    config = _planar(stack, CONCAVE_START[2]) if planar else preset(stack)
    controller = Controller(stack=config)
    q = start_at(controller, CONCAVE_START)
    history = run(controller, q, Goal(CONCAVE_GOAL), CONCAVE_SPHERES, 12.0)
    assert history['clearance'].min() > -1e-3
    remaining = np.linalg.norm(history['final_tool'] - CONCAVE_GOAL)
    streamed = any('stream' in d['active_fields'] for d in history['diagnostics'])
    if escapes:
        assert remaining < 0.01
        assert streamed
    else:
        assert remaining > 0.5
        # Stuck: the last two seconds do not move tool0.
        assert np.ptp(history['tool'][-200:], axis=0).max() < 1e-3
        assert not streamed


def test_start_inside_an_obstacle_moves_out():
    controller = Controller('table_4_4')
    q = start_at(controller, (0.6, 0.2, 0.3))
    sphere = Ellipsoid.sphere((0.62, 0.2, 0.3), 0.1)
    assert clearance(controller, q, [sphere]) < -0.05
    history = run(controller, q, Target((0.6, 0.2, 0.3)), [sphere], 4.0)
    assert ellipsoid_distance(history['final_tool'], sphere).distance > 0.0
    assert history['clearance'][-1] > history['clearance'][0] + 0.05


def test_joint_outside_its_limits_comes_back():
    controller = Controller('table_4_4')
    q = start_at(controller, (0.6, 0.2, 0.3))
    q[2] = np.pi + 0.1  # the elbow is limited to +-pi
    history = run(controller, q, Target(controller.robot.tool_position(q)), [], 3.0)
    elbow = history['q'][:, 2]
    back = int(np.argmax(elbow <= np.pi))
    assert 0 < back < 100
    assert np.all(np.diff(elbow[:back]) < 0.0)
    assert np.all(elbow[back:] <= np.pi + 1e-9)


@pytest.mark.parametrize('policy', ['zero', 'predict', 'hold'])
def test_safe_exits(policy):
    """Algorithm 3 with one active-search iteration: the safe exit is taken, bounded."""
    # Each policy on its own: no switch to the zero exit after a run of safe exits.
    controller = Controller('collision_avoidance', max_iterations=1, safe_exit=policy,
                            safe_exit_ticks=1000)
    q = start_at(controller, (0.6, 0.2, 0.3))
    sphere = Ellipsoid.sphere((0.6, 0.42, 0.3), 0.1)
    commands = [np.zeros(6), np.zeros(6)]
    used = 0
    for k in range(150):
        output = controller.step(q, Target((0.6, 0.6, 0.3)), [sphere], k * DT)
        check_command(controller, output.command, commands[-1])
        if output.diagnostics['safe_exit']:
            assert output.diagnostics['safe_exit'] == policy
            previous, before = commands[-1], commands[-2]
            step = controller.robot.qdd_max * DT
            if policy == 'hold':
                expected = previous
            elif policy == 'predict':
                expected = previous + np.clip(previous - before, -step, step)
            else:
                expected = previous - np.clip(previous, -step, step)
            if not output.diagnostics['clamped']:
                np.testing.assert_allclose(output.command, expected, atol=1e-12)
            used += int(np.linalg.norm(previous) > 0.0)
        commands.append(output.command)
        q = q + output.command * DT
    assert used > 0
    assert output.diagnostics['safe_exit_count'] >= used


def test_a_run_of_safe_exits_falls_back_to_the_zero_exit():
    controller = Controller('collision_avoidance', max_iterations=1, safe_exit='hold',
                            safe_exit_ticks=3)
    q = start_at(controller, (0.6, 0.2, 0.3))
    sphere = Ellipsoid.sphere((0.6, 0.42, 0.3), 0.1)
    streak, zeros = 0, 0
    for k in range(150):
        diagnostics = controller.step(q, Target((0.6, 0.6, 0.3)), [sphere], k * DT).diagnostics
        q = q + controller.previous_command * DT
        if not diagnostics['safe_exit']:
            assert diagnostics['converged'] and diagnostics['safe_exit_streak'] == 0
            streak = 0
            continue
        streak += 1
        assert diagnostics['safe_exit_streak'] == streak
        assert diagnostics['safe_exit'] == ('hold' if streak <= 3 else 'zero')
        zeros += int(streak > 3)
    assert zeros > 0


def test_stop_command_decelerates_within_the_acceleration_bound():
    controller = Controller('collision_avoidance')
    q = start_at(controller, (0.6, 0.2, 0.3))
    history = run(controller, q, Target((0.2, 0.6, 0.5)), [], 0.5)
    previous = history['command'][-1]
    assert np.linalg.norm(previous) > 0.1
    ticks = int(np.ceil(np.max(np.abs(previous) / (controller.robot.qdd_max * DT)))) + 1
    for _ in range(ticks):
        command = controller.stop_command()
        check_command(controller, command, previous)
        assert np.all(np.abs(command) <= np.abs(previous) + TOLERANCE)
        previous = command
    np.testing.assert_array_equal(previous, np.zeros(6))


@pytest.mark.parametrize('steps', [1, 3, 5, 7, 10, 13])
def test_stop_command_reaches_zero_in_the_promised_number_of_ticks(steps):
    controller = Controller('table_4_4')
    q = start_at(controller, (0.6, 0.2, 0.3))
    step = controller.robot.qdd_max * DT
    # Speeds reached by ramping up one step per tick carry the round-off of the sums.
    speed = np.zeros(6)
    for _ in range(steps):
        speed = speed + step
    controller.reset(q, speed * np.array([1, -1, 1, -1, 1, -1]))
    expected = int(np.ceil(np.max(np.abs(speed) / step) - 1e-9))
    ticks = 0
    while np.any(controller.previous_command != 0.0):
        controller.stop_command()
        ticks += 1
        assert ticks <= expected
    assert ticks == expected == steps


def test_no_reference_brings_the_arm_to_rest_within_the_bounds():
    controller = Controller('table_4_4')
    q = start_at(controller, (0.6, 0.2, 0.3))
    moving = run(controller, q, Target((0.2, 0.6, 0.5)), [], 0.5)
    resting = run(controller, moving['final_q'], None, [], 1.0)
    speeds = np.abs(resting['command']).max(axis=1)
    assert speeds[0] > 0.05
    assert np.all(np.diff(speeds) <= 1e-12)
    np.testing.assert_allclose(resting['command'][-1], 0.0, atol=1e-9)


def test_last_resort_scaling_keeps_the_direction_and_is_counted():
    """Without a bounds level the solution breaks Eqs. 3.6-3.7: the guard scales it down."""
    config = {'name': 'tracking_only', 'levels': [
        {'name': 'tracking', 'tasks': [{'type': 'reference', 'tracking_gain': 50.0}]}]}
    controller = Controller(stack=config)
    q = start_at(controller, (0.6, 0.2, 0.3))
    output = controller.step(q, Target((0.0, 0.8, 0.6)), [], 0.0)
    assert output.diagnostics['clamped'] and output.diagnostics['clamp_count'] == 1
    assert 0.0 < output.diagnostics['scale'] < 1.0
    check_command(controller, output.command, np.zeros(6))
    unclamped = controller.solver.solve([
        out.level for out in controller.stack.build(_state(controller, q))]).x
    np.testing.assert_allclose(output.command, output.diagnostics['scale'] * unclamped,
                               rtol=1e-6, atol=1e-9)


def _state(controller: Controller, q: np.ndarray):
    from hqp_controller.tasks.base import TickState

    return TickState(controller.robot, controller.robot.forward(q), np.zeros(6),
                     Target((0.0, 0.8, 0.6)), [], 0.0, DT, controller.config.kappa)


def test_end_effector_pose_and_plain_diagnostics():
    controller = Controller('table_4_4')
    q = start_at(controller, (0.6, 0.2, 0.3))
    output = controller.step(q, Goal((0.5, 0.3, 0.3)),
                             [Ellipsoid.sphere((0.6, 0.35, 0.3), 0.1)], 0.0)
    np.testing.assert_allclose(output.end_effector.position, (0.6, 0.2, 0.3), atol=1e-6)
    assert np.linalg.norm(output.end_effector.orientation) == pytest.approx(1.0)
    for key in ('solve_time_us', 'tick_time_us', 'tick_cpu_us', 'iterations', 'converged',
                'safe_exit', 'clamped', 'active_fields', 'active_collision_avoidance',
                'rows_tracking'):
        assert key in output.diagnostics
    assert all(isinstance(v, (bool, int, float, str)) for v in output.diagnostics.values())


def test_configuration_from_a_mapping_with_task_parameters():
    overrides = {'stream': {'danger_distance': 0.25},
                 'collision_avoidance': {'safety_distance': 0.05}}
    controller = Controller({'stack': 'table_4_4', 'rate': 125.0, 'kappa': 0.5,
                             'qd_max': [1.0] * 6, 'task_parameters': overrides})
    assert controller.dt == pytest.approx(0.008)
    np.testing.assert_array_equal(controller.robot.qd_max, np.ones(6))
    assert controller.stack.levels[1].tasks[0].params['safety_distance'] == 0.05
    q = start_at(controller, (0.6, 0.2, 0.3))
    # tool0 0.2 m from the surface, the goal behind the sphere: only the wider danger distance
    # switches the stream on.
    sphere, goal = Ellipsoid.sphere((0.6, 0.5, 0.3), 0.1), Goal((0.6, 0.8, 0.3))
    output = controller.step(q, goal, [sphere], 0.0)
    check_command(controller, output.command, np.zeros(6))
    assert output.diagnostics['active_fields'] == 'stream'
    default = Controller('table_4_4').step(q, goal, [sphere], 0.0)
    assert default.diagnostics['active_fields'] == ''


def test_bad_input_raises():
    controller = Controller('table_4_4')
    q = start_at(controller, (0.6, 0.2, 0.3))
    with pytest.raises(ValueError):
        controller.step(q[:5], Goal((0.5, 0.3, 0.3)))
    with pytest.raises(ValueError):
        controller.step(np.full(6, np.nan), Goal((0.5, 0.3, 0.3)))
    with pytest.raises(ValueError):
        controller.step(q, (0.5, 0.3, 0.3))
    with pytest.raises(ValueError):
        controller.step(q, Goal((0.5, 0.3, 0.3)), [(0.0, 0.0, 0.0)])
    with pytest.raises(ValueError):
        Controller({'stack': 'table_4_4', 'rat': 100.0})
    with pytest.raises(ValueError):
        ControllerConfig(safe_exit='panic')
    with pytest.raises(ValueError):
        Controller('no_such_stack')
