"""Measure whether the graph keeps 100 Hz in real time for 60 s with the recorder on.

Run from the repository root:

    .venv/bin/python bench/graph_realtime.py [--seconds 60] [--baseline-seconds 30] [--nice N]
        [--output bench/results/graph_realtime.md]

Each node runs in a process of its own, as on a robot PC: ``sim_bridge`` (servo mode,
free-running at 125 Hz on the wall clock), ``controller`` (100 Hz on the steady clock, Table
4.4 stack, tracking, missed cycles caught up by ``hqp_controller.cycle_schedule``),
``dmp_generator`` (ellipsoid arc of Table 6.1) and the recorder
(``python -m hqp_dmp_ros.recorder``, every graph topic) from the second phase on. This process
is the user: it sends a new goal every 4 s (so the arm keeps moving), keeps one sphere obstacle
near the path, and timestamps every command on arrival.

Phases, in one invocation: a bare 100 Hz sleep loop with nothing else running (how often this
machine itself stalls); the graph without the recorder; the graph with the recorder (the
measured phase); then, recorder still on, the controller restarted with ``max_catch_up:=0``
(a plain timer, which drops the periods it wakes up late for) for comparison. Reported:
command count against the expected one, inter-arrival median, p99 and max, the share of
intervals over 1.5 periods, the controller's own tick time and loop counters from /hqp/status,
and the recorder's message count.
"""

import datetime
import os
import platform
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from dmp_generator import mcap_reader  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_dmp_ros import conversions  # noqa: E402
from hqp_dmp_ros.qos import GOAL_QOS  # noqa: E402
import numpy as np  # noqa: E402
from processes import stop  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from results_file import command_line, positive, publish, report_parser  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

COMMAND_TOPIC = '/forward_velocity_controller/commands'
Q0 = [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
START = np.array([0.53, 0.57, -0.47])
OFFSETS = ([-0.3, 0.1, 0.25], [0.0, -0.2, 0.15], [-0.15, 0.25, 0.3], [0.05, 0.05, 0.0])
GOALS = [START + np.array(offset) for offset in OFFSETS]
PERIOD = 0.01


class Listener(Node):
    """The user: goals, an obstacle, and the arrival time of every command."""

    def __init__(self) -> None:
        super().__init__('bench_user')
        self.arrivals: List[float] = []
        self.ticks_us: List[float] = []
        self.ticks_cpu_us: List[float] = []
        self.loop: Dict[str, str] = {}
        self.goal_pub = self.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self.obstacle_pub = self.create_publisher(MarkerArray, '/obstacles', 10)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)
        self.create_subscription(DiagnosticArray, '/hqp/status', self._on_status, 1000)

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.arrivals.append(time.monotonic())

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'tick_time_us':
                    self.ticks_us.append(float(kv.value))
                elif kv.key == 'tick_cpu_us':
                    self.ticks_cpu_us.append(float(kv.value))
                elif kv.key.startswith('loop_'):
                    self.loop[kv.key] = kv.value

    def send(self, goal: np.ndarray) -> None:
        stamp = self.get_clock().now().to_msg()
        self.goal_pub.publish(conversions.array_to_point(goal, stamp))
        sphere = Ellipsoid.sphere(START + [-0.15, 0.25, 0.05], 0.08)
        self.obstacle_pub.publish(MarkerArray(markers=[conversions.ellipsoid_to_marker(
            sphere, 0, stamp, ns='bench')]))


def _start(command: List[str], log: str) -> subprocess.Popen:
    stream = open(log, 'w')
    return subprocess.Popen(command, cwd=ROOT, stdout=stream, stderr=subprocess.STDOUT,
                            env=dict(os.environ))


def _controller(logs: str, nice: int, max_catch_up: int) -> subprocess.Popen:
    # On a robot PC the control loop gets CPU priority; nice (not SCHED_FIFO) cannot starve
    # the other jobs of a shared machine.
    first = ['nice', '-n', str(nice)] if nice else []
    command = [os.path.join(os.path.dirname(sys.executable), 'controller'), '--ros-args',
               '--params-file', os.path.join(ROOT, 'config', 'controller.yaml'),
               '-p', f'max_catch_up:={max_catch_up}']
    return _start(first + command, os.path.join(logs, f'controller_{max_catch_up}.log'))


def _nodes(logs: str, nice: int) -> List[subprocess.Popen]:
    bin_dir = os.path.dirname(sys.executable)
    first = ['nice', '-n', str(nice)] if nice else []
    config = os.path.join(ROOT, 'config')
    q0 = '[' + ', '.join(repr(v) for v in Q0) + ']'
    sim = [os.path.join(bin_dir, 'sim_bridge'), '--ros-args', '--params-file',
           os.path.join(config, 'sim_bridge.yaml'), '-p', f'initial_q:={q0}', '-p',
           'publish_clock:=false']
    dmp = [os.path.join(bin_dir, 'dmp_generator'), '--ros-args', '--params-file',
           os.path.join(config, 'dmp_generator.yaml')]
    return [_start(first + sim, os.path.join(logs, 'sim_bridge.log')),
            _start(dmp, os.path.join(logs, 'dmp_generator.log'))]


