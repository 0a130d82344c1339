"""``hqp-dmp run SCENARIO``: the whole graph in one process, in lockstep, recorded, summarised.

One executor (``hqp_dmp.executor.LockstepExecutor``) spins, in this order, the sim bridge
(lockstep: sim time advances one control period per command), the controller, the DMP generator,
a scenario *user* node that publishes the scenario's goals and obstacles on ``/goal`` and
``/obstacles`` at their sim times as a user would, a monitor that listens to the topics for the
summary, and the MCAP recorder. Every node but the sim bridge runs on ``/clock``. The run ends
when sim time reaches the duration. Nothing in a run depends on wall time: the messages already
published when the graph is built (the sim bridge's initial state) are served before its first
period, whatever the time the graph took to build; the bridge's republish of its state for late
joiners (``lockstep_kick``) is put out of reach, as a machine stall would otherwise insert one;
and the nodes have no parameter services (nobody outside sets them; each wait has fewer
entities).

``direct=True`` (``hqp-dmp run --direct``) runs the same nodes in the same order without DDS:
messages are handed over in memory and one loop serves the callbacks (``hqp_dmp.direct``); it
gives the same commands, several times faster, for campaigns. The recording then goes through the
same recorder node and MCAP writer, fed in memory.

The summary is measured on the topics, with the sim's ground truth where there is one: goal error
(tool0 of the simulation against the last goal), minimum clearance and contacts
(``/sim/clearance``, ``/sim/contacts``), max |q̇|/limit per joint (``/joint_states`` against
the controller's velocity bounds: ``velocity_limits`` times ``velocity_scale``), safe exits and
solver time percentiles (``/hqp/status``), the real-time factor (sim seconds per wall second),
the CPU time of the loop (``cpu_time_s``), the median and p99 wall time between successive
commands (``cycle_wall_ms_p50``, ``cycle_wall_ms_p99``) and, in direct mode, the wall time in
each node's callbacks (``node_time_s``).
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import os
import sys
from threading import Event
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from hqp_controller.robot_description import DEFAULT_ROBOT
from hqp_dmp import metrics
from hqp_dmp.direct import Bus, direct_class, DirectLoop
from hqp_dmp.executor import LockstepExecutor, OrderedExecutor
from hqp_dmp.run_metadata import describe_run
from hqp_dmp.scenario import node_parameters, resolve, Scenario, ScenarioError, ScenarioObstacle
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC, ControllerNode
from hqp_dmp_ros.dmp_node import DmpNode
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.qos import GOAL_QOS
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
from hqp_dmp_ros.stop_signal import StopSignal
from hqp_dmp_ros.tf_publisher import live_tf_nodes
import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String, UInt32
from visualization_msgs.msg import MarkerArray

#: A static obstacle is published again this often (s of sim time), as a perception system
#: would, so that a node started late still learns of it.
STATIC_REPUBLISH = 1.0
_SIM_TIME = [Parameter('use_sim_time', value=True)]
#: The sim bridge's ``lockstep_kick`` in a run (s): its maximum (see ``run``).
LOCKSTEP_KICK = 60.0
#: The executors ``run`` can serve the DDS graph with (``lockstep`` is not an rclpy one).
EXECUTORS = {'lockstep': LockstepExecutor, 'rclpy': OrderedExecutor, 'events': EventsExecutor}


class ScenarioUser(Node):
    """Publishes a scenario's goals and obstacles at their sim times, on the user's topics.

    Moving obstacles are published every control period (their velocity is what the receivers
    estimate from successive stamped poses); static ones when they appear and every
    ``STATIC_REPUBLISH`` s; a vanishing one gets a DELETE. ``ground_truth``, when given, is
    called with the obstacles present whenever that set or one of their velocities changes, so
    that the simulation moves them exactly instead of following the markers.
    """

    def __init__(self, scenario: Scenario, period: float,
                 ground_truth: Callable[[list[ScenarioObstacle]], None] | None = None,
                 **kwargs: Any) -> None:
        """Create the node; ``period`` is the publishing period (s of sim time)."""
        super().__init__('scenario_user', parameter_overrides=list(_SIM_TIME), **kwargs)
        self._scenario = scenario
        self._ground_truth = ground_truth
        self._truth: tuple | None = None
        self._goal_pub = self.create_publisher(PointStamped, '/goal', GOAL_QOS)
        self._obstacle_pub = self.create_publisher(MarkerArray, '/obstacles', 10)
        self._goals_sent = 0
        self._published: dict[int, float] = {}
        self._deleted: set[int] = set()
        self._moving = [o.moving for o in scenario.obstacles]
        self.create_timer(period, self._on_tick)

    def _on_tick(self) -> None:
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        stamp = now.to_msg()
        goals = self._scenario.goals
        while self._goals_sent < len(goals) and goals[self._goals_sent].t <= t + 1e-9:
            goal = goals[self._goals_sent]
            self._goal_pub.publish(conversions.array_to_point(goal.position, stamp))
            self.get_logger().info(f'{t:.2f} s: goal {goal.position.tolist()}')
            self._goals_sent += 1
        markers = MarkerArray()
        # Each obstacle is evaluated at most once per tick (an Ellipsoid validates itself).
        evaluated: dict[int, Any] = {}
        present = []
        for obstacle, moving in zip(self._scenario.obstacles, self._moving):
            i = obstacle.marker_id
            if obstacle.present(t + 1e-9):
                present.append(obstacle)
                last = self._published.get(i)
                if last is None or moving or t - last >= STATIC_REPUBLISH - 1e-9:
                    if last is None:
                        self.get_logger().info(f'{t:.2f} s: obstacle {obstacle.name!r} appears')
                    evaluated[i] = obstacle.at(t)
                    markers.markers.append(conversions.ellipsoid_to_marker(
                        evaluated[i], i, stamp, ns='scenario'))
                    self._published[i] = t
            elif i in self._published and i not in self._deleted:
                self.get_logger().info(f'{t:.2f} s: obstacle {obstacle.name!r} vanishes')
                markers.markers.append(conversions.delete_marker('scenario', i, stamp))
                self._deleted.add(i)
        if markers.markers:
            self._obstacle_pub.publish(markers)
        if self._ground_truth is not None:
            truth = tuple((o.marker_id, self._velocity(o, t, evaluated)) for o in present)
            if truth != self._truth:
                self._ground_truth(present)
                self._truth = truth

    @staticmethod
    def _velocity(obstacle: ScenarioObstacle, t: float, evaluated: dict[int, Any]
                  ) -> tuple[float, ...]:
        """Return the velocity (m/s) of a present obstacle at ``t`` (``obstacle.at(t)``'s)."""
        if len(obstacle.keyframes) == 1:
            # As ScenarioObstacle.at, with no Ellipsoid to build.
            return tuple(obstacle.velocity.tolist()) if t >= obstacle.appear else (0.0,) * 3
        done = evaluated.get(obstacle.marker_id)
        return tuple((obstacle.at(t) if done is None else done).velocity.tolist())


@dataclass
class RunMonitor:
    """What the summary needs, gathered from the topics by a listening node.

    Attributes:
        commands: (sim time s, command (6,) rad/s) per received command.
        command_wall: steady-clock time (s, ``time.perf_counter``) of each received command.
        clearance: min ground-truth clearance seen, m.
        contact_steps: published states with at least one robot contact (``/sim/contacts``:
            obstacles, environment and self contacts).
        max_contacts: most contacts (pairs of bodies) at once.
        contacts_by_pair: ``robot|other`` -> states in which that pair touched
            (``/sim/contact_pairs``).
        environment_contact_steps: states with a contact with the pedestal, floor or table.
        self_contact_steps: states with a contact between two links of the robot.
        blocked_by: every obstacle ``/hqp/status`` reported the arm blocked by.
        qd_ratio: (n,) max |q̇| / limit per joint over ``/joint_states``.
        solve_us: solver time per tick from ``/hqp/status``, µs.
        status: the last status key/values.
        status_message: the last status message.
        status_level: the last status level (DiagnosticStatus OK 0, WARN 1, ERROR 2).
        blocked_ticks: status messages that said the arm is blocked (``blocked`` in the message
            or a non-empty ``blocked_by`` value).
        watchdog_events: status messages whose watchdog was not ok.
        last_q: (6,) rad, the last ``/joint_states`` positions (the goal error's tool0).
        goal_distances: (sim time s, ``goal_distance`` m) of each status that has one.
    """

    commands: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)
    command_wall: list[float] = field(default_factory=list)
    clearance: float = math.inf
    contact_steps: int = 0
    max_contacts: int = 0
    contacts_by_pair: dict[str, int] = field(default_factory=dict)
    environment_contact_steps: int = 0
    self_contact_steps: int = 0
    blocked_by: list[str] = field(default_factory=list)
    qd_ratio: np.ndarray = field(default_factory=lambda: np.zeros(6))
    solve_us: list[float] = field(default_factory=list)
    status: dict[str, str] = field(default_factory=dict)
    status_message: str = ''
    status_level: int = 0
    blocked_ticks: int = 0
    watchdog_events: int = 0
    last_q: np.ndarray | None = None
    goal_distances: list[tuple[float, float]] = field(default_factory=list)

    def approach(self, seconds: float = 1.0) -> float | None:
        """How much closer to the goal (m) the last ``seconds`` of statuses got; None if unknown.

        Positive for an arm still approaching when the run ended.
        """
        samples = [(t, d) for t, d in self.goal_distances if math.isfinite(d)]
        if not samples or samples[-1][0] - samples[0][0] < seconds:
            return None
        end, last = samples[-1]
        before = next(d for t, d in reversed(samples) if t <= end - seconds)
        return before - last

    @property
    def blocked(self) -> bool:
        """Whether the last status said the arm is blocked."""
        return _says_blocked(self.status_message, self.status)

    def attach(self, node: Node, joint_names: list[str], qd_max: np.ndarray) -> None:
        """Subscribe ``node`` to the topics measured."""
        self.qd_ratio = np.zeros(len(joint_names))

        def on_command(msg: Float64MultiArray) -> None:
            t = node.get_clock().now().nanoseconds * 1e-9
            self.commands.append((t, tuple(msg.data)))
            self.command_wall.append(time.perf_counter())

        def on_clearance(msg: Float64) -> None:
            self.clearance = min(self.clearance, msg.data)

        def on_contacts(msg: UInt32) -> None:
            self.contact_steps += msg.data > 0
            self.max_contacts = max(self.max_contacts, msg.data)

        def on_pairs(msg: String) -> None:
            pairs = json.loads(msg.data)
            for pair in pairs:
                key = f'{pair["robot"]}|{pair["other"]}'
                self.contacts_by_pair[key] = self.contacts_by_pair.get(key, 0) + 1
            kinds = {pair['kind'] for pair in pairs}
            self.environment_contact_steps += 'environment' in kinds
            self.self_contact_steps += 'self' in kinds

        def on_joints(msg: JointState) -> None:
            self.last_q, qdot = conversions.joint_state_to_arrays(msg, joint_names)
            if qdot is not None:
                self.qd_ratio = np.maximum(self.qd_ratio, np.abs(qdot) / qd_max)

        def on_status(msg: DiagnosticArray) -> None:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                self.status = values
                self.status_message = status.message
                self.status_level = ord(status.level)  # a byte field
                self.blocked_ticks += _says_blocked(status.message, values)
                if 'solve_time_us' in values and values.get('watchdog') == 'ok':
                    self.solve_us.append(float(values['solve_time_us']))
                if values.get('watchdog', 'ok') != 'ok':
                    self.watchdog_events += 1
                distance = _number(values.get('goal_distance', ''))
                if distance is not None:
                    t = node.get_clock().now().nanoseconds * 1e-9
                    self.goal_distances.append((t, distance))
                blocked = values.get('blocked_by', '')
                if blocked and blocked not in self.blocked_by:
                    self.blocked_by.append(blocked)

        node.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_command, 100)
        node.create_subscription(Float64, '/sim/clearance', on_clearance, 100)
        node.create_subscription(UInt32, '/sim/contacts', on_contacts, 100)
        node.create_subscription(String, '/sim/contact_pairs', on_pairs, 100)
        node.create_subscription(JointState, '/joint_states', on_joints, 100)
        node.create_subscription(DiagnosticArray, '/hqp/status', on_status, 100)


