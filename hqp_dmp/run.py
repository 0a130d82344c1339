"""``hqp-dmp run SCENARIO``: the whole graph in one process, in lockstep, recorded, summarised.

One executor spins, in this order, the sim bridge (lockstep: sim time advances one control period
per command), the controller, the DMP generator, a scenario *user* node that publishes the
scenario's goals and obstacles on ``/goal`` and ``/obstacles`` at their sim times as a user
would, a monitor that listens to the topics for the summary, and the MCAP recorder. Every node
but the sim bridge runs on ``/clock``. The run ends when sim time reaches the duration.

The summary is measured on the topics, with the sim's ground truth where there is one: goal error
(tool0 of the simulation against the last goal), minimum clearance and contacts
(``/sim/clearance``, ``/sim/contacts``), max |q̇|/limit per joint (``/joint_states`` against
the controller's velocity bounds: ``velocity_limits`` times ``velocity_scale``), safe exits and
solver time percentiles (``/hqp/status``), and the real-time factor (sim seconds per wall
second).
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import os
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from dmp_generator.node import DmpNode
from geometry_msgs.msg import PointStamped
from hqp_controller.node import COMMAND_TOPIC, ControllerNode
from hqp_dmp import conversions as cv
from hqp_dmp.executor import OrderedExecutor
from hqp_dmp.params import override_list
from hqp_dmp.scenario import node_parameters, resolve, Scenario, ScenarioError
import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, UInt32
from ur10_sim_bridge.node import SimBridgeNode
from visualization_msgs.msg import MarkerArray

#: A static obstacle is published again this often (s of sim time), as a perception system
#: would, so that a node started late still learns of it.
STATIC_REPUBLISH = 1.0
_SIM_TIME = [Parameter('use_sim_time', value=True)]


class ScenarioUser(Node):
    """Publishes a scenario's goals and obstacles at their sim times, on the user's topics.

    Moving obstacles are published every control period (their velocity is what the receivers
    estimate from successive poses); static ones when they appear and every
    ``STATIC_REPUBLISH`` s; a vanishing one gets a DELETE.
    """

    def __init__(self, scenario: Scenario, period: float, **kwargs: Any) -> None:
        """Create the node; ``period`` is the publishing period (s of sim time)."""
        super().__init__('scenario_user', parameter_overrides=list(_SIM_TIME), **kwargs)
        self._scenario = scenario
        self._goal_pub = self.create_publisher(PointStamped, '/goal', 10)
        self._obstacle_pub = self.create_publisher(MarkerArray, '/obstacles', 10)
        self._goals_sent = 0
        self._published: dict[int, float] = {}
        self._deleted: set[int] = set()
        self.create_timer(period, self._on_tick)

    def _on_tick(self) -> None:
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        stamp = now.to_msg()
        goals = self._scenario.goals
        while self._goals_sent < len(goals) and goals[self._goals_sent].t <= t + 1e-9:
            goal = goals[self._goals_sent]
            self._goal_pub.publish(cv.array_to_point(goal.position, stamp))
            self.get_logger().info(f'{t:.2f} s: goal {goal.position.tolist()}')
            self._goals_sent += 1
        markers = MarkerArray()
        for obstacle in self._scenario.obstacles:
            i = obstacle.marker_id
            if obstacle.present(t + 1e-9):
                last = self._published.get(i)
                if last is None or obstacle.moving or t - last >= STATIC_REPUBLISH - 1e-9:
                    if last is None:
                        self.get_logger().info(f'{t:.2f} s: obstacle {obstacle.name!r} appears')
                    markers.markers.append(cv.ellipsoid_to_marker(
                        obstacle.at(t), i, stamp, ns='scenario'))
                    self._published[i] = t
            elif i in self._published and i not in self._deleted:
                self.get_logger().info(f'{t:.2f} s: obstacle {obstacle.name!r} vanishes')
                markers.markers.append(cv.delete_marker('scenario', i, stamp))
                self._deleted.add(i)
        if markers.markers:
            self._obstacle_pub.publish(markers)


@dataclass
class RunMonitor:
    """What the summary needs, gathered from the topics by a listening node.

    Attributes:
        commands: (sim time s, command (6,) rad/s) per received command.
        clearance: min ground-truth clearance seen, m.
        contact_steps: published states with at least one robot-obstacle contact.
        max_contacts: most contacts at once.
        qd_ratio: (6,) max |q̇| / limit per joint over ``/joint_states``.
        solve_us: solver time per tick from ``/hqp/status``, µs.
        status: the last status key/values.
        status_message: the last status message.
        status_level: the last status level (DiagnosticStatus OK 0, WARN 1, ERROR 2).
        blocked_ticks: status messages that said the arm is blocked (``blocked`` in the message
            or a non-empty ``blocked_by`` value).
        watchdog_events: status messages whose watchdog was not ok.
    """

    commands: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)
    clearance: float = math.inf
    contact_steps: int = 0
    max_contacts: int = 0
    qd_ratio: np.ndarray = field(default_factory=lambda: np.zeros(6))
    solve_us: list[float] = field(default_factory=list)
    status: dict[str, str] = field(default_factory=dict)
    status_message: str = ''
    status_level: int = 0
    blocked_ticks: int = 0
    watchdog_events: int = 0

    @property
    def blocked(self) -> bool:
        """Whether the last status said the arm is blocked."""
        return _says_blocked(self.status_message, self.status)

    def attach(self, node: Node, joint_names: list[str], qd_max: np.ndarray) -> None:
        """Subscribe ``node`` to the topics measured."""
        def on_command(msg: Float64MultiArray) -> None:
            t = node.get_clock().now().nanoseconds * 1e-9
            self.commands.append((t, tuple(msg.data)))

        def on_clearance(msg: Float64) -> None:
            self.clearance = min(self.clearance, msg.data)

        def on_contacts(msg: UInt32) -> None:
            self.contact_steps += msg.data > 0
            self.max_contacts = max(self.max_contacts, msg.data)

        def on_joints(msg: JointState) -> None:
            _, qdot = cv.joint_state_to_arrays(msg, joint_names)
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

        node.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_command, 100)
        node.create_subscription(Float64, '/sim/clearance', on_clearance, 100)
        node.create_subscription(UInt32, '/sim/contacts', on_contacts, 100)
        node.create_subscription(JointState, '/joint_states', on_joints, 100)
        node.create_subscription(DiagnosticArray, '/hqp/status', on_status, 100)


def _says_blocked(message: str, values: dict[str, str]) -> bool:
    """Whether a controller status reports the arm blocked by an obstacle."""
    return 'blocked' in message.lower() or bool(values.get('blocked_by', '').strip())


def _make_recorder(path: str, context: Context) -> Node | None:
    try:
        from hqp_dmp.recorder import Recorder
    except ImportError:
        return None
    return Recorder(context=context, parameter_overrides=list(_SIM_TIME) + [
        Parameter('output', value=path)])


def run(scenario: Scenario, out_dir: str | None = None, record: bool = True,
        duration: float | None = None, wall_timeout: float | None = None) -> dict[str, Any]:
    """Run ``scenario`` in lockstep and return its summary (see the module docstring).

    Args:
        scenario: what to run.
        out_dir: where the recording and ``summary.json`` go; nothing is written when None.
        record: record the run to ``<out_dir>/<name>.mcap`` (needs ``out_dir``).
        duration: sim seconds to run instead of the scenario's duration.
        wall_timeout: give up after this many wall seconds (default: 20 s + 20 × duration).

    Returns:
        The summary as plain data; ``commands`` holds every command with its sim time.
    """
    duration = scenario.duration if duration is None else float(duration)
    wall_timeout = 20.0 + 20.0 * duration if wall_timeout is None else wall_timeout
    params = {name: node_parameters(scenario, name)
              for name in ('controller', 'dmp_generator', 'sim_bridge')}
    params['sim_bridge']['lockstep'] = True
    period = 1.0 / float(params['controller'].get('rate', 100.0))
    params['sim_bridge']['control_period'] = period
    context = Context()
    rclpy.init(args=[], context=context)
    nodes: list[Node] = []
    recorder = None
    try:
        controller = ControllerNode(context=context, parameter_overrides=override_list(
            params['controller']) + _SIM_TIME)
        nodes.append(controller)
        dmp = DmpNode(context=context, parameter_overrides=override_list(
            params['dmp_generator']) + _SIM_TIME)
        nodes.append(dmp)
        nodes.append(ScenarioUser(scenario, period, context=context))
        listener = Node('run_monitor', context=context, parameter_overrides=list(_SIM_TIME))
        nodes.append(listener)
        monitor = RunMonitor()
        robot = controller.controller.robot
        monitor.attach(listener, list(robot.joint_names), np.asarray(robot.qd_max))
        if record and out_dir:
            os.makedirs(out_dir, exist_ok=True)
            recorder = _make_recorder(os.path.join(out_dir, f'{scenario.name}.mcap'), context)
            if recorder is not None:
                nodes.append(recorder)
        sim = SimBridgeNode(context=context, parameter_overrides=override_list(
            params['sim_bridge']))
        nodes.insert(0, sim)
        if recorder is not None:
            _wait_for_recorder(recorder)
        executor = OrderedExecutor(context=context)
        for node in nodes:
            executor.add_node(node)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        started = wall.now()
        end_ns = int(round(duration * 1e9))
        stalled = False
        while sim.sim_time * 1e9 < end_ns - 1:
            executor.spin_once(timeout_sec=0.1)
            if (wall.now() - started).nanoseconds * 1e-9 > wall_timeout:
                stalled = True
                break
        wall_s = (wall.now() - started).nanoseconds * 1e-9
        summary = _summary(scenario, sim, monitor, wall_s, stalled, period)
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
        'goal_error_m': None if goal is None else float(np.linalg.norm(position - goal)),
        'min_clearance_m': monitor.clearance,
        'contact_steps': monitor.contact_steps,
        'max_contacts': monitor.max_contacts,
        'max_qd_ratio': [float(v) for v in monitor.qd_ratio],
        'safe_exits': int(monitor.status.get('safe_exit_count', '0')),
        'clamped_ticks': int(monitor.status.get('clamp_count', '0')),
        'watchdog_events': monitor.watchdog_events,
        'status_message': monitor.status_message,
        'status_level': monitor.status_level,
        'blocked': monitor.blocked,
        'blocked_ticks': monitor.blocked_ticks,
        'solve_us_p50': float(np.percentile(solve, 50)),
        'solve_us_p99': float(np.percentile(solve, 99)),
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
        + ('  STALLED' if summary['stalled'] else ''),
        f'  commands          {summary["command_count"]} '
        f'({summary["command_rate_hz"]:.2f} Hz of sim time)',
        f'  goal error        {number(summary["goal_error_m"], " m")}',
        f'  min clearance     {number(summary["min_clearance_m"], " m")} (sim ground truth)',
        f'  contacts          {summary["contact_steps"]} steps, at most '
        f'{summary["max_contacts"]} at once',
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
    summary = run(scenario, out_dir=out_dir, record=not options.no_record,
                  duration=options.duration)
    print(format_summary(summary))
    return 1 if summary['stalled'] else 0


if __name__ == '__main__':
    sys.exit(main())
