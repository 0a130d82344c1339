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
import datetime
import gc
import os
import platform
import subprocess
import sys
import tempfile
import time
from typing import Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for path in (ROOT, os.path.join(ROOT, 'test')):
    if path not in sys.path:
        sys.path.insert(0, path)

import daqp  # noqa: E402, F401
from hqp_controller.hqp import _SEARCH, HQPSolver, Level  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
from random_stacks import BENCH_SHAPES, SlowlyVaryingStack  # noqa: E402
from reference_cascade import (compare_to_reference, kanoun_cascade,  # noqa: E402
                               plain_cascade, ReferenceFailed)
from results_file import command_line, publish  # noqa: E402
import scipy  # noqa: E402

DESCRIPTIONS = {
    'a': 'n=6: 6 box + 6 avoidance + 3 tracking + 6 posture',
    'b': 'n=6: 18 box (3 stacked) + 14 avoidance + 3 tracking + 6 posture',
    'c': 'n=30: 30 box + 20 inequality + 12 equality + 30 posture',
}
TARGETS_US = {'a': 40.0, 'b': 50.0}
SPEEDUP_TARGET = 3.0
SOTH_TARGET_US = 11.0
# Every so many steps the warm solution is also checked against the refined reference.
REFERENCE_EVERY = 10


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
    block = np.concatenate([lv.rows_and_bounds for lv in levels])
    ends = np.cumsum([lv.m for lv in levels]).astype(np.int64)
    t0 = time.perf_counter_ns()
    _SEARCH(block, ends, status, -1, solver.rank_tol, solver.feasibility_tol, solver.dual_tol)
    return time.perf_counter_ns() - t0


