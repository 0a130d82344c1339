"""The three-process graph on wall time: command rate, the node's tick cost, a bare loop beside.

Run from the repository root:

    .venv/bin/python bench/graph_realtime.py [--seconds 60] [--baseline-seconds 30] [--nice N]
        [--busy N] [--bare-work-us 1000] [--output bench/results/graph_realtime.md]

Each node runs in a process of its own, as on a robot PC: ``sim_bridge`` (servo mode,
free-running at 125 Hz on the wall clock), ``controller`` (100 Hz on the steady clock, Table
4.4 stack, tracking, missed cycles caught up by ``hqp_controller.cycle_schedule``, its status at
1 Hz so that each status's p50 / p99 are of 100 ticks), ``dmp_generator`` (ellipsoid arc of
Table 6.1) and the recorder (``python -m hqp_dmp_ros.recorder``, every graph topic) from the
second phase on. This process is the user: it sends a new goal every 4 s (so the arm keeps
moving), keeps one sphere obstacle near the path, and timestamps every command on arrival.

Beside the graph, for the whole run, a bare loop in a process of its own (``--bare-loop``)
wakes every 10 ms on the same steady-clock deadlines and spends ``--bare-work-us`` of CPU
(``time.thread_time``): its wake-up lateness and its work's wall time, in windows of 100
periods like the controller's, are what this machine at this load does to any 100 Hz loop. The
controller's ``node_tick_cpu_us`` (``time.thread_time`` in its loop thread) and
``node_tick_time_us`` (wall) come from ``/hqp/status``.

Phases, in one invocation: the graph without the recorder (the node's figures); the graph with
the recorder; then, recorder still on, the controller restarted with ``max_catch_up:=0`` (a
plain timer, which drops the periods it wakes up late for) for comparison. ``--busy N`` starts N
CPU-bound ``while True: pass`` processes for the whole run.
"""

import argparse
import datetime
import os
import platform
import signal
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
from hqp_dmp.run_metadata import git_commit  # noqa: E402
from hqp_dmp_ros import conversions  # noqa: E402
from hqp_dmp_ros.qos import GOAL_QOS  # noqa: E402
import numpy as np  # noqa: E402
from processes import kill, start_busy, stop  # noqa: E402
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
#: The controller's status rate here, Hz: each status's percentiles are of 100 ticks.
STATUS_RATE = 1.0
#: Periods per window of the bare loop, as many as the controller's ticks per status.
WINDOW = int(round(1.0 / (STATUS_RATE * PERIOD)))
WINDOW_KEYS = ('node_tick_cpu_us_p50', 'node_tick_time_us_p50', 'node_tick_time_us_p99',
               'step_cpu_us_p50')


class Listener(Node):
    """The user: goals, an obstacle, and the arrival time of every command."""

    def __init__(self) -> None:
        super().__init__('bench_user')
        self.arrivals: List[float] = []
        #: Per status (a window of 100 ticks): the p50 / p99 of ``WINDOW_KEYS``.
        self.windows: Dict[str, List[float]] = {key: [] for key in WINDOW_KEYS}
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
                if kv.key in WINDOW_KEYS:
                    self.windows[kv.key].append(float(kv.value))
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
               '-p', f'max_catch_up:={max_catch_up}', '-p', f'status_rate:={STATUS_RATE}']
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
    first_arrival = len(listener.arrivals)
    first_window = {key: len(values) for key, values in listener.windows.items()}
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
    result = _statistics(arrivals, started, ended)
    result['span'] = (started, ended)
    for key, values in listener.windows.items():
        result[key] = _median(values[first_window[key]:])
    for key in ('loop_caught_up', 'loop_skipped', 'loop_stalls'):
        if key in listener.loop:
            result[key] = int(listener.loop[key]) - int(loop_before.get(key, 0))
    return result


def _median(values: List[float]) -> float:
    return float(np.median(values)) if values else float('nan')


def _statistics(arrivals: np.ndarray, started: float, ended: float) -> Dict[str, Any]:
    gaps = np.diff(arrivals)
    return {
        'seconds': ended - started, 'commands': len(arrivals),
        'expected': int(round((ended - started) / PERIOD)),
        'gap_median': float(np.median(gaps)), 'gap_p99': float(np.percentile(gaps, 99)),
        'gap_max': float(np.max(gaps)), 'missed': float(np.mean(gaps > 1.5 * PERIOD)),
    }


