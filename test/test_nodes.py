"""The ROS 2 graph over real rclpy and Fast DDS: sim bridge, controller, DMP generator.

Each test brings up real nodes in a context of its own (the test process has its own ROS domain,
see conftest.py), drives them on the topics as a user would, and measures on the topics.
"""

import json
import math
import os
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp.run import main as run_main, run, ScenarioUser
from hqp_dmp.scenario import config_parameters, Scenario
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_graph import Q0, RosGraph, START, User
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros


class ShufflingDriver(Node):
    """Republishes the sim's joint states in a new random joint order each time, then /clock.

    It stands where a real UR driver would, which does not promise any joint order.
    """

    def __init__(self, context: Context) -> None:
        super().__init__('shuffling_driver', context=context)
        self._rng = np.random.default_rng(7)
        self._joints = self.create_publisher(JointState, '/joint_states', 10)
        self._clock = self.create_publisher(ClockMsg, '/clock', 10)
        self.shuffled = 0
        self.create_subscription(JointState, '/sim/raw_joint_states', self._on_joints, 10)

    def _on_joints(self, msg: JointState) -> None:
        order = self._rng.permutation(len(msg.name))
        self.shuffled += int(np.any(order != np.arange(len(order))))
        out = JointState(header=msg.header, name=[msg.name[i] for i in order],
                         position=[msg.position[i] for i in order],
                         velocity=[msg.velocity[i] for i in order])
        self._joints.publish(out)
        self._clock.publish(ClockMsg(clock=msg.header.stamp))


def _tool(sim: SimBridgeNode) -> np.ndarray:
    return sim.sim.tool0_pose()[0]


def _run_attractor_to(graph: RosGraph, sim: SimBridgeNode, user: User, goal: np.ndarray,
                      sim_seconds: float, obstacle: Ellipsoid | None = None) -> None:
    assert graph.spin_until(lambda: sim.sim_time >= 0.1, 20.0), 'lockstep did not start'
    if obstacle is not None:
        user.send_obstacle(obstacle)
        assert graph.spin_until(lambda: sim.sim.obstacles(), 30.0), 'sim never got the obstacle'
    user.send_goal(goal)
    assert graph.spin_until(lambda: sim.sim_time >= sim_seconds, 30.0 + 10.0 * sim_seconds)


def test_goal_reached_in_sim_time_with_commands_on_every_period(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='attractor')
    user = graph.user()
    goal = START + np.array([-0.2, 0.2, 0.1])
    _run_attractor_to(graph, sim, user, goal, 4.0)
    assert np.linalg.norm(_tool(sim) - goal) < 0.01
    assert user.description and '<robot' in user.description[0]
    # One command per control period of sim time, and every command within the bounds.
    times = np.array([t for t, _ in user.commands])
    window = (times >= 1.0) & (times < 3.0)
    assert abs(np.count_nonzero(window) / 2.0 - 100.0) <= 2.0
    commands = np.array([c for _, c in user.commands])
    qd_max = controller.controller.robot.qd_max
    assert np.all(np.isfinite(commands)) and np.all(np.abs(commands) <= qd_max + 1e-9)
    moved = np.max(np.abs(commands), axis=0)
    assert np.max(moved) > 0.1, 'the arm did not move: the test would prove nothing'