def _number(text: str) -> float | None:
    """``text`` as a float, None when it is not a number."""
    try:
        return float(text)
    except ValueError:
        return None


def _says_blocked(message: str, values: dict[str, str]) -> bool:
    """Whether a controller status reports the arm blocked by an obstacle."""
    return 'blocked' in message.lower() or bool(values.get('blocked_by', '').strip())


def _make_recorder(path: str, make: Callable[..., Node], described: str = '',
                   robot: str = DEFAULT_ROBOT) -> Node | None:
    try:
        from hqp_dmp_ros.recorder import Recorder
    except ImportError:
        return None
    return make(Recorder, parameter_overrides=list(_SIM_TIME) + [
        Parameter('output', value=path), Parameter('run_metadata', value=described),
        Parameter('robot', value=robot)])


def run(scenario: Scenario, out_dir: str | None = None, record: bool = True,
        duration: float | None = None, wall_timeout: float | None = None,
        direct: bool = False, executor: str = 'lockstep', stop: Event | None = None
        ) -> dict[str, Any]:
    """Run ``scenario`` in lockstep and return its summary (see the module docstring).

    Args:
        scenario: what to run.
        out_dir: where the recording and ``summary.json`` go; nothing is written when None.
        record: record the run to the bag folder ``out_dir`` (``<out_dir name>_0.mcap``).
        duration: sim seconds to run instead of the scenario's duration.
        wall_timeout: give up after this many wall seconds (default: 20 s + 20 × duration).
        direct: run in DIRECT mode (in memory, one loop; ``hqp_dmp.direct``) instead of over
            DDS.
        executor: what serves the DDS graph: ``lockstep`` (``LockstepExecutor``), ``rclpy``
            (rclpy's own executor in a fixed node order, ``OrderedExecutor``: the path before
            ``LockstepExecutor``) or ``events`` (``rclpy.experimental.EventsExecutor``: the same
            commands here, but served in arrival order, not node order; without recording, as
            rclpy 7.1.6's fails with ``SystemError`` on the recorder); the last two for
            benchmarks. Unused in direct mode.
        stop: once set, end the run early (a signal), summary and recording still written.

    Returns:
        The summary as plain data; ``commands`` holds every command with its sim time.
    """
    duration = scenario.duration if duration is None else float(duration)
    wall_timeout = 20.0 + 20.0 * duration if wall_timeout is None else wall_timeout
    params = {name: node_parameters(scenario, name)
              for name in ('controller', 'dmp_generator', 'sim_bridge')}
    params['sim_bridge']['lockstep'] = True
    # The scenario knows how its obstacles move: the ground truth follows that, not the markers.
    params['sim_bridge']['obstacle_source'] = 'scripted'
    # All subscribers are here from the start, so the bridge's republish of the last state after
    # lockstep_kick wall seconds without a command (for late joiners) is not needed; it is put
    # out of reach because a machine stall that long would insert a state between a command
    # and the next tick, and change the run.
    params['sim_bridge']['lockstep_kick'] = LOCKSTEP_KICK
    period = 1.0 / float(params['controller'].get('rate', 100.0))
    params['sim_bridge']['control_period'] = period
    if executor not in EXECUTORS:
        raise ValueError(f'executor must be one of {sorted(EXECUTORS)}, got {executor!r}')
    rclpy_executor = executor != 'lockstep' and not direct
    if rclpy_executor and executor == 'events' and record and out_dir:
        raise ValueError("executor 'events' cannot record: rclpy 7.1.6's EventsExecutor fails "
                         'with SystemError on the recorder')
    context = Context()
    rclpy.init(args=[], context=context)
    bus = Bus() if direct else None

    def make(cls: type, *args: Any, **kwargs: Any) -> Node:
        # Nobody sets parameters of this in-process graph from outside: without the six
        # parameter services per node, each wait has 36 fewer entities.
        kwargs.update(context=context, start_parameter_services=rclpy_executor)
        if bus is None:
            return cls(*args, **kwargs)
        return direct_class(cls)(*args, bus=bus, **kwargs)

    nodes: list[Node] = []
    recorder = None
    try:
        controller = make(ControllerNode, parameter_overrides=override_list(
            params['controller']) + _SIM_TIME)
        nodes.append(controller)
        dmp = make(DmpNode, parameter_overrides=override_list(
            params['dmp_generator']) + _SIM_TIME)
        nodes.append(dmp)
        simulated: list[SimBridgeNode] = []

        def ground_truth(present: list[ScenarioObstacle]) -> None:
            sim_node = simulated[0]
            sim_node.set_scripted_obstacles([o.at(sim_node.sim_time) for o in present])

        nodes.append(make(ScenarioUser, scenario, period, ground_truth))
        listener = make(Node, 'run_monitor', parameter_overrides=list(_SIM_TIME))
        nodes.append(listener)
        if not direct:
            # A live /tf where tf2_msgs exists; the in-memory bus carries the run's own topics.
            nodes += live_tf_nodes(context=context, parameter_overrides=list(_SIM_TIME) + [
                Parameter('robot', value=scenario.robot)])
        monitor = RunMonitor()
        robot = controller.controller.robot
        monitor.attach(listener, list(robot.joint_names), np.asarray(robot.qd_max))
        if record and out_dir:
            os.makedirs(out_dir, exist_ok=True)
            recorder = _make_recorder(out_dir, make, json.dumps(describe_run(
                scenario.name, scenario.source, params)), scenario.robot)
            if recorder is not None:
                nodes.append(recorder)
        sim = make(SimBridgeNode, parameter_overrides=override_list(params['sim_bridge']))
        simulated.append(sim)
        nodes.insert(0, sim)
        if recorder is not None:
            _wait_for_recorder(recorder)
        end_ns = int(round(duration * 1e9))
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        started = wall.now()
        cpu_started = time.process_time()

        def finished() -> bool:
            return sim.sim_time * 1e9 >= end_ns - 1 or (stop is not None and stop.is_set())

        if rclpy_executor:
            stalled = _spin_rclpy(EXECUTORS[executor](context=context), nodes, finished,
                                  wall_timeout)
        else:
            loop = DirectLoop(bus, nodes) if bus is not None else LockstepExecutor(
                context=context)
            if bus is None:
                for node in nodes:
                    loop.add_node(node)
            loop.drain()
            stalled = loop.spin_until(finished, wall_timeout)
        wall_s = (wall.now() - started).nanoseconds * 1e-9
        summary = _summary(scenario, sim, monitor, wall_s, stalled, period)
        summary['cpu_time_s'] = time.process_time() - cpu_started
        summary['stopped'] = stop is not None and stop.is_set()
        if bus is not None:
            summary['node_time_s'] = dict(loop.node_time)
        if recorder is not None:
            summary['recording'] = recorder.close()
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
        with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
            json.dump({k: _json_value(v) for k, v in summary.items() if k != 'commands'},
                      stream, indent=2)
    return summary


