"""Driver silences and input floods against the controller executable on wall time (issue 14).

The controller runs as it would on a robot PC: the ``controller`` executable in a process of its
own, on wall time, with ``config/controller.yaml`` (attractor mode). This process stands where
the UR driver is: a thread publishes ``/joint_states`` at 125 Hz (stamped, the velocities being
the command it holds), integrates the commands it receives, and alternates between two goals so
the arm keeps moving.

Scenarios (each ``--seconds`` long, in one run, so their numbers compare):

* ``silences``: every second the driver goes silent for 150 ms; ``silences + map``: the same
  with a 100-marker obstacle map (far from the arm) at 40 Hz. For each silence, with ``t0``
  the stamp of the last state before it: the last command that is not a step of the
  watchdog's stop ramp (``c_k = c_{k-1} - clip(c_{k-1}, +-a dt)``) must have been published
  (DDS source time) by ``t0 + state_timeout + 1 / rate``.
* ``steady`` (the baseline), ``1000 markers at 10 Hz``, ``5 kHz joint-state bursts`` (40 states
  back to back every 8 ms): the commands published per second of wall time against the rate
  (kept %), gaps between commands (median, p99, max), and the controller's CPU per tick
  (``node_tick_cpu_us``, ``time.thread_time`` in its loop thread, and the part of it spent in
  ``Controller.step``, ``step_cpu_us``) from ``/hqp/status``; medians of the windowed p50s.

Run: ``.venv/bin/python bench/stall.py [--seconds 20]``; writes ``bench/results/stall.md``.
"""

import argparse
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
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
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
DRIVER_PERIOD, SILENCE = 0.008, 0.150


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
        for status in msg.status:
            self.status.append({kv.key: kv.value for kv in status.values})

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
            for _ in range(self.burst):
                stamp = time.time()
                self.joints.publish(conversions.arrays_to_joint_state(
                    NAMES, self.q, held, conversions.seconds_to_stamp(stamp)))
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


def _rates(commands: list[tuple[float, np.ndarray]], start: float, end: float
           ) -> dict[str, float]:
    times = np.array([t for t, _ in commands])
    times = times[(times >= start) & (times < end)]
    gaps = np.diff(times) * 1e3 if len(times) > 1 else np.array([np.nan])
    return {'kept': 100.0 * len(times) / ((end - start) * RATE),
            'gap_p50': float(np.median(gaps)), 'gap_p99': float(np.percentile(gaps, 99)),
            'gap_max': float(np.max(gaps))}


def _median_of(status: list[dict[str, str]], key: str) -> float:
    values = [float(s[key]) for s in status
              if s.get('watchdog') == 'ok' and s.get(key, 'nan') != 'nan']
    return float(np.median(values)) if values else float('nan')


