"""The controller node cannot be crashed, blinded or fooled; shutdown stops the arm (issue 14).

Real nodes over Fast DDS. Most tests drive the controller's clock themselves
(``safety_graph.ClockDriver``): every input is waited for until the controller has taken it,
then one period of /clock makes it tick once, so counts and commands are exact, whatever the
load of the machine.
"""

import math
import os
import signal
import subprocess
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from hqp_controller.hqp import HQPSolver
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp.scenario import config_parameters
from hqp_dmp_ros import conversions
from hqp_dmp_ros.input_checks import MAX_MARKERS_PER_MESSAGE, read_marker_array
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.qos import GOAL_QOS
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from ros_graph import Q0, RosGraph, START
from safety_graph import check_commands, ClockDriver
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros

GOAL = START + np.array([-0.3, 0.2, 0.2])
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _moving_driver(graph: RosGraph, ticks: int = 40, **params: Any) -> ClockDriver:
    """Start a controller on the driver's clock, attracted to GOAL, moving after ``ticks``."""
    controller = graph.controller(mode='attractor', **params)
    driver = graph.add(ClockDriver(graph, controller, Q0))
    driver.send(driver.goals,
                conversions.array_to_point(GOAL, conversions.seconds_to_stamp(driver.t)),
                'goals_received')
    for _ in range(ticks):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    assert np.max(np.abs(driver.held)) > 0.1, 'not moving: the test would prove nothing'
    return driver


def _step(driver: ClockDriver) -> float:
    robot = driver.controller.controller.robot
    return float(robot.qdd_max[0] * driver.dt)


def test_implausible_joint_states_are_refused_counted_and_do_not_poison_later_ones(
        graph: RosGraph) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller
    robot = controller.controller.robot
    before = controller.counters

    def bad(kind: str) -> JointState:
        msg = driver.state()
        if kind == 'implausible_joint_positions':
            msg.position[2] = float(robot.q_max[2] + 0.5)
        elif kind == 'implausible_joint_velocities':
            msg.velocity[0] = 50.0
        elif kind == 'joint_effort_mismatches':
            msg.effort = [0.0, 1.0]
        elif kind == 'future_joint_states':
            msg.header.stamp = conversions.seconds_to_stamp(driver.t + 1e6)
        elif kind == 'backwards_joint_states':
            msg.header.stamp = conversions.seconds_to_stamp(driver.t - 0.5 * driver.dt)
        return msg

    kinds = ('implausible_joint_positions', 'implausible_joint_velocities',
             'joint_effort_mismatches', 'future_joint_states', 'backwards_joint_states')
    for k in range(50):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.send(driver.joints, bad(kinds[k % len(kinds)]), 'joint_states_received')
        driver.cycle()
    counters = controller.counters
    for kind in kinds:
        assert counters[kind] - before[kind] == 10, kind
    assert counters['rejected_joint_states'] == 0 and counters['watchdog_stops'] == 0
    # Refused, they changed nothing: the good states after each +1e6 s stamp were taken.
    check_commands(np.array(driver.commands), robot.qd_max, _step(driver), np.zeros(6))
    assert np.max(np.abs(driver.held)) > 0.1


def test_a_state_is_aged_by_its_stamp_not_by_when_it_arrives(graph: RosGraph) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller
    moving = driver.held.copy()
    # States that waited 0.2 s somewhere (a queue, a stalled driver) arrive now.
    for _ in range(5):
        old = driver.state()
        old.header.stamp = conversions.seconds_to_stamp(driver.t - 0.2)
        controller.input_guard.states_lost()  # not refused as backwards: only their age matters
        driver.send(driver.joints, old, 'joint_states_received')
        driver.cycle()
    assert controller.counters['watchdog_stops'] == 1
    ramp = np.array(driver.commands[-6:])
    expected = [moving]
    for _ in range(5):
        previous = expected[-1]
        expected.append(previous - np.clip(previous, -_step(driver), _step(driver)))
    np.testing.assert_allclose(ramp, np.array(expected), atol=1e-12)


