"""Driver silences and input floods against the controller executable on wall time (issue 14).

The controller runs as it would on a robot PC: the ``controller`` executable in a process of its
own, on wall time, with ``config/controller.yaml`` (attractor mode). This process stands where
the UR driver is: a thread publishes ``/joint_states`` at 125 Hz (stamped, the velocities being
the command it holds), integrates the commands it receives, and alternates between two goals so
the arm keeps moving.

Scenarios (each ``--seconds`` long, in one run, so their numbers compare). Each runs in
``--repeats`` blocks, round robin with the others, so that a change of this shared machine's
load hits every scenario alike; the first ``SETTLE`` s of a block are left out, and a block
with a map ends by deleting it (the next block must not carry its obstacles).

* ``silences``: every second the driver goes silent for 150 ms; ``silences + map``: the same
  with a 100-marker obstacle map (far from the arm) at 40 Hz. For each silence, with ``t0``
  the stamp of the last state before it: the last command that is not a step of the
  watchdog's stop ramp (``c_k = c_{k-1} - clip(c_{k-1}, +-a dt)``) must have been published
  (DDS source time) by ``t0 + state_timeout + 1 / rate``.
* ``steady`` (the baseline), ``1000 markers at 10 Hz``, ``5 kHz joint-state bursts`` (40 states
  back to back every 8 ms, one message restamped) and, as its control, the same bursts with all
  but the first state of each period on a topic nobody reads (what the load costs the machine,
  not the controller): the commands published per second of wall time against the rate
  (kept %, and over the baseline's), gaps between commands (median, p99, max), the ticks the
  controller ran (its ``node_ticks`` over the status stamps: fewer commands than ticks were lost
  on the way, fewer ticks than periods in the controller), the cycles the loop skipped
  (``loop_skipped``: stalls beyond ``max_catch_up``), the CPU of the controller process and of
  this one (all threads, ``/proc``), and the controller's CPU per tick
  (``node_tick_cpu_us``, ``time.thread_time`` in its loop thread, and the part of it spent in
  ``Controller.step``, ``step_cpu_us``) from ``/hqp/status``; medians of the windowed p50s.

``--nice -10`` (root) starts the controller with the priority a robot PC gives its control
process: the other jobs of this machine then stall it less, and what is left is what the load
under test costs.

Run: ``.venv/bin/python bench/stall.py [--seconds 20] [--repeats 5] [--only markers,bursts]
[--nice -10] [--priority 50]``; writes ``bench/results/stall.md``. ``--priority`` is the
controller's ``loop_priority``: its control loop thread under SCHED_FIFO (root).
"""

import argparse
import math
import os
import subprocess
import sys
import threading
import time
from typing import Any

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_dmp_ros import conversions  # noqa: E402
from hqp_dmp_ros.controller_node import COMMAND_TOPIC  # noqa: E402
from hqp_dmp_ros.qos import GOAL_QOS  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from results_file import machine_line, publish  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

NAMES = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
         'wrist_2_joint', 'wrist_3_joint']
