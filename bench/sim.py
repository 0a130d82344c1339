"""Benchmark UR10Sim: simulated seconds per wall second, per-step cost, against raw mj_step.

Run from the repository root:

    .venv/bin/python bench/sim.py [--seconds 10] [--output bench/results/sim.md]

The headline case is issue 17's target (<= 3x bare ``mj_step``): servo mode, two obstacles
(the thesis's sphere and a moving one), contacts checked at every 2 ms physics step (inside
``step``) and read after it, the ground-truth clearance read at 100 Hz (every fifth step, the
rate the bridge publishes it), the arm sweeping past the obstacles; compared on the median
over 10 ms blocks (five steps and one clearance read) of the wall time per 2 ms step, since the
clearance reads make the steps unequal (the mean is shown too: on a shared machine it mostly
counts the times the process was preempted). The baseline, measured in the same run and
interleaved with the cases in chunks of ``CHUNK`` simulated s, is bare ``mj_step`` on the same
model (no servo law, no clearance), i.e. the floor any Python wrapper can reach. The other rows
keep issue 2's cases (clearance read after every step).
"""

import argparse
import datetime
import math
import os
import platform
import subprocess
import sys
import time
from typing import Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.obstacles import Ellipsoid  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from results_file import publish  # noqa: E402
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim  # noqa: E402

Q0 = np.array([0.3, -1.2, 1.4, -0.7, -1.5, 0.4])
OBSTACLES = [Ellipsoid.sphere((0.0, 1.0, -0.1), 0.3, name='thesis'),
             Ellipsoid.sphere((0.6, 0.2, -0.3), 0.15, velocity=(0.0, 0.05, 0.0), name='moving')]


#: Simulated s per case between switches to the next case.
CHUNK = 0.4
#: The bridge's publish period in lockstep (one clearance read), s.
PERIOD = 0.01
TARGET = ('**servo, 2 obstacles, contacts every 2 ms step, clearance at 100 Hz** (target)')
BASELINE = 'bare mj_step (baseline)'
#: Earlier results, appended below a new report (the before of issue 17's changes).
HISTORY = os.path.join(ROOT, 'bench', 'results', 'sim_history.md')


def _command(t: float) -> np.ndarray:
    """Return the (6,) joint velocity command at time ``t`` s, rad/s: a slow sweep."""
    phases = np.arange(6)
    return 0.6 * np.sin(2.0 * math.pi * 0.25 * t + phases)


