"""``bench/tick.py --many`` (issue 17): the tick with 200 near and 200 far spheres.

The loop of :mod:`tick_scene` drives q; at every tick more controllers are stepped at the same q
and target: with no obstacles (the baseline), with 200 spheres more than 1 m from the arm and
with 200 small spheres near it, each obstacle list passed as the same objects every tick, as an
``ObstacleSet`` and as a plain list. Targets: 200 near spheres <= 0.6 ms, 200 far spheres <=
1.1x the empty tick (medians).
"""

import argparse
import sys
import time
from typing import Dict, List, Tuple

from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.targets import Target
import numpy as np
from provenance import report_head
from results_file import publish
from tick_scene import paired_ticks, PERIOD, SEED, SPHERES, START, stats, target_at


def sweep_capsules(controller: Controller, ticks: int) -> Tuple[np.ndarray, np.ndarray]:
    """Capsule end points (T S, 3) m along ``ticks`` ticks of the two-sphere loop."""
    q = controller.robot.inverse_position(START, SEED)
    starts, ends = [], []
    for k in range(ticks):
        kinematics = controller.robot.forward(q)
        starts.append(kinematics.capsule_starts)
        ends.append(kinematics.capsule_ends)
        q = q + controller.step(q, target_at(k * controller.dt), SPHERES,
                                k * controller.dt).command * controller.dt
    return np.concatenate(starts), np.concatenate(ends)


def many_spheres(controller: Controller, seed: int = 17) -> Dict[str, List[Ellipsoid]]:
    """200 far spheres (r = 0.05 m, 2.5-4 m from the base) and 200 near ones (r = 0.02 m)."""
    rng = np.random.default_rng(seed)
    starts, ends = sweep_capsules(Controller('table_4_4'), int(PERIOD / controller.dt))
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    far = [Ellipsoid.sphere(d * r, 0.05, name=f'far_{k}')
           for k, (d, r) in enumerate(zip(directions, rng.uniform(2.5, 4.0, 200)))]
    d12 = ends - starts
    length2 = np.maximum(np.einsum('sk,sk->s', d12, d12), 1e-18)
    near: List[Ellipsoid] = []
    while len(near) < 200:
        centre = rng.uniform((-0.2, -0.8, -0.4), (1.2, 0.9, 1.0))
        t = np.clip(((centre - starts) * d12).sum(axis=1) / length2, 0.0, 1.0)
        gap = np.linalg.norm(starts + t[:, None] * d12 - centre, axis=1).min()
        if 0.15 + 0.02 <= gap <= 0.6:
            near.append(Ellipsoid.sphere(centre, 0.02, name=f'near_{len(near)}'))
    return {'far': far, 'near': near}


def run_many(ticks: int, warmup: int, stack: str = 'table_4_4') -> Dict[str, object]:
    """Time the empty, 200-far and 200-near controllers at the states of the two-sphere loop.

    The loop is driven by the Table 4.4 stack; the timed controllers run ``stack``.
    """
    driver = Controller('table_4_4')
    scenes = many_spheres(driver)
    cases = {'empty': (Controller(stack), []),
             'far': (Controller(stack), ObstacleSet(scenes['far'])),
             'far_list': (Controller(stack), scenes['far']),
             'near': (Controller(stack), ObstacleSet(scenes['near'])),
             'near_list': (Controller(stack), scenes['near'])}
    times: Dict[str, List[float]] = {name: [] for name in cases}
    rows: Dict[str, List[int]] = {name: [] for name in cases}
    active: Dict[str, List[int]] = {name: [] for name in cases}
    safe_exits = dict.fromkeys(cases, 0)

    def others(q: np.ndarray, target: Target, t: float) -> None:
        for name, (controller, obstacles) in cases.items():
            started = time.perf_counter_ns()
            output = controller.step(q, target, obstacles, t)
            elapsed = (time.perf_counter_ns() - started) / 1e3
            if t >= warmup * driver.dt:
                times[name].append(elapsed)
                rows[name].append(output.diagnostics['rows_collision_avoidance'])
                active[name].append(output.diagnostics['active_collision_avoidance'])
                safe_exits[name] += int(bool(output.diagnostics['safe_exit']))

    for _ in paired_ticks(driver, SPHERES, others, ticks, warmup):
        pass
    result: Dict[str, object] = {
        name: {'time': stats(times[name]), 'rows': float(np.mean(rows[name])),
               'active': float(np.mean(active[name])), 'active_max': int(max(active[name])),
               'safe_exits': safe_exits[name]} for name in cases}
    return result | {'ticks': ticks, 'stack': stack}


