"""The Markdown report of ``bench/wall_scenes.py`` (``bench/results/wall_scenes.md``)."""

import argparse
from typing import Any

from hqp_dmp.run_metadata import git_commit
from results_file import machine_line
from wall_scene_specs import STILL_FROM


def _contact_text(row: dict[str, Any]) -> str:
    if not row.get('contact_states'):
        return '0'
    pairs = ', '.join(f'{robot}-{other} ({kind})' for robot, other, kind in row['pairs'])
    return f'{row["contact_states"]}: {pairs}'


def report(rows: list[dict[str, Any]], args: argparse.Namespace) -> str:
    """Format the rows as ``bench/results/wall_scenes.md``."""
    options = (f' --scenes {args.scenes} --seed {args.seed} --noise {args.noise:g} '
               f'--marker-rate {args.marker_rate:g}' + (f' --nice {args.nice}' if args.nice
                                                        else '')
               + (f' --priority {args.priority}' if args.priority else '')
               + (f' --sim-priority {args.sim_priority}' if args.sim_priority else '')
               + (f' --controller-chrt {args.controller_chrt}' if args.controller_chrt
                  else '')
               + (f' --only {args.only}' if args.only else ''))
    done = [r for r in rows if 'error' not in r]
    touching = [r for r in done if r['contact_states']]
    static = [r for r in done if r['kind'] == 'static_jitter']
    lines = ['# Scenes on wall time with the three processes', '',
             machine_line() + ' Load average at the end (1, 5, 15 min): '
             + ', '.join(f'{v:.1f}' for v in args.load)
             + f'. Commit: {git_commit() or "unknown"}. '
             f'Wall time of the run: {args.wall / 60.0:.1f} min.', '',
             f'Command: `.venv/bin/python bench/wall_scenes.py{options}`', '',
             f'Scenes run: {len(done)} of {len(rows)}; with a contact (sim ground truth, '
             f'obstacles, environment and self): {len(touching)}; min clearance over all: '
             + (f'{min(r["min_clearance"] for r in done) * 100.0:.1f} cm' if done else 'n/a')
             + '; static-jitter scenes, commanded RMS from '
             f'{STILL_FROM:g} s: '
             + (', '.join(f'{r["command_rms"]:.2g} rad/s' for r in static) or 'n/a') + '.', '',
             '| scene | class | mode | obstacles (moving) | contact states: pairs | '
             'min clearance (cm) | goal error (cm) | tool from goal, max (cm) | '
             'command RMS (rad/s) | commands of 100 Hz | sim states of 125 Hz | last status |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        if 'error' in r:
            lines.append(f'| {r["name"]} | {r["error"]} ||||||||||')
            continue
        travel = f'{r["tool_travel"] * 100.0:.1f}' if r['kind'] != 'sweep' else ''
        lines.append(
            f'| {r["name"]} | {r["label"]} | {r["mode"]} | {r["obstacles"]} ({r["moving"]}) '
            f'| {_contact_text(r)} | {r["min_clearance"] * 100.0:.1f} '
            f'| {r["goal_error"] * 100.0:.1f} | {travel} '
            f'| {r["command_rms"]:.3g} | {r["kept"]:.0f} % | {r["sim_kept"]:.0f} % '
            f'| {r["status"]} |')
    lines += ['', 'Contact states: `/sim/contacts` messages (one per sim state, 125 Hz) with a '
              'contact, from the start of the scene; every sample is timed by its DDS source '
              'time, so what this process takes in late still counts where it happened. '
              'Goal error: the tool (`/hqp/end_effector`) at the end.'
              " Command RMS: of every joint's commanded speed from "
              f'{STILL_FROM:g} s on. Head-on and static-jitter scenes hold the tool where it '
              'starts (attractor, goal = the start).', '']
    return '\n'.join(lines)
