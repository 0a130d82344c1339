"""Run chosen scenes of a sweep seed and count contacts per kind (before/after comparisons).

``hqp-dmp sweep`` runs scenes 0 .. N - 1; this runs a list of scene indices (e.g. the scenes of
a campaign that touched, plus a block of ordinary ones), so that a controller change is judged
on exactly the same scenes. Writes ``results.json`` (every row, as the sweep writes it) and
prints one line per scene and a summary: avoidable scenes with contacts (obstacle, environment,
self), least clearance, goal successes.

Usage::

    .venv/bin/python bench/contact_scenes.py --seed 11 --indices 0-59,83,273,402 --out DIR
"""

import argparse
import json
import os
import sys
import time

from hqp_dmp.run_summary import json_value
from hqp_dmp.sweep import _sweep_star, run_local, tabulate


def parse_indices(text: str) -> list[int]:
    """Return the indices of ``'83,273,0-59'`` (ranges inclusive) in order, without repeats."""
    indices: list[int] = []
    for part in text.split(','):
        if '-' in part:
            low, high = (int(v) for v in part.split('-'))
            indices.extend(range(low, high + 1))
        elif part:
            indices.append(int(part))
    return list(dict.fromkeys(indices))


def describe(row: dict) -> str:
    """One scene's outcome in a line."""
    if 'error' in row:
        return f'{row["name"]}: ERROR {row["error"]}'
    summary = row['summary']
    obstacle = row['contact_steps'] - summary.get('environment_contact_steps', 0) - summary.get(
        'self_contact_steps', 0)
    clearance = row['min_clearance_m']
    return (f'{row["name"]} {row["label"]:28s} {row["mode"]:9s} '
            f'{"ok  " if row["success"] else "FAIL"} clearance '
            f'{100 * clearance if clearance is not None else float("nan"):6.1f} cm contacts '
            f'{row["contact_steps"]:4d} (obstacle {obstacle}, environment '
            f'{summary.get("environment_contact_steps", 0)}, self '
            f'{summary.get("self_contact_steps", 0)})')


def summarise(rows: list[dict]) -> str:
    """Avoidable scenes with contacts of each kind, least clearance, successes."""
    avoidable = [r for r in rows if 'error' not in r and r['avoidable']]
    touched = [r for r in avoidable if r['contact_steps'] > 0]
    self_touch = [r for r in avoidable if r['summary'].get('self_contact_steps', 0) > 0]
    environment = [r for r in avoidable if r['summary'].get('environment_contact_steps', 0) > 0]
    negative = [r for r in avoidable if (r['min_clearance_m'] or 0.0) < 0.0]
    free = [r for r in avoidable if r['goal_free']]
    least = min((r['min_clearance_m'] for r in avoidable if r['min_clearance_m'] is not None),
                default=float('nan'))
    return (f'{len(rows)} scenes, {len(avoidable)} avoidable: {len(touched)} with contacts '
            f'({len(self_touch)} self, {len(environment)} environment), {len(negative)} with '
            f'clearance < 0, least {100 * least:.1f} cm; success '
            f'{sum(r["success"] for r in free)} of {len(free)} free goals; touched: '
            f'{[r["name"] for r in touched]}')


def main(argv: list[str] | None = None) -> int:
    """Run the scenes and write ``results.json``; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--indices', required=True, help='e.g. 0-59,83,273')
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--jobs', type=int, default=1)
    parser.add_argument('--stack', default='')
    parser.add_argument('--out', required=True)
    options = parser.parse_args(argv)
    os.makedirs(options.out, exist_ok=True)
    tasks = [(options.seed, i, options.duration, options.stack)
             for i in parse_indices(options.indices)]
    started = time.monotonic()
    rows = []
    runner = (map(_sweep_star, tasks) if options.jobs == 1
              else run_local(tasks, options.jobs, os.path.join(options.out, 'logs')))
    for row in runner:
        rows.append(row)
        print(describe(row), flush=True)
    rows.sort(key=lambda row: row['index'])
    good = [r for r in rows if 'error' not in r]
    with open(os.path.join(options.out, 'results.json'), 'w', encoding='utf-8') as stream:
        json.dump(json_value({'seed': options.seed, 'indices': options.indices,
                              'wall_time_s': time.monotonic() - started,
                              'table': tabulate(good), 'results': rows}), stream, indent=1)
    print(summarise(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
