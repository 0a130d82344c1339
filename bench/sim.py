"""Benchmark UR10Sim: simulated seconds per wall second, per-step cost, against raw mj_step.

Run from the repository root:

    .venv/bin/python bench/sim.py [--seconds 10] [--output bench/results/sim.md]

The headline case is issue 17's target (<= 3x bare ``mj_step``): servo mode, two obstacles
(the thesis's sphere and a moving one), contacts checked at every 2 ms physics step (inside
``step``) and read after it, the ground-truth clearance read at 100 Hz (every fifth step, the
rate the bridge publishes it), the arm sweeping past the obstacles; compared on the mean wall
time per 2 ms step, since the clearance reads make the steps unequal. The baseline, measured in
the same run, is bare ``mj_step`` on the same model (no servo law, no clearance), i.e. the
floor any Python wrapper can reach. The other rows keep issue 2's cases (clearance read after
every step).
"""

import argparse
import datetime
import math
import os
import platform
import sys
import time
from typing import Callable, Dict, List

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


TARGET = ('**servo, 2 obstacles, contacts every 2 ms step, clearance at 100 Hz** (target)')


def _command(t: float) -> np.ndarray:
    """Return the (6,) joint velocity command at time ``t`` s, rad/s: a slow sweep."""
    phases = np.arange(6)
    return 0.6 * np.sin(2.0 * math.pi * 0.25 * t + phases)


def _sweep(mode: str, obstacles: List[Ellipsoid], dt: float, monitor: bool,
           seconds: float, clearance_every: int = 1) -> Dict[str, float]:
    """Time one run of ``set_command``, ``step`` and (if ``monitor``) clearance and contacts.

    Args:
        mode: the sim's mode.
        obstacles: the obstacles.
        dt: duration of each ``step`` call, s.
        monitor: read ``contacts()`` after every call and ``clearance()`` after every
            ``clearance_every``-th.
        seconds: simulated time, s.
        clearance_every: calls between clearance reads.

    Returns:
        Wall time per step (median, p99, mean, µs), simulated / wall time over the run, minimum
        clearance (m) and the number of contacts summed over the steps.
    """
    sim = UR10Sim(mode=mode, q0=Q0)
    sim.set_obstacles(obstacles)
    steps = round(seconds / dt)
    commands = [_command(number * dt) for number in range(steps)]
    samples = np.empty(steps)
    clearances = np.full(steps, np.inf)
    contacts = 0
    start = time.perf_counter()
    for number in range(steps):
        tick = time.perf_counter_ns()
        sim.set_command(commands[number])
        sim.step(dt)
        if monitor:
            if number % clearance_every == 0:
                clearances[number] = sim.clearance()
            contacts += sim.contacts()
        samples[number] = time.perf_counter_ns() - tick
    wall = time.perf_counter() - start
    return {'median_us': float(np.median(samples)) * 1e-3,
            'p99_us': float(np.percentile(samples, 99)) * 1e-3,
            'mean_us': float(np.mean(samples)) * 1e-3,
            'realtime': seconds / wall, 'dt': dt,
            'min_clearance': float(np.min(clearances)) if monitor and obstacles else math.nan,
            'contacts': contacts}


def _bare_mj_step(seconds: float) -> Dict[str, float]:
    """Time bare mj_step on the same model with constant controls."""
    sim = UR10Sim(mode='servo', q0=Q0)
    model, data = sim.model, sim.data
    data.ctrl[:] = data.qfrc_bias
    steps = round(seconds / TIMESTEP)
    samples = np.empty(steps)
    start = time.perf_counter()
    for number in range(steps):
        tick = time.perf_counter_ns()
        mujoco.mj_step(model, data)
        samples[number] = time.perf_counter_ns() - tick
    wall = time.perf_counter() - start
    return {'median_us': float(np.median(samples)) * 1e-3,
            'p99_us': float(np.percentile(samples, 99)) * 1e-3,
            'mean_us': float(np.mean(samples)) * 1e-3,
            'realtime': seconds / wall, 'dt': TIMESTEP, 'min_clearance': math.nan,
            'contacts': 0}


def main() -> None:
    """Run the cases and write the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='simulated s per case')
    parser.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results', 'sim.md'))
    arguments = parser.parse_args()
    seconds = arguments.seconds
    cases: Dict[str, Callable[[], Dict[str, float]]] = {
        'bare mj_step (baseline)': lambda: _bare_mj_step(seconds),
        'servo, no obstacles, 2 ms steps': lambda: _sweep('servo', [], TIMESTEP, False, seconds),
        TARGET: lambda: _sweep('servo', OBSTACLES, TIMESTEP, True, seconds, 5),
        'servo, 2 obstacles, clearance + contacts every 2 ms step':
            lambda: _sweep('servo', OBSTACLES, TIMESTEP, True, seconds),
        'servo, 2 obstacles, 8 ms steps (125 Hz), clearance + contacts each':
            lambda: _sweep('servo', OBSTACLES, 4 * TIMESTEP, True, seconds),
        'kinematic, 2 obstacles, clearance + contacts every 2 ms step':
            lambda: _sweep('kinematic', OBSTACLES, TIMESTEP, True, seconds),
    }
    results = {name: case() for name, case in cases.items()}
    baseline = results['bare mj_step (baseline)']['median_us']
    baseline_mean = results['bare mj_step (baseline)']['mean_us']
    lines = [
        '# UR10Sim benchmark',
        '',
        f'Command: `.venv/bin/python bench/sim.py --seconds {seconds:g}` '
        f'({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, '
        f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average '
        f'{os.getloadavg()[0]:.2f} at the end, Python {platform.python_version()}, '
        f'MuJoCo {mujoco.__version__}).',
        '',
        f'{seconds:g} simulated s per case; the arm sweeps past the thesis sphere (0, 1, -0.1) '
        'r = 0.3 and a moving sphere. Wall time per `step()` call (with `set_command` and, where '
        'stated, `clearance()` + `contacts()`). "x real time (median)" = step duration / median '
        'wall time per step; "x real time (run)" = simulated s / wall s over the whole run, which '
        'also counts the times the process was preempted on this shared machine (see p99); '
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
    target = results[TARGET]
    ratio = target['mean_us'] / baseline_mean
    verdict = 'met' if ratio <= 3.0 else 'NOT met'
    lines += ['', 'Target <= 3x bare mj_step (servo, two obstacles, contacts every 2 ms step, '
              f'clearance at 100 Hz): {ratio:.2f}x on the mean step '
              f"({target['median_us'] / baseline:.2f}x on the median): {verdict}.", '']
    text = '\n'.join(lines)
    publish(text, arguments.output)


if __name__ == '__main__':
    main()