def report_many(result: Dict[str, object], command: str) -> str:
    """Format the ``--many`` result as the markdown of ``bench/results/tick_many.md``."""
    empty, far, near = result['empty'], result['far'], result['near']
    far_ratio = far['time']['median'] / empty['time']['median']
    labels = {'empty': 'no obstacles (baseline)',
              'far': '200 spheres > 1 m from the arm (ObstacleSet)',
              'far_list': '200 spheres > 1 m from the arm (list)',
              'near': '200 spheres 0.15-0.6 m from the arm (ObstacleSet)',
              'near_list': '200 spheres 0.15-0.6 m from the arm (list)'}
    lines = report_head('Controller tick with 200 obstacles, near and far', command) + [
        'Scene: the loop of `bench/tick.py` (UR10, Table 4.4 stack, target sweeping y in '
        '[-0.3, 0.5] m, two spheres) drives q. At every tick, at the same q and target, three '
        'more controllers are stepped in turn: no obstacles; 200 spheres r = 0.05 m 2.5-4 m from '
        'the base (more than 1 m from any link); 200 spheres r = 0.02 m whose surface comes '
        'within 0.15-0.6 m of some link during the sweep (seeded). Each passes the same '
        '`ObstacleSet` (what a node builds once per `/obstacles` message), or the same list of '
        'ellipsoids, every tick: from a list the controller rebuilds the set only when its '
        'ellipsoid objects change, after comparing their identities (the list rows).',
        '',
        f"{result['ticks']} timed ticks; the timed controllers' stack: "
        f"`{result.get('stack', 'table_4_4')}`.",
        '',
        '| case | median (us) | p99 (us) | mean (us) | avoidance rows | active rows mean / max '
        '| safe exits |',
        '|---|---|---|---|---|---|---|',
    ]
    for name in ('empty', 'far', 'far_list', 'near', 'near_list'):
        case = result[name]
        lines.append(f"| {labels[name]} | {case['time']['median']:.0f} | "
                     f"{case['time']['p99']:.0f} | {case['time']['mean']:.0f} | "
                     f"{case['rows']:.0f} | {case['active']:.2f} / {case['active_max']} | "
                     f"{case['safe_exits']} |")
    lines += [
        '',
        f'Ratio of medians: 200 far / empty {far_ratio:.2f}, 200 near / empty '
        f"{near['time']['median'] / empty['time']['median']:.2f}.",
        '',
        '| target | met |',
        '|---|---|',
        f"| 200 near spheres <= 0.6 ms (median {near['time']['median']:.0f} us) | "
        f"{'yes' if near['time']['median'] <= 600.0 else 'no'} |",
        f'| 200 far spheres <= 1.1x the empty tick ({far_ratio:.2f}x) | '
        f"{'yes' if far_ratio <= 1.1 else 'no'} |",
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Run ``--many`` on another stack (``bench/tick.py --many`` is the Table 4.4 one)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--stack', default='table_4_4', help='stack preset of the timed ticks')
    parser.add_argument('--ticks', type=int, default=3000)
    parser.add_argument('--warmup', type=int, default=200)
    parser.add_argument('--output', default=None, help='default: print only')
    args = parser.parse_args()
    if args.ticks < 1 or args.warmup < 0:
        raise ValueError('--ticks must be >= 1 and --warmup >= 0')
    command = ('OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick_many.py '
               + ' '.join(sys.argv[1:])).strip()
    text = report_many(run_many(args.ticks, args.warmup, args.stack), command)
    if args.output is None:
        print(text)
    else:
        publish(text, args.output)


if __name__ == '__main__':
    main()
