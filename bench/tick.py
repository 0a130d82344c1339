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
import gc
import os
import sys
import time
from typing import Callable, Dict, Iterator, List, Sequence, Tuple

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.obstacles import Ellipsoid, ObstacleSet  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
import mink  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from results_file import machine_line, publish  # noqa: E402
from ur10_sim_bridge.model import build_model, ModelIndex, PEDESTAL_HEIGHT  # noqa: E402

SPHERES = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15, name='outer'),
           Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15, name='inner')]
START = np.array([0.8, -0.3, 0.3])
SEED = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
PERIOD = 8.0
TARGETS = {'median_us': 250.0, 'p99_us': 1000.0, 'ratio': 2.5}


def target_at(t: float) -> Target:
    """Target sweeping y between -0.3 and 0.5 m through the spheres, period 8 s."""
    phase = 2.0 * np.pi * t / PERIOD
    position = START + np.array([0.0, 0.4 * (1.0 - np.cos(phase)), 0.0])
    velocity = np.array([0.0, 0.4 * np.sin(phase) * 2.0 * np.pi / PERIOD, 0.0])
    return Target(position, velocity)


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


def _stats(samples: List[float]) -> Dict[str, float]:
    values = np.asarray(samples, dtype=float)
    return {'median': float(np.median(values)), 'p99': float(np.percentile(values, 99)),
            'mean': float(np.mean(values))}


def _paired_ticks(controller: Controller, obstacles: List[Ellipsoid],
                  baseline: Callable[[np.ndarray, object, float], object], ticks: int,
                  warmup: int) -> Iterator[Tuple[object, float, float]]:
    """Run the closed loop, timing ``controller`` and then ``baseline`` at the same state.

    Yields, for each tick after ``warmup``: the controller's output and both times, µs.
    """
    dt = controller.dt
    q = controller.robot.inverse_position(START, SEED)
    gc.disable()
    try:
        for k in range(warmup + ticks):
            t = k * dt
            target = target_at(t)
            started = time.perf_counter_ns()
            output = controller.step(q, target, obstacles, t)
            middle = time.perf_counter_ns()
            baseline(q, target, t)
            ended = time.perf_counter_ns()
            if k >= warmup:
                yield output, (middle - started) / 1e3, (ended - middle) / 1e3
            q = q + output.command * dt
    finally:
        gc.enable()


def run(ticks: int, warmup: int) -> Dict[str, object]:
    """Run the closed loop and time both steps at every tick after ``warmup``."""
    controller = Controller('table_4_4')
    dt = controller.dt
    baseline = MinkStep(controller.robot.qd_max)
    baseline.set_posture(controller.robot.inverse_position(START, SEED))
    ours, solver, theirs, ratios = [], [], [], []
    active_ticks, iterations, safe_exits, clamps = 0, [], 0, 0
    for output, ours_us, theirs_us in _paired_ticks(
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
        'ours': _stats(ours), 'solver': _stats(solver), 'mink': _stats(theirs),
        'solver_share': float(np.sum(solver) / np.sum(ours)),
        'solver_share_median': float(np.median(ratios)),
        'active_fraction': active_ticks / ticks, 'iterations_max': int(max(iterations)),
        'iterations_mean': float(np.mean(iterations)), 'safe_exits': safe_exits,
        'clamps': clamps, 'ticks': ticks,
    }


