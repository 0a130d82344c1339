"""Benchmark one ``Controller.step`` against a weighted differential-IK step of mink, same run.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick.py [--ticks 3000] [--warmup 200]
                                                          [--output bench/results/tick.md]
    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick.py --load [--ellipsoids] [--ticks 3000]
                                                          [--output bench/results/tick_load.md]

``--load`` (issue 9): the same loop with ten spheres, five by the link segments and five on the
target's path, so that the collision-avoidance level checks 10 obstacles x (tool0 + 5 segments)
at every tick; the same-run baseline is a second controller stepped at the same q and target
with the two spheres above. Target: tick p99 under 5 ms. ``--ellipsoids`` makes the ten obstacles
ellipsoids (semi-axes 1.6, 1 and 0.6 times the radius, seeded random orientations), whose
distances take the exact segment-ellipsoid search instead of the sphere's closed form; its
default output is ``bench/results/tick_load_ellipsoids.md``.

``--many`` (issue 17): the loop of the two spheres drives q; at every tick three more
controllers are stepped at the same q and target: with no obstacles (the baseline), with 200
spheres more than 1 m from the arm, and with 200 small spheres near it (each within 0.6 m of
some link at some point of the sweep, none closer than 0.15 m), each obstacle list passed as
the same objects every tick, as a node does between two ``/obstacles`` messages (as an
``ObstacleSet`` and as a plain list, in two more controllers). Targets:
200 near spheres <= 0.6 ms, 200 far spheres <= 1.1x the empty tick (medians); default output
``bench/results/tick_many.md``.

Scene: the UR10, the Table 4.4 stack (bounds / collision avoidance of tool0 and the link
segments / adaptive stream / tracking) and two overlapping spheres that a target moving at
100 Hz passes through, so that avoidance rows and the stream switch on and off. The closed loop
is integrated kinematically (q += qd dt).

At every tick, at the same q and target, the reference a user would pick instead is timed right
after ours: one mink step (``Configuration.update`` + ``solve_ik`` with DAQP) with a position
``FrameTask`` on tool0, a ``PostureTask``, ``ConfigurationLimit``, ``VelocityLimit`` and mink's
``CollisionAvoidanceLimit`` between the robot's collision meshes and the two spheres (the
MuJoCo model of ``ur10_sim_bridge.model``). It has no strict priorities and no acceleration
bound. The garbage collector is paused while timing; BLAS is pinned to one thread because
OpenBLAS's thread start-up costs milliseconds on calls this small on a loaded machine.
"""

import argparse
import os
import sys
from typing import Dict, Sequence, Tuple

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
import mink  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from provenance import report_head  # noqa: E402
from results_file import publish  # noqa: E402
from tick_load import report_load, run_load  # noqa: E402
from tick_many import report_many, run_many  # noqa: E402
from tick_scene import (paired_ticks, PERIOD, SEED, SPHERES, START,  # noqa: E402
                        stats, target_at)
from ur10_sim_bridge.model import build_model, ModelIndex, PEDESTAL_HEIGHT  # noqa: E402

TARGETS = {'median_us': 250.0, 'p99_us': 1000.0, 'ratio': 2.5, 'issue_17_ratio': 1.0}
# The scene's names, for the scripts that import them from here.
__all__ = ['MinkStep', 'PERIOD', 'SEED', 'SPHERES', 'START', 'target_at']