def test_dmp_graph_reaches_a_user_goal_in_sim_time(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    graph.controller(mode='tracking')
    dmp = graph.dmp(demo='minimum_jerk', demo_duration=2.0, tau=2.0)
    user = graph.user()
    targets: list[np.ndarray] = []
    user.create_subscription(conversions.MultiDOFJointTrajectory, '/dmp/target',
                             lambda m: targets.append(conversions.msg_to_target(m)[0]), 100)
    goal = START + np.array([-0.25, 0.15, 0.2])
    _run_attractor_to(graph, sim, user, goal, 3.5)
    assert dmp.generator.finished
    assert len(targets) > 250, 'the DMP did not stream targets at the control rate'
    assert np.linalg.norm(targets[-1] - goal) < 0.005
    assert np.linalg.norm(_tool(sim) - goal) < 0.01
    # Tracking, not jumping: the targets moved smoothly from the start to the goal.
    steps = np.linalg.norm(np.diff(np.array(targets), axis=0), axis=1)
    assert steps.max() < 0.01 and np.linalg.norm(targets[0] - START) < 0.01


def test_new_goal_mid_motion_retargets_without_a_jump(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    graph.controller(mode='tracking')
    graph.dmp(demo='minimum_jerk', demo_duration=2.0, tau=2.0)
    user = graph.user()
    targets: list[np.ndarray] = []
    user.create_subscription(conversions.MultiDOFJointTrajectory, '/dmp/target',
                             lambda m: targets.append(conversions.msg_to_target(m)[0]), 100)
    first, second = START + np.array([-0.3, 0.1, 0.2]), START + np.array([-0.1, 0.3, 0.2])
    _run_attractor_to(graph, sim, user, first, 1.0)
    assert np.linalg.norm(_tool(sim) - first) > 0.05, 'already there: no mid-motion change'
    user.send_goal(second)
    assert graph.spin_until(lambda: sim.sim_time >= 4.0, 60.0)
    assert np.linalg.norm(_tool(sim) - second) < 0.01
    steps = np.linalg.norm(np.diff(np.array(targets), axis=0), axis=1)
    assert steps.max() < 0.01, 'the target jumped when the goal changed'


def test_no_target_or_stale_target_holds_position(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='tracking', target_timeout=0.1)
    user = graph.user()
    target_pub = user.create_publisher(conversions.MultiDOFJointTrajectory, '/dmp/target', 10)
    speed = np.array([0.0, 0.1, 0.0])

    def stream_targets() -> None:
        t = user.now()
        if 0.5 <= t < 1.0:
            target_pub.publish(conversions.target_to_msg(START + speed * (t - 0.5), speed,
                                                         np.zeros(3),
                                                         user.get_clock().now().to_msg()))

    user.create_timer(0.01, stream_targets)
    assert graph.spin_until(lambda: sim.sim_time >= 0.45, 20.0)
    np.testing.assert_allclose(_tool(sim), START, atol=1e-3)
    assert user.status[-1].message == 'holding position (no target yet)'
    assert graph.spin_until(lambda: sim.sim_time >= 1.05, 20.0)
    moved_to = _tool(sim)
    assert moved_to[1] - START[1] > 0.03, 'the target stream was not tracked'
    assert graph.spin_until(lambda: sim.sim_time >= 2.0, 20.0)
    assert user.status[-1].message == 'holding position (target stale)'
    held = _tool(sim)
    assert np.linalg.norm(held - moved_to) < 0.02
    assert graph.spin_until(lambda: sim.sim_time >= 2.5, 20.0)
    np.testing.assert_allclose(_tool(sim), held, atol=1e-3)
    assert controller.counters['rejected_targets'] == 0


def test_status_explains_silence_and_counts_rejected_inputs(graph: RosGraph) -> None:
    graph.controller(sim_time=False)
    user = graph.user(sim_time=False)
    assert graph.spin_until(lambda: len(user.status) >= 3, 20.0)
    assert user.status[-1].level == DiagnosticStatus.WARN
    assert 'waiting for /joint_states' in user.status[-1].message
    cube = conversions.ellipsoid_to_marker(Ellipsoid.sphere([0.0, 1.0, 0.0], 0.2), 1,
                                           user.get_clock().now().to_msg())
    cube.type = conversions.Marker.CUBE
    user.obstacle_pub.publish(MarkerArray(markers=[cube]))
    user.send_goal([math.nan, 0.0, 0.0])
    joints = user.create_publisher(JointState, '/joint_states', 10)
    joints.publish(JointState(name=['shoulder_pan_joint'], position=[0.0]))

    def counted() -> bool:
        values = {kv.key: kv.value for kv in user.status[-1].values}
        return all(values[k] == '1' for k in (
            'rejected_obstacles', 'rejected_goals', 'rejected_joint_states'))

    assert graph.spin_until(counted, 20.0)
    assert 'waiting for /joint_states' in user.status[-1].message
    assert not user.commands


def test_first_command_continues_the_measured_joint_velocity(graph: RosGraph) -> None:
    controller = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    joints = user.create_publisher(JointState, '/joint_states', 10)
    names = list(controller.controller.robot.joint_names)
    velocity = np.array([0.5, -0.4, 0.3, 0.0, 0.2, -0.6])
    started = user.now()

    def publish_state() -> None:
        t = user.now() - started
        joints.publish(conversions.arrays_to_joint_state(names, np.array(Q0) + velocity * t,
                                                         velocity,
                                                         user.get_clock().now().to_msg()))

    user.create_timer(0.008, publish_state)
    assert graph.spin_until(lambda: len(user.commands) >= 3, 20.0)
    first = user.commands[0][1]
    step = controller.controller.robot.qdd_max / controller.get_parameter('rate').value
    # Bounded relative to the joints' motion, not to rest: no jump from 0.6 rad/s to 0.05.
    assert np.all(np.abs(first - velocity) <= step + 1e-9), first


def test_viewer_without_a_display_is_skipped(graph: RosGraph, monkeypatch: Any) -> None:
    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    sim = graph.sim(viewer=True, lockstep=True)
    assert sim.sim.viewer is None


def test_bad_start_parameters_are_refused_with_the_reason() -> None:
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        with pytest.raises(ValueError, match='initial_q needs 6 elements'):
            SimBridgeNode(context=context, parameter_overrides=override_list(
                {'initial_q': [0.0] * 5}))
        with pytest.raises(ValueError, match='not a multiple'):
            SimBridgeNode(context=context, parameter_overrides=override_list(
                {'control_period': 0.005}))
    finally:
        rclpy.try_shutdown(context=context)


def test_free_running_sim_time_keeps_the_publish_grid_and_one_tick_per_period(
        graph: RosGraph) -> None:
    # Free-running, the sim paces sim time by the wall clock, so how many states and commands
    # arrive per second depends on the machine (rates are bench/'s, not a test's). What does
    # not: every state is stamped on the 1 / publish_rate grid of sim time, the controller's
    # sim-time timer never ticks more than once per period, every command keeps the
    # acceleration bound, and the closed loop reaches the goal.
    controller = graph.controller(mode='attractor')
    user = graph.user()
    sim = graph.sim(lockstep=False, publish_rate=125.0, real_time_factor=0.5)
    assert graph.spin_until(lambda: sim.sim_time >= 0.2, 20.0)
    goal = START + np.array([0.0, 0.1, 0.1])
    user.send_goal(goal)
    assert graph.spin_until(lambda: np.linalg.norm(_tool(sim) - goal) < 0.01
                            and len(user.commands) > 100, 120.0), 'the goal was not reached'
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                       for _, m in user.joint_states], dtype=np.int64)
    steps = np.diff(stamps)
    assert len(steps) > 100 and np.all(steps > 0) and np.all(steps % 8_000_000 == 0), \
        'joint states off the 125 Hz grid of sim time'
    assert user.count('node_ticks') > 50
    assert user.count('node_ticks') <= sim.sim_time * 100.0 + 1.0, 'more ticks than periods'
    commands = np.array([c for _, c in user.commands])
    a_max = controller.controller.robot.qdd_max
    assert np.all(np.abs(np.diff(commands, axis=0)) <= a_max * 0.01 + 1e-9)


