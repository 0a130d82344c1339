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

The driver is in ``stall_driver.py``, the analysis and the report in ``stall_report.py``.

``--busy N`` starts N CPU-bound ``while True: pass`` processes for the whole run (issue 14's
load for ``make test``: two), so that a run states the load it stood beside.

Run: ``.venv/bin/python bench/stall.py [--seconds 20] [--repeats 5] [--only markers,bursts]
[--busy 2] [--nice -10] [--priority 50]``; writes ``bench/results/stall.md``. ``--priority`` is the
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

from hqp_dmp_ros import conversions  # noqa: E402
import numpy as np  # noqa: E402
from processes import add_scheduling_arguments, kill, spin_in_background  # noqa: E402
from processes import start_busy  # noqa: E402
import rclpy  # noqa: E402
from results_file import publish  # noqa: E402
from stall_driver import Driver, GOALS, marker_map, SILENCE, STATE_TIMEOUT  # noqa: E402
from stall_report import combine, judge_silences, report, SETTLE  # noqa: E402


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
            'silences': (judge_silences(driver.commands, driver.last_fresh[first_silence:])
                         if silences else None)}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0)
    add_scheduling_arguments(parser, 'run the controller under nice -n NICE (a robot PC gives '
                             'the control process priority; negative values need root)')
    parser.add_argument('--busy', type=int, default=0,
                        help="start BUSY CPU-bound 'while True: pass' processes beside it for "
                        'the whole run (the load of make test in issue 14: 2)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME:=VALUE',
                        help='a controller parameter (repeatable), e.g. own_session:=false')
    parser.add_argument('--repeats', type=int, default=5,
                        help='blocks per scenario, run round robin (seconds are split)')
    parser.add_argument('--only', default='',
                        help='comma-separated scenario keys to run (steady always runs): '
                        + ', '.join(k for k, *_ in SCENARIOS[1:]))
    parser.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'stall.md'))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the scenarios against the controller executable and write the report."""
    args = _parser().parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '13')
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    first = ['nice', '-n', str(args.nice)] if args.nice else []
    command = [os.path.join(os.path.dirname(sys.executable), 'controller'), '--ros-args',
               '--params-file', os.path.join(ROOT, 'config', 'controller.yaml'),
               '-p', 'mode:=attractor', '-p', f'state_timeout:={STATE_TIMEOUT}',
               '-p', f'loop_priority:={args.priority}']
    for setting in args.set:
        command += ['-p', setting]
    # Started first, so that the controller starts beside the load it will run beside.
    busy = start_busy(args.busy)
    controller = subprocess.Popen(first + command, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=dict(os.environ))
    rclpy.init()
    driver = Driver()
    spinner = spin_in_background(driver)
    feeder = threading.Thread(target=driver.run, daemon=True)
    feeder.start()
    try:
        deadline = time.monotonic() + 120.0
        while len(driver.commands) < 50 and time.monotonic() < deadline:
            time.sleep(0.1)
        if len(driver.commands) < 50:
            print('the controller sent no commands', file=sys.stderr)
            return 1
        small_map, big_map = marker_map(100, 1), marker_map(1000, 2)
        maps = {None: None, 'small': small_map, 'big': big_map}
        only = set(filter(None, args.only.split(',')))
        chosen = [s for s in SCENARIOS if s[0] == 'steady' or not only or s[0] in only]
        blocks: dict[str, list[dict[str, Any]]] = {s[0]: [] for s in chosen}
        # Round robin: a change of the machine's load hits every scenario alike.
        for _ in range(args.repeats):
            for key, _, silences, markers, rate, burst, topic in chosen:
                blocks[key].append(_block(driver, controller.pid, args.seconds / args.repeats,
                                          silences, maps[markers], rate, burst, topic))
        results = [combine(name, blocks[key]) for key, name, *_ in chosen]
    finally:
        driver.running = False
        feeder.join(timeout=5.0)
        controller.terminate()
        controller.wait(timeout=30)
        rclpy.try_shutdown()
        spinner.join(timeout=5.0)
        kill(busy)
    args.load = os.getloadavg()
    publish(report(results, args), args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