def test_a_marker_at_1e300_is_refused_and_the_node_keeps_controlling(graph: RosGraph) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller
    markers = []
    for k, (x, diameter) in enumerate(((1e300, 0.2), (1e155, 0.2), (-1e308, 0.2),
                                       (0.5, 1e300), (25.0, 0.2))):
        marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START, 0.1), k,
                                                 conversions.seconds_to_stamp(driver.t), ns='huge')
        marker.pose.position.x = x
        marker.scale.x = marker.scale.y = marker.scale.z = diameter
        markers.append(marker)
    driver.send(driver.markers, MarkerArray(markers=markers),
                'obstacle_messages_received')
    for _ in range(20):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    counters = controller.counters
    assert counters['implausible_obstacles'] == 5 and counters['rejected_obstacles'] == 5
    assert counters['tick_exceptions'] == 0 and counters['callback_exceptions'] == 0
    assert controller.obstacles_held == 0
    robot = controller.controller.robot
    check_commands(np.array(driver.commands), robot.qd_max, _step(driver), np.zeros(6))


class RaisingSolver(HQPSolver):
    """The real solver, made to raise on the next ``failures`` calls (fault injection)."""

    failures = 0

    def solve(self, levels: list) -> Any:
        if self.failures > 0:
            self.failures -= 1
            raise RuntimeError('injected fault')
        return super().solve(levels)


def test_an_exception_in_a_tick_is_counted_the_arm_ramps_to_rest_and_control_resumes(
        graph: RosGraph) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller
    solver = RaisingSolver(6, max_iterations=100)
    controller.controller.solver = solver
    solver.failures = 3
    moving = driver.held.copy()
    for _ in range(80):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    counters = controller.counters
    assert counters['tick_exceptions'] == 3 and counters['unsafe_outputs'] == 0
    commands = np.array(driver.commands)
    robot = controller.controller.robot
    check_commands(commands, robot.qd_max, _step(driver), np.zeros(6))
    after = commands[-80:]
    rest = int(np.ceil(np.max(np.abs(moving)) / _step(driver)))
    # Ramped to rest at the bound (one command per period), then control resumed.
    np.testing.assert_array_equal(after[rest - 1], np.zeros(6))
    assert np.all(np.abs(after[:rest - 1]).max(axis=1) > 0.0)
    assert np.max(np.abs(after[-1])) > 0.05, 'control did not resume'


@pytest.mark.parametrize('bad', ['nan', 'too fast', 'a jump'])
def test_an_unsafe_core_output_is_never_sent_counted_and_ramped_instead(
        graph: RosGraph, bad: str) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller
    robot = controller.controller.robot
    core = controller.controller

    class UnsafeCore(type(core)):
        """The core, but its next outputs break the node's last check (the core's own never do)."""

        unsafe = 3

        def step(self, *args: Any, **kwargs: Any) -> Any:
            output = super().step(*args, **kwargs)
            if self.unsafe:
                self.unsafe -= 1
                command = np.array(output.command, dtype=float)
                if bad == 'nan':
                    command[0] = math.nan
                elif bad == 'too fast':
                    command[1] = 2.0 * robot.qd_max[1]
                else:
                    command[2] += 10.0 * _step(driver)
                output.command = command
            return output

    core.__class__ = UnsafeCore
    moving = driver.held.copy()
    for _ in range(3):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    assert controller.counters['unsafe_outputs'] == 3
    commands = np.array(driver.commands)
    check_commands(commands, robot.qd_max, _step(driver), np.zeros(6))
    # What was sent instead: the watchdog's ramp towards zero, one step per period.
    expected = moving
    for command in commands[-3:]:
        expected = expected - np.clip(expected, -_step(driver), _step(driver))
        np.testing.assert_allclose(command, expected, atol=1e-12)