class _Case:
    """One case of the benchmark, run in chunks so that the cases interleave.

    Args:
        mode: the sim's mode; None: bare ``mj_step`` (the baseline) on the servo model.
        obstacles: the obstacles.
        dt: duration of each ``step`` call, s.
        monitor: read ``contacts()`` after every call and ``clearance()`` after every
            ``clearance_every``-th.
        clearance_every: calls between clearance reads.
    """

    def __init__(self, mode: str | None, obstacles: List[Ellipsoid], dt: float,
                 monitor: bool = False, clearance_every: int = 1) -> None:
        self.sim = UR10Sim(mode=mode or 'servo', q0=Q0)
        self.sim.set_obstacles(obstacles)
        self.bare = mode is None
        if self.bare:
            self.sim.data.ctrl[:] = self.sim.data.qfrc_bias
        self.dt, self.monitor, self.every = dt, monitor, clearance_every
        self.obstacles = obstacles
        self.samples: List[int] = []
        self.clearance = math.inf
        self.contacts = 0
        self.wall = 0.0
        self.calls = 0

    def run(self, seconds: float) -> None:
        """Time ``seconds`` more of simulated time."""
        steps = round(seconds / self.dt)
        sim, samples = self.sim, self.samples
        start = time.perf_counter()
        if self.bare:
            model, data = sim.model, sim.data
            for _ in range(steps):
                tick = time.perf_counter_ns()
                mujoco.mj_step(model, data)
                samples.append(time.perf_counter_ns() - tick)
        else:
            commands = [_command((self.calls + number) * self.dt) for number in range(steps)]
            for number in range(steps):
                tick = time.perf_counter_ns()
                sim.set_command(commands[number])
                sim.step(self.dt)
                if self.monitor:
                    if (self.calls + number) % self.every == 0:
                        self.clearance = min(self.clearance, sim.clearance())
                    self.contacts += sim.contacts()
                samples.append(time.perf_counter_ns() - tick)
        self.calls += steps
        self.wall += time.perf_counter() - start

    def result(self) -> Dict[str, float]:
        """Wall time per step (median, p99, mean, µs), sim / wall time, clearance, contacts."""
        samples = np.asarray(self.samples, dtype=float) * 1e-3
        shown = self.monitor and self.obstacles and not self.bare
        # Per publish period (10 ms, one clearance read) rather than per call, so that the
        # median counts the clearance reads too.
        block = max(1, round(PERIOD / self.dt))
        blocks = samples[:len(samples) // block * block].reshape(-1, block).sum(axis=1) / block
        return {'median_us': float(np.median(blocks)),
                'p99_block_us': float(np.percentile(blocks, 99)),
                'p99_us': float(np.percentile(samples, 99)),
                'mean_us': float(np.mean(samples)),
                'realtime': self.calls * self.dt / self.wall, 'dt': self.dt,
                'min_clearance': self.clearance if shown else math.nan,
                'contacts': self.contacts}


def _cases() -> Dict[str, _Case]:
    """Return the cases by label, the baseline first."""
    return {
        BASELINE: _Case(None, [], TIMESTEP),
        'servo, no obstacles, 2 ms steps': _Case('servo', [], TIMESTEP),
        TARGET: _Case('servo', OBSTACLES, TIMESTEP, True, 5),
        'servo, 2 obstacles, clearance + contacts every 2 ms step':
            _Case('servo', OBSTACLES, TIMESTEP, True),
        'servo, 2 obstacles, 8 ms steps (125 Hz), clearance + contacts each':
            _Case('servo', OBSTACLES, 4 * TIMESTEP, True),
        'kinematic, 2 obstacles, clearance + contacts every 2 ms step':
            _Case('kinematic', OBSTACLES, TIMESTEP, True),
    }


def _commit() -> str:
    """Return the checked-out commit (with ``+`` if the tree has changes), or ``unknown``."""
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, check=True,
                                capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=ROOT, check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return commit + ('+' if dirty.strip() else '')


def _summary(results: Dict[str, Dict[str, float]], seconds: float, load: float) -> List[str]:
    """Return the report's top section: command, commit, load, the target's ratios."""
    baseline, target = results[BASELINE], results[TARGET]
    ratio = target['median_us'] / baseline['median_us']
    verdict = 'met' if ratio <= 3.0 else 'NOT met'
    return [
        '# UR10Sim benchmark',
        '',
        f'Command: `OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/sim.py --seconds {seconds:g}` '
        f'at commit {_commit()} '
        f'({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, '
        f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average '
        f'{load:.2f} before and {os.getloadavg()[0]:.2f} after, Python '
        f'{platform.python_version()}, MuJoCo {mujoco.__version__}).',
        '',
        f'Target <= 3x bare mj_step (servo, two obstacles, contacts every 2 ms step, clearance '
        f'at 100 Hz), against the bare `mj_step` measured in the same run: **{ratio:.2f}x** on '
        f"the median 10 ms block, {target['p99_block_us'] / baseline['p99_block_us']:.2f}x on "
        f"the p99 block ({target['median_us']:.1f} and {target['p99_block_us']:.1f} µs per "
        f"step against {baseline['median_us']:.1f} and {baseline['p99_block_us']:.1f}) "
        f"({target['mean_us'] / baseline['mean_us']:.2f}x on the mean, which also counts the "
        f'times this process was preempted on the shared machine): {verdict}.',
    ]


def _table(results: Dict[str, Dict[str, float]], seconds: float) -> List[str]:
    """Return the explanation and the table of every case."""
    baseline = results[BASELINE]['median_us']
    baseline_mean = results[BASELINE]['mean_us']
    lines = [
        f'{seconds:g} simulated s per case; the arm sweeps past the thesis sphere (0, 1, -0.1) '
        'r = 0.3 and a moving sphere. Wall time per `step()` call (with `set_command` and, where '
        'stated, `clearance()` + `contacts()`); median over 10 ms blocks (the mean of the steps '
        'of a block; one clearance read per block in the target case), p99 over the calls. '
        '"x real time (median)" = step duration / median wall time per step; "x real time '
        '(run)" = simulated s / wall s over the whole run, which also counts the times the '
        'process was preempted on this shared machine (see p99); '
        '"x bare" = median (and mean) wall time per 2 ms simulated over the bare `mj_step` '
        'median (mean), same run, same model. Contacts are checked inside `step()` at every '
        'physics step in every case with obstacles; "contacts" sums the `contacts()` reads.',
        '',
        '| case | median µs / step | p99 µs / step | mean µs / step | x real time (median) | '
        'x real time (run) | x bare (median) | x bare (mean) | min clearance m | contacts |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for name, result in results.items():
        per_timestep = result['median_us'] * TIMESTEP / result['dt']
        mean_timestep = result['mean_us'] * TIMESTEP / result['dt']
        lines.append(f"| {name} | {result['median_us']:.1f} | {result['p99_us']:.1f} | "
                     f"{result['mean_us']:.1f} | "
                     f"{result['dt'] * 1e6 / result['median_us']:.0f} | "
                     f"{result['realtime']:.0f} | {per_timestep / baseline:.2f} | "
                     f'{mean_timestep / baseline_mean:.2f} | '
                     f"{result['min_clearance']:.3f} | {result['contacts']} |")
    return lines


def main() -> None:
    """Run the cases interleaved and write the Markdown report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='simulated s per case')
    parser.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results', 'sim.md'))
    parser.add_argument('--history', default=HISTORY,
                        help='Markdown kept below the new results (earlier runs); "" for none')
    arguments = parser.parse_args()
    seconds, load = arguments.seconds, os.getloadavg()[0]
    cases = _cases()
    # Interleaved in chunks, so that a change in the machine's load reaches every case alike.
    chunks = max(1, round(seconds / CHUNK))
    for _ in range(chunks):
        for case in cases.values():
            case.run(seconds / chunks)
    results = {name: case.result() for name, case in cases.items()}
    lines = _summary(results, seconds, load) + [''] + _table(results, seconds) + ['']
    if arguments.history and os.path.exists(arguments.history):
        with open(arguments.history, encoding='utf-8') as stream:
            lines += ['', stream.read().rstrip(), '']
    publish('\n'.join(lines), arguments.output)


if __name__ == '__main__':
    main()