Q0 = [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
START = np.array([0.53, 0.57, -0.47])
GOALS = [START + np.array([-0.3, 0.2, 0.2]), START + np.array([0.1, -0.2, 0.15])]
RATE, STATE_TIMEOUT, ACCELERATION = 100.0, 0.05, 5.0
#: s at the start of each block left out of the rates (the previous block's load ending).
SETTLE = 0.5
DRIVER_PERIOD, SILENCE = 0.008, 0.150


#: (key, name, driver silences, marker map, map rate Hz, states per driver period, topic the
#: states beyond the first of a period go to).
SCENARIOS = (
    ('steady', 'steady (baseline)', False, None, 1.0, 1, '/joint_states'),
    ('silences', 'silences', True, None, 1.0, 1, '/joint_states'),
    ('map', 'silences + 100-marker map at 40 Hz', True, 'small', 40.0, 1, '/joint_states'),
    ('markers', '1000 markers at 10 Hz', False, 'big', 10.0, 1, '/joint_states'),
    ('bursts', '5 kHz joint-state bursts', False, None, 1.0, 40, '/joint_states'),
    ('unread', '5 kHz bursts on a topic nobody reads', False, None, 1.0, 40,
     '/bench/unread_joint_states'),
)


def _markers(count: int, seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.0, 1.0, size=(count, 3))
    centres = 3.0 * centres / np.linalg.norm(centres, axis=1, keepdims=True)
    return serialize_message(MarkerArray(markers=[
        conversions.ellipsoid_to_marker(Ellipsoid.sphere(c, 0.05), k, conversions.Time(), ns='map')
        for k, c in enumerate(centres)]))


class Driver(Node):
    """The UR driver's side: states from a thread of its own, commands and status taken in."""

    def __init__(self) -> None:
        super().__init__('bench_driver')
        self.joints = self.create_publisher(JointState, '/joint_states', 10)
        self.unread = self.create_publisher(JointState, '/bench/unread_joint_states', 10)
        self.burst_topic = '/joint_states'
        self.goals = self.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self.markers = self.create_publisher(MarkerArray, '/obstacles', 10)
        self.commands: list[tuple[float, np.ndarray]] = []
        self.status: list[dict[str, str]] = []
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)
        self.create_subscription(DiagnosticArray, '/hqp/status', self._on_status, 100)
        self.q = np.array(Q0)
        self.held = np.zeros(6)
        self.lock = threading.Lock()
        self.silent_until = 0.0
        self.last_fresh: list[float] = []  # stamp of the last state before each silence
        self.burst = 1
        self.running = True
        self.fresh = 0.0
        self._silent = False

    def _on_command(self, msg: Float64MultiArray, info: dict) -> None:
        command = np.array(msg.data)
        with self.lock:
            self.held = command
            self.commands.append((info['source_timestamp'] * 1e-9, command))

    def _on_status(self, msg: DiagnosticArray) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.status.append({'stamp': repr(stamp), **values})

    def run(self) -> None:
        last = time.monotonic()
        deadline = last
        while self.running:
            deadline += DRIVER_PERIOD
            time.sleep(max(0.0, deadline - time.monotonic()))
            now = time.monotonic()
            with self.lock:
                self.q = self.q + self.held * (now - last)
                held = self.held.copy()
            last = now
            if now < self.silent_until:
                if not self._silent:
                    self.last_fresh.append(self.fresh)
                    self._silent = True
                continue
            self._silent = False
            msg = conversions.arrays_to_joint_state(NAMES, self.q, held, conversions.Time())
            extra = self.joints if self.burst_topic == '/joint_states' else self.unread
            for k in range(self.burst):
                # One message per period, restamped: the load is the controller's to take, not
                # this process's to build (a driver sends what it measured once).
                stamp = time.time()
                msg.header.stamp = conversions.seconds_to_stamp(stamp)
                publisher = self.joints if k == 0 else extra
                publisher.publish(msg)
                if publisher is self.joints:
                    self.fresh = stamp

    def silence(self) -> None:
        self.silent_until = time.monotonic() + SILENCE


def _is_ramp(previous: np.ndarray, command: np.ndarray) -> bool:
    step = ACCELERATION / RATE
    return bool(np.allclose(command, previous - np.clip(previous, -step, step), atol=1e-9))