def load_obstacles(controller: Controller, q: np.ndarray, ellipsoids: bool = False
                   ) -> List[Ellipsoid]:
    """Ten obstacles: five 0.17 m off the link segments at ``q``, five on the target's path.

    Spheres, or with ``ellipsoids`` ellipsoids of the same centres with semi-axes 1.6, 1 and 0.6
    times the sphere's radius, turned by seeded random rotations.
    """
    kinematics = controller.robot.forward(q)
    centres, radii, names = [], [], []
    for k, (a, b) in enumerate(zip(kinematics.segment_starts, kinematics.segment_ends)):
        offset = np.array([0.0, 0.0, 0.17]) if k % 2 == 0 else np.array([0.0, -0.17, 0.0])
        centres.append((a + b) / 2.0 + offset)
        radii.append(0.05)
        names.append(f'link_{k}')
    for k, y in enumerate(np.linspace(-0.2, 0.4, 5)):
        centres.append(np.array([0.8, y, 0.3 + (0.16 if k % 2 == 0 else -0.16)]))
        radii.append(0.07)
        names.append(f'path_{k}')
    if not ellipsoids:
        return [Ellipsoid.sphere(c, r, name=n) for c, r, n in zip(centres, radii, names)]
    rng = np.random.default_rng(9)
    obstacles = []
    for centre, radius, name in zip(centres, radii, names):
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rotation *= np.sign(np.linalg.det(rotation))
        obstacles.append(Ellipsoid(center=centre, semi_axes=radius * np.array([1.6, 1.0, 0.6]),
                                   rotation=rotation, name=name))
    return obstacles


def run_load(ticks: int, warmup: int, ellipsoids: bool = False) -> Dict[str, object]:
    """Run the closed loop with ten obstacles; time a two-sphere controller at the same states."""
    controller = Controller('table_4_4')
    baseline = Controller('table_4_4')
    spheres = load_obstacles(controller, controller.robot.inverse_position(START, SEED),
                             ellipsoids)
    ours, theirs, solver, rows, active = [], [], [], [], []
    safe_exits = clamps = 0
    for output, ours_us, theirs_us in _paired_ticks(
            controller, spheres, lambda q, target, t: baseline.step(q, target, SPHERES, t),
            ticks, warmup):
        diagnostics = output.diagnostics
        ours.append(ours_us)
        theirs.append(theirs_us)
        solver.append(diagnostics['solve_time_us'])
        rows.append(diagnostics['rows_collision_avoidance'])
        active.append(diagnostics['active_collision_avoidance'])
        safe_exits += int(bool(diagnostics['safe_exit']))
        clamps += int(diagnostics['clamped'])
    return {'ours': _stats(ours), 'baseline': _stats(theirs), 'solver': _stats(solver),
            'rows_mean': float(np.mean(rows)), 'active_mean': float(np.mean(active)),
            'active_max': int(max(active)),
            'active_fraction': float(np.mean(np.array(active) > 0)), 'safe_exits': safe_exits,
            'clamps': clamps, 'ticks': ticks, 'pairs': len(spheres) * 6,
            'ellipsoids': ellipsoids}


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


def run_many(ticks: int, warmup: int) -> Dict[str, object]:
    """Time the empty, 200-far and 200-near controllers at the states of the two-sphere loop."""
    driver = Controller('table_4_4')
    scenes = many_spheres(driver)
    cases = {'empty': (Controller('table_4_4'), []),
             'far': (Controller('table_4_4'), ObstacleSet(scenes['far'])),
             'far_list': (Controller('table_4_4'), scenes['far']),
             'near': (Controller('table_4_4'), ObstacleSet(scenes['near'])),
             'near_list': (Controller('table_4_4'), scenes['near'])}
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

    for _ in _paired_ticks(driver, SPHERES, others, ticks, warmup):
        pass
    return {name: {'time': _stats(times[name]), 'rows': float(np.mean(rows[name])),
                   'active': float(np.mean(active[name])), 'active_max': int(max(active[name])),
                   'safe_exits': safe_exits[name]} for name in cases} | {'ticks': ticks}


