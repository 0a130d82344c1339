"""Rerun chosen scenes of a sweep seed with the sweep's own code and write their result rows.

Run from the repository root (the environment of ``hqp-dmp sweep``: AMENT_PREFIX_PATH etc.):

    .venv/bin/python bench/sweep_rows.py --seed 47 --out rows.json 160,177,623
    .venv/bin/python bench/sweep_rows.py --seed 59 --jobs 2 --jsonl rows.jsonl 0-299
    .venv/bin/python bench/sweep_rows.py --seed 62 --robot panda --jsonl panda.jsonl 0-29

Each scene is ``hqp_dmp.sweep._sweep_star((seed, index, duration, stack, robot, settle))``, as
a ``hqp-dmp sweep --robot ROBOT`` worker runs it (the UR10 by default). Every row is saved as its
scene ends, so a campaign cut short keeps every finished scene and another range of the same seed
can run beside it: ``--out`` rewrites the JSON list of rows (``results.json``'s), ``--jsonl``
appends one row a line. One line per scene goes to stdout (bench/results/sweep_goals.md,
bench/results/sweep.md).
"""

import argparse
import json
import multiprocessing

from hqp_controller.robot_description import DEFAULT_ROBOT, SHIPPED
from hqp_dmp import sweep


def _indices(text: str) -> list[int]:
    """Return the scene indices of ``text``: comma-separated indices or ranges ``A-B`` (B in)."""
    indices = []
    for part in text.split(','):
        first, _, last = part.partition('-')
        indices.extend(range(int(first), int(last or first) + 1))
    return indices


def main() -> None:
    """Run the scenes of the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--settle', type=float, default=6.0)
    parser.add_argument('--stack', default='', help="stack preset ('' for the default)")
    parser.add_argument('--robot', default=DEFAULT_ROBOT, choices=sorted(SHIPPED),
                        help=f'the arm of every scene (default {DEFAULT_ROBOT})')
    parser.add_argument('--jobs', type=int, default=1, help='worker processes')
    parser.add_argument('--out', help='JSON file for the rows, rewritten after each scene')
    parser.add_argument('--jsonl', help='JSONL file the rows are appended to')
    parser.add_argument('indices', help='comma-separated scene indices or ranges A-B')
    options = parser.parse_args()
    if not (options.out or options.jsonl):
        parser.error('give --out or --jsonl')
    tasks = [(options.seed, index, options.duration, options.stack, options.robot,
              options.settle)
             for index in _indices(options.indices)]
    rows = []
    with multiprocessing.get_context('spawn').Pool(options.jobs, maxtasksperchild=20) as pool:
        for row in pool.imap_unordered(sweep._sweep_star, tasks):
            rows.append(row)
            print(row.get('index'), row.get('label'), row.get('success'),
                  row.get('contact_steps'), row.get('min_clearance_m'),
                  row.get('status_message'), row.get('error', ''), flush=True)
            if options.out:
                with open(options.out, 'w', encoding='utf-8') as stream:
                    json.dump(rows, stream)
            if options.jsonl:
                with open(options.jsonl, 'a', encoding='utf-8') as stream:
                    stream.write(json.dumps(row, default=str) + '\n')


if __name__ == '__main__':
    main()
