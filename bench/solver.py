"""Benchmark HQPSolver against the cascade of QPs solved with DAQP, in the same run.

Run from the repository root:

    .venv/bin/python bench/solver.py [--trajectories 40] [--steps 100]
                                     [--output bench/results/solver.md]

Shapes (issue 2), random and well conditioned, each trajectory a slowly varying problem as in a
100 Hz loop (``test/random_stacks.py``: SlowlyVaryingStack):

(a) n=6: 6 box + 6 one-sided avoidance rows + 3 tracking + 6 posture;
(b) n=6: 18 box rows (three stacked boxes) + 14 avoidance rows + 3 tracking + 6 posture;
(c) n=30: 30 box + 20 inequality + 12 equality + 30 posture.

Per trajectory, three passes over its steps, each like its own control loop: the warm-started
solver (one solver per trajectory, kept across its steps), cold solves (``reset()`` before each)
and the baseline, the Kanoun cascade with one DAQP QP per level
(``test/reference_cascade.py``: plain_cascade). What a caller pays per ``solve()`` call is
timed, the Python around the compiled search included, on ``Level`` objects built freshly right
before each call as a controller does every tick (their construction is timed separately, in
the "incl. building" column); the baseline's level tuples are built beforehand. The report
also gives the distribution of iterations per call and of rows held active at the solution,
so that a user can tell whether their problems look like these. The garbage collector is paused
while timing. Before that, the first call in a fresh process (import + first solve) is timed in
two subprocesses sharing an empty numba cache directory: the first compiles the solver's
kernels, the second loads them from the cache.
"""

import argparse
import gc
import os
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Tuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for path in (ROOT, os.path.join(ROOT, 'test')):
    if path not in sys.path:
        sys.path.insert(0, path)

import daqp  # noqa: E402, F401
from hqp_controller.hqp import _PADDING, _SEARCH, _SEARCH_FEW, FEW_BLOCKS  # noqa: E402
from hqp_controller.hqp import HQPSolver, Level  # noqa: E402
import numpy as np  # noqa: E402
from random_stacks import BENCH_SHAPES, SlowlyVaryingStack  # noqa: E402
from reference_cascade import (compare_to_reference, kanoun_cascade,  # noqa: E402
                               plain_cascade, ReferenceFailed)
from results_file import command_line, publish  # noqa: E402
from solver_report import REFERENCE_EVERY, report  # noqa: E402


def _us(samples: List[int]) -> Dict[str, float]:
    values = np.asarray(samples, dtype=float) / 1000.0
    return {'median': float(np.median(values)), 'p99': float(np.percentile(values, 99))}


FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
from hqp_controller.hqp import HQPSolver
from random_stacks import BENCH_SHAPES, SlowlyVaryingStack
spec = dict(BENCH_SHAPES['a'])
n = spec.pop('n')
levels = SlowlyVaryingStack(np.random.default_rng(0), n, **spec).at(0)
HQPSolver(n).solve(levels)
print(time.perf_counter() - t0)
"""


def first_call_seconds(cache_dir: str) -> float:
    """Import + first solve (shape (a)) in a fresh interpreter using ``cache_dir`` for numba."""
    env = {key: value for key, value in os.environ.items() if not key.startswith('NUMBA_')}
    env['NUMBA_CACHE_DIR'] = cache_dir
    env['PYTHONPATH'] = os.pathsep.join((ROOT, os.path.join(ROOT, 'test')))
    done = subprocess.run([sys.executable, '-c', FIRST_CALL], cwd=cache_dir, env=env,
                          capture_output=True, text=True, check=True)
    return float(done.stdout.strip())


def _kernel_ns(levels: List[Level], status: np.ndarray, solver: HQPSolver) -> int:
    """Time the compiled active search alone on ``levels`` from the active set ``status``."""
    few = len(levels) <= FEW_BLOCKS
    kernel = _SEARCH_FEW if few else _SEARCH
    blocks = [lv.rows_and_bounds for lv in levels] + list(
        _PADDING[len(levels):FEW_BLOCKS if few else None])
    ends = np.cumsum([lv.m for lv in levels]).astype(np.int64)
    total = int(ends[-1])
    x, w, active = np.empty(solver.n), np.empty(total), np.empty(total, dtype=bool)
    t0 = time.perf_counter_ns()
    kernel(*blocks, len(levels), ends, status, -1, solver.rank_tol, solver.feasibility_tol,
           solver.dual_tol, x, w, active)
    return time.perf_counter_ns() - t0


def _fresh(levels: List[Level]) -> List[Level]:
    """Build new ``Level`` objects with the rows of ``levels``, as a controller does per tick."""
    return [Level(lv.A, lv.lower, lv.upper, lv.name) for lv in levels]


def _warm_pass(problems: List[List[Level]], n: int) -> Dict[str, list]:
    """One warm-started solver along a trajectory: call times, kernel times, iterations."""
    warm = HQPSolver(n)
    out: Dict[str, list] = {'ns': [], 'kernel_ns': [], 'its': [], 'active_rows': [], 'x': [],
                            'not_converged': []}
    for step, levels in enumerate(problems):
        fresh = _fresh(levels)
        keys, sizes = warm._keys(fresh)
        start = warm._remembered(keys, sizes).copy()
        t0 = time.perf_counter_ns()
        result = warm.solve(fresh)
        t1 = time.perf_counter_ns()
        if step:
            out['kernel_ns'].append(_kernel_ns(fresh, start, warm))
            out['ns'].append(t1 - t0)
            out['its'].append(result.iterations)
            out['active_rows'].append(sum(int(np.count_nonzero(a & (lv.lower != lv.upper)))
                                          for a, lv in zip(result.active, levels)))
        out['not_converged'].append(not result.converged)
        out['x'].append(result.x)
    return out


def _rebuild_pass(problems: List[List[Level]], n: int) -> List[int]:
    """Warm again, building the Level objects (validation) inside the timing."""
    solver = HQPSolver(n)
    times = []
    for step, levels in enumerate(problems):
        t0 = time.perf_counter_ns()
        solver.solve(_fresh(levels))
        if step:
            times.append(time.perf_counter_ns() - t0)
    return times


def _cold_pass(problems: List[List[Level]], cold: HQPSolver,
               warm_x: List[np.ndarray]) -> Dict[str, object]:
    """``reset()`` before every solve: call times, iterations, largest x difference to warm."""
    out: Dict[str, object] = {'ns': [], 'its': [], 'not_converged': 0, 'dev': 0.0}
    for step, levels in enumerate(problems):
        cold.reset()
        t0 = time.perf_counter_ns()
        result = cold.solve(levels)
        out['ns'].append(time.perf_counter_ns() - t0)
        out['its'].append(result.iterations)
        out['not_converged'] += not result.converged
        out['dev'] = max(out['dev'], float(np.max(np.abs(warm_x[step] - result.x))))
    return out


def _baseline_pass(tuples: List[list], n: int, warm_x: List[np.ndarray]) -> Dict[str, object]:
    """Run the DAQP cascade on the same problems: times, failures, largest x diff to warm."""
    out: Dict[str, object] = {'ns': [], 'failed': 0, 'dev': 0.0}
    for step, rows in enumerate(tuples):
        t0 = time.perf_counter_ns()
        try:
            x_base = plain_cascade(rows, n)
        except ReferenceFailed:
            x_base = None
        out['ns'].append(time.perf_counter_ns() - t0)
        if x_base is None:
            out['failed'] += 1
        else:
            out['dev'] = max(out['dev'], float(np.max(np.abs(warm_x[step] - x_base))))
    return out


def _reference_checks(problems: List[List[Level]], tuples: List[list], n: int,
                      warm_x: List[np.ndarray]) -> Tuple[int, int]:
    """Every ``REFERENCE_EVERY`` th step against the refined reference: (checked, disagreeing)."""
    checked = disagreements = 0
    for step in range(0, len(problems), REFERENCE_EVERY):
        try:
            x_ref, _, _ = kanoun_cascade(tuples[step], n)
        except ReferenceFailed:
            continue
        checked += 1
        disagreements += bool(compare_to_reference(problems[step], warm_x[step], x_ref))
    return checked, disagreements


def run_shape(shape: str, trajectories: int, steps: int) -> Dict[str, object]:
    """Time warm, cold and baseline solves over the trajectories of one shape.

    Per trajectory, each pass runs as its own control loop would; the garbage collector is
    paused while timing.

    Returns:
        Timings (µs), iteration counts, convergence failures and the largest deviation of the
        solver's x from the cold solve and from the baseline.
    """
    spec = dict(BENCH_SHAPES[shape])
    n = spec.pop('n')
    totals: Dict[str, list] = {key: [] for key in ('warm', 'kernel', 'build', 'cold', 'base',
                                                   'warm_its', 'cold_its', 'active_rows')}
    not_converged = base_failed = checked = disagreements = 0
    dev_cold = dev_base = 0.0
    cold = HQPSolver(n)
    for trajectory in range(trajectories):
        stack = SlowlyVaryingStack(np.random.default_rng([trajectory, 2026]), n, **spec)
        problems = [stack.at(step) for step in range(steps)]
        tuples = [[(lv.A, lv.lower, lv.upper) for lv in levels] for levels in problems]
        gc.collect()
        gc.disable()
        warm = _warm_pass(problems, n)
        totals['build'] += _rebuild_pass(problems, n)
        colds = _cold_pass(problems, cold, warm['x'])
        base = _baseline_pass(tuples, n, warm['x'])
        gc.enable()
        more_checked, more_disagreements = _reference_checks(problems, tuples, n, warm['x'])
        totals['warm'] += warm['ns']
        totals['kernel'] += warm['kernel_ns']
        totals['warm_its'] += warm['its']
        totals['active_rows'] += warm['active_rows']
        totals['cold'] += colds['ns']
        totals['cold_its'] += colds['its']
        totals['base'] += base['ns']
        not_converged += sum(warm['not_converged']) + colds['not_converged']
        base_failed += base['failed']
        dev_cold, dev_base = max(dev_cold, colds['dev']), max(dev_base, base['dev'])
        checked += more_checked
        disagreements += more_disagreements
    return {
        'warm': _us(totals['warm']), 'build': _us(totals['build']), 'cold': _us(totals['cold']),
        'base': _us(totals['base']), 'kernel': _us(totals['kernel']),
        'warm_its': (float(np.mean(totals['warm_its'])), int(np.max(totals['warm_its']))),
        'warm_its_all': totals['warm_its'], 'active_rows': totals['active_rows'],
        'cold_its': (float(np.mean(totals['cold_its'])), int(np.max(totals['cold_its']))),
        'not_converged': not_converged, 'dev_cold': dev_cold, 'dev_base': dev_base,
        'solves': len(totals['cold']), 'base_failed': base_failed,
        'checked': checked, 'disagreements': disagreements,
    }


def cold_large(trajectories: int = 10) -> List[tuple]:
    """Cold first solves at n = 45 and 60: (n, rows, iterations, not converged) per size."""
    rows = []
    for n in (45, 60):
        iterations, failed = [], 0
        for trajectory in range(trajectories):
            stack = SlowlyVaryingStack(np.random.default_rng([trajectory, 7]), n, n, 2 * n // 3,
                                       2 * n // 5)
            levels = stack.at(0)
            result = HQPSolver(n).solve(levels)
            iterations.append(result.iterations)
            failed += not result.converged
        rows.append((n, sum(lv.m for lv in levels), iterations, failed))
    return rows


def main() -> None:
    """Parse arguments, run the three shapes and write the markdown report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--trajectories', type=int, default=40)
    parser.add_argument('--steps', type=int, default=100)
    parser.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results', 'solver.md'))
    parser.add_argument('--first-call', type=float, nargs=2, metavar=('COMPILE', 'CACHED'),
                        help='report these first-call times, s (of an earlier run) instead of '
                             'measuring them again (some minutes on a loaded machine)')
    args = parser.parse_args()
    threads = os.environ.get('OPENBLAS_NUM_THREADS')
    command = command_line(__file__,
                           environment=f'OPENBLAS_NUM_THREADS={threads}' if threads else '')
    if args.first_call:
        first_call = {'compile': args.first_call[0], 'cached': args.first_call[1],
                      'reused': True}
    else:
        with tempfile.TemporaryDirectory() as cache_dir:
            first_call = {'compile': first_call_seconds(cache_dir),
                          'cached': first_call_seconds(cache_dir)}
    print(f"first call: {first_call['compile']:.1f} s compiling, "
          f"{first_call['cached']:.2f} s cached", flush=True)
    results = {}
    for shape in sorted(BENCH_SHAPES):
        results[shape] = run_shape(shape, args.trajectories, args.steps)
        r = results[shape]
        print(f"({shape}) warm {r['warm']['median']:.1f}/{r['warm']['p99']:.1f} us, "
              f"cold {r['cold']['median']:.1f}/{r['cold']['p99']:.1f} us, "
              f"daqp {r['base']['median']:.1f}/{r['base']['p99']:.1f} us, "
              f"its warm {r['warm_its']} cold {r['cold_its']}", flush=True)
    cold_rows = cold_large()
    text = report(results, command, args.trajectories, args.steps, first_call, cold_rows)
    publish(text, args.output)


if __name__ == '__main__':
    main()