def mink_scene(model: mujoco.MjModel, index: ModelIndex, spheres: Sequence[Ellipsoid],
               qd_max: np.ndarray) -> Tuple[mink.Configuration, list]:
    """Place ``spheres`` in the sim ``model``; return mink's configuration and its limits.

    The limits are the joint range, ``qd_max`` (n,) rad/s and 2 cm between every robot geom and
    every sphere (detected from 15 cm), as the stack's avoidance keeps.
    """
    configuration = mink.Configuration(model)
    for geom, mocap, sphere in zip(index.obstacle_geoms, index.obstacle_mocap, spheres):
        model.geom_size[geom] = sphere.semi_axes
        configuration.data.mocap_pos[mocap] = sphere.center + [0.0, 0.0, PEDESTAL_HEIGHT]
    names = [model.joint(j).name for j in range(model.njnt)]
    pairs = [(index.robot_geoms.tolist(), index.obstacle_geoms[:len(spheres)].tolist())]
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict(zip(names, qd_max))),
        mink.CollisionAvoidanceLimit(model, pairs, minimum_distance_from_collisions=0.02,
                                     collision_detection_distance=0.15),
    ]
    return configuration, limits


class MinkStep:
    """One weighted differential-IK step of mink on the same robot and spheres."""

    def __init__(self, qd_max: np.ndarray) -> None:
        self.model = build_model()
        self.configuration, self.limits = mink_scene(self.model, ModelIndex.of(self.model),
                                                     SPHERES, qd_max)
        self.task = mink.FrameTask('tool0', 'site', position_cost=1.0, orientation_cost=0.0)
        self.posture = mink.PostureTask(self.model, cost=1e-3)

    def set_posture(self, q: np.ndarray) -> None:
        """Use ``q`` (6,) rad as the posture task's target."""
        self.configuration.update(q)
        self.posture.set_target_from_configuration(self.configuration)

    def step(self, q: np.ndarray, target: Target, dt: float) -> np.ndarray:
        """Return mink's joint velocities (6,) rad/s towards ``target`` from ``q``."""
        self.configuration.update(q)
        self.task.set_target(mink.SE3.from_translation(
            target.position + np.array([0.0, 0.0, PEDESTAL_HEIGHT])))
        return mink.solve_ik(self.configuration, [self.task, self.posture], dt, 'daqp',
                             limits=self.limits)


def run(ticks: int, warmup: int) -> Dict[str, object]:
    """Run the closed loop and time both steps at every tick after ``warmup``."""
    controller = Controller('table_4_4')
    dt = controller.dt
    baseline = MinkStep(controller.robot.qd_max)
    baseline.set_posture(controller.robot.inverse_position(START, SEED))
    ours, solver, theirs, ratios = [], [], [], []
    active_ticks, iterations, safe_exits, clamps = 0, [], 0, 0
    for output, ours_us, theirs_us in paired_ticks(
            controller, SPHERES, lambda q, target, t: baseline.step(q, target, dt), ticks,
            warmup):
        ours.append(ours_us)
        theirs.append(theirs_us)
        diagnostics = output.diagnostics
        solver.append(diagnostics['solve_time_us'])
        ratios.append(solver[-1] / ours[-1])
        active_ticks += int(bool(diagnostics['active_fields'])
                            or diagnostics['active_collision_avoidance'] > 0)
        iterations.append(diagnostics['iterations'])
        safe_exits += int(bool(diagnostics['safe_exit']))
        clamps += int(diagnostics['clamped'])
    return {
        'ours': stats(ours), 'solver': stats(solver), 'mink': stats(theirs),
        'solver_share': float(np.sum(solver) / np.sum(ours)),
        'solver_share_median': float(np.median(ratios)),
        'active_fraction': active_ticks / ticks, 'iterations_max': int(max(iterations)),
        'iterations_mean': float(np.mean(iterations)), 'safe_exits': safe_exits,
        'clamps': clamps, 'ticks': ticks,
    }


