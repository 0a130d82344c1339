"""What ``Controller.step``'s own CPU clock costs in wall time: tick.py's loop with and without.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick_clock.py [--ticks 1500] [--repeats 3]
        [--output bench/results/tick_clock.md]

``Controller.step`` reads ``time.thread_time`` at its start and end for its ``tick_cpu_us``
diagnostic (the node's ``step_cpu_us`` in ``/hqp/status``). Unlike ``time.perf_counter``, a
thread's CPU clock is a system call (no vDSO). This runs ``bench/tick_scene.py``'s closed loop
(Table 4.4 stack, two spheres, 100 Hz target) alternately with the controller module's clock as
it is and with ``thread_time`` replaced by ``perf_counter`` (the ``tick_cpu_us`` value is then
wrong: a measurement only), ``--repeats`` times each in one process, and reports the wall time
per step: median, p99 and mean. The garbage collector is paused while timing. A measurement of
this machine's cost of the system call, not a change of the controller.
"""

import os
import sys
import time
from typing import Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for path in (ROOT, os.path.join(ROOT, 'bench')):
    if path not in sys.path:
        sys.path.insert(0, path)
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import hqp_controller.controller as controller_module  # noqa: E402
import numpy as np  # noqa: E402
from provenance import report_head  # noqa: E402
from results_file import command_line, publish, report_parser  # noqa: E402
from tick_scene import paired_ticks, SPHERES  # noqa: E402


class _NoCpuClock:
    """The controller module's ``time``, with ``thread_time`` taken from ``perf_counter``."""

    perf_counter = staticmethod(time.perf_counter)
    thread_time = staticmethod(time.perf_counter)


WAYS = (('thread_time (as shipped)', time), ('perf_counter instead', _NoCpuClock))


def measure(ticks: int, repeats: int) -> Dict[str, List[Dict[str, float]]]:
    """Per way, per repeat, the median, p99 and mean wall time of a step, us."""
    results: Dict[str, List[Dict[str, float]]] = {label: [] for label, _ in WAYS}
    try:
        for _ in range(repeats):
            for label, clock in WAYS:
                controller_module.time = clock
                controller = controller_module.Controller('table_4_4')
                steps = np.array([ours for _, ours, _ in paired_ticks(
                    controller, SPHERES, lambda q, target, t: None, ticks, 200)])
                results[label].append({'median': float(np.median(steps)),
                                       'p99': float(np.percentile(steps, 99)),
                                       'mean': float(np.mean(steps))})
    finally:
        controller_module.time = time
    return results


def report(results: Dict[str, List[Dict[str, float]]], command: str, ticks: int) -> str:
    """Return the markdown report."""
    lines = report_head("Controller.step's CPU clock in wall time", command) + [
        f"{ticks} timed steps per repeat of `bench/tick_scene.py`'s loop, the two ways "
        'alternating in one process (module docstring of `bench/tick_clock.py`).',
        '',
        '| repeat | way | median (us) | p99 (us) | mean (us) |',
        '|---|---|---|---|---|',
    ]
    for index in range(len(next(iter(results.values())))):
        for label, _ in WAYS:
            row = results[label][index]
            lines.append(f"| {index + 1} | {label} | {row['median']:.1f} | {row['p99']:.1f} | "
                         f"{row['mean']:.1f} |")
    shipped, without = (np.median([r['median'] for r in results[label]]) for label, _ in WAYS)
    lines += ['', f'Median of the medians: {shipped:.1f} us with the CPU clock, {without:.1f} us '
              f'without ({without / shipped:.2f}x).', '']
    return '\n'.join(lines)


def main() -> None:
    """Parse arguments, measure, write the report."""
    parser = report_parser(__doc__, 'tick_clock.md')
    parser.add_argument('--ticks', type=int, default=1500)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    results = measure(args.ticks, args.repeats)
    publish(report(results, command_line(__file__), args.ticks), args.output)


if __name__ == '__main__':
    main()
