"""The tables of ``hqp-dmp sweep``: outcome counts per class, worst scenes, markdown report."""

import math
import os
from typing import Any, Iterable

from hqp_controller.robot_description import DEFAULT_ROBOT
from hqp_dmp.run_summary import json_value
import numpy as np
import yaml

#: Order of the table's rows.
CLASSES = ('avoidable, goal free', 'avoidable, goal not free', 'unavoidable, goal free',
           'unavoidable, goal not free')


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def tabulate(results: Iterable[dict]) -> dict[str, dict[str, Any]]:
    """Count outcomes per class (``CLASSES``) and over all scenes.

    Returns:
        Row name -> ``scenes``, ``success``, ``contacts`` (scenes with any contact), ``stuck``,
        ``blocked_reported``, ``approaching``, ``stalled``, and the min clearance's ``min``,
        ``p5`` and ``median`` over the row's scenes (m, None without scenes).
    """
    results = list(results)
    table = {}
    for label in CLASSES + ('all',):
        rows = [r for r in results if label in ('all', r['label'])]
        clearances = [r['min_clearance_m'] for r in rows
                      if r['min_clearance_m'] is not None and math.isfinite(r['min_clearance_m'])]
        table[label] = {
            'scenes': len(rows),
            'success': sum(r['success'] for r in rows),
            'contacts': sum(r['contact'] for r in rows),
            'stuck': sum(r['stuck'] for r in rows),
            'blocked_reported': sum(r['blocked_reported'] for r in rows),
            'approaching': sum(r.get('approaching', False) for r in rows),
            'stalled': sum(r['stalled'] for r in rows),
            'clearance_min': min(clearances) if clearances else None,
            'clearance_p5': _percentile(clearances, 5),
            'clearance_median': _percentile(clearances, 50),
        }
    return table


def worst(results: Iterable[dict], count: int) -> list[dict]:
    """Return the ``count`` scenes of least clearance (deepest contact first), then error."""
    def key(row: dict) -> tuple:
        clearance = row['min_clearance_m']
        return (math.inf if clearance is None else clearance, -(row['goal_error_m'] or 0.0))
    return sorted(results, key=key)[:count]


def cm(value: float | None) -> str:
    """``value`` m in cm with one decimal, ``n/a`` for None."""
    return 'n/a' if value is None else f'{100.0 * value:.1f}'


def format_table(table: dict[str, dict[str, Any]]) -> str:
    """Render the table as markdown (clearances in cm)."""
    lines = ['| class | scenes | success (goal < 1 cm) | contacts | stuck | blocked & reported '
             '| approaching at the end | clearance min / p5 / median (cm) |',
             '|---|---:|---:|---:|---:|---:|---:|---|']
    for label, row in table.items():
        lines.append(f'| {label} | {row["scenes"]} | {row["success"]} | {row["contacts"]} | '
                     f'{row["stuck"]} | {row["blocked_reported"]} | '
                     f'{row.get("approaching", 0)} | '
                     f'{cm(row["clearance_min"])} / {cm(row["clearance_p5"])} / '
                     f'{cm(row["clearance_median"])} |')
    return '\n'.join(lines)


def write_worst(rows: list[dict], out_dir: str) -> list[str]:
    """Write each row's scenario as ``worst_<k>.yaml`` (k from 1, worst first); their paths."""
    paths = []
    for k, row in enumerate(rows, start=1):
        path = os.path.join(out_dir, f'worst_{k}.yaml')
        header = (f'# hqp-dmp sweep: worst scene {k} ({row["name"]}, {row["label"]}): '
                  f'min clearance {cm(row["min_clearance_m"])} cm, goal error '
                  f'{cm(row["goal_error_m"])} cm, {row["contact_steps"]} contact steps.\n'
                  f'# Rerun: hqp-dmp run {path}\n')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(header)
            yaml.safe_dump(json_value(row['scenario']), stream, sort_keys=False,
                           default_flow_style=None)
        paths.append(path)
    return paths


def format_report(meta: dict, table: dict, worst_rows: list[dict],
                  worst_paths: list[str]) -> str:
    """Render the markdown report: command, table, worst scenes (rows and their files)."""
    command = (f'hqp-dmp sweep --scenes {meta["scenes"]} --seed {meta["seed"]} '
               f'--duration {meta["duration_s"]:g}'
               + (f' --settle {meta["settle_s"]:g}' if 'settle_s' in meta else '')
               + ('' if meta['stack'] == 'default' else f' --stack {meta["stack"]}')
               + ('' if meta.get('robot', DEFAULT_ROBOT) == DEFAULT_ROBOT
                  else f' --robot {meta["robot"]}'))
    lines = [f'# hqp-dmp sweep: {meta["scenes"]} scenes, seed {meta["seed"]}', '',
             f'`{command}`: stack {meta["stack"]}, {meta["duration_s"]:g} s of sim time each, '
             f'{meta["runner"]}, {meta["wall_time_s"]:.0f} s wall '
             f'({meta["wall_time_per_scene_s"]:.1f} s per scene).', '',
             'Success: tool0 within 1 cm of the goal at the end. Contacts: scenes with any sim '
             'ground-truth contact. Blocked & reported: failed, and the last /hqp/status says '
             'blocked. Approaching at the end: failed, not blocked, and tool0 still got 1 cm '
             'closer to the goal over the last second. Stuck: failed without any of these.', '',
             format_table(table), '']
    if meta['errors']:
        lines += [f'{len(meta["errors"])} scene(s) did not run (not in the table):', '']
        lines += [f'- {row["name"]}: {row["error"]}' for row in meta['errors']]
        lines.append('')
    lines += ['## Worst scenes (least clearance)', '']
    for path, row in zip(worst_paths, worst_rows):
        lines.append(f'- `{os.path.basename(path)}` ({row["name"]}, {row["label"]}, '
                     f'{row["mode"]}, {row["obstacles"]} obstacles, {row["moving"]} moving): '
                     f'clearance {cm(row["min_clearance_m"])} cm, goal error '
                     f'{cm(row["goal_error_m"])} cm, last status "{row["status_message"]}"')
    return '\n'.join(lines)
