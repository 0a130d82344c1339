"""Time from process start to the first controller command, with a cold and a warm numba cache.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/startup.py [--repeats 3]
                                                             [--output bench/results/startup.md]

Each sample is a fresh ``python -c`` process that imports the controller (which takes every
kernel of the core from the ahead-of-time module, or compiles or loads it with numba:
``hqp_controller/jit.py``), builds a ``Controller('table_4_4')`` and computes its first command
with two spheres; the time is measured from just before the process is started to the command,
so it includes the interpreter's start and every import. "AOT": the kernels of the module
``make setup`` builds (``python -m hqp_controller.jit``), numba not imported; "warm": numba
(``HQP_DMP_NO_AOT=1``) loading every kernel from its cache; "cold": numba with an empty
``NUMBA_CACHE_DIR`` (every kernel compiled, as on the first run after a change of the sources
without a rebuild). A bare ``python -c pass`` and ``import numpy, pinocchio`` in the same run are
the floor. The node adds rclpy's own start-up (its import and a context, measured here too) to
these. The cases are interleaved, ``--repeats`` times (the cold case ``--cold-repeats`` times, as
each takes minutes).
"""

import os
import subprocess
import sys
import tempfile
import time
from typing import Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.jit import NO_AOT  # noqa: E402
import numpy as np  # noqa: E402
from results_file import command_line, machine_line, positive, publish, report_parser  # noqa: E402

FIRST_COMMAND = """
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
controller = Controller('table_4_4')
q = [0.0, -1.2, 1.5, -1.87, -1.57, 0.0]
spheres = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15), Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15)]
output = controller.step(q, Target((0.8, -0.3, 0.3), (0.0, 0.0, 0.0)), spheres, 0.0)
assert output.command.shape == (6,)
"""
RCLPY = """
import rclpy
rclpy.init()
rclpy.shutdown()
"""
FLOOR = {'python -c pass': 'pass', 'import numpy, pinocchio': 'import numpy, pinocchio'}


def _seconds(code: str, cache_dir: str, aot: bool = True) -> float:
    """Wall time of a fresh interpreter running ``code`` with ``cache_dir`` as numba's cache."""
    env = {key: value for key, value in os.environ.items()
           if not key.startswith('NUMBA_') and key != NO_AOT}
    env['NUMBA_CACHE_DIR'] = cache_dir
    if not aot:
        env[NO_AOT] = '1'
    env['PYTHONPATH'] = ROOT
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    started = time.perf_counter()
    subprocess.run([sys.executable, '-c', code], cwd=cache_dir, env=env, check=True,
                   capture_output=True)
    return time.perf_counter() - started


def run(repeats: int, cold_repeats: int) -> Dict[str, List[float]]:
    """Time every case ``repeats`` times, each cold case with its own empty cache."""
    times: Dict[str, List[float]] = {'aot': [], 'warm': [], 'cold': [], 'rclpy init': []}
    times.update({name: [] for name in FLOOR})
    for repeat in range(repeats):
        with tempfile.TemporaryDirectory() as cache_dir:
            if repeat < cold_repeats:
                times['cold'].append(_seconds(FIRST_COMMAND, cache_dir, aot=False))
            else:
                # Fill this empty cache for the warm case, untimed.
                _seconds(FIRST_COMMAND, cache_dir, aot=False)
            times['warm'].append(_seconds(FIRST_COMMAND, cache_dir, aot=False))
            times['aot'].append(_seconds(FIRST_COMMAND, cache_dir))
            times['rclpy init'].append(_seconds(RCLPY, cache_dir))
            for name, code in FLOOR.items():
                times[name].append(_seconds(code, cache_dir))
    return times


def report(times: Dict[str, List[float]], command: str) -> str:
    """Format the timings as the markdown of ``bench/results/startup.md``."""
    labels = {'aot': 'first command, AOT kernels (make setup; target)',
              'warm': 'first command, numba, warm cache',
              'cold': 'first command, numba, cold cache (compiles every kernel)',
              'rclpy init': 'import rclpy + init + shutdown (what a node adds)',
              'python -c pass': 'python -c pass (floor)',
              'import numpy, pinocchio': 'import numpy, pinocchio (floor)'}
    warm = float(np.median(times['aot']))
    numba_warm = float(np.median(times['warm']))
    lines = [
        '# Start-up: process start to the first controller command',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        'Each sample is a fresh interpreter: import the controller, build '
        "`Controller('table_4_4')`, compute one command with two spheres; timed from before "
        'the process starts. AOT: the kernels `make setup` compiles ahead of time, numba not '
        'imported; numba warm: `HQP_DMP_NO_AOT=1`, every kernel loaded from the numba cache; '
        'cold: the same with an empty `NUMBA_CACHE_DIR`. '
        f"{len(times['aot'])} samples per case ({len(times['cold'])} cold); median (min-max) s.",
        '',
        '| case | median s | min s | max s |',
        '|---|---|---|---|',
    ]
    for name, values in times.items():
        if not values:
            continue
        lines.append(f'| {labels[name]} | {np.median(values):.2f} | {np.min(values):.2f} | '
                     f'{np.max(values):.2f} |')
    with_node = warm + float(np.median(times['rclpy init']))
    lines += [
        '',
        '| target | met |',
        '|---|---|',
        f'| first command <= 3 s with a warm cache ({warm:.2f} s with the AOT kernels; '
        f"{with_node:.2f} s with rclpy's start-up added; numba's warm cache {numba_warm:.2f} s) "
        f"| {'yes' if with_node <= 3.0 else 'no'} |",
        '',
        '`make setup` compiles every kernel ahead of time into `hqp_controller/_aot_kernels*.so` '
        '(`python -m hqp_controller.jit`) with a digest of the sources: a process whose sources '
        'match it never imports numba. When a source changed since (or `HQP_DMP_NO_AOT` is set) '
        'every kernel is compiled eagerly at import with `cache=True` instead, and numba writes '
        'the machine code next to the sources (`__pycache__`) or, for a read-only install, to its '
        'per-user cache, so only the first process after a change pays the cold time.',
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = report_parser(__doc__, 'startup.md')
    parser.add_argument('--repeats', type=positive(), default=3)
    parser.add_argument('--cold-repeats', type=int, default=1,
                        help='how many of the repeats also time a cold numba cache')
    args = parser.parse_args()
    command = command_line(__file__)
    publish(report(run(args.repeats, args.cold_repeats), command), args.output)


if __name__ == '__main__':
    main()
