"""Real-time factor of ``hqp_dmp.run.run`` (avoid_vortex): direct, DDS lockstep, rclpy executor.

Run from the repository root:

    .venv/bin/python bench/lockstep.py [--duration 4] [--repeats 3] [--leak-runs 20]
        [--output bench/results/lockstep.md]

Six ways of running the same scenario, interleaved, ``--repeats`` times each in one process:

* direct mode (``run(direct=True)``), without and with recording;
* the DDS lockstep graph served by ``LockstepExecutor`` (the default), without and with
  recording;
* the baseline: the same graph served by rclpy's executor (``executor='rclpy'``, the path
  before ``LockstepExecutor``), without and with recording;
* the same graph served by ``rclpy.experimental.EventsExecutor`` (``executor='events'``),
  which serves callbacks in arrival order rather than node order; without recording only, as
  rclpy 7.1.6's EventsExecutor fails with ``SystemError`` on the recorder.

Reported per way (medians over the repeats): the real-time factor (sim seconds per wall second of
the run loop), the same per CPU second of the process (less sensitive to the other jobs on this
machine), the ratio of the wall real-time factor to the baseline's of the same repeat, and the
median and p99 of the wall time per control cycle (between successive commands). Each way should
send the baseline's commands bit for bit; the report says whether it did (the EventsExecutor
serves the monitor, which counts the commands, in another order, so it may see one more). For
direct mode the wall time is also split by node (callbacks, their publishing included) and the
loop's own rest.

Then ``--leak-runs`` direct runs of 1 s of sim time in a row in the same process: wall time of
the first and last five, resident memory, threads and open files before and after.
"""

import argparse
import os
import sys
import tempfile
import time
from typing import Any

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
# Before rclpy and numpy load: as the Makefile exports them.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from hqp_dmp.run import run  # noqa: E402
from hqp_dmp.scenario import resolve, Scenario  # noqa: E402
import numpy as np  # noqa: E402
from results_file import publish  # noqa: E402

#: (label, run keywords, recorded); the first is the baseline.
MODES = (
    ('rclpy executor (before), no recording', {'executor': 'rclpy'}, False),
    ('rclpy executor (before), recording', {'executor': 'rclpy'}, True),
    ('DDS lockstep, no recording', {}, False),
    ('DDS lockstep, recording', {}, True),
    ('direct, no recording', {'direct': True}, False),
    ('direct, recording', {'direct': True}, True),
    ('rclpy EventsExecutor, no recording', {'executor': 'events'}, False),
)
TARGETS = {'direct, no recording': 20.0, 'DDS lockstep, recording': 3.0}


def _rss_mb() -> float:
    with open('/proc/self/status', encoding='utf-8') as stream:
        for line in stream:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


def _resources() -> tuple[float, int, int]:
    return _rss_mb(), len(os.listdir('/proc/self/task')), len(os.listdir('/proc/self/fd'))


def _measure(scenario: Scenario, duration: float, repeats: int, out: str) -> dict[str, Any]:
    results: dict[str, list[dict[str, Any]]] = {label: [] for label, _, _ in MODES}
    for repeat in range(repeats):
        for label, keywords, recorded in MODES:
            summary = run(scenario, out_dir=os.path.join(out, str(repeat)) if recorded else None,
                          record=recorded, duration=duration, **keywords)
            results[label].append(summary)
            print(f'{label}: real-time factor {summary["real_time_factor"]:.2f}', flush=True)
    return results


def _leaks(scenario: Scenario, runs: int) -> dict[str, Any]:
    run(scenario, record=False, duration=1.0, direct=True)
    before = _resources()
    walls = []
    for _ in range(runs):
        started = time.perf_counter()
        run(scenario, record=False, duration=1.0, direct=True)
        walls.append(time.perf_counter() - started)
    return {'before': before, 'after': _resources(), 'walls': walls}


def _same(reference: list, runs: list[list]) -> str:
    """Say whether every run sent the reference commands (times and values, bit for bit)."""
    if all(commands == reference for commands in runs):
        return 'yes'
    if all(commands[:len(reference)] == reference[:len(commands)] for commands in runs):
        counts = sorted({len(commands) for commands in runs})
        return f'same sequence, {counts} commands seen instead of {len(reference)}'
    return 'NO'


def _header(args: argparse.Namespace, loads: tuple[tuple, tuple]) -> list[str]:
    """Return the title, command, machine line and the explanation of the ways' table."""
    return [
        "# Lockstep runner: direct mode, DDS lockstep and rclpy's executor", '',
        f'Command: `.venv/bin/python bench/lockstep.py --duration {args.duration:g} '
        f'--repeats {args.repeats} --leak-runs {args.leak_runs}`', '',
        f'Date (UTC): {time.strftime("%Y-%m-%d %H:%M", time.gmtime())}; Python '
        f'{sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} cores shared with '
        f'other jobs; load average before {loads[0][0]:.2f}, after {loads[1][0]:.2f}; '
        f'OPENBLAS_NUM_THREADS={os.environ.get("OPENBLAS_NUM_THREADS")}; GC on.', '',
        f'`run()` on avoid_vortex, {args.duration:g} s of sim time (goal at 0.5 s, tracking the '
        f'DMP around the sphere), the six ways interleaved, {args.repeats} repeats in one '
        'process (medians). Real-time factor: sim seconds per wall second of the run loop '
        "(start-up excluded); per CPU second: per second of this process's CPU time. Ratio: "
        "wall real-time factor over the baseline's (rclpy's executor, same recording "
        'setting) in the same repeat. Cycle: wall time between successive commands. '
        f'With a load average near {loads[0][0]:.0f} on {os.cpu_count()} cores this process '
        'gets a small share of the machine, so the absolute factors are low and vary; the '
        'ratios to the baseline of the same repeat are what compares the ways.', '',
    ]