def _scenario(driver: Driver, name: str, seconds: float, silences: bool,
              markers: bytes | None, marker_rate: float, burst: int) -> dict[str, Any]:
    driver.burst = burst
    first_command, first_status, first_silence = (len(driver.commands), len(driver.status),
                                                  len(driver.last_fresh))
    start = time.time()
    end = start + seconds
    next_marker = next_silence = next_goal = time.monotonic()
    goal = 0
    while time.time() < end:
        now = time.monotonic()
        if now >= next_goal:
            driver.goals.publish(conversions.array_to_point(GOALS[goal % 2],
                                                            conversions.seconds_to_stamp(
                time.time())))
            goal += 1
            next_goal = now + 1.0
        if markers is not None and now >= next_marker:
            driver.markers.publish(markers)
            next_marker += 1.0 / marker_rate
        if silences and now >= next_silence + 0.5:
            driver.silence()
            next_silence = now + 0.5 + SILENCE
        time.sleep(0.002)
    commands = driver.commands[first_command:]
    result = {'name': name, **_rates(commands, start + 0.5, end)}
    status = driver.status[first_status:]
    result['cpu_p50'] = _median_of(status, 'node_tick_cpu_us_p50')
    result['step_p50'] = _median_of(status, 'step_cpu_us_p50')
    result['tick_p99'] = _median_of(status, 'node_tick_time_us_p99')
    if silences:
        result['silences'] = _judge_silences(driver.commands,
                                             driver.last_fresh[first_silence:])
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the scenarios against the controller executable and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--nice', type=int, default=0,
                        help='run the controller under nice -n NICE (a robot PC gives the '
                        'control process priority; negative values need root)')
    parser.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'stall.md'))
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '13')
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    first = ['nice', '-n', str(args.nice)] if args.nice else []
    command = [os.path.join(os.path.dirname(sys.executable), 'controller'), '--ros-args',
               '--params-file', os.path.join(ROOT, 'config', 'controller.yaml'),
               '-p', 'mode:=attractor', '-p', f'state_timeout:={STATE_TIMEOUT}']
    controller = subprocess.Popen(first + command, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=dict(os.environ))
    rclpy.init()
    driver = Driver()
    executor = SingleThreadedExecutor()
    executor.add_node(driver)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    feeder = threading.Thread(target=driver.run, daemon=True)
    feeder.start()
    results = []
    try:
        deadline = time.monotonic() + 120.0
        while len(driver.commands) < 50 and time.monotonic() < deadline:
            time.sleep(0.1)
        if len(driver.commands) < 50:
            print('the controller sent no commands', file=sys.stderr)
            return 1
        small_map, big_map = _markers(100, 1), _markers(1000, 2)
        for name, silences, markers, rate, burst in (
                ('steady (baseline)', False, None, 1.0, 1),
                ('silences', True, None, 1.0, 1),
                ('silences + 100-marker map at 40 Hz', True, small_map, 40.0, 1),
                ('1000 markers at 10 Hz', False, big_map, 10.0, 1),
                ('5 kHz joint-state bursts', False, None, 1.0, 40)):
            results.append(_scenario(driver, name, args.seconds, silences, markers, rate,
                                     burst))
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


def _report(results: list[dict[str, Any]], args: argparse.Namespace) -> str:
    lines = ['# Driver silences and input floods against the controller executable', '',
             machine_line() + ' Load average at the end (1, 5, 15 min): '
             + ', '.join(f'{v:.1f}' for v in args.load) + '.', '',
             f'Command: `.venv/bin/python bench/stall.py --seconds {args.seconds:g}'
             + (f' --nice {args.nice}' if args.nice else '') + '` '
             f'({args.seconds:g} s per scenario, one run; controller {RATE:g} Hz, '
             f'state_timeout {STATE_TIMEOUT * 1e3:g} ms, wall time, its own process).', '',
             '| scenario | commands kept | gap p50 / p99 / max (ms) | CPU per tick p50 (us) '
             '| of which Controller.step (us) | tick time p99 (us) | silences within timeout + '
             'period | last fresh command after the last state, median / max (ms) |',
             '|---|---|---|---|---|---|---|---|']
    for r in results:
        silence, late = '', ''
        if 'silences' in r:
            passed, judged, lateness = r['silences']
            silence = f'{passed} / {judged}'
            late = (f'{np.median(lateness):.0f} / {np.max(lateness):.0f}' if lateness
                    else 'n/a')
        lines.append(f'| {r["name"]} | {r["kept"]:.1f} % | {r["gap_p50"]:.1f} / '
                     f'{r["gap_p99"]:.1f} / {r["gap_max"]:.1f} | {r["cpu_p50"]:.0f} | '
                     f'{r["step_p50"]:.0f} | {r["tick_p99"]:.0f} | {silence} | {late} |')
    lines += ['', f'A silence passes when the last command that is not a watchdog ramp step '
              f'was published at most state_timeout + one period '
              f'({(STATE_TIMEOUT + 1.0 / RATE) * 1e3:g} ms) after the stamp of the last state '
              f'before the silence (DDS source times, same machine clock). Silences that '
              f'start with the arm at rest are not judged.', '']
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