def bare_loop(work_us: float, out: str) -> None:
    """Wake every period, spend ``work_us`` of CPU; on SIGINT or SIGTERM save the samples.

    Args:
        work_us: CPU time per period, us (``time.thread_time``).
        out: ``.npy`` file of the (k, 3) samples: steady-clock wake-up, lateness after the
            deadline, wall time of the work.
    """
    stopped = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: stopped.append(True))
    samples = []
    wake = time.monotonic()
    while not stopped:
        wake += PERIOD
        time.sleep(max(0.0, wake - time.monotonic()))
        woke = time.monotonic()
        cpu = time.thread_time()
        while time.thread_time() - cpu < work_us * 1e-6:
            pass
        samples.append((woke, woke - wake, time.monotonic() - woke))
        if woke - wake > PERIOD:
            wake = woke  # like the controller's skipped cycles: no burst of late wake-ups
    np.save(out, np.array(samples))


def _bare_statistics(samples: np.ndarray, span: tuple[float, float]) -> Dict[str, float]:
    """Return the bare loop's windowed p50 / p99 (us) within ``span``, medians of windows."""
    inside = samples[(samples[:, 0] >= span[0]) & (samples[:, 0] < span[1])]
    windows = [inside[k:k + WINDOW] for k in range(0, len(inside) - WINDOW + 1, WINDOW)]
    if not windows:
        return {}
    wall = [np.percentile(w[:, 2], (50, 99)) for w in windows]
    late = [np.percentile(w[:, 1], 99) for w in windows]
    return {'bare_time_p50': float(np.median([w[0] for w in wall])) * 1e6,
            'bare_time_p99': float(np.median([w[1] for w in wall])) * 1e6,
            'bare_late_p99': float(np.median(late)) * 1e6,
            'bare_late_max': float(np.max(inside[:, 1])) * 1e6,
            'bare_kept': 100.0 * len(inside) / ((span[1] - span[0]) / PERIOD)}


def run(seconds: float, baseline_seconds: float, workdir: str, nice: int = 0,
        max_catch_up: int = 5, busy: int = 0, bare_work_us: float = 1000.0) -> Dict[str, Any]:
    """Bring the graph up beside the bare loop; measure without the recorder, with it, timer."""
    loads = start_busy(busy)
    samples = os.path.join(workdir, 'bare_loop.npy')
    bare = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--bare-loop', samples,
                             '--bare-work-us', repr(bare_work_us)], cwd=ROOT)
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
        stop([bare], 20.0)
        loop = np.load(samples)
        for phase in (baseline, measured, timer):
            phase.update(_bare_statistics(loop, phase['span']))
        recorded = sum(1 for _ in mcap_reader.iter_messages(recording))
        return {'baseline': baseline, 'recorded': measured,
                'timer': timer, 'messages': recorded,
                'recorder_exit': recorder.returncode, 'nice': nice, 'busy': busy,
                'bare_work_us': bare_work_us, 'max_catch_up': max_catch_up,
                'load': os.getloadavg()}
    finally:
        if recorder is not None:
            stop([recorder], 20.0)
        stop(processes + [controller, bare], 20.0)
        kill(loads)
        executor.shutdown()
        listener.destroy_node()
        rclpy.try_shutdown()


def _row(name: str, r: Dict[str, Any]) -> str:
    """Return the table row of one phase's statistics ``r``."""
    loop = (f"{r['loop_stalls']} / {r['loop_caught_up']} / {r['loop_skipped']}"
            if 'loop_caught_up' in r else '-')
    nan = float('nan')
    return (f"| {name} | {r['seconds']:.1f} | {r['commands']} / {r['expected']} | "
            f"{r['commands'] / r['seconds']:.2f} | "
            f"{r['gap_median'] * 1e3:.2f} / {r['gap_p99'] * 1e3:.1f} / "
            f"{r['gap_max'] * 1e3:.1f} | {100.0 * r['missed']:.2f} | {loop} | "
            f"{r['node_tick_cpu_us_p50']:.0f} | {r['step_cpu_us_p50']:.0f} | "
            f"{r['node_tick_time_us_p50']:.0f} / {r['node_tick_time_us_p99']:.0f} | "
            f"{r.get('bare_time_p50', nan):.0f} / {r.get('bare_time_p99', nan):.0f} | "
            f"{r.get('bare_late_p99', nan) * 1e-3:.1f} / {r.get('bare_late_max', nan) * 1e-3:.1f}"
            f" | {r.get('bare_kept', nan):.1f} % |")