def _judge_silences(commands: list[tuple[float, np.ndarray]], fresh: list[float]
                    ) -> tuple[int, int, list[float]]:
    """Return (passed, judged, lateness of the last non-ramp command per silence, ms)."""
    times = np.array([t for t, _ in commands])
    passed = judged = 0
    lateness = []
    for t0 in fresh:
        window = np.flatnonzero((times > t0) & (times < t0 + SILENCE))
        if len(window) == 0 or window[0] == 0:
            continue
        before = commands[window[0] - 1][1]
        if np.max(np.abs(before)) <= ACCELERATION / RATE:
            continue  # at rest: a ramp is indistinguishable from holding still
        judged += 1
        last = t0
        for i in window:
            if not _is_ramp(commands[i - 1][1], commands[i][1]):
                last = times[i]
            else:
                break
        lateness.append((last - t0) * 1e3)
        passed += last - t0 <= STATE_TIMEOUT + 1.0 / RATE
    return passed, judged, lateness


def _rates(times: np.ndarray, gaps: np.ndarray, seconds: float) -> dict[str, float]:
    gaps = gaps * 1e3 if len(gaps) else np.array([np.nan])
    return {'kept': 100.0 * len(times) / (seconds * RATE),
            'gap_p50': float(np.median(gaps)), 'gap_p99': float(np.percentile(gaps, 99)),
            'gap_max': float(np.max(gaps))}


def _median_of(status: list[dict[str, str]], key: str) -> float:
    values = [float(s[key]) for s in status
              if s.get('watchdog') == 'ok' and s.get(key, 'nan') != 'nan']
    return float(np.median(values)) if values else float('nan')