def test_an_exception_in_a_callback_is_counted_and_the_node_keeps_running(
        graph: RosGraph) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller

    class RaisingTracker(type(controller.obstacle_tracker)):
        def apply_records(self, markers: Any, now: float) -> list[str]:
            raise KeyError('injected fault')

    controller.obstacle_tracker.__class__ = RaisingTracker
    marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START + 0.5, 0.1), 0,
                                             conversions.seconds_to_stamp(driver.t))
    driver.send(driver.markers, MarkerArray(markers=[marker]),
                'obstacle_messages_received')
    for _ in range(80):
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    assert controller.counters['callback_exceptions'] == 1
    robot = controller.controller.robot
    commands = np.array(driver.commands)
    check_commands(commands, robot.qd_max, _step(driver), np.zeros(6))
    assert np.any(np.all(commands[-80:] == 0.0, axis=1)), 'the arm was not brought to rest'
    assert np.max(np.abs(commands[-1])) > 0.05, 'control did not resume'


def _parameter_msg(name: str, type_id: int) -> ParameterMsg:
    msg = ParameterMsg(name=name)
    msg.value.type = type_id
    return msg


def test_malformed_unknown_and_fixed_parameter_requests_are_refused_and_counted(
        graph: RosGraph) -> None:
    controller = graph.controller(sim_time=False)
    user = graph.user(sim_time=False)
    client = user.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=30.0)
    requests = [
        [_parameter_msg('state_timeout', 10)],
        [_parameter_msg('state_timeout', 200)],
        [Parameter('no_such_parameter', value=1.0).to_parameter_msg()],
        [Parameter('use_sim_time', value=True).to_parameter_msg()],
        [Parameter('state_timeout', value=-1.0).to_parameter_msg()],
    ]
    for parameters in requests:
        future = client.call_async(SetParameters.Request(parameters=parameters))
        assert graph.spin_until(future.done, 30.0), 'the parameter service did not answer'
        (result,) = future.result().results
        assert not result.successful and result.reason
    counters = controller.counters
    assert counters['malformed_parameter_requests'] == 2
    assert counters['unknown_parameters'] == 1
    assert counters['refused_parameters'] == 5
    assert controller.get_parameter('use_sim_time').value is False
    # In process too: use_sim_time is read-only after start.
    (result,) = controller.set_parameters([Parameter('use_sim_time', value=True)])
    assert not result.successful and controller.counters['refused_parameters'] == 6
    # Still serving: a good request is taken.
    future = client.call_async(SetParameters.Request(parameters=[
        Parameter('state_timeout', value=0.08).to_parameter_msg()]))
    assert graph.spin_until(future.done, 30.0) and future.result().results[0].successful
    assert controller.get_parameter('state_timeout').value == 0.08
    assert controller.live_parameters['state_timeout'] == 0.08, 'the tick would not see the change'
    assert graph.spin_until(lambda: user.count('malformed_parameter_requests') == 2, 30.0)


def test_a_second_joint_state_publisher_is_warned(graph: RosGraph) -> None:
    driver = _moving_driver(graph, ticks=5)
    controller = driver.controller
    user = graph.user()
    assert controller.counters['other_joint_state_publishers'] == 0
    second = user.create_publisher(JointState, '/joint_states', 10)
    assert graph.spin_until(lambda: controller.count_publishers('/joint_states') == 2, 30.0)
    for _ in range(110):  # the graph is looked at once a second (of the node clock)
        driver.send(driver.joints, driver.state(), 'joint_states_received')
        driver.cycle()
    assert controller.counters['other_joint_state_publishers'] == 1
    assert controller.counters['other_joint_state_publisher_detections'] == 1
    assert graph.spin_until(lambda: user.status and user.status[-1].level == DiagnosticStatus.WARN
                            and '/joint_states' in user.status[-1].message, 30.0)
    user.destroy_publisher(second)