def _phase(listener: Listener, executor: SingleThreadedExecutor, seconds: float
           ) -> Dict[str, Any]:
    """Spin ``seconds`` after the first command, a new goal every 4 s; return the statistics."""
    deadline = time.monotonic() + 120.0
    while not listener.arrivals and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    if not listener.arrivals:
        raise RuntimeError('no command from the controller within 120 s')
    # Skip the start-up (first solves, discovery): measure a steady window.
    settle = time.monotonic() + 2.0
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.05)
    first_arrival, first_tick = len(listener.arrivals), len(listener.ticks_us)
    first_cpu = len(listener.ticks_cpu_us)
    loop_before = dict(listener.loop)
    started = time.monotonic()
    goal = 0
    listener.send(GOALS[goal])
    next_goal = started + 4.0
    while time.monotonic() < started + seconds:
        executor.spin_once(timeout_sec=0.01)
        if time.monotonic() >= next_goal:
            goal = (goal + 1) % len(GOALS)
            listener.send(GOALS[goal])
            next_goal += 4.0
    ended = time.monotonic()
    arrivals = np.array([t for t in listener.arrivals[first_arrival:] if t <= ended])
    result = _statistics(arrivals, started, ended, np.array(listener.ticks_us[first_tick:]))
    cpu = np.array(listener.ticks_cpu_us[first_cpu:])
    result['tick_cpu_p99_us'] = float(np.percentile(cpu, 99)) if len(cpu) else float('nan')
    for key in ('loop_caught_up', 'loop_skipped', 'loop_stalls'):
        if key in listener.loop:
            result[key] = int(listener.loop[key]) - int(loop_before.get(key, 0))
    return result


def _statistics(arrivals: np.ndarray, started: float, ended: float, ticks: np.ndarray
                ) -> Dict[str, Any]:
    gaps = np.diff(arrivals)
    return {
        'seconds': ended - started, 'commands': len(arrivals),
        'expected': int(round((ended - started) / PERIOD)),
        'gap_median': float(np.median(gaps)), 'gap_p99': float(np.percentile(gaps, 99)),
        'gap_max': float(np.max(gaps)), 'missed': float(np.mean(gaps > 1.5 * PERIOD)),
        'tick_median_us': float(np.median(ticks)) if len(ticks) else float('nan'),
        'tick_p99_us': float(np.percentile(ticks, 99)) if len(ticks) else float('nan'),
    }


def _bare_loop(seconds: float) -> Dict[str, Any]:
    """Wake every period with nothing else to do: how well this machine keeps 100 Hz at all."""
    started = time.monotonic()
    wake, arrivals = started, []
    while wake < started + seconds:
        wake += PERIOD
        time.sleep(max(0.0, wake - time.monotonic()))
        arrivals.append(time.monotonic())
    return _statistics(np.array(arrivals), started, arrivals[-1], np.zeros(0))


def run(seconds: float, baseline_seconds: float, workdir: str, nice: int = 0,
        max_catch_up: int = 5) -> Dict[str, Any]:
    """Bring the graph up; measure without the recorder, with it, then without catch-up."""
    machine = _bare_loop(baseline_seconds)
    processes = _nodes(workdir, nice)
    controller = _controller(workdir, nice, max_catch_up)
    rclpy.init()
    listener = Listener()
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    recorder = None
    try:
        baseline = _phase(listener, executor, baseline_seconds)
        recording = os.path.join(workdir, 'graph_realtime.mcap')
        recorder = _start([sys.executable, '-m', 'hqp_dmp_ros.recorder', '-o', recording],
                          os.path.join(workdir, 'recorder.log'))
        time.sleep(3.0)  # discovery and first subscriptions, outside the measured window
        measured = _phase(listener, executor, seconds)
        stop([controller], 20.0)
        # Take in the stopped controller's last messages: they must not count as the new one's.
        drain = time.monotonic() + 1.0
        while time.monotonic() < drain:
            executor.spin_once(timeout_sec=0.05)
        listener.arrivals.clear()
        listener.loop.clear()
        controller = _controller(workdir, nice, 0)
        timer = _phase(listener, executor, baseline_seconds)
        stop([recorder], 20.0)
        recorded = sum(1 for _ in mcap_reader.iter_messages(recording))
        return {'machine': machine, 'baseline': baseline, 'recorded': measured,
                'timer': timer, 'messages': recorded,
                'recorder_exit': recorder.returncode, 'nice': nice,
                'max_catch_up': max_catch_up}
    finally:
        if recorder is not None:
            stop([recorder], 20.0)
        stop(processes + [controller], 20.0)
        executor.shutdown()
        listener.destroy_node()
        rclpy.try_shutdown()