def test_obstacle_on_the_path_no_contact_and_positive_clearance(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    graph.controller(mode='attractor', stack='table_4_4')
    user = graph.user()
    goal = START + np.array([-0.5, 0.2, 0.3])
    sphere = Ellipsoid.sphere((START + goal) / 2.0, 0.1)
    _run_attractor_to(graph, sim, user, goal, 5.0, obstacle=sphere)
    clearance = np.array(user.clearance)
    clearance = clearance[np.isfinite(clearance)]
    assert len(clearance) > 300
    assert np.all(clearance > 0.0), f'min clearance {clearance.min()}'
    assert sum(user.contacts) == 0
    # The sphere was in the way and the arm went past it, so avoiding it was necessary.
    assert clearance.min() < 0.15
    assert np.linalg.norm(_tool(sim) - goal) < 0.05, 'the arm did not get past the sphere'


def test_shuffled_joint_states_give_the_same_commands(graph: RosGraph) -> None:
    def run(shuffle: bool) -> list[np.ndarray]:
        run_graph = RosGraph()
        try:
            remap = ['--ros-args', '-r', '/joint_states:=/sim/raw_joint_states']
            sim = SimBridgeNode(context=run_graph.context, cli_args=remap if shuffle else None,
                                parameter_overrides=override_list({
                                    'initial_q': Q0, 'mode': 'kinematic', 'lockstep': True,
                                    'publish_clock': not shuffle}))
            run_graph.add(sim)
            if shuffle:
                driver = run_graph.add(ShufflingDriver(run_graph.context))
            controller = run_graph.controller(mode='attractor')
            user = run_graph.user()
            _run_attractor_to(run_graph, sim, user, START + np.array([-0.2, 0.2, 0.1]), 1.5)
            assert controller.counters['rejected_joint_states'] == 0
            if shuffle:
                assert driver.shuffled > 100
            return [c for _, c in user.commands]
        finally:
            run_graph.close()

    direct, shuffled = run(False), run(True)
    assert len(direct) > 100
    n = min(len(direct), len(shuffled))
    assert n > 100
    np.testing.assert_array_equal(np.array(shuffled[:n]), np.array(direct[:n]))


class SilencingDriver(Node):
    """Forwards the lockstep sim's joint states and /clock; silent on states when told.

    It stands where the UR driver is, and keeps the clock going through a silence, so the
    controller's watchdog runs on sim time: every command is logged with the sim time of the
    last /clock sent before it (in lockstep, the tick it answers).
    """

    def __init__(self, context: Context) -> None:
        super().__init__('silencing_driver', context=context)
        self._joints = self.create_publisher(JointState, '/joint_states', 10)
        self._clock = self.create_publisher(ClockMsg, '/clock', 10)
        self.silent_from = math.inf
        self.last_state = -math.inf
        self.clock = -math.inf
        self.commands: list[tuple[float, np.ndarray]] = []
        self.create_subscription(JointState, '/sim/raw_joint_states', self._on_joints, 10)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)

    def _on_joints(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if stamp < self.silent_from:
            self._joints.publish(msg)
            self.last_state = stamp
        self.clock = stamp
        self._clock.publish(ClockMsg(clock=msg.header.stamp))

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.commands.append((self.clock, np.array(msg.data)))


def test_silent_driver_controller_decelerates_within_bound_after_the_timeout_in_sim_time(
        graph: RosGraph) -> None:
    remap = ['--ros-args', '-r', '/joint_states:=/sim/raw_joint_states']
    merged = config_parameters('sim_bridge')
    merged.update({'initial_q': Q0, 'mode': 'kinematic', 'lockstep': True,
                   'publish_clock': False})
    sim = graph.add(SimBridgeNode(context=graph.context, cli_args=remap,
                                  parameter_overrides=override_list(merged)))
    driver = graph.add(SilencingDriver(graph.context))
    timeout = 0.05
    controller = graph.controller(mode='attractor', state_timeout=timeout)
    user = graph.user()
    assert graph.spin_until(lambda: sim.sim_time >= 0.1, 20.0), 'lockstep did not start'
    user.send_goal(START + np.array([-0.6, 0.3, 0.4]))
    qd_max = controller.controller.robot.qd_max
    assert graph.spin_until(
        lambda: driver.commands and np.max(np.abs(driver.commands[-1][1]) / qd_max) > 0.1, 60.0)
    driver.silent_from = sim.sim_time + 0.005
    a_max = controller.controller.robot.qdd_max
    stop_time = float(np.max(qd_max / a_max))
    assert graph.spin_until(lambda: driver.clock > driver.silent_from + stop_time + 0.5, 120.0)
    t0 = driver.last_state
    assert t0 < driver.silent_from
    commands = np.array([c for _, c in driver.commands])
    clocks = np.array([t for t, _ in driver.commands])
    steps = np.abs(np.diff(commands, axis=0))
    dt = 1.0 / controller.get_parameter('rate').value
    assert np.all(steps <= a_max * dt + 1e-9), f'max step {steps.max()}'
    assert np.count_nonzero(clocks > t0 + stop_time) > 10, 'the controller stopped publishing'
    moving = np.any(commands != 0.0, axis=1)
    assert not moving[-1], 'the arm was not brought to rest'
    rest = int(np.flatnonzero(moving)[-1]) + 1
    # Walk back over the ramp: each command is the previous one shrunk by a_max dt per joint.
    start = rest
    while start > 0 and np.allclose(
            commands[start], np.sign(commands[start - 1]) * np.maximum(
                np.abs(commands[start - 1]) - a_max * dt, 0.0), atol=1e-12):
        start -= 1
    ramp_ticks = rest - start
    assert ramp_ticks == int(np.ceil(np.max(np.abs(commands[start]) / (a_max * dt)) - 1e-9))
    assert np.max(np.abs(commands[start])) > 0.05, 'nothing to decelerate from'
    # commands[start] is the last one computed from a state: sent from the last tick of sim
    # time at most state_timeout after that state's stamp (logged at that tick's clock, or at
    # the next one when the sim's next state reached the driver before the command did).
    assert t0 + timeout - dt - 1e-6 <= clocks[start] <= t0 + timeout + dt + 1e-6, \
        (clocks[start] - t0, timeout)
    reports = [s for s in user.status if s.level == DiagnosticStatus.ERROR]
    assert reports and 'joint states' in reports[-1].message
    values = {kv.key: kv.value for kv in reports[-1].values}
    assert values['watchdog'].startswith('joint states') and int(values['watchdog_stops']) >= 1


def test_parameters_refuse_bad_values_and_keep_the_old_one(graph: RosGraph) -> None:
    controller = graph.controller()
    sim = graph.sim()
    for node, name, bad in ((controller, 'state_timeout', -1.0),
                            (controller, 'state_timeout', 'soon'),
                            (controller, 'state_timeout', math.nan),
                            (controller, 'mode', 'teleport'),
                            (controller, 'rate', 50.0),
                            (sim, 'lockstep_kick', 0.0)):
        before = node.get_parameter(name).value
        (result,) = node.set_parameters([Parameter(name, value=bad)])
        assert not result.successful, (name, bad)
        assert node.get_parameter(name).value == before
    (result,) = controller.set_parameters([Parameter('state_timeout', value=0.2)])
    assert result.successful and controller.get_parameter('state_timeout').value == 0.2
    (result,) = controller.set_parameters([Parameter('mode', value='attractor')])
    assert result.successful


def test_every_config_parameter_is_declared_with_a_description(graph: RosGraph) -> None:
    for name, node in (('controller', graph.controller()), ('sim_bridge', graph.sim())):
        config = config_parameters(name)
        for key, value in config.items():
            assert node.has_parameter(key), f'{name}.yaml sets undeclared {key}'
            declared = node.get_parameter(key).value
            assert type(declared) is type(value) or isinstance(value, list), (key, value)
            (descriptor,) = node.describe_parameters([key])
            assert descriptor.description


def test_sim_bridge_ground_truth_sees_an_obstacle_at_the_tool(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=False)
    user = graph.user(sim_time=False)
    assert graph.spin_until(lambda: len(user.clearance) > 3, 20.0)
    assert math.isinf(user.clearance[-1])
    user.send_obstacle(Ellipsoid.sphere(_tool(sim) + np.array([0.0, 0.0, 0.0]), 0.05))
    assert graph.spin_until(lambda: user.contacts and user.contacts[-1] > 0, 30.0)
    assert user.clearance[-1] <= 0.0
    user.obstacle_pub.publish(MarkerArray(markers=[
        conversions.delete_marker('test', 0, user.get_clock().now().to_msg())]))
    assert graph.spin_until(lambda: math.isinf(user.clearance[-1]), 30.0)


SHORT = {
    'duration': 2.0, 'initial_q': Q0, 'stack': 'table_4_4', 'mode': 'tracking',
    'dmp': {'demo': 'minimum_jerk', 'demo_duration': 1.5, 'tau': 1.5},
    'sim': {'mode': 'servo'},
    'goals': [{'t': 0.2, 'position': (START + [-0.2, 0.2, 0.2]).tolist()}],
    'obstacles': [{'center': (START + [-0.1, 0.3, 0.0]).tolist(), 'radius': 0.08,
                   'appear': 0.3, 'velocity': [0.05, 0.0, 0.0]}],
}


def test_two_lockstep_runs_of_a_scenario_send_identical_commands() -> None:
    scenario = Scenario.from_dict(SHORT)
    first = run(scenario, record=False)
    second = run(scenario, record=False)
    assert not first['stalled'] and not second['stalled']
    assert abs(first['command_count'] - 200) <= 2
    assert first['command_count'] == second['command_count']
    assert [t for t, _ in first['commands']] == [t for t, _ in second['commands']]
    a = np.array([c for _, c in first['commands']])
    b = np.array([c for _, c in second['commands']])
    assert np.max(np.abs(a)) > 0.05, 'nothing moved: identical zeros would prove nothing'
    np.testing.assert_array_equal(a, b)
    assert first['contact_steps'] == 0 and first['min_clearance_m'] > 0.0


def test_scenario_user_publishes_obstacles_that_appear_move_and_vanish(graph: RosGraph) -> None:
    scenario = Scenario.from_dict({'duration': 1.0, 'obstacles': [
        {'center': [0.0, 1.0, 0.5], 'radius': 0.1, 'appear': 0.2, 'vanish': 0.6,
         'velocity': [0.5, 0.0, 0.0]}], 'goals': [{'t': 0.3, 'position': START.tolist()}]})
    sim = graph.sim(lockstep=True)
    graph.controller(mode='attractor')
    graph.add(ScenarioUser(scenario, 0.01, context=graph.context))
    listener = graph.user()
    goals: list[tuple[float, np.ndarray]] = []
    listener.create_subscription(conversions.PointStamped, '/goal', lambda m: goals.append(
        (listener.now(), conversions.point_to_array(m))), 10)
    assert graph.spin_until(lambda: sim.sim_time >= 0.15, 20.0)
    assert sim.sim.obstacles() == [] and goals == []
    assert graph.spin_until(lambda: sim.sim_time >= 0.4, 20.0)
    (obstacle,) = sim.sim.obstacles()
    # The ground truth is where the last marker put it, held: no motion invented from markers.
    np.testing.assert_allclose(obstacle.center, [0.5 * (0.4 - 0.2), 1.0, 0.5], atol=0.011)
    assert not obstacle.velocity.any()
    ((when, where),) = goals
    assert when == pytest.approx(0.3, abs=0.011)
    np.testing.assert_allclose(where, START)
    assert graph.spin_until(lambda: sim.sim_time >= 0.7, 20.0)
    assert sim.sim.obstacles() == []


def test_hqp_dmp_run_records_and_prints_a_summary(tmp_path: Any, capsys: Any) -> None:
    path = os.path.join(str(tmp_path), 'short.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(SHORT, stream)
    out = os.path.join(str(tmp_path), 'out')
    assert run_main([path, '--out', out, '--duration', '1.0']) == 0
    printed = capsys.readouterr().out
    for label in ('goal error', 'min clearance', 'contacts', 'max |qd|/limit', 'safe exits',
                  'solver time', 'real-time factor'):
        assert label in printed
    with open(os.path.join(out, 'summary.json'), encoding='utf-8') as stream:
        summary = json.load(stream)
    assert summary['scenario'] == 'short' and abs(summary['sim_time_s'] - 1.0) < 1e-9
    assert summary['solve_us_p50'] > 0.0 and summary['contact_steps'] == 0
    recording = os.path.join(out, 'out_0.mcap')  # the out dir is a rosbag2 bag folder
    assert summary['recording'] == recording and os.path.isfile(os.path.join(out, 'metadata.yaml'))
    assert os.path.getsize(recording) > 1000
    from mcap.reader import make_reader
    with open(recording, 'rb') as stream:
        channels = {c.topic for c in make_reader(stream).get_summary().channels.values()}
    assert {'/joint_states', COMMAND_TOPIC, '/dmp/target', '/goal', '/obstacles'} <= channels
    assert run_main([os.path.join(str(tmp_path), 'missing.yaml')]) == 2


def test_console_scripts_start_with_their_config_and_exit_cleanly_on_sigint() -> None:
    import signal
    import subprocess
    import sys
    from conftest import ROOT
    processes = {}
    try:
        for executable in ('controller', 'dmp_generator', 'sim_bridge'):
            script = os.path.join(os.path.dirname(sys.executable), executable)
            config = os.path.join(ROOT, 'config', f'{executable}.yaml')
            processes[executable] = subprocess.Popen(
                [script, '--ros-args', '--params-file', config],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for executable, process in processes.items():
            lines = []
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline:
                line = process.stdout.readline()
                lines.append(line)
                if 'waiting for' in line or 'started' in line or not line:
                    break
            assert any(f'[{executable}]' in line for line in lines), lines
        time.sleep(1.0)
        for executable, process in processes.items():
            assert process.poll() is None, f'{executable} exited by itself'
            process.send_signal(signal.SIGINT)
        for executable, process in processes.items():
            assert process.wait(timeout=30.0) == 0, executable
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()


def test_on_wall_time_targets_taken_by_the_loop_are_tracked_then_held_when_stale(
        graph: RosGraph) -> None:
    # On wall time the loop thread takes /dmp/target itself (keep last 1, aged from arrival).
    sim = graph.sim(lockstep=False, publish_clock=False)
    graph.controller(sim_time=False, mode='tracking', target_timeout=0.1)
    user = graph.user(sim_time=False)
    target_pub = user.create_publisher(conversions.MultiDOFJointTrajectory, '/dmp/target', 10)
    speed = np.array([0.0, 0.1, 0.0])
    streaming = {'from': None, 'sent': 0}

    def stream_targets() -> None:
        if streaming['from'] is None or streaming['sent'] >= 60:
            return
        t = 0.01 * streaming['sent']
        target_pub.publish(conversions.target_to_msg(streaming['from'] + speed * t, speed,
                                                     np.zeros(3),
                                                     user.get_clock().now().to_msg()))
        streaming['sent'] += 1

    user.create_timer(0.01, stream_targets)
    assert graph.spin_until(lambda: user.status and user.status[-1].message
                            == 'holding position (no target yet)', 60.0)
    start = _tool(sim).copy()
    streaming['from'] = start
    assert graph.spin_until(lambda: _tool(sim)[1] - start[1] > 0.01, 60.0), 'not tracked'
    assert graph.spin_until(lambda: streaming['sent'] >= 60 and user.status[-1].message
                            == 'holding position (target stale)', 60.0)