def _ways(results: dict[str, list[dict[str, Any]]]) -> tuple[list[str], dict[str, float]]:
    """Return the table of the ways and each way's median real-time factor."""
    base_label = MODES[0][0]
    reference = results[base_label][0]['commands']
    lines = ['| way | real-time factor | per CPU second | ratio to baseline | cycle median (ms) '
             '| cycle p99 (ms) | same commands as baseline |',
             '|---|---|---|---|---|---|---|']
    medians = {}
    for label, _, recorded in MODES:
        runs = results[label]
        baseline = results[MODES[1][0] if recorded else base_label]
        rtf = float(np.median([r['real_time_factor'] for r in runs]))
        medians[label] = rtf
        cpu = float(np.median([r['sim_time_s'] / r['cpu_time_s'] for r in runs]))
        ratio = float(np.median([r['real_time_factor'] / b['real_time_factor']
                                 for r, b in zip(runs, baseline)]))
        p50 = float(np.median([r['cycle_wall_ms_p50'] for r in runs]))
        p99 = float(np.median([r['cycle_wall_ms_p99'] for r in runs]))
        lines.append(f'| {label} | {rtf:.2f} | {cpu:.2f} | {ratio:.2f} | {p50:.2f} | {p99:.2f} '
                     f'| {_same(reference, [r["commands"] for r in runs])} |')
    return lines, medians


def _direct_split(results: dict[str, list[dict[str, Any]]], rtf: float) -> list[str]:
    """Return direct mode's wall time per cycle by node, and what the loop itself costs."""
    direct = results['direct, no recording']
    total = float(np.median([r['wall_time_s'] for r in direct]))
    cycles = float(np.median([r['command_count'] for r in direct]))
    split = {name: float(np.median([r['node_time_s'][name] for r in direct]))
             for name in direct[0]['node_time_s']}
    lines = ['', 'Direct mode without recording, wall time per cycle by node (callbacks with '
             'their publishing; the rest is the loop itself):', '',
             '| part | us per cycle | share (%) |', '|---|---|---|']
    loop = total - sum(split.values())
    for name, seconds in [*split.items(), ('loop (snapshot, dispatch)', loop)]:
        lines.append(f'| {name} | {seconds / cycles * 1e6:.0f} | {100 * seconds / total:.1f} |')
    lines += ['', f'The loop itself takes {100 * loop / total:.0f} % of a direct run; the rest is '
              "the nodes' own code (the controller's tick, the simulation step, the DMP step, "
              'building and converting their messages), which bounds what any runner can reach: '
              f'with no loop at all, this run would reach {rtf * total / (total - loop):.2f}x '
              'real time.']
    return lines


def _leak_lines(leaks: dict[str, Any]) -> list[str]:
    """Return the wall time of the first and last direct runs and the resources around them."""
    walls = leaks['walls']
    (rss0, threads0, fds0), (rss1, threads1, fds1) = leaks['before'], leaks['after']
    return ['', f'{len(walls)} direct runs of 1 s of sim time in a row, in one process:', '',
            '| | first 5 | last 5 |', '|---|---|---|',
            f'| wall per run, median (s) | {np.median(walls[:5]):.3f} | '
            f'{np.median(walls[-5:]):.3f} |', '',
            f'Resident memory {rss0:.0f} MB before, {rss1:.0f} MB after; threads {threads0} '
            f'before, {threads1} after; open files {fds0} before, {fds1} after.']


def _report(args: argparse.Namespace, results: dict[str, list[dict[str, Any]]],
            leaks: dict[str, Any], loads: tuple[tuple, tuple]) -> str:
    """Return the Markdown report: the ways, direct mode's split, the leak runs, the targets."""
    ways, medians = _ways(results)
    lines = _header(args, loads) + ways
    lines += _direct_split(results, medians['direct, no recording']) + _leak_lines(leaks)
    lines += ['', '| target | measured | met |', '|---|---|---|']
    for label, target in TARGETS.items():
        met = 'yes' if medians[label] >= target else 'no'
        lines.append(f'| {label} >= {target:g}x real time | {medians[label]:.2f}x | {met} |')
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Measure and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=4.0, help='sim seconds per run')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--leak-runs', type=int, default=20)
    parser.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results',
                                                         'lockstep.md'))
    args = parser.parse_args()
    scenario = Scenario.load(resolve('avoid_vortex'))
    loads = [os.getloadavg()]
    with tempfile.TemporaryDirectory() as out:
        # The first run in a process compiles the numba kernels: not part of any measurement.
        run(scenario, record=False, duration=0.2, direct=True)
        results = _measure(scenario, args.duration, args.repeats, out)
    leaks = _leaks(scenario, args.leak_runs)
    loads.append(os.getloadavg())
    publish(_report(args, results, leaks, tuple(loads)), args.output)


if __name__ == '__main__':
    main()