@pytest.mark.parametrize('report', ['no velocities', 'true velocities'])
def test_after_start_the_first_command_continues_what_the_arm_does(graph: RosGraph,
                                                                   report: str) -> None:
    controller = graph.controller(mode='attractor')
    driver = graph.add(ClockDriver(graph, controller, Q0))
    # The driver still holds the command of a controller that died.
    driver.held = np.array([0.4, -0.3, 0.2, 0.0, 0.1, -0.4])
    velocity = [] if report == 'no velocities' else None
    waited = 0
    while not controller.velocities_known:
        assert waited < 5, 'never controlled'
        msg = driver.state(velocity)
        driver.send(driver.joints, msg, 'joint_states_received')
        driver.cycle(expect_command=False)
        driver.q = driver.q + driver.held * driver.dt
        waited += 1
    driver.send(driver.joints, driver.state(velocity), 'joint_states_received')
    first = driver.cycle()
    held = np.array([0.4, -0.3, 0.2, 0.0, 0.1, -0.4])
    assert np.all(np.abs(first - held) <= _step(driver) + 1e-6), first
    assert controller.counters['inconsistent_joint_velocities'] == 0


def test_spoofed_velocities_are_refused_or_never_controlled_from(graph: RosGraph) -> None:
    controller = graph.controller(mode='attractor')
    driver = graph.add(ClockDriver(graph, controller, Q0))
    driver.held = np.array([0.4, -0.3, 0.2, 0.0, 0.1, -0.4])
    for k in range(10):
        lie = np.full(6, 50.0) if k % 2 else np.array([2.0, 2.0, -2.0, 2.0, -2.0, 2.0])
        driver.send(driver.joints, driver.state(lie), 'joint_states_received')
        driver.cycle(expect_command=False)
        driver.q = driver.q + driver.held * driver.dt
    counters = controller.counters
    assert counters['implausible_joint_velocities'] == 5
    assert counters['inconsistent_joint_velocities'] >= 3
    assert not driver.commands and not controller.velocities_known


def test_at_rest_after_start_the_controller_commands_zero(graph: RosGraph) -> None:
    controller = graph.controller(mode='attractor')
    driver = graph.add(ClockDriver(graph, controller, Q0))
    driver.send(driver.joints, driver.state(), 'joint_states_received')
    assert np.all(driver.cycle() == 0.0)
    driver.send(driver.joints, driver.state(), 'joint_states_received')
    driver.cycle()
    assert controller.velocities_known


def test_an_oversize_marker_array_is_cut_before_it_is_read(graph: RosGraph) -> None:
    driver = _moving_driver(graph)
    controller = driver.controller
    stamp = conversions.seconds_to_stamp(driver.t)
    far = [conversions.ellipsoid_to_marker(Ellipsoid.sphere([5.0, 0.01 * k, 3.0], 0.05), k, stamp,
                                           ns='crowd') for k in range(1000)]
    driver.send(driver.markers, MarkerArray(markers=far), 'obstacle_messages_received')
    counters = controller.counters
    assert counters['oversize_marker_arrays'] == 1
    assert counters['obstacle_markers_capped'] == 1000 - MAX_MARKERS_PER_MESSAGE
    assert controller.obstacles_held == MAX_MARKERS_PER_MESSAGE


def test_on_wall_time_the_loop_thread_takes_the_joint_states_no_executor_runs_them(
        graph: RosGraph) -> None:
    # A flood of states must not wake the executor (each wake-up is Python holding the GIL the
    # loop needs): the subscription is left out of every executor's wait set, and the loop
    # thread takes the newest state itself, so the controller works with no executor at all.
    controller = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    graph.executor.remove_node(controller)
    (states,) = [s for s in controller.subscriptions if s.topic_name == '/joint_states']
    assert not graph.executor.can_execute(states)
    names = list(controller.controller.robot.joint_names)
    published = [0]

    def fed() -> bool:
        for _ in range(20):
            user.joint_pub.publish(conversions.arrays_to_joint_state(
                names, np.array(Q0), np.zeros(6), user.stamp()))
            published[0] += 1
        return len(user.commands) > 20 and controller.counters['joint_states_received'] > 5

    assert graph.spin_until(fed, 60.0), 'no states taken or no commands without an executor'
    assert controller.velocities_known and controller.counters['rejected_joint_states'] == 0
    robot = controller.controller.robot
    check_commands(np.array([c for _, c in user.commands]), robot.qd_max,
                   robot.qdd_max[0] * controller.controller.dt, np.zeros(6))
    # Fewer taken than sent (one per tick): the rest were superseded, and counted so.
    counters = controller.counters
    assert counters['joint_states_received'] < published[0]
    assert counters['superseded_joint_states'] > 0