def _cpu_seconds(pid: int) -> float:
    """CPU time (user + system, all threads) of process ``pid`` so far, s."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _block(driver: Driver, pid: int, seconds: float, silences: bool, markers: bytes | None,
           marker_rate: float, burst: int, topic: str) -> dict[str, Any]:
    """Run one block of a scenario; return its command times, gaps, status and silences."""
    driver.burst, driver.burst_topic = burst, topic
    cpu = (_cpu_seconds(pid), _cpu_seconds(os.getpid()))
    first_command, first_status, first_silence = (len(driver.commands), len(driver.status),
                                                  len(driver.last_fresh))
    start = time.time()
    end = start + seconds
    next_marker = next_silence = next_goal = time.monotonic()
    goal = 0
    while time.time() < end:
        now = time.monotonic()
        if now >= next_goal:
            driver.goals.publish(conversions.array_to_point(
                GOALS[goal % 2], conversions.seconds_to_stamp(time.time())))
            goal += 1
            next_goal = now + 1.0
        if markers is not None and now >= next_marker:
            driver.markers.publish(markers)
            next_marker += 1.0 / marker_rate
        if silences and now >= next_silence + 0.5:
            driver.silence()
            next_silence = now + 0.5 + SILENCE
        time.sleep(0.002)
    driver.burst = 1
    cpu = (_cpu_seconds(pid) - cpu[0], _cpu_seconds(os.getpid()) - cpu[1])
    if markers is not None:
        # The next block starts without the map (the baseline must not carry its obstacles).
        delete_all = conversions.Marker(action=conversions.Marker.DELETEALL)
        driver.markers.publish(conversions.MarkerArray(markers=[delete_all]))
    times = np.array([t for t, _ in driver.commands[first_command:]])
    times = times[(times >= start + SETTLE) & (times < end)]
    skipped = [float(s['loop_skipped']) for s in driver.status[first_status:]
               if 'loop_skipped' in s]
    # The ticks the controller ran (its own count, from the statuses of the measured window):
    # fewer commands than ticks were lost on the way, fewer ticks than periods in the loop.
    ticks = [(float(s['stamp']), float(s['node_ticks'])) for s in driver.status[first_status:]
             if 'node_ticks' in s and start + SETTLE <= float(s['stamp']) < end]
    return {'times': times, 'gaps': np.diff(times), 'seconds': end - start - SETTLE,
            'ticks': (ticks[-1][1] - ticks[0][1], ticks[-1][0] - ticks[0][0]) if len(ticks) > 1
            else (math.nan, math.nan),
            'cpu': (cpu[0] / seconds, cpu[1] / seconds),
            'skipped': max(skipped) - min(skipped) if skipped else math.nan,
            'status': driver.status[first_status:],
            'silences': (_judge_silences(driver.commands, driver.last_fresh[first_silence:])
                         if silences else None)}


def _combine(name: str, blocks: list[dict[str, Any]]) -> dict[str, Any]:
    """Pool the blocks of one scenario into its row of the report."""
    result = {'name': name, **_rates(np.concatenate([b['times'] for b in blocks]),
                                     np.concatenate([b['gaps'] for b in blocks]),
                                     sum(b['seconds'] for b in blocks))}
    result['block_kept'] = [100.0 * len(b['times']) / (b['seconds'] * RATE) for b in blocks]
    result['controller_cpu'] = 100.0 * np.mean([b['cpu'][0] for b in blocks])
    result['bench_cpu'] = 100.0 * np.mean([b['cpu'][1] for b in blocks])
    result['ticks'] = 100.0 * sum(b['ticks'][0] for b in blocks) / (
        sum(b['ticks'][1] for b in blocks) * RATE)
    result['skipped'] = 100.0 * sum(b['skipped'] for b in blocks) / (
        sum(b['seconds'] + SETTLE for b in blocks) * RATE)
    status = [s for b in blocks for s in b['status']]
    result['cpu_p50'] = _median_of(status, 'node_tick_cpu_us_p50')
    result['step_p50'] = _median_of(status, 'step_cpu_us_p50')
    result['tick_p99'] = _median_of(status, 'node_tick_time_us_p99')
    if blocks[0]['silences'] is not None:
        result['silences'] = (sum(b['silences'][0] for b in blocks),
                              sum(b['silences'][1] for b in blocks),
                              [x for b in blocks for x in b['silences'][2]])
    return result


def _spin(executor: SingleThreadedExecutor) -> None:
    try:
        executor.spin()
    except ExternalShutdownException:
        pass  # rclpy shut down at the end of the run


def main(argv: list[str] | None = None) -> int:
    """Run the scenarios against the controller executable and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--nice', type=int, default=0,
                        help='run the controller under nice -n NICE (a robot PC gives the '
                        'control process priority; negative values need root)')
    parser.add_argument('--priority', type=int, default=0,
                        help="the controller's loop_priority (SCHED_FIFO of its control loop "
                        'thread; root)')
    parser.add_argument('--repeats', type=int, default=5,
                        help='blocks per scenario, run round robin (seconds are split)')
    parser.add_argument('--only', default='',
                        help='comma-separated scenario keys to run (steady always runs): '
                        + ', '.join(k for k, *_ in SCENARIOS[1:]))
    parser.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'stall.md'))
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '13')
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    first = ['nice', '-n', str(args.nice)] if args.nice else []
    command = [os.path.join(os.path.dirname(sys.executable), 'controller'), '--ros-args',
               '--params-file', os.path.join(ROOT, 'config', 'controller.yaml'),
               '-p', 'mode:=attractor', '-p', f'state_timeout:={STATE_TIMEOUT}',
               '-p', f'loop_priority:={args.priority}']
    controller = subprocess.Popen(first + command, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=dict(os.environ))
    rclpy.init()
    driver = Driver()
    executor = SingleThreadedExecutor()
    executor.add_node(driver)
    spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
    spinner.start()
    feeder = threading.Thread(target=driver.run, daemon=True)
    feeder.start()
    try:
        deadline = time.monotonic() + 120.0
        while len(driver.commands) < 50 and time.monotonic() < deadline:
            time.sleep(0.1)
        if len(driver.commands) < 50:
            print('the controller sent no commands', file=sys.stderr)
            return 1
        small_map, big_map = _markers(100, 1), _markers(1000, 2)
        maps = {None: None, 'small': small_map, 'big': big_map}
        only = set(filter(None, args.only.split(',')))
        chosen = [s for s in SCENARIOS if s[0] == 'steady' or not only or s[0] in only]
        blocks: dict[str, list[dict[str, Any]]] = {s[0]: [] for s in chosen}
        # Round robin: a change of the machine's load hits every scenario alike.
        for _ in range(args.repeats):
            for key, _, silences, markers, rate, burst, topic in chosen:
                blocks[key].append(_block(driver, controller.pid, args.seconds / args.repeats,
                                          silences, maps[markers], rate, burst, topic))
        results = [_combine(name, blocks[key]) for key, name, *_ in chosen]
    finally:
        driver.running = False
        feeder.join(timeout=5.0)
        controller.terminate()
        controller.wait(timeout=30)
        rclpy.try_shutdown()
        spinner.join(timeout=5.0)
    args.load = os.getloadavg()
    publish(_report(results, args), args.out)
    return 0


