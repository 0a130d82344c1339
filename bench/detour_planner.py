"""The detour planner on sweep misses: checks per plan, success, and the time of one check.

Run from the repository root, after ``bench/goals_misses.py`` has written the traces of the
misses (the configuration each arm ended in):

    .venv/bin/python bench/goals_misses.py --seed 29 --out /tmp/misses 6 18 92 ...
    .venv/bin/python bench/detour_planner.py --seed 29 --traces /tmp/misses --planner-seeds 3

For each traced scene, the planner (``hqp_controller.detour_planner``) runs from the blocked
configuration (the trace's last q) to the scene's goal, among the obstacles where they are at the
end of the trace (moving ones as their swept volume over the next second), once per planner
seed; and from the scene's start q with the obstacles at t = 0. It prints a markdown table:
success, clearance evaluations, waypoints, travel (the sum over the segments of the largest
joint motion), wall time per plan, and the median and p99 time of one
clearance evaluation (``FreeSpace.clearance``) against one forward kinematics
(``RobotModel.forward``) measured in the same run.
"""

import argparse
import glob
import json
import os
import sys
import time

from hqp_controller.detour_planner import DetourPlanner, plan_all
from hqp_controller.free_space import FreeSpace
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_dmp import scenes
import numpy as np


def obstacles_at(scene: scenes.Scene, t: float) -> list:
    """Return the scene's obstacles at ``t`` s, moving ones with their velocity."""
    out = []
    for obstacle in scene.obstacles:
        at = obstacle.at(t)
        out.append(Ellipsoid(center=at.center, semi_axes=at.semi_axes, rotation=at.rotation,
                             velocity=obstacle.velocity))
    return out


def timed(function, arguments: list) -> np.ndarray:
    """Return the wall times, s, of ``function`` on each of ``arguments`` (after a warm-up)."""
    for argument in arguments[:20]:
        function(argument)
    times = []
    for argument in arguments:
        start = time.perf_counter()
        function(argument)
        times.append(time.perf_counter() - start)
    return np.array(times)


def main() -> int:
    """Plan out of every traced miss; print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True, help='the campaign seed')
    parser.add_argument('--traces', required=True, help='bench/goals_misses.py --out DIR')
    parser.add_argument('--planner-seeds', type=int, default=3)
    parser.add_argument('--max-checks', type=int, default=20000)
    options = parser.parse_args()
    robot = RobotModel()
    rows, check_times, forward_times = [], [], []
    files = sorted(glob.glob(os.path.join(options.traces, f'trace_{options.seed}_*.json')),
                   key=lambda name: int(name.rsplit('_', 1)[1].split('.')[0]))
    for name in files:
        with open(name, encoding='utf-8') as stream:
            trace = json.load(stream)['trace']
        index = int(name.rsplit('_', 1)[1].split('.')[0])
        scene = scenes.generate_scene(options.seed, index)
        cases = [('blocked', np.array(trace[-1]['q']), obstacles_at(scene, trace[-1]['t']))]
        cases.append(('start', np.array(scene.initial_q), obstacles_at(scene, 0.0)))
        for label, q_start, obstacles in cases:
            space = FreeSpace(robot, obstacles)
            start = space.clearances(q_start)
            for seed in range(options.planner_seeds if label == 'blocked' else 1):
                began = time.perf_counter()
                planner = DetourPlanner(space, q_start, np.array(scene.goal), seed=seed,
                                        max_checks=options.max_checks)
                plan, checks = plan_all(planner)
                travel = 0.0 if plan is None else float(
                    np.abs(np.diff(plan.path, axis=0)).max(axis=1).sum())
                rows.append((scene.name, label, seed, 100 * start.least, plan is not None,
                             checks, 0 if plan is None else len(plan.path), travel,
                             time.perf_counter() - began, planner.reason))
                print(' | '.join(str(v) for v in rows[-1]), file=sys.stderr, flush=True)
            rng = np.random.default_rng(index)
            samples = list(q_start + rng.uniform(-0.5, 0.5, (200, robot.dof)))
            check_times.append(timed(space.clearance, samples))
            forward_times.append(timed(robot.forward, samples))
    print('| scene | from | planner seed | start clearance (cm) | plan | checks | waypoints '
          '| travel (rad) | wall time (s) | why not |')
    print('|---|---|---:|---:|---|---:|---:|---:|---:|---|')
    for name, label, seed, clearance, found, checks, waypoints, travel, wall, reason in rows:
        print(f'| {name} | {label} | {seed} | {clearance:.1f} | {"yes" if found else "no"} '
              f'| {checks} | {waypoints} | {travel:.2f} | {wall:.2f} | {reason} |')
    for label in ('blocked', 'start'):
        chosen = [r for r in rows if r[1] == label]
        found = [r[5] for r in chosen if r[4]]
        print(f'\n{label}: {len(found)} of {len(chosen)} plans found; checks per plan found: '
              f'median {np.median(found) if found else float("nan"):.0f}, '
              f'max {max(found) if found else 0}')
    checks, forwards = np.concatenate(check_times), np.concatenate(forward_times)
    print(f'\nclearance(): median {1e6 * np.median(checks):.0f} us, p99 '
          f'{1e6 * np.percentile(checks, 99):.0f} us; forward(): median '
          f'{1e6 * np.median(forwards):.1f} us, p99 {1e6 * np.percentile(forwards, 99):.1f} us; '
          f'ratio of the medians {np.median(checks) / np.median(forwards):.1f} '
          f'({len(checks)} configurations within 0.5 rad of each start)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