def _spin_rclpy(executor: Executor, nodes: list[Node], finished: Callable[[], bool],
                wall_timeout: float) -> bool:
    """Spin ``nodes`` with an rclpy executor until ``finished()``; True: stalled."""
    for node in nodes:
        executor.add_node(node)
    wall = Clock(clock_type=ClockType.STEADY_TIME)
    started = wall.now()
    while not finished():
        executor.spin_once(timeout_sec=0.1)
        if (wall.now() - started).nanoseconds * 1e-9 > wall_timeout:
            return True
    return False


def _wait_for_recorder(recorder: Node, timeout: float = 3.0) -> None:
    """Wait until the recorder has subscribed to the graph's topics (discovery is async)."""
    wanted = {'/joint_states', COMMAND_TOPIC, '/hqp/status', '/dmp/target', '/goal',
              '/obstacles', '/clock'}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not wanted <= set(recorder.subscribed_topics):
        recorder.discover()
        time.sleep(0.02)


def _summary(scenario: Scenario, sim: SimBridgeNode, monitor: RunMonitor, wall_s: float,
             stalled: bool, period: float) -> dict[str, Any]:
    position, _ = sim.sim.tool0_pose()
    goal = scenario.goals[-1].position if scenario.goals else None
    solve = np.asarray(monitor.solve_us) if monitor.solve_us else np.full(1, math.nan)
    cycles = np.diff(monitor.command_wall) * 1e3 if len(monitor.command_wall) > 1 else \
        np.full(1, math.nan)
    sim_s = sim.sim_time
    return {
        'scenario': scenario.name,
        'sim_time_s': sim_s,
        'wall_time_s': wall_s,
        'real_time_factor': sim_s / wall_s if wall_s > 0 else math.inf,
        'stalled': stalled,
        'commands': monitor.commands,
        'command_count': len(monitor.commands),
        'command_rate_hz': _rate([t for t, _ in monitor.commands]),
        'end_effector': [float(v) for v in position],
        'goal': None if goal is None else [float(v) for v in goal],
        'goal_error_m': metrics.goal_error(monitor.last_q, goal, sim.sim.description),
        'min_clearance_m': monitor.clearance,
        'contact_steps': monitor.contact_steps,
        'max_contacts': monitor.max_contacts,
        'contacts_by_pair': dict(monitor.contacts_by_pair),
        'environment_contact_steps': monitor.environment_contact_steps,
        'self_contact_steps': monitor.self_contact_steps,
        'blocked_by': list(monitor.blocked_by),
        'max_qd_ratio': [float(v) for v in monitor.qd_ratio],
        'safe_exits': int(monitor.status.get('safe_exit_count', '0')),
        'clamped_ticks': int(monitor.status.get('clamp_count', '0')),
        'watchdog_events': monitor.watchdog_events,
        'status_message': monitor.status_message,
        'status_level': monitor.status_level,
        'blocked': monitor.blocked,
        'blocked_ticks': monitor.blocked_ticks,
        'approach_last_second_m': monitor.approach(),
        'solve_us_p50': float(np.percentile(solve, 50)),
        'solve_us_p99': float(np.percentile(solve, 99)),
        'cycle_wall_ms_p50': float(np.percentile(cycles, 50)),
        'cycle_wall_ms_p99': float(np.percentile(cycles, 99)),
        'control_period_s': period,
    }


