"""Trace stored sweep scenes tick by tick: goal distance, status, detour state, what blocks.

Reruns a campaign row's own scenario (as ``bench/rerun_rows.py``) in direct mode, optionally for
longer than drawn, and prints every ``--every`` s of sim time: tool0's distance to the goal,
its approach over the last second, the blocked monitor's ``blocked_by``, the detour's status
and counts, the command's joint speeds and, while a detour is followed, its path time, rate and
the arm's place along it; and each plan found, with the arm's drift from its start and whether
the arm could join it. Diagnosis only: the controller's ``step`` and the detour's ``_joined``
are wrapped to read them, nothing is changed.

Usage (from the repository root, the environment of ``hqp-dmp sweep``)::

    PYTHONPATH=bench .venv/bin/python bench/trace_rows.py --duration 26 --rows ROWS 119,378
"""

import argparse
import json
from typing import Any, List, Tuple

from hqp_controller import controller as controller_module
from hqp_controller import detour as detour_module
from hqp_dmp import sweep
from hqp_dmp.run import run
from hqp_dmp.scenario import Scenario
import numpy as np
from rerun_rows import job_of


def _line(t: float, distance: float, approach: float, diagnostics: dict, command: np.ndarray,
          detour: Any, aim: str) -> str:
    """One trace line (distances m, printed in cm); ``aim`` describes the reference's velocity."""
    line = (f'{t:6.2f} s  goal {100 * distance:7.2f} cm  approach/s {100 * approach:6.2f} cm  '
            f"blocked '{diagnostics.get('blocked_by', '')}'  detour "
            f"'{diagnostics.get('detour', '')}' {diagnostics.get('detours_planned', 0)}-"
            f"{diagnostics.get('detours_failed', 0)}  fields "
            f"'{diagnostics.get('active_fields', '')}'  |qd| "
            f'{np.round(np.abs(command), 2).tolist()}{aim}')
    if detour is not None and detour.status == detour_module.FOLLOWING:
        line += (f'  tau {detour._tau:.2f}/{detour._path.total:.2f} rate {detour._rate:.2f} '
                 f'place {detour._position:.2f}')
    return line


def _aim(target: Any, goal: Any, output: Any) -> str:
    """Return the tool target's speed (cm/s) and its cosine with the way to the goal."""
    velocity = getattr(target, 'velocity', None)
    if velocity is None or goal is None:
        return ''
    way = np.asarray(goal, dtype=float) - output.end_effector.position
    speed, length = float(np.linalg.norm(velocity)), float(np.linalg.norm(way))
    cosine = float(velocity @ way) / (speed * length) if speed * length > 0.0 else 0.0
    return f'  target {100 * speed:.2f} cm/s, cos {cosine:+.2f}'


def trace(row: dict, duration: float, every: float) -> List[str]:
    """Run ``row``'s scenario for ``duration`` s; its trace, one line per ``every`` s."""
    lines: List[str] = []
    history: List[Tuple[float, float]] = []
    step = controller_module.Controller.step
    joined = detour_module.Detour._joined

    def traced_step(self, q, target, obstacles=(), t=0.0, goal=None):
        output = step(self, q, target, obstacles, t, goal)
        now, distance = float(t), float(output.diagnostics.get('goal_distance', np.nan))
        history.append((now, distance))
        if len(history) == 1 or now - history[-2][0] >= every - 1e-9 or \
                int(now / every + 1e-9) != int(history[-2][0] / every + 1e-9):
            before = next(d for s, d in history if s >= now - 1.0)
            lines.append(_line(now, distance, before - distance, output.diagnostics,
                               output.command, self.detour, _aim(target, goal, output)))
        return output

    def traced_joined(self, q, planner):
        path = joined(self, q, planner)
        drift = np.round(np.abs(q - planner.plan.path[0]), 2).tolist()
        lines.append(f'  plan found, t {history[-1][0] if history else 0.0:.2f} s: drift '
                     f'{drift} rad, joined {path is not None}')
        return path

    controller_module.Controller.step = traced_step
    detour_module.Detour._joined = traced_joined
    try:
        scenario = Scenario.from_dict(job_of(row)['scenario'])
        with sweep.isolated_ros():
            summary = run(scenario, out_dir=None, record=False, direct=True, duration=duration,
                          wall_timeout=20.0 + 10.0 * duration)
    finally:
        controller_module.Controller.step = step
        detour_module.Detour._joined = joined
    lines.append(f"end: goal error {100 * summary['goal_error_m']:.2f} cm, status "
                 f"'{summary.get('status_message', '')}', blocked {summary.get('blocked')}")
    return lines


def main() -> None:
    """Trace the command line's indices."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rows', required=True, help='JSONL of sweep result rows')
    parser.add_argument('--duration', type=float, default=None, help='sim s (default: drawn)')
    parser.add_argument('--every', type=float, default=0.5, help='sim s between lines')
    parser.add_argument('indices', help='comma-separated scene indices')
    options = parser.parse_args()
    with open(options.rows, encoding='utf-8') as stream:
        rows = {row['index']: row for row in map(json.loads, stream)}
    for index in (int(i) for i in options.indices.split(',')):
        row = rows[index]
        duration = options.duration or row['scenario']['duration']
        print(f"scene {index} ({row['label']}, {row['mode']})", flush=True)
        for line in trace(row, duration, options.every):
            print(line, flush=True)


if __name__ == '__main__':
    main()
