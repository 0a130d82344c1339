"""Benchmark the cost of the self_avoidance task in the default stack, same run.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/self_avoidance.py [--ticks 2000]
                                                                    [--output FILE]

Default output: bench/results/self_avoidance.md.

The closed loop of bench/tick.py (the UR10, two spheres a target sweeps through, kinematic
integration) with the default stack ``table_4_4_smooth``; at every tick a second controller
with the same stack minus its ``self_avoidance`` task (the baseline) is stepped at the same q
and target, and the task's own ``rows`` call is timed alone. Reported: median and p99 of each, CPU
(the thread's time) and wall, and the ratio of the CPU medians of the full tick to the
baseline's. On a loaded machine the wall times are the scheduler's: the first call of each tick
(the full tick) absorbs most of the waits for a core, so only the CPU times compare.
"""

import copy
import gc
import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))

from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
from hqp_controller.tasks.base import TickState  # noqa: E402
from hqp_controller.tasks.self_avoidance import SelfAvoidanceTask  # noqa: E402
import numpy as np  # noqa: E402
from results_file import machine_line, publish, report_parser  # noqa: E402
import yaml  # noqa: E402


# bench/tick.py's scene (not imported: it needs mink).
SPHERES = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15, name='outer'),
           Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15, name='inner')]
START = np.array([0.8, -0.3, 0.3])
SEED = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
PERIOD = 8.0
NAMES = ('tick, table_4_4_smooth', 'tick, same stack without self_avoidance',
         'self_avoidance rows alone (with the kinematics)')


def target_at(t: float) -> Target:
    """Target sweeping y between -0.3 and 0.5 m through the spheres, period 8 s."""
    phase = 2.0 * np.pi * t / PERIOD
    position = START + np.array([0.0, 0.4 * (1.0 - np.cos(phase)), 0.0])
    velocity = np.array([0.0, 0.4 * np.sin(phase) * 2.0 * np.pi / PERIOD, 0.0])
    return Target(position, velocity)


def _stacks() -> tuple:
    with open(os.path.join(ROOT, 'config', 'stacks', 'table_4_4_smooth.yaml')) as stream:
        full = yaml.safe_load(stream)
    baseline = copy.deepcopy(full)
    for level in baseline['levels']:
        level['tasks'] = [t for t in level['tasks'] if t['type'] != 'self_avoidance']
    return full, baseline


def main() -> None:
    """Run the loop and print (or write) the table."""
    parser = report_parser(__doc__, 'self_avoidance.md')
    parser.add_argument('--ticks', type=int, default=2000)
    parser.add_argument('--warmup', type=int, default=200)
    args = parser.parse_args()
    full, baseline = _stacks()
    controller = Controller({'stack': full})
    reference = Controller({'stack': baseline})
    task = next(t for level in controller.stack.levels for t in level.tasks
                if isinstance(t, SelfAvoidanceTask))
    q = controller.robot.inverse_position(START, SEED)
    dt = controller.dt
    samples = {name: ([], []) for name in NAMES}
    qd = np.zeros(6)
    gc.disable()
    try:
        for k in range(args.warmup + args.ticks):
            t = k * dt
            target = target_at(t)
            calls = (lambda: controller.step(q, target, SPHERES, t),
                     lambda: reference.step(q, target, SPHERES, t),
                     lambda: task.rows(TickState(controller.robot, controller.robot.forward(q),
                                                 qd, target, SPHERES, t, dt, 0.2)))
            for name, call in zip(NAMES, calls):
                wall, cpu = time.perf_counter_ns(), time.thread_time_ns()
                result = call()
                cpu, wall = time.thread_time_ns() - cpu, time.perf_counter_ns() - wall
                if name == NAMES[0]:
                    output = result
                if k >= args.warmup:
                    samples[name][0].append(wall / 1e3)
                    samples[name][1].append(cpu / 1e3)
            qd = output.command
            q = q + output.command * dt
    finally:
        gc.enable()
    lines = [
        '# self_avoidance cost in the default stack',
        '',
        f'Command: `OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/self_avoidance.py '
        f'--ticks {args.ticks}`',
        '',
        machine_line(),
        '',
        '| what | CPU median (us) | CPU p99 (us) | wall median (us) | wall p99 (us) |',
        '|---|---:|---:|---:|---:|',
    ]
    for name in NAMES:
        wall, cpu = samples[name]
        lines.append(f'| {name} | {np.median(cpu):.0f} | {np.percentile(cpu, 99):.0f} | '
                     f'{np.median(wall):.0f} | {np.percentile(wall, 99):.0f} |')
    ratio = np.median(samples[NAMES[0]][1]) / np.median(samples[NAMES[1]][1])
    lines += ['', f'Ratio of the CPU medians (with / without): {ratio:.2f}. CPU: the '
              'thread time of the process (``time.thread_time_ns``), which the other jobs on '
              'the machine do not inflate as they do the wall time.', '']
    publish('\n'.join(lines), args.output)


if __name__ == '__main__':
    main()