def _json_value(value: Any) -> Any:
    """Replace non-finite floats (no obstacle: infinite clearance) by null, as JSON has none."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_json_value(v) for v in value]
    return value


def _rate(times: list[float]) -> float:
    """Messages per second over the span of their receive times (s), 0 for fewer than two."""
    if len(times) < 2 or times[-1] <= times[0]:
        return 0.0
    return (len(times) - 1) / (times[-1] - times[0])


def format_summary(summary: dict[str, Any]) -> str:
    """Render a summary for the terminal."""
    def number(value: Any, unit: str = '', digits: int = 4) -> str:
        return 'n/a' if value is None else f'{value:.{digits}g}{unit}'

    lines = [
        f'scenario {summary["scenario"]}: {summary["sim_time_s"]:.2f} s of sim time in '
        f'{summary["wall_time_s"]:.2f} s (real-time factor {summary["real_time_factor"]:.2f})'
        + ('  STALLED' if summary['stalled'] else '')
        + ('  STOPPED by a signal' if summary.get('stopped') else ''),
        f'  commands          {summary["command_count"]} '
        f'({summary["command_rate_hz"]:.2f} Hz of sim time)',
        f'  goal error        {number(summary["goal_error_m"], " m")} '
        f'({metrics.DEFINITIONS["goal_error_m"]})',
        f'  min clearance     {number(summary["min_clearance_m"], " m")} (sim ground truth)',
        f'  contacts          {summary["contact_steps"]} steps, at most '
        f'{summary["max_contacts"]} at once (environment '
        f'{summary.get("environment_contact_steps", 0)}, self '
        f'{summary.get("self_contact_steps", 0)} steps)'
        + ''.join(f'\n    {pair}: {steps} steps'
                  for pair, steps in sorted(summary.get('contacts_by_pair', {}).items())),
        '  max |qd|/limit    ' + ' '.join(f'{r:.2f}' for r in summary['max_qd_ratio']),
        f'  safe exits        {summary["safe_exits"]}  (clamped ticks '
        f'{summary["clamped_ticks"]}, watchdog events {summary["watchdog_events"]})',
        f'  solver time       p50 {number(summary["solve_us_p50"], " us")}, '
        f'p99 {number(summary["solve_us_p99"], " us")}',
    ]
    if summary.get('recording'):
        lines.append(f'  recording         {summary["recording"]}')
    return '\n'.join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='hqp-dmp run', description='Run a scenario end to end: sim bridge in lockstep, '
        'controller, DMP generator, recorder, in one process.')
    parser.add_argument('scenario', help='scenario file, or a name under config/scenarios')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (default runs/<scenario name>)')
    parser.add_argument('--no-record', action='store_true', help='do not record to MCAP')
    parser.add_argument('--duration', type=float, metavar='S',
                        help="sim seconds to run instead of the scenario's duration")
    parser.add_argument('--direct', action='store_true',
                        help='direct mode: the same nodes stepped by one loop, messages in '
                        'memory instead of DDS (same commands, faster; for campaigns)')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``hqp-dmp run`` with ``argv``; returns the exit code."""
    options = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scenario = Scenario.load(resolve(options.scenario))
    except (OSError, ScenarioError) as error:
        print(f'hqp-dmp run: {error}', file=sys.stderr)
        return 2
    if options.duration is not None and not options.duration > 0.0:
        print('hqp-dmp run: --duration must be > 0', file=sys.stderr)
        return 2
    out_dir = options.out or os.path.join('runs', scenario.name)
    with StopSignal('hqp-dmp run') as stop:
        summary = run(scenario, out_dir=out_dir, record=not options.no_record,
                      duration=options.duration, direct=options.direct, stop=stop.event)
    print(format_summary(summary))
    return 1 if summary['stalled'] else 0


if __name__ == '__main__':
    sys.exit(main())
