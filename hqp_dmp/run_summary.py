"""A run's summary: what a listening node gathers from the topics, and the summary made of it."""

from dataclasses import dataclass, field
import json
import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from hqp_dmp import metrics
from hqp_dmp.scenario import Scenario
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String, UInt32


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


def summarise(scenario: Scenario, sim: SimBridgeNode, monitor: RunMonitor, wall_s: float,
              stalled: bool, period: float) -> dict[str, Any]:
    """Return the summary of a finished run (``hqp_dmp.run``'s module docstring), plain data."""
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
        'detours_planned': int(monitor.status.get('detours_planned', '0')),
        'detours_failed': int(monitor.status.get('detours_failed', '0')),
        'pinch_escapes': int(monitor.status.get('pinch_escapes', '0')),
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


def json_value(value: Any) -> Any:
    """Return ``value`` as plain JSON, through lists, tuples and dicts.

    Non-finite floats (no obstacle: infinite clearance) become null, as JSON has none; numpy
    scalars become plain numbers.
    """
    if isinstance(value, dict):
        return {k: json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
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
