"""The analysis and the Markdown report of ``bench/stall.py``: silences judged, blocks pooled."""

import argparse
from typing import Any

from hqp_dmp.run_metadata import git_commit
import numpy as np
from results_file import machine_line
from stall_driver import ACCELERATION, RATE, SILENCE, STATE_TIMEOUT

#: s at the start of each block left out of the rates (the previous block's load ending).
SETTLE = 0.5


def _is_ramp(previous: np.ndarray, command: np.ndarray) -> bool:
    step = ACCELERATION / RATE
    return bool(np.allclose(command, previous - np.clip(previous, -step, step), atol=1e-9))


def judge_silences(commands: list[tuple[float, np.ndarray]], fresh: list[float]
                   ) -> tuple[int, int, list[float]]:
    """Return (passed, judged, lateness of the last non-ramp command per silence, ms)."""
    times = np.array([t for t, _ in commands])
    passed = judged = 0
    lateness = []
    for t0 in fresh:
        window = np.flatnonzero((times > t0) & (times < t0 + SILENCE))
        if len(window) == 0 or window[0] == 0:
            continue
        before = commands[window[0] - 1][1]
        if np.max(np.abs(before)) <= ACCELERATION / RATE:
            continue  # at rest: a ramp is indistinguishable from holding still
        judged += 1
        last = t0
        for i in window:
            if not _is_ramp(commands[i - 1][1], commands[i][1]):
                last = times[i]
            else:
                break
        lateness.append((last - t0) * 1e3)
        passed += last - t0 <= STATE_TIMEOUT + 1.0 / RATE
    return passed, judged, lateness


def _rates(times: np.ndarray, gaps: np.ndarray, seconds: float) -> dict[str, float]:
    gaps = gaps * 1e3 if len(gaps) else np.array([np.nan])
    return {'kept': 100.0 * len(times) / (seconds * RATE),
            'gap_p50': float(np.median(gaps)), 'gap_p99': float(np.percentile(gaps, 99)),
            'gap_max': float(np.max(gaps))}


def _median_of(status: list[dict[str, str]], key: str) -> float:
    values = [float(s[key]) for s in status
              if s.get('watchdog') == 'ok' and s.get(key, 'nan') != 'nan']
    return float(np.median(values)) if values else float('nan')


def combine(name: str, blocks: list[dict[str, Any]]) -> dict[str, Any]:
    """Pool the blocks of one scenario into its row of the report."""
    result = {'name': name, **_rates(np.concatenate([b['times'] for b in blocks]),
                                     np.concatenate([b['gaps'] for b in blocks]),
                                     sum(b['seconds'] for b in blocks))}
    result['block_kept'] = [100.0 * len(b['times']) / (b['seconds'] * RATE) for b in blocks]
    result['controller_cpu'] = 100.0 * np.mean([b['cpu'][0] for b in blocks])
    result['bench_cpu'] = 100.0 * np.mean([b['cpu'][1] for b in blocks])
    result['ticks'] = 100.0 * sum(b['ticks'][0] for b in blocks) / (
        sum(b['ticks'][1] for b in blocks) * RATE)
    result['skipped'] = 100.0 * sum(b['skipped'] for b in blocks) / (
        sum(b['seconds'] + SETTLE for b in blocks) * RATE)
    status = [s for b in blocks for s in b['status']]
    result['cpu_p50'] = _median_of(status, 'node_tick_cpu_us_p50')
    result['step_p50'] = _median_of(status, 'step_cpu_us_p50')
    result['tick_p99'] = _median_of(status, 'node_tick_time_us_p99')
    if blocks[0]['silences'] is not None:
        result['silences'] = (sum(b['silences'][0] for b in blocks),
                              sum(b['silences'][1] for b in blocks),
                              [x for b in blocks for x in b['silences'][2]])
    return result


def report(results: list[dict[str, Any]], args: argparse.Namespace) -> str:
    """Return the Markdown report of the pooled ``results`` of a run with ``args``."""
    baseline = results[0]['kept']
    options = (f' --repeats {args.repeats}' + (f' --only {args.only}' if args.only else '')
               + (f' --nice {args.nice}' if args.nice else '')
               + (f' --priority {args.priority}' if args.priority else '')
               + (f' --busy {args.busy}' if args.busy else '')
               + ''.join(f' --set {setting}' for setting in args.set))
    load = ', '.join(f'{v:.1f}' for v in args.load)
    lines = ['# Driver silences and input floods against the controller executable', '',
             machine_line() + f' Load average at the end (1, 5, 15 min): {load}. '
             f'Commit: {git_commit() or "unknown"}.', '',
             f'Command: `.venv/bin/python bench/stall.py --seconds {args.seconds:g}{options}` '
             f'({args.seconds:g} s per scenario in {args.repeats} blocks, run round robin with '
             f'the other scenarios, the first {SETTLE:g} s of each block left out; controller '
             f'{RATE:g} Hz, state_timeout {STATE_TIMEOUT * 1e3:g} ms, wall time, its own '
             f'process).', '',
             '| scenario | commands kept | of the baseline | blocks kept, min / max '
             '| ticks run by the controller | cycles skipped by the loop '
             '| CPU of the controller / of this process '
             '| gap p50 / p99 / max (ms) | CPU per tick p50 (us) '
             '| of which Controller.step (us) | tick time p99 (us) | silences within timeout + '
             'period | last fresh command after the last state, median / max (ms) |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        silence, late = '', ''
        if 'silences' in r:
            passed, judged, lateness = r['silences']
            silence = f'{passed} / {judged}'
            late = (f'{np.median(lateness):.0f} / {np.max(lateness):.0f}' if lateness
                    else 'n/a')
        lines.append(f'| {r["name"]} | {r["kept"]:.1f} % | {100.0 * r["kept"] / baseline:.1f} % '
                     f'| {min(r["block_kept"]):.1f} / {max(r["block_kept"]):.1f} % '
                     f'| {r["ticks"]:.1f} % | {r["skipped"]:.1f} % '
                     f'| {r["controller_cpu"]:.0f} / {r["bench_cpu"]:.0f} % '
                     f'| {r["gap_p50"]:.1f} / '
                     f'{r["gap_p99"]:.1f} / {r["gap_max"]:.1f} | {r["cpu_p50"]:.0f} | '
                     f'{r["step_p50"]:.0f} | {r["tick_p99"]:.0f} | {silence} | {late} |')
    lines += ['', f'A silence passes when the last command that is not a watchdog ramp step '
              f'was published at most state_timeout + one period '
              f'({(STATE_TIMEOUT + 1.0 / RATE) * 1e3:g} ms) after the stamp of the last state '
              f'before the silence (DDS source times, same machine clock). Silences that '
              f'start with the arm at rest are not judged. "Of the baseline": commands kept '
              f'over those of the steady scenario in the same run.', '']
    return '\n'.join(lines)