def test_read_marker_array_reads_exactly_the_fields_of_the_first_markers() -> None:
    rng = np.random.default_rng(4)
    markers = []
    for k in range(40):
        stamp = conversions.Time(sec=k, nanosec=int(rng.integers(10**9)))
        marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere(rng.normal(size=3), 0.1), k,
                                                 stamp, ns='n' * int(rng.integers(0, 6)),
                                                 frame_id=('base_link', '', 'wörld')[k % 3])
        marker.id = int(rng.integers(-2**31, 2**31))
        marker.type = int(rng.choice([conversions.Marker.SPHERE, conversions.Marker.CUBE]))
        marker.action = int(rng.choice([conversions.Marker.ADD, conversions.Marker.DELETE,
                                        conversions.Marker.DELETEALL, 7]))
        marker.pose.orientation.x = float(rng.normal())
        marker.scale.y = float(rng.choice([0.3, -1.0, math.nan, 1e300]))
        marker.lifetime = conversions.Duration(sec=int(rng.integers(3)),
                                               nanosec=int(rng.integers(10**9)))
        marker.points = [conversions.Point(x=float(i)) for i in range(int(rng.integers(0, 3)))]
        marker.text = 't' * int(rng.integers(0, 9))
        marker.texture.data = bytes(int(rng.integers(0, 5)))
        marker.mesh_file.data = bytes(int(rng.integers(0, 7)))
        marker.frame_locked = bool(rng.integers(2))
        markers.append(marker)
    data = serialize_message(MarkerArray(markers=markers))
    everything = conversions.marker_records(MarkerArray(markers=markers))
    for keep in (0, 1, 13, 39, 40, 100):
        records, total = read_marker_array(data, keep)
        assert total == 40
        # NaN != NaN: compared by their text.
        assert repr(records) == repr(everything[:keep])
    with pytest.raises(ValueError):
        read_marker_array(data[:200], 5)
    with pytest.raises(ValueError):
        read_marker_array(b'\x01\x00\x00\x00' + data[4:], 5)


def test_a_restarted_dmp_node_resumes_the_current_goal(graph: RosGraph) -> None:
    user = graph.user(sim_time=False)
    params = config_parameters('dmp_generator')
    params.update({'demo': 'minimum_jerk', 'demo_duration': 1.0, 'tau': 1.0})
    feedback = user.create_publisher(conversions.PoseStamped, '/hqp/end_effector', 10)
    targets: list[np.ndarray] = []
    user.create_subscription(conversions.MultiDOFJointTrajectory, '/dmp/target',
                             lambda m: targets.append(conversions.msg_to_target(m)[0]), 100)
    # The goal is given before the DMP node exists (or while it restarts).
    user.send_goal(GOAL)
    from hqp_dmp_ros.dmp_node import DmpNode
    dmp = graph.add(DmpNode(context=graph.context, parameter_overrides=override_list(params)))

    def fed() -> bool:
        feedback.publish(conversions.arrays_to_pose(START, None, user.stamp()))
        return len(targets) > 5

    assert graph.spin_until(fed, 20.0), 'the DMP node did not pick up the current goal'
    np.testing.assert_allclose(dmp.generator.goal, GOAL, atol=1e-9)
    assert user.goal_pub.qos_profile == GOAL_QOS


Run = tuple[list[tuple[float, np.ndarray]], float, str, int]


