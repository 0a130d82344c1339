"""Time from process start to the first controller command, with a cold and a warm numba cache.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/startup.py [--repeats 3]
                                                             [--output bench/results/startup.md]

Each sample is a fresh ``python -c`` process that imports the controller (which compiles or
loads every numba kernel of the core at import: ``hqp_controller/jit.py``), builds a
``Controller('table_4_4')`` and computes its first command with two spheres; the time is
measured from just before the process is started to the command, so it includes the
interpreter's start and every import. "cold": an empty ``NUMBA_CACHE_DIR`` (every kernel is
compiled, as on the first run after an install or a change of the sources); "warm": the same
directory again (every kernel loaded from the cache). A bare ``python -c pass`` and
``import numpy, pinocchio`` in the same run are the floor. The node adds rclpy's own start-up
(its import and a context, measured here too) to these.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from typing import Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
from results_file import machine_line, publish  # noqa: E402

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


def _seconds(code: str, cache_dir: str) -> float:
    """Wall time of a fresh interpreter running ``code`` with ``cache_dir`` as numba's cache."""
    env = {key: value for key, value in os.environ.items() if not key.startswith('NUMBA_')}
    env['NUMBA_CACHE_DIR'] = cache_dir
    env['PYTHONPATH'] = ROOT
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    started = time.perf_counter()
    subprocess.run([sys.executable, '-c', code], cwd=cache_dir, env=env, check=True,
                   capture_output=True)
    return time.perf_counter() - started


def run(repeats: int) -> Dict[str, List[float]]:
    """Time every case ``repeats`` times, each cold case with its own empty cache."""
    times: Dict[str, List[float]] = {'cold': [], 'warm': [], 'rclpy init': []}
    times.update({name: [] for name in FLOOR})
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache_dir:
            times['cold'].append(_seconds(FIRST_COMMAND, cache_dir))
            times['warm'].append(_seconds(FIRST_COMMAND, cache_dir))
            times['rclpy init'].append(_seconds(RCLPY, cache_dir))
            for name, code in FLOOR.items():
                times[name].append(_seconds(code, cache_dir))
    return times


def report(times: Dict[str, List[float]], command: str) -> str:
    """Format the timings as the markdown of ``bench/results/startup.md``."""
    labels = {'cold': 'first command, cold numba cache (compiles every kernel)',
              'warm': 'first command, warm numba cache (target)',
              'rclpy init': 'import rclpy + init + shutdown (what a node adds)',
              'python -c pass': 'python -c pass (floor)',
              'import numpy, pinocchio': 'import numpy, pinocchio (floor)'}
    warm = float(np.median(times['warm']))
    lines = [
        '# Start-up: process start to the first controller command',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        'Each sample is a fresh interpreter: import the controller, build '
        "`Controller('table_4_4')`, compute one command with two spheres; timed from before "
        'the process starts. Cold: an empty `NUMBA_CACHE_DIR`; warm: the same directory again. '
        f"{len(times['warm'])} samples per case; median (min-max) s.",
        '',
        '| case | median s | min s | max s |',
        '|---|---|---|---|',
    ]
    for name, values in times.items():
        lines.append(f'| {labels[name]} | {np.median(values):.2f} | {np.min(values):.2f} | '
                     f'{np.max(values):.2f} |')
    with_node = warm + float(np.median(times['rclpy init']))
    lines += [
        '',
        '| target | met |',
        '|---|---|',
        f'| first command <= 3 s with a warm cache ({warm:.2f} s; {with_node:.2f} s with '
        f"rclpy's start-up added) | {'yes' if with_node <= 3.0 else 'no'} |",
        '',
        'The kernels are compiled eagerly at import with `cache=True`: numba writes the machine '
        'code next to the sources (`__pycache__`) or, for a read-only install, to its per-user '
        'cache, so only the first process after an install or a change of the sources pays the '
        'cold time; `make setup` runs one such import to fill it.',
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results',
                                                         'startup.md'))
    args = parser.parse_args()
    if args.repeats < 1:
        raise ValueError('--repeats must be >= 1')
    command = ('OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/startup.py '
               + ' '.join(sys.argv[1:])).strip()
    publish(report(run(args.repeats), command), args.output)


if __name__ == '__main__':
    main()
