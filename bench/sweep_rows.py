"""Rerun chosen scenes of a sweep seed with the sweep's own code and write their result rows.

Run from the repository root (the environment of ``hqp-dmp sweep``: AMENT_PREFIX_PATH etc.):

    .venv/bin/python bench/sweep_rows.py --seed 47 --out rows.json 160,177,623

Each scene is ``hqp_dmp.sweep._sweep_star((seed, index, duration, '', 'ur10', settle))``, as a
``hqp-dmp sweep --jobs 1`` worker runs it; the rows (``results.json``'s) are rewritten after each
scene, and one line per scene goes to stdout (bench/results/sweep_goals.md).
"""

import argparse
import json

from hqp_dmp import sweep


def main() -> None:
    """Run the scenes of the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--settle', type=float, default=6.0)
    parser.add_argument('--out', required=True, help='JSON file for the rows')
    parser.add_argument('indices', help='comma-separated scene indices')
    options = parser.parse_args()
    rows = []
    for index in (int(text) for text in options.indices.split(',')):
        row = sweep._sweep_star((options.seed, index, options.duration, '', 'ur10',
                                 options.settle))
        rows.append(row)
        print(index, row.get('label'), row.get('success'), row.get('contact_steps'),
              row.get('min_clearance_m'), row.get('status_message'), row.get('error', ''),
              flush=True)
        with open(options.out, 'w', encoding='utf-8') as stream:
            json.dump(rows, stream)


if __name__ == '__main__':
    main()