def _driver_process_run(signal_number: int) -> Run:
    """Run the controller executable against a driver here; signal it once the arm moves."""
    graph = RosGraph()
    config = os.path.join(ROOT, 'config', 'controller.yaml')
    script = os.path.join(os.path.dirname(sys.executable), 'controller')
    process = subprocess.Popen(
        [script, '--ros-args', '--params-file', config, '-p', 'mode:=attractor',
         '-p', 'state_timeout:=0.5'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    try:
        user = graph.user(sim_time=False)
        names = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
                 'wrist_2_joint', 'wrist_3_joint']
        state = {'q': np.array(Q0), 'held': np.zeros(6), 't': time.monotonic()}

        def drive() -> None:
            now = time.monotonic()
            if user.commands:
                state['held'] = user.commands[-1][1]
            state['q'] = state['q'] + state['held'] * (now - state['t'])
            state['t'] = now
            user.joint_pub.publish(conversions.arrays_to_joint_state(
                names, state['q'], state['held'], user.stamp()))

        user.create_timer(0.008, drive)
        assert graph.spin_until(lambda: len(user.commands) > 3, 90.0), 'the controller is mute'
        assert graph.spin_until(lambda: user.goal_pub.get_subscription_count() > 0, 30.0)
        user.send_goal(GOAL)
        assert graph.spin_until(lambda: np.max(np.abs(user.commands[-1][1])) > 0.3, 30.0)
        signalled = user.now()
        process.send_signal(signal_number)
        assert graph.spin_until(lambda: process.poll() is not None, 30.0), 'did not exit'
        # The process waited for the zero to be acknowledged: it is in this reader's queue.
        graph.spin_until(lambda: not np.any(user.commands[-1][1]), 30.0)
        output = process.stdout.read()
        return list(user.commands), signalled, output, process.returncode
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        graph.close()


@pytest.mark.parametrize('signal_number', [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_ramp_the_arm_to_zero_before_the_controller_exits(
        signal_number: int) -> None:
    commands, signalled, output, code = _driver_process_run(signal_number)
    assert code == 0, output
    assert 'context is invalid' not in output and 'Traceback' not in output, output
    values = np.array([c for _, c in commands])
    step = 5.0 / 100.0
    check_commands(values, np.array([2.094, 2.094, 3.1416, 3.1416, 3.1416, 3.1416]), step)
    times = np.array([t for t, _ in commands])
    after = values[times >= signalled]
    assert np.all(values[-1] == 0.0), 'the last command is not zero'
    assert np.max(np.abs(after[0])) > 0.2, 'nothing was moving when the signal came'
    assert 'ramping the arm to zero' in output
    assert math.isfinite(float(np.max(np.abs(after))))


def _fifo_threads() -> list[tuple[int, int]]:
    """(thread id, priority) of this process's threads under SCHED_FIFO."""
    found = []
    for task in os.listdir('/proc/self/task'):
        try:
            if os.sched_getscheduler(int(task)) == os.SCHED_FIFO:
                found.append((int(task), os.sched_getparam(int(task)).sched_priority))
        except OSError:
            pass  # the thread ended meanwhile
    return found


def test_loop_priority_puts_the_control_loop_thread_alone_under_sched_fifo(
        graph: RosGraph) -> None:
    if os.geteuid() != 0:
        pytest.skip('SCHED_FIFO needs CAP_SYS_NICE')
    assert _fifo_threads() == []
    controller = graph.controller(sim_time=False, mode='attractor', loop_priority=3)
    user = graph.user(sim_time=False)
    names = list(controller.controller.robot.joint_names)
    user.create_timer(0.008, lambda: user.joint_pub.publish(conversions.arrays_to_joint_state(
        names, np.array(Q0), np.zeros(6), user.stamp())))
    assert graph.spin_until(lambda: len(_fifo_threads()) == 1 and len(user.commands) > 20, 60.0)
    ((_, priority),) = _fifo_threads()
    assert priority == 3 and len(os.listdir('/proc/self/task')) > 1
    graph.remove(controller)
    assert _fifo_threads() == [], 'the loop thread outlived its node'