def _commit() -> str:
    """Return the commit checked out (``+changes`` when the tree differs), or unknown."""
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, text=True,
                                capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=ROOT, text=True, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return commit + (' +changes' if dirty.strip() else '')


def _report(results: list[dict[str, Any]], args: argparse.Namespace) -> str:
    baseline = results[0]['kept']
    options = (f' --repeats {args.repeats}' + (f' --only {args.only}' if args.only else '')
               + (f' --nice {args.nice}' if args.nice else '')
               + (f' --priority {args.priority}' if args.priority else ''))
    lines = ['# Driver silences and input floods against the controller executable', '',
             machine_line() + ' Load average at the end (1, 5, 15 min): '
             + ', '.join(f'{v:.1f}' for v in args.load) + f'. Commit: {_commit()}.', '',
             f'Command: `.venv/bin/python bench/stall.py --seconds {args.seconds:g}{options}` '
             f'({args.seconds:g} s per scenario in {args.repeats} blocks, run round robin with '
             f'the other scenarios, the first {SETTLE:g} s of each block left out; controller '
             f'{RATE:g} Hz, state_timeout {STATE_TIMEOUT * 1e3:g} ms, wall time, its own '
             f'process).', '',
             '| scenario | commands kept | of the baseline | blocks kept, min / max '
             '| ticks run by the controller | cycles skipped by the loop '
             '| CPU of the controller / of this process '
             '| gap p50 / p99 / max (ms) | CPU per tick p50 (us) '
             '| of which Controller.step (us) | tick time p99 (us) | silences within timeout + '
             'period | last fresh command after the last state, median / max (ms) |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        silence, late = '', ''
        if 'silences' in r:
            passed, judged, lateness = r['silences']
            silence = f'{passed} / {judged}'
            late = (f'{np.median(lateness):.0f} / {np.max(lateness):.0f}' if lateness
                    else 'n/a')
        lines.append(f'| {r["name"]} | {r["kept"]:.1f} % | {100.0 * r["kept"] / baseline:.1f} % '
                     f'| {min(r["block_kept"]):.1f} / {max(r["block_kept"]):.1f} % '
                     f'| {r["ticks"]:.1f} % | {r["skipped"]:.1f} % '
                     f'| {r["controller_cpu"]:.0f} / {r["bench_cpu"]:.0f} % '
                     f'| {r["gap_p50"]:.1f} / '
                     f'{r["gap_p99"]:.1f} / {r["gap_max"]:.1f} | {r["cpu_p50"]:.0f} | '
                     f'{r["step_p50"]:.0f} | {r["tick_p99"]:.0f} | {silence} | {late} |')
    lines += ['', f'A silence passes when the last command that is not a watchdog ramp step '
              f'was published at most state_timeout + one period '
              f'({(STATE_TIMEOUT + 1.0 / RATE) * 1e3:g} ms) after the stamp of the last state '
              f'before the silence (DDS source times, same machine clock). Silences that '
              f'start with the arm at rest are not judged. "Of the baseline": commands kept '
              f'over those of the steady scenario in the same run.', '']
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