def report_many(result: Dict[str, object], command: str) -> str:
    """Format the ``--many`` result as the markdown of ``bench/results/tick_many.md``."""
    empty, far, near = result['empty'], result['far'], result['near']
    far_ratio = far['time']['median'] / empty['time']['median']
    labels = {'empty': 'no obstacles (baseline)',
              'far': '200 spheres > 1 m from the arm (ObstacleSet)',
              'far_list': '200 spheres > 1 m from the arm (list)',
              'near': '200 spheres 0.15-0.6 m from the arm (ObstacleSet)',
              'near_list': '200 spheres 0.15-0.6 m from the arm (list)'}
    lines = [
        '# Controller tick with 200 obstacles, near and far',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        'Scene: the loop of `bench/tick.py` (UR10, Table 4.4 stack, target sweeping y in '
        '[-0.3, 0.5] m, two spheres) drives q. At every tick, at the same q and target, three '
        'more controllers are stepped in turn: no obstacles; 200 spheres r = 0.05 m 2.5-4 m from '
        'the base (more than 1 m from any link); 200 spheres r = 0.02 m whose surface comes '
        'within 0.15-0.6 m of some link during the sweep (seeded). Each passes the same '
        '`ObstacleSet` (what a node builds once per `/obstacles` message), or the same list of '
        'ellipsoids, every tick: from a list the controller rebuilds the set only when its '
        'ellipsoid objects change, after comparing their identities (the list rows).',
        '',
        f"{result['ticks']} timed ticks.",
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


def report_load(result: Dict[str, object], command: str) -> str:
    """Format the ``--load`` result as the markdown of ``bench/results/tick_load.md``."""
    ours, base, solver = result['ours'], result['baseline'], result['solver']
    met = ours['p99'] < 5000.0
    kind = 'ellipsoids' if result['ellipsoids'] else 'spheres'
    shape = ('ellipsoids with the centres of these spheres, semi-axes 1.6, 1 and 0.6 times the '
             'radius, seeded random orientations: ' if result['ellipsoids'] else '')
    lines = [
        '# Controller tick under load: 10 obstacles x all link segments at 100 Hz',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        'Scene: the loop of `bench/tick.py` (UR10, Table 4.4 stack, 100 Hz target sweeping y in '
        f'[-0.3, 0.5] m at x = 0.8, z = 0.3, kinematic closed loop) with ten {kind}: {shape}five '
        'of r = 0.05 m 0.17 m off the midpoints of the five link segments at the start, five of '
        f"r = 0.07 m above and below the target's path: {result['pairs']} obstacle-part pairs "
        '(tool0 and 5 segments) per tick. Baseline, same run, same q and target at every tick: '
        'the same controller with the two spheres of `tick.md`.',
        '',
        f"{result['ticks']} timed ticks; collision-avoidance level: {result['rows_mean']:.0f} "
        'rows per tick on average, of which active (held at their bound) mean '
        f"{result['active_mean']:.2f}, max {result['active_max']}, some active in "
        f"{100.0 * result['active_fraction']:.0f} % of ticks; safe exits "
        f"{result['safe_exits']}, last-resort scalings {result['clamps']}.",
        '',
        '| step | median (us) | p99 (us) | mean (us) |',
        '|---|---|---|---|',
        f"| Controller.step, 10 {kind} | {ours['median']:.0f} | {ours['p99']:.0f} | "
        f"{ours['mean']:.0f} |",
        f"| of which HQPSolver.solve | {solver['median']:.0f} | {solver['p99']:.0f} | "
        f"{solver['mean']:.0f} |",
        f"| Controller.step, 2 spheres (baseline) | {base['median']:.0f} | {base['p99']:.0f} | "
        f"{base['mean']:.0f} |",
        '',
        f"Ratio 10 {kind} / 2 spheres: median {ours['median'] / base['median']:.2f}, p99 "
        f"{ours['p99'] / base['p99']:.2f}.",
        '',
        '| target | met |',
        '|---|---|',
        f"| tick p99 < 5 ms with 10 obstacles | {'yes' if met else 'no'} |",
    ]
    return '\n'.join(lines) + '\n'


def report(result: Dict[str, object], command: str) -> str:
    """Format the result as the markdown of ``bench/results/tick.md``."""
    ours, mink_step, solver = result['ours'], result['mink'], result['solver']
    ratio = ours['median'] / mink_step['median']
    checks = [
        ('tick median <= 250 us', ours['median'] <= TARGETS['median_us']),
        ('tick p99 <= 1 ms', ours['p99'] <= TARGETS['p99_us']),
        ('median <= 2.5x mink step', ratio <= TARGETS['ratio']),
    ]
    lines = [
        '# Controller tick vs weighted differential IK (mink)',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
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
        f'ours / mink: {ratio:.2f}.',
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