def _row(name: str, r: Dict[str, Any]) -> str:
    """Return the table row of one phase's statistics ``r``."""
    loop = (f"{r['loop_stalls']} / {r['loop_caught_up']} / {r['loop_skipped']}"
            if 'loop_caught_up' in r else '-')
    return (f"| {name} | {r['seconds']:.1f} | {r['commands']} / {r['expected']} | "
            f"{r['commands'] / r['seconds']:.2f} | "
            f"{r['gap_median'] * 1e3:.2f} | {r['gap_p99'] * 1e3:.2f} | "
            f"{r['gap_max'] * 1e3:.1f} | {100.0 * r['missed']:.2f} | {loop} | "
            f"{r['tick_median_us']:.0f} | {r['tick_p99_us']:.0f} | "
            f"{r.get('tick_cpu_p99_us', float('nan')):.0f} |")


def _introduction(result: Dict[str, Any], command: str) -> List[str]:
    """Return the report's heading, command, machine line and the description of the phases."""
    try:
        load = ', '.join(f'{v:.2f}' for v in os.getloadavg())
    except OSError:
        load = 'n/a'
    return [
        '# The graph in real time with the recorder on',
        '',
        f'Command: `{command}`',
        '',
        f'Date (UTC): {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M}; '
        f'Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores '
        f'shared with other jobs (load average at the end {load}).',
        '',
        'One process per node: sim bridge (servo, 125 Hz on the wall clock), controller '
        '(100 Hz, Table 4.4 stack, tracking), DMP generator, and the recorder of every graph '
        'topic from the second graph phase on. A user process sends a new goal every 4 s, keeps '
        'one sphere near the path and timestamps each command on arrival. All phases are in '
        'the same run: first a bare 100 Hz sleep loop with nothing else running, which shows '
        'how often this machine itself stalls. The controller catches up at most '
        f"{result['max_catch_up']} missed cycles after a stall; the last phase restarts it "
        'with `max_catch_up:=0` (a plain timer: missed periods dropped) for comparison. '
        f"Controller and sim bridge niceness {result['nice']}.",
    ]


def report(result: Dict[str, Any], command: str) -> str:
    """Format ``result`` as the markdown of ``bench/results/graph_realtime.md``."""
    rec, timer = result['recorded'], result['timer']
    rate = rec['commands'] / rec['seconds']
    ok = abs(rate - 100.0) <= 2.0
    lines = _introduction(result, command) + [
        '',
        '| phase | s | commands / expected | Hz | interval median (ms) | p99 (ms) | max (ms) | '
        'intervals > 15 ms (%) | stalls / caught up / skipped | tick median (us) | '
        'tick p99 (us) | tick CPU p99 (us) |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|',
        _row('bare 100 Hz sleep loop (this machine)', result['machine']),
        _row('controller, no recorder', result['baseline']),
        _row('controller, recorder on', rec),
        _row('controller without catch-up, recorder on', timer),
        '',
        'Stalls: times the controller woke up a period or more late. Caught up: missed '
        'cycles it ran at once afterwards (a plain timer drops them). Skipped: cycles given '
        'up after stalls over `max_catch_up` periods. Intervals over 15 ms come from stalls '
        'of the whole machine, which also show in the bare loop. No loop can publish while the '
        'machine is stopped, so the interval p99 is reported here but not used as a target. '
        'Tick times are wall time; tick CPU time leaves out preemption by the other processes '
        '(a machine stop still counts in both, since the guest cannot see it).',
        '',
        f'Rate with the recorder: {rate:.2f} Hz; without catch-up '
        f"{timer['commands'] / timer['seconds']:.2f} Hz. The recorder wrote "
        f"{result['messages']} messages and exited with {result['recorder_exit']}.",
        '',
        '| target | met |',
        '|---|---|',
        f"| 100 Hz ± 2 % with the recorder for {rec['seconds']:.0f} s | "
        f"{'yes' if ok else 'no'} |",
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = report_parser(__doc__, 'graph_realtime.md')
    parser.add_argument('--seconds', type=positive(float), default=60.0)
    parser.add_argument('--baseline-seconds', type=positive(float), default=30.0)
    parser.add_argument('--nice', type=int, default=0,
                        help='niceness of the controller and sim bridge (negative: priority)')
    parser.add_argument('--max-catch-up', type=int, default=5,
                        help='max_catch_up of the controller in the measured phases')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    command = command_line(__file__, environment='')
    with tempfile.TemporaryDirectory() as workdir:
        result = run(args.seconds, args.baseline_seconds, workdir, args.nice,
                     args.max_catch_up)
    text = report(result, command.strip())
    publish(text, args.output)


if __name__ == '__main__':
    main()
