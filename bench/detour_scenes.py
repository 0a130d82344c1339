"""Rerun chosen sweep scenes with the default stack and say what the detours did.

Run from the repository root (the environment of ``hqp-dmp sweep``: AMENT_PREFIX_PATH etc.):

    .venv/bin/python bench/detour_scenes.py --seed 29 --jobs 2 6 18 24 ...

Each scene runs as ``hqp-dmp sweep`` runs it (``hqp_dmp.sweep.sweep_one``, direct mode, 12 s);
one line per scene (label, goal reached, goal error, contacts, detours planned and given up,
the last status), then the counts.
"""

import argparse

from hqp_dmp import sweep


def main() -> None:
    """Parse the arguments, run the scenes, print the lines and the counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--stack', default='')
    parser.add_argument('indices', type=int, nargs='+')
    options = parser.parse_args()
    tasks = [(options.seed, index, options.duration, options.stack)
             for index in options.indices]
    rows = sorted(sweep.run_local(tasks, options.jobs), key=lambda row: row['index'])
    reached = contacts = detoured = 0
    for row in rows:
        if 'error' in row:
            print(f'{row["name"]}: error {row["error"]}')
            continue
        summary = row['summary']
        reached += bool(row['success'])
        contacts += bool(row['contact'])
        detoured += summary.get('detours_planned', 0) > 0
        print(f'{row["name"]}  {row["label"]:28s} reached {str(row["success"]):5s} '
              f'error {row["goal_error_m"]:.3f} m  contact steps {row["contact_steps"]:4d}  '
              f'min clearance {row["min_clearance_m"]:.3f} m  detours '
              f'{summary.get("detours_planned", 0)} (given up {summary.get("detours_failed", 0)})'
              f'  status {row["status_message"]!r}')
    print(f'{len(rows)} scenes: {reached} reached, {contacts} with contacts, {detoured} with a '
          f'detour planned')


if __name__ == '__main__':
    main()
