"""Tick cost of the default stack's prediction horizon: 2.5 s against 1.0 s, same run.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick_horizon.py [--ticks 2000]
        [--output bench/results/tick_horizon.md]

The loop of :mod:`tick_scene` (UR10, Table 4.4 stack, two spheres) drives q. At every tick, at
the same q and target, two controllers of the default stack (``table_4_4_smooth``) are stepped
in turn, alternating which goes first: one as shipped (the ``prediction`` level's horizon 2.5 s)
and one whose ``prediction`` level has a horizon of 1.0 s (the stack file with that one value
changed). Each passes the same ``ObstacleSet`` every tick: 40 spheres r = 0.03 m near the arm
(0.15-0.6 m from a link during the sweep, seeded, as ``tick_many``'s), moving at 0.1-0.5 m/s in
random directions, so every one is swept over the horizon (the bisection of
``sphere_rows._swept_closest`` for those approaching). Reported: median, p99 and mean of each,
and the ratio of the medians and of the p99s.
"""

import argparse
import os
import sys
import tempfile
import time
from typing import Dict, List

from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.stack_presets import preset_path
import numpy as np
from provenance import report_head
from results_file import publish
from tick_many import many_spheres
from tick_scene import paired_ticks, SPHERES, stats
import yaml

STACK = 'table_4_4_smooth'


def stack_with_horizon(horizon: float, directory: str) -> str:
    """Write the default stack with its ``prediction`` level's horizon set; return the path."""
    with open(preset_path(STACK)) as stream:
        config = yaml.safe_load(stream)
    changed = 0
    for level in config['levels']:
        if level['name'] == 'prediction':
            for task in level['tasks']:
                task['horizon'] = float(horizon)
                changed += 1
    if changed != 1:
        raise ValueError(f'{STACK}: expected one prediction task, found {changed}')
    path = os.path.join(directory, f'{STACK}_horizon_{horizon:g}.yaml')
    with open(path, 'w') as stream:
        yaml.safe_dump(config, stream)
    return path


def moving_spheres(seed: int = 23) -> List[Ellipsoid]:
    """40 spheres near the arm's sweep (``tick_many``'s near ones), each moving at 0.1-0.5 m/s."""
    rng = np.random.default_rng(seed)
    near = many_spheres(Controller('table_4_4'))['near'][:40]
    directions = rng.normal(size=(len(near), 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    speeds = rng.uniform(0.1, 0.5, len(near))
    return [Ellipsoid.sphere(o.center, 0.03, velocity=d * v, name=f'moving_{k}')
            for k, (o, d, v) in enumerate(zip(near, directions, speeds))]


def run(ticks: int, warmup: int) -> Dict[str, object]:
    """Time both horizons at the states of the two-sphere loop."""
    driver = Controller('table_4_4')
    obstacles = ObstacleSet(moving_spheres())
    with tempfile.TemporaryDirectory() as directory:
        cases = {'2.5 s': Controller(STACK),
                 '1.0 s': Controller(stack_with_horizon(1.0, directory))}
    times: Dict[str, List[float]] = {name: [] for name in cases}
    rows: Dict[str, List[int]] = {name: [] for name in cases}
    order = list(cases)

    def both(q: np.ndarray, target: object, t: float) -> None:
        order.reverse()
        for name in order:
            started = time.perf_counter_ns()
            output = cases[name].step(q, target, obstacles, t)
            elapsed = (time.perf_counter_ns() - started) / 1e3
            if t >= warmup * driver.dt:
                times[name].append(elapsed)
                rows[name].append(output.diagnostics.get('rows_prediction', 0))

    for _ in paired_ticks(driver, SPHERES, both, ticks, warmup):
        pass
    return {name: {'time': stats(times[name]), 'rows': float(np.mean(rows[name]))}
            for name in cases} | {'ticks': ticks}


def report(result: Dict[str, object], command: str) -> str:
    """Format the result as markdown."""
    long, short = result['2.5 s'], result['1.0 s']
    lines = report_head('Tick cost of the prediction horizon (default stack)', command) + [
        f"Scene: see `bench/tick_horizon.py`'s docstring; {result['ticks']} timed ticks of each, "
        f'stack `{STACK}`, 40 moving spheres near the arm.',
        '',
        '| prediction horizon | median (us) | p99 (us) | mean (us) | prediction rows |',
        '|---|---|---|---|---|',
    ]
    for name in ('2.5 s', '1.0 s'):
        case = result[name]
        lines.append(f"| {name} | {case['time']['median']:.0f} | {case['time']['p99']:.0f} | "
                     f"{case['time']['mean']:.0f} | {case['rows']:.0f} |")
    median = long['time']['median'] / short['time']['median']
    lines += ['', f'Ratio 2.5 s / 1.0 s: median {median:.2f}, '
              f"p99 {long['time']['p99'] / short['time']['p99']:.2f}."]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--ticks', type=int, default=2000)
    parser.add_argument('--warmup', type=int, default=200)
    parser.add_argument('--output', default=None, help='default: print only')
    args = parser.parse_args()
    if args.ticks < 1 or args.warmup < 0:
        raise ValueError('--ticks must be >= 1 and --warmup >= 0')
    command = ('OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick_horizon.py '
               + ' '.join(sys.argv[1:])).strip()
    text = report(run(args.ticks, args.warmup), command)
    if args.output is None:
        print(text)
    else:
        publish(text, args.output)


if __name__ == '__main__':
    main()
