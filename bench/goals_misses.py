"""Why sweep scenes miss their goal: rerun them with a per-tick trace and sort them by mechanism.

Run from the repository root (the environment of ``hqp-dmp sweep``: AMENT_PREFIX_PATH etc.):

    .venv/bin/python bench/goals_misses.py --seed 29 --out /tmp/misses 6 10 18 ...

Each scene is rerun as ``hqp-dmp sweep --jobs 1`` runs it (``hqp_dmp.sweep.sweep_one``, direct
mode); ``Controller.step`` is wrapped to record, per tick, tool0, the goal distance, q, the sources
of the active avoidance rows and the fields acting. The trace goes to ``trace_<seed>_<index>.json``
and the scene's class, judged on its last 1-2 s, to stdout (bench/results/sweep_goals.md):

* C: a joint within 0.05 rad of its position limit;
* D: still closing in (>= 1 cm nearer the goal over the last second);
* E: moving without progress (tool0 moved >= 3 cm over the last 2 s);
* A: at rest, an obstacle's rows binding (with the link capsule nearest that obstacle);
* B: at rest, the environment's (and self-avoidance) rows binding; B2: self-avoidance only;
* F: at rest, no row binding.
"""

import argparse
from collections import Counter
import json
import os
import sys

from hqp_controller import controller as controller_module
from hqp_controller.segment_distance import segment_distance
from hqp_dmp import sweep
from hqp_dmp.goal_margins import capsule_arm
import numpy as np

_TRACE: list = []


def _instrument() -> None:
    """Wrap ``Controller._solve`` and ``step`` so that each tick is appended to ``_TRACE``."""
    solve, step = controller_module.Controller._solve, controller_module.Controller.step

    def traced_solve(self, state, diagnostics):
        result = solve(self, state, diagnostics)
        self.trace_binding = sorted(set(result.binding))
        return result

    def traced_step(self, q, target, obstacles=(), t=0.0, goal=None):
        out = step(self, q, target, obstacles, t, goal)
        _TRACE.append({'t': float(t), 'q': [float(v) for v in q],
                       'tool': out.end_effector.position.tolist(),
                       'dist': float(out.diagnostics.get('goal_distance', np.nan)),
                       'fields': out.diagnostics.get('active_fields', ''),
                       'binding': getattr(self, 'trace_binding', [])})
        return out

    controller_module.Controller._solve = traced_solve
    controller_module.Controller.step = traced_step


def classify_trace(trace: list, scene: sweep.scenes.Scene) -> tuple:
    """Return the class letter and words of a traced miss, and the nearest capsule if held."""
    arm = capsule_arm(scene.robot)
    last, last_two = trace[-100:], trace[-200:]
    q = np.array(last[-1]['q'])
    limits = np.minimum(np.abs(arm.model.q_max - q), np.abs(q - arm.model.q_min))
    moved = np.linalg.norm(np.array(last_two[-1]['tool']) - np.array(last_two[0]['tool']))
    approach = trace[-101]['dist'] - trace[-1]['dist']
    counts = Counter(source for tick in last for source in tick['binding'])
    held = [source for source, count in counts.items() if count >= 30]
    obstacles = {f'scenario/{i}': o for i, o in enumerate(scene.obstacles)}
    if np.any(limits < 0.05):
        return 'C', 'a joint at its position limit', ''
    if approach >= 0.01:
        return 'D', 'still closing in at the end', ''
    if moved >= 0.03:
        return 'E', 'moving without progress', ''
    by_obstacle = [obstacles[s] for s in held if s in obstacles]
    if by_obstacle:
        starts, ends, radii = arm.capsules(q)
        names = [segment.name for segment in arm.description.segments]
        ellipsoid = by_obstacle[0].at(last[-1]['t'])
        gaps = [segment_distance(a, b, ellipsoid).distance - r
                for a, b, r in zip(starts, ends, radii)]
        return 'A', 'at rest, held by an obstacle', names[int(np.argmin(gaps))]
    if any(s.startswith('environment/') for s in held):
        return 'B', 'at rest, against the environment', ''
    if held:
        return 'B2', 'at rest, self-avoidance only', ''
    return 'F', 'at rest, no row binding', ''


def main() -> int:
    """Rerun the scenes given on the command line; print one class line per scene."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--out', required=True, help='directory for the traces')
    parser.add_argument('indices', type=int, nargs='+')
    options = parser.parse_args()
    os.makedirs(options.out, exist_ok=True)
    _instrument()
    tally: Counter = Counter()
    for index in options.indices:
        _TRACE.clear()
        job = sweep.prepare_scene(options.seed, index, options.duration)
        row = sweep.run_scene(job)
        scene = sweep.scenes.generate_scene(options.seed, index, options.duration)
        with open(os.path.join(options.out, f'trace_{options.seed}_{index}.json'), 'w',
                  encoding='utf-8') as stream:
            json.dump({'name': row['name'], 'label': row['label'], 'trace': _TRACE}, stream)
        if row['success']:
            print(f'{row["name"]}: reached', flush=True)
            continue
        letter, words, capsule = classify_trace(_TRACE, scene)
        tally[letter] += 1
        print(f'{row["name"]} {row["label"]}, {row["mode"]}: {letter} {words}'
              + (f' ({capsule})' if capsule else '')
              + f', {100 * row["goal_error_m"]:.1f} cm short', flush=True)
    print(', '.join(f'{letter}: {count}' for letter, count in sorted(tally.items())))
    return 0


if __name__ == '__main__':
    sys.exit(main())
