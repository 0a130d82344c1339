"""Rerun the scenarios stored in sweep result rows, exactly as drawn then, on this tree.

``sweep_rows.py`` draws scene ``index`` of a seed anew, and the generator's seen-coming rule
(``hqp_dmp.seen_coming``) evaluates the controller's own avoidance rows: a change of their
turn-on redraws some scenes. This reruns the scenarios a campaign's rows hold (their
``scenario`` field), with their classification, through ``hqp_dmp.sweep.run_scene`` (what a
``hqp-dmp sweep`` worker runs), so a before/after comparison is on identical scenes.

Usage (from the repository root, the environment of ``hqp-dmp sweep``)::

    .venv/bin/python bench/rerun_rows.py --rows bench/results/campaign61/rows_7e9d15c.jsonl \
        --jsonl OUT 70,171 [--stack NAME_OR_YAML]
"""

import argparse
import json

from hqp_dmp import sweep

#: Row fields of :func:`hqp_dmp.sweep.prepare_scene`'s ``classification``.
CLASSIFICATION = ('label', 'avoidable', 'reasons', 'goal_free', 'start_clearance_m')
#: Row fields of its ``scene``.
SCENE = ('name', 'seed', 'index', 'mode', 'demo', 'obstacles', 'moving', 'ellipsoids',
         'goal_inside')


def job_of(row: dict, stack: str = '') -> dict:
    """Return the :func:`hqp_dmp.sweep.run_scene` job of a result row (its own scenario).

    ``stack``: a preset name or YAML path the scenario's controller runs instead ('' for its own).
    """
    scenario = {**row['scenario'], 'stack': stack} if stack else row['scenario']
    return {'scenario': scenario,
            'classification': {key: row[key] for key in CLASSIFICATION},
            'scene': {key: row[key] for key in SCENE}}


def main() -> None:
    """Rerun the rows of the command line's indices, one line each, appending to ``--jsonl``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rows', required=True, help='JSONL of sweep result rows')
    parser.add_argument('--jsonl', required=True, help='file the new rows are appended to')
    parser.add_argument('--stack', default='', help='stack preset name or YAML path')
    parser.add_argument('indices', help='comma-separated scene indices')
    options = parser.parse_args()
    with open(options.rows, encoding='utf-8') as stream:
        rows = {row['index']: row for row in map(json.loads, stream)}
    for index in (int(i) for i in options.indices.split(',')):
        result = sweep.run_scene(job_of(rows[index], options.stack))
        with open(options.jsonl, 'a', encoding='utf-8') as stream:
            stream.write(json.dumps(result) + '\n')
        print(f"{result['name']} {result['label']}: success {result['success']}, clearance "
              f"{100 * result['min_clearance_m']:.2f} cm, contact steps "
              f"{result['contact_steps']}", flush=True)


if __name__ == '__main__':
    main()
