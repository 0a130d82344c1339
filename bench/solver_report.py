"""The Markdown report of ``bench/solver.py`` (``bench/results/solver.md``)."""

import datetime
import os
import platform
from typing import Dict, List

import numba
import numpy as np
from provenance import provenance
import scipy

DESCRIPTIONS = {
    'a': 'n=6: 6 box + 6 avoidance + 3 tracking + 6 posture',
    'b': 'n=6: 18 box (3 stacked) + 14 avoidance + 3 tracking + 6 posture',
    'c': 'n=30: 30 box + 20 inequality + 12 equality + 30 posture',
}
TARGETS_US = {'a': 40.0, 'b': 50.0}
SPEEDUP_TARGET = 3.0
SOTH_TARGET_US = 11.0
# Every so many steps the warm solution is also checked against the refined reference (bench/
# solver.py does it).
REFERENCE_EVERY = 10


def _header(command: str, trajectories: int, steps: int,
            first_call: Dict[str, float]) -> List[str]:
    """Return the title, command, machine, commit, load and the first-call paragraph."""
    now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    return [
        '# HQP solver benchmark',
        '',
        f'Command: `{command}` ({now}, {platform.machine()}, {os.cpu_count()} cores, Python '
        f'{platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, numba '
        f'{numba.__version__}).',
        '',
        'At the end of the run: ' + provenance(),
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
        'median / HQP median; "x DAQP" = HQP median / baseline median.',
        '',
    ]


def _main_table(results: Dict[str, Dict[str, object]]) -> List[str]:
    """One row per shape: warm, building, cold and baseline times, convergence, agreement."""
    lines = [
        '| shape | HQP warm median / p99 µs | x DAQP median / p99 | warm incl. building the '
        'Levels median / p99 µs | warm iterations mean / max | HQP cold median / p99 µs | '
        'cold iterations mean / max | DAQP cascade median / p99 µs | x speed-up warm | '
        'x speed-up cold | HQP not converged | cascade failed | max abs x diff vs cold / vs '
        'cascade | disagreements with the refined reference |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for shape, r in results.items():
        w, c, b = r['warm'], r['cold'], r['base']
        lines.append(
            f"| ({shape}) {DESCRIPTIONS[shape]} | {w['median']:.1f} / {w['p99']:.1f} | "
            f"{w['median'] / b['median']:.3f} / {w['p99'] / b['p99']:.3f} | "
            f"{r['build']['median']:.1f} / {r['build']['p99']:.1f} | "
            f"{r['warm_its'][0]:.3f} / {r['warm_its'][1]} | {c['median']:.1f} / "
            f"{c['p99']:.1f} | {r['cold_its'][0]:.2f} / {r['cold_its'][1]} | "
            f"{b['median']:.1f} / {b['p99']:.1f} | {b['median'] / w['median']:.1f} | "
            f"{b['median'] / c['median']:.1f} | "
            f"{r['not_converged']} of {2 * r['solves']} | {r['base_failed']} of {r['solves']} | "
            f"{r['dev_cold']:.1e} / {r['dev_base']:.1e} | {r['disagreements']} of "
            f"{r['checked']} |")
    return lines


def _verdicts(results: Dict[str, Dict[str, object]]) -> List[str]:
    """Return the targets of issues 2 and 17, met or not, per shape."""
    verdicts = ['', 'Targets (issues 2 and 17):', '']
    for shape, r in results.items():
        w = r['warm']
        speed_warm = r['base']['median'] / w['median']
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
    return verdicts


def _shape_tables(results: Dict[str, Dict[str, object]],
                  cold_rows: List[tuple]) -> List[str]:
    """Return the warm calls' iterations and active rows; the cold first solves at n = 45, 60."""
    lines = ['', 'What the problems look like (warm calls): iterations per call and inequality '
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
    for n, rows, its, failed in cold_rows:
        lines.append(f'| {n} | {rows} | {np.median(its):.0f} / {max(its)} | {failed} of '
                     f'{len(its)} |')
    return lines


def _notes(results: Dict[str, Dict[str, object]]) -> List[str]:
    """Return what the columns compare, and where the time of a warm call goes."""
    kernel = ', '.join(f"{r['kernel']['median']:.1f} µs on ({shape})"
                       for shape, r in results.items())
    python = ', '.join(f"{r['warm']['median'] - r['kernel']['median']:.1f} µs on ({shape})"
                       for shape, r in results.items())
    return [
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
        'search alone (HCOD, eHQP, multipliers, step and release decisions, one numba call, '
        f'`hqp_controller/active_search.py`) takes a median of {kernel} (called through its '
        'machine-code entry point, as `solve` calls it); the rest of a call is Python '
        f"(medians: {python}): comparing the levels' names and shapes with the last call's "
        '(when they match, its keys, level boundaries and active set are reused as they are), '
        'allocating x, the slacks and the active flags (the search writes them), and the '
        "result. The levels' blocks are passed to the search as separate arguments (up to 4 "
        'to `search_few`, up to 8 to `search`; a longer stack is concatenated first), the '
        "search's helpers are inlined into it and its arrays are views of two allocations per "
        'call, and the per-level slack and active views of '
        'the result are sliced when read (`LevelViews`); a caller reading all of them pays '
        'some 0.2 µs per view more.',
        '',
    ]


def report(results: Dict[str, Dict[str, object]], command: str, trajectories: int,
           steps: int, first_call: Dict[str, float], cold_rows: List[tuple]) -> str:
    """Render the results as the markdown of ``bench/results/solver.md``."""
    lines = (_header(command, trajectories, steps, first_call) + _main_table(results)
             + _shape_tables(results, cold_rows) + _verdicts(results) + _notes(results))
    return '\n'.join(lines)
