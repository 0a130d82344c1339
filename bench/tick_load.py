"""``bench/tick.py --load`` (issue 9): the tick with ten obstacles by the arm and its path.

The loop of :mod:`tick_scene` with ten spheres (or ellipsoids), five by the link segments and
five on the target's path, against a second controller stepped at the same q and target with
the two spheres of the loop. Target: tick p99 under 5 ms.
"""

from typing import Dict, List

from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
import numpy as np
from provenance import report_head
from tick_scene import paired_ticks, SEED, SPHERES, START, stats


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
    for output, ours_us, theirs_us in paired_ticks(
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
    return {'ours': stats(ours), 'baseline': stats(theirs), 'solver': stats(solver),
            'rows_mean': float(np.mean(rows)), 'active_mean': float(np.mean(active)),
            'active_max': int(max(active)),
            'active_fraction': float(np.mean(np.array(active) > 0)), 'safe_exits': safe_exits,
            'clamps': clamps, 'ticks': ticks, 'pairs': len(spheres) * 6,
            'ellipsoids': ellipsoids}


def report_load(result: Dict[str, object], command: str) -> str:
    """Format the ``--load`` result as the markdown of ``bench/results/tick_load.md``."""
    ours, base, solver = result['ours'], result['baseline'], result['solver']
    met = ours['p99'] < 5000.0
    kind = 'ellipsoids' if result['ellipsoids'] else 'spheres'
    shape = ('ellipsoids with the centres of these spheres, semi-axes 1.6, 1 and 0.6 times the '
             'radius, seeded random orientations: ' if result['ellipsoids'] else '')
    title = 'Controller tick under load: 10 obstacles x all link segments at 100 Hz'
    lines = report_head(title, command) + [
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