def report(result: Dict[str, object], command: str) -> str:
    """Format the result as the markdown of ``bench/results/tick.md``."""
    ours, mink_step, solver = result['ours'], result['mink'], result['solver']
    ratio = ours['median'] / mink_step['median']
    checks = [
        ('tick median <= 250 us', ours['median'] <= TARGETS['median_us']),
        ('tick p99 <= 1 ms', ours['p99'] <= TARGETS['p99_us']),
        ('median <= 2.5x mink step', ratio <= TARGETS['ratio']),
        ('median <= 1.0x mink step (issue 17)', ratio <= TARGETS['issue_17_ratio']),
    ]
    lines = report_head('Controller tick vs weighted differential IK (mink)', command) + [
        'Scene: UR10, Table 4.4 stack (safety bounds / collision avoidance of tool0 and 5 link '
        'segments / adaptive stream / tracking), two overlapping spheres r = 0.15 m at '
        '(0.9, 0.1, 0.2) and (0.7, 0.1, 0.2), a 100 Hz target sweeping y in [-0.3, 0.5] m at '
        'x = 0.8, z = 0.3 (8 s period), kinematic closed loop. Baseline at the same q and '
        'target, timed right after each tick: mink FrameTask (position) + PostureTask + '
        'Configuration/Velocity limits + CollisionAvoidanceLimit (robot meshes vs the spheres), '
        'DAQP.',
        '',
        f"{result['ticks']} timed ticks; avoidance rows or stream active in "
        f"{100.0 * result['active_fraction']:.0f} % of them; active-search iterations mean "
        f"{result['iterations_mean']:.2f}, max {result['iterations_max']}; safe exits "
        f"{result['safe_exits']}, last-resort scalings {result['clamps']}.",
        '',
        '| step | median (us) | p99 (us) | mean (us) |',
        '|---|---|---|---|',
        f"| Controller.step (ours) | {ours['median']:.0f} | {ours['p99']:.0f} | "
        f"{ours['mean']:.0f} |",
        f"| of which HQPSolver.solve | {solver['median']:.0f} | {solver['p99']:.0f} | "
        f"{solver['mean']:.0f} |",
        f"| mink step (baseline) | {mink_step['median']:.0f} | {mink_step['p99']:.0f} | "
        f"{mink_step['mean']:.0f} |",
        '',
        f"Solver share of the tick: {100.0 * result['solver_share']:.0f} % of the total time "
        f"(median per tick {100.0 * result['solver_share_median']:.0f} %). Ratio of medians "
        f"ours / mink: {ratio:.2f}; of p99s: {ours['p99'] / mink_step['p99']:.2f}.",
        '',
        '| target | met |',
        '|---|---|',
    ]
    lines += [f"| {name} | {'yes' if ok else 'no'} |" for name, ok in checks]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--ticks', type=int, default=3000)
    parser.add_argument('--warmup', type=int, default=200)
    parser.add_argument('--output', default=None,
                        help='default bench/results/tick.md (tick_load.md with --load)')
    parser.add_argument('--load', action='store_true',
                        help='ten obstacles x all link segments (issue 9)')
    parser.add_argument('--ellipsoids', action='store_true',
                        help='with --load: ellipsoids instead of spheres')
    parser.add_argument('--many', action='store_true',
                        help='200 near and 200 far spheres against no obstacles (issue 17)')
    args = parser.parse_args()
    if args.ticks < 1 or args.warmup < 0:
        raise ValueError('--ticks must be >= 1 and --warmup >= 0')
    if args.ellipsoids and not args.load:
        parser.error('--ellipsoids needs --load')
    if args.many and args.load:
        parser.error('--many and --load are separate runs')
    if args.output is None:
        name = ('tick_load_ellipsoids.md' if args.ellipsoids else 'tick_load.md') \
            if args.load else ('tick_many.md' if args.many else 'tick.md')
        args.output = os.path.join(ROOT, 'bench', 'results', name)
    command = 'OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tick.py ' + ' '.join(sys.argv[1:])
    if args.many:
        text = report_many(run_many(args.ticks, args.warmup), command.strip())
    elif args.load:
        text = report_load(run_load(args.ticks, args.warmup, args.ellipsoids), command.strip())
    else:
        text = report(run(args.ticks, args.warmup), command.strip())
    publish(text, args.output)


if __name__ == '__main__':
    main()