def _introduction(result: Dict[str, Any], command: str) -> List[str]:
    """Return the report's heading, command, machine line and the description of the phases."""
    load = ', '.join(f'{v:.2f}' for v in result['load'])
    return [
        '# The three-process graph on wall time: rate, tick cost, a bare loop beside',
        '',
        f'Command: `{command}`',
        '',
        f'Date (UTC): {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M}; '
        f'Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores '
        f'shared with other jobs (load average at the end {load}); commit '
        f'{git_commit() or "unknown"}; {result["busy"]} CPU-bound busy loop(s) beside it.',
        '',
        'One process per node: sim bridge (servo, 125 Hz on the wall clock), controller '
        '(100 Hz, Table 4.4 stack, tracking, status at 1 Hz: the p50 / p99 of each status are of '
        '100 ticks), DMP generator, and the recorder of every graph topic from the second phase '
        'on. A user process sends a new goal every 4 s, keeps one sphere near the path and '
        'timestamps each command on arrival. Beside them for the whole run, a bare 100 Hz loop '
        f"in a process of its own spends {result['bare_work_us']:g} us of CPU per period: its "
        'wall time per period and its wake-up lateness (windows of 100 periods, medians of the '
        'p50 / p99 of the windows, as for the controller) are what this machine at this load does '
        'to any such loop, in the same seconds. The controller catches up at most '
        f"{result['max_catch_up']} missed cycles after a stall; the last phase restarts it "
        'with `max_catch_up:=0` (a plain timer: missed periods dropped) for comparison. '
        f"Controller and sim bridge niceness {result['nice']}.",
    ]


def report(result: Dict[str, Any], command: str) -> str:
    """Format ``result`` as the markdown of ``bench/results/graph_realtime.md``."""
    graph, rec, timer = result['baseline'], result['recorded'], result['timer']
    rate = rec['commands'] / rec['seconds']
    cpu, tick_p99 = graph['node_tick_cpu_us_p50'], graph['node_tick_time_us_p99']
    lines = _introduction(result, command) + [
        '',
        '| phase | s | commands / expected | Hz | command interval median / p99 / max (ms) '
        '| intervals > 15 ms (%) | stalls / caught up / skipped | CPU per tick p50 (us) '
        '| of which Controller.step (us) | tick time p50 / p99 (us) '
        '| bare loop: wall per period p50 / p99 (us) | bare loop: lateness p99 / max (ms) '
        '| bare loop: periods run |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|',
        _row('graph, no recorder', graph),
        _row('graph, recorder on', rec),
        _row('graph without catch-up, recorder on', timer),
        '',
        'Stalls: times the controller woke up a period or more late. Caught up: missed '
        'cycles it ran at once afterwards (a plain timer drops them). Skipped: cycles given '
        'up after stalls over `max_catch_up` periods. CPU per tick is `time.thread_time` of '
        'the loop thread of the controller over one tick (`node_tick_cpu_us`), tick time its wall '
        'time (`node_tick_time_us`): preemption by the other processes shows in the second, '
        'as it does in the wall per period of the bare loop.',
        '',
        f'Rate with the recorder: {rate:.2f} Hz; without catch-up '
        f"{timer['commands'] / timer['seconds']:.2f} Hz. The recorder wrote "
        f"{result['messages']} messages and exited with {result['recorder_exit']}.",
        '',
        '| target (issue 17, graph without the recorder) | measured | met |',
        '|---|---|---|',
        f'| CPU per tick <= 1.5 ms median | {cpu:.0f} us | {"yes" if cpu <= 1500 else "no"} |',
        f'| tick time p99 <= 1 ms | {tick_p99:.0f} us (bare loop beside it: '
        f'{graph.get("bare_time_p99", float("nan")):.0f} us for '
        f'{result["bare_work_us"]:g} us of CPU) | {"yes" if tick_p99 <= 1000 else "no"} |',
        f"| 100 Hz +- 2 % with the recorder for {rec['seconds']:.0f} s | {rate:.2f} Hz | "
        f"{'yes' if abs(rate - 100.0) <= 2.0 else 'no'} |",
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report (or be the bare loop)."""
    parser = report_parser(__doc__, 'graph_realtime.md')
    parser.add_argument('--seconds', type=positive(float), default=60.0)
    parser.add_argument('--baseline-seconds', type=positive(float), default=30.0)
    parser.add_argument('--nice', type=int, default=0,
                        help='niceness of the controller and sim bridge (negative: priority)')
    parser.add_argument('--max-catch-up', type=int, default=5,
                        help='max_catch_up of the controller in the measured phases')
    parser.add_argument('--busy', type=positive(int, allow_zero=True), default=0,
                        help='CPU-bound "while True: pass" processes beside the run')
    parser.add_argument('--bare-work-us', type=positive(float), default=1000.0,
                        help='CPU per period of the bare loop beside the graph, us')
    parser.add_argument('--bare-loop', metavar='NPY', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.bare_loop:
        bare_loop(args.bare_work_us, args.bare_loop)
        return
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    command = command_line(__file__, environment='')
    with tempfile.TemporaryDirectory() as workdir:
        result = run(args.seconds, args.baseline_seconds, workdir, args.nice,
                     args.max_catch_up, args.busy, args.bare_work_us)
    text = report(result, command.strip())
    publish(text, args.output)


if __name__ == '__main__':
    main()