def run_shape(shape: str, trajectories: int, steps: int) -> Dict[str, object]:
    """Time warm, cold and baseline solves over the trajectories of one shape.

    Returns:
        Timings (µs), iteration counts, convergence failures and the largest deviation of the
        solver's x from the cold solve and from the baseline.
    """
    spec = dict(BENCH_SHAPES[shape])
    n = spec.pop('n')
    warm_ns: List[int] = []
    build_ns: List[int] = []
    cold_ns: List[int] = []
    base_ns: List[int] = []
    warm_its: List[int] = []
    cold_its: List[int] = []
    active_rows: List[int] = []
    kernel_ns: List[int] = []
    not_converged = 0
    base_failed = 0
    dev_cold = 0.0
    dev_base = 0.0
    checked = 0
    disagreements = 0
    cold = HQPSolver(n)
    for trajectory in range(trajectories):
        stack = SlowlyVaryingStack(np.random.default_rng([trajectory, 2026]), n, **spec)
        problems = [stack.at(step) for step in range(steps)]
        tuples = [[(lv.A, lv.lower, lv.upper) for lv in levels] for levels in problems]
        warm = HQPSolver(n)
        warm_x = []
        gc.collect()
        gc.disable()
        # Each solver runs its own pass over the trajectory, as it would in its control loop.
        for step, levels in enumerate(problems):
            fresh = [Level(lv.A, lv.lower, lv.upper, lv.name) for lv in levels]
            keys, sizes = warm._keys(fresh)
            start = warm._remembered(keys, sizes).copy()
            t0 = time.perf_counter_ns()
            w = warm.solve(fresh)
            t1 = time.perf_counter_ns()
            if step:
                kernel_ns.append(_kernel_ns(fresh, start, warm))
            if step:
                warm_ns.append(t1 - t0)
                warm_its.append(w.iterations)
                active_rows.append(sum(int(np.count_nonzero(a & (lv.lower != lv.upper)))
                                       for a, lv in zip(w.active, levels)))
            not_converged += not w.converged
            warm_x.append(w.x)
        rebuild = HQPSolver(n)
        for step, levels in enumerate(problems):
            # Warm again, this time building the Level objects (validation) inside the timing.
            t0 = time.perf_counter_ns()
            rebuilt = [Level(lv.A, lv.lower, lv.upper, lv.name) for lv in levels]
            rebuild.solve(rebuilt)
            if step:
                build_ns.append(time.perf_counter_ns() - t0)
        for step, levels in enumerate(problems):
            cold.reset()
            t0 = time.perf_counter_ns()
            c = cold.solve(levels)
            t1 = time.perf_counter_ns()
            cold_ns.append(t1 - t0)
            cold_its.append(c.iterations)
            not_converged += not c.converged
            dev_cold = max(dev_cold, float(np.max(np.abs(warm_x[step] - c.x))))
        for step, rows in enumerate(tuples):
            t0 = time.perf_counter_ns()
            try:
                x_base = plain_cascade(rows, n)
            except ReferenceFailed:
                x_base = None
            base_ns.append(time.perf_counter_ns() - t0)
            if x_base is None:
                base_failed += 1
            else:
                dev_base = max(dev_base, float(np.max(np.abs(warm_x[step] - x_base))))
        gc.enable()
        for step in range(0, steps, REFERENCE_EVERY):
            try:
                x_ref, _, _ = kanoun_cascade(tuples[step], n)
            except ReferenceFailed:
                continue
            checked += 1
            disagreements += bool(compare_to_reference(problems[step], warm_x[step], x_ref))
    return {
        'warm': _us(warm_ns), 'build': _us(build_ns), 'cold': _us(cold_ns),
        'base': _us(base_ns),
        'warm_its': (float(np.mean(warm_its)), int(np.max(warm_its))),
        'warm_its_all': warm_its, 'active_rows': active_rows, 'kernel': _us(kernel_ns),
        'cold_its': (float(np.mean(cold_its)), int(np.max(cold_its))),
        'not_converged': not_converged, 'dev_cold': dev_cold, 'dev_base': dev_base,
        'solves': len(cold_ns), 'base_failed': base_failed,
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


def report(results: Dict[str, Dict[str, object]], command: str, trajectories: int,
           steps: int, first_call: Dict[str, float], cold_large: List[tuple]) -> str:
    """Render the results as the markdown of ``bench/results/solver.md``."""
    now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    load = os.getloadavg()[0]
    lines = [
        '# HQP solver benchmark',
        '',
        f'Command: `{command}` ({now}, {platform.machine()}, {os.cpu_count()} cores, load '
        f'average {load:.2f} at the end, Python {platform.python_version()}, numpy '
        f'{np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}).',
        '',
        *([f'`OPENBLAS_NUM_THREADS={os.environ["OPENBLAS_NUM_THREADS"]}`: the solver calls no '
           'BLAS; it keeps the numpy / scipy calls of the baseline and of the reference check '
           'from waking a thread pool on this shared machine.', '']
          if os.environ.get('OPENBLAS_NUM_THREADS') else []),
        'First call in a fresh process (import + first solve of a shape (a) stack): '
        f"{first_call['compile']:.1f} s with an empty numba cache (compiling the kernels, once "
        f"per checkout and Python version), {first_call['cached']:.2f} s once the cache holds "
        "them (`__pycache__` next to the sources, or numba's per-user cache when that is "
        'read-only)' + (' (not measured in this run: `--first-call`, from an earlier one).'
                        if first_call.get('reused') else '.'),
        '',
        f'{trajectories} trajectories x {steps} slowly varying steps (100 Hz) per shape. '
        'Wall time of one `solve()` call in µs, as a caller pays it (Python included), on '
        '`Level` objects built freshly before each call. "warm": one solver kept along each '
        'trajectory (its first step, a cold start, is left out); "incl. building the Levels": '
        'the same with the `Level` objects (copy + validation) built inside the timing, as a '
        'controller does every tick; "cold": `reset()` before every solve; '
        'baseline: the Kanoun et al. 2011 cascade, one DAQP QP per level, measured in the same '
        'run on the same problems. Iterations = eHQP solves per call. "x speed-up" = baseline '
        'median / HQP median.',
        '',
        '| shape | HQP warm median / p99 µs | warm incl. building the Levels median / p99 µs | '
        'warm iterations mean / max | '
        'HQP cold median / p99 µs | cold iterations mean / max | DAQP cascade median / p99 µs '
        '| x speed-up warm | x speed-up cold | HQP not converged | cascade failed | max abs x '
        'diff vs cold / vs cascade | disagreements with the refined reference |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    verdicts = []
    for shape, r in results.items():
        w, c, b = r['warm'], r['cold'], r['base']
        speed_warm = b['median'] / w['median']
        speed_cold = b['median'] / c['median']
        lines.append(
            f"| ({shape}) {DESCRIPTIONS[shape]} | {w['median']:.1f} / {w['p99']:.1f} | "
            f"{r['build']['median']:.1f} / {r['build']['p99']:.1f} | "
            f"{r['warm_its'][0]:.3f} / {r['warm_its'][1]} | {c['median']:.1f} / "
            f"{c['p99']:.1f} | {r['cold_its'][0]:.2f} / {r['cold_its'][1]} | "
            f"{b['median']:.1f} / {b['p99']:.1f} | {speed_warm:.1f} | {speed_cold:.1f} | "
            f"{r['not_converged']} of {2 * r['solves']} | {r['base_failed']} of {r['solves']} | "
            f"{r['dev_cold']:.1e} / "
            f"{r['dev_base']:.1e} | {r['disagreements']} of {r['checked']} |")
        checks = []
        if shape in TARGETS_US:
            met = w['median'] <= TARGETS_US[shape]
            checks.append(f"warm median {w['median']:.1f} µs <= {TARGETS_US[shape]:.0f} µs: "
                          f"{'met' if met else 'NOT met'}")
        if shape == 'a':
            met = w['median'] <= SOTH_TARGET_US
            checks.append(f"warm median <= 2x soth's 5.6 µs ({SOTH_TARGET_US:.0f} µs, issue "
                          f"17): {w['median'] / 5.6:.1f}x soth, {'met' if met else 'NOT met'}")
        met = speed_warm >= SPEEDUP_TARGET
        checks.append(f'>= {SPEEDUP_TARGET:.0f}x faster than the DAQP cascade (warm): '
                      f"{speed_warm:.1f}x, {'met' if met else 'NOT met'}")
        verdicts.append(f'- ({shape}) ' + '; '.join(checks))
    lines += ['', 'What the problems look like (warm calls): iterations per call and inequality '
              'rows held active at the solution.', '',
              '| shape | 1 iteration | 2 | 3-5 | > 5 | active inequality rows median / max |',
              '|---|---|---|---|---|---|']
    for shape, r in results.items():
        its = np.asarray(r['warm_its_all'])
        shares = [np.mean(its == 1), np.mean(its == 2), np.mean((its >= 3) & (its <= 5)),
                  np.mean(its > 5)]
        lines.append(f'| ({shape}) | ' + ' | '.join(f'{100.0 * v:.1f} %' for v in shares)
                     + f" | {np.median(r['active_rows']):.0f} / {max(r['active_rows'])} |")
    lines += ['', 'Cold first solves of larger stacks (the shape (c) scaled; default cap, which '
              'grows with the bounded inequality rows):', '',
              '| n | rows | cold iterations median / max | not converged |', '|---|---|---|---|']
    for n, rows, its, failed in cold_large:
        lines.append(f'| {n} | {rows} | {np.median(its):.0f} / {max(its)} | {failed} of '
                     f'{len(its)} |')
    lines += ['', 'Targets (issues 2 and 17):', ''] + verdicts + [
        '',
        'The "vs cascade" column is the largest difference between the solver and the '
        'baseline cascade over all steps; the baseline is regularised (1e-6 ||x||^2 per level) '
        "and its tolerances are DAQP's, so it is not exact. Exactness is checked against the "
        'refined reference `kanoun_cascade` (proximal passes, `test/reference_cascade.py`) on '
        f'every {REFERENCE_EVERY}th step here and on the 384 random stacks of '
        '`test/test_hqp.py`. "cascade failed" counts steps where DAQP reported a level QP '
        'infeasible (timed all the same).',
        '',
        'Where the time goes, measured here on the same warm calls: the compiled active '
        'search alone (HCOD, eHQP, multipliers, step and release decisions, one numba call) '
        'takes a median of ' + ', '.join(f"{r['kernel']['median']:.1f} µs on ({shape})"
                                         for shape, r in results.items())
        + ' (called through its machine-code entry point, as `solve` calls it); the rest of a '
        "call is Python: comparing the levels' names and shapes with the last call's (when "
        'they match, its keys, level boundaries and active set are reused as they are), one '
        'concatenation of the levels and the split of the result into per-level views '
        '(medians of the Python part: ' + ', '.join(
            f"{r['warm']['median'] - r['kernel']['median']:.1f} µs on ({shape})"
            for shape, r in results.items()) + '). '
        'Before the search was compiled it was some 60 numpy / LAPACK calls of 0.3-2.5 µs each '
        'per iteration (67.7 / 69.7 / 106 µs warm medians for (a) / (b) / (c), 2026-12-12 '
        '08:07 UTC). On (c) the '
        'Householder QR of the active rows dominates.',
        '',
    ]
    return '\n'.join(lines)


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
