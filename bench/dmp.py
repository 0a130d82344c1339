"""Benchmark the DMP generator against movement_primitives (PyPI), in the same run.

Run from the repository root (``make bench`` installs movement_primitives first):

    .venv/bin/python bench/dmp.py [--repeats 200] [--steps 3000]
                                  [--output bench/results/dmp.md]

Learning: a 3-D demonstration of 1000 samples (the Table 5.2 arc over 10 s) with 100 basis
functions per dimension; ours with the thesis's forcing fit (Eq. 5.10 - 5.15) and with the
trajectory fit, movement_primitives' ``DMP.imitate``.

One online step, 3-D at 100 Hz: ``Generator.step`` (what the DMP node calls: dt from t, goal
rate limit, couplings, finished flag, arrays out) and ``Dmp.step`` (the bare integration);
``DMP.step`` of movement_primitives (its default RK4 in Cython over 1 ms sub-steps). With two
obstacles: Hoffmann's steering term (Eq. 5.19) on both sides, movement_primitives with two of
its ``CouplingTermObstacleAvoidance3D`` summed. Each call is timed on its own; the motion is
restarted every 1000 steps (tau = 10 s) so all steps are mid-motion ones.

Quality on the same arc: reproduction RMS from rest over [0, tau] and the largest distance to
the goal over [tau, 1.5 tau].

BLAS is limited to one thread: on this shared 2-core machine a threaded BLAS competing for
the cores makes the (1000, 100) least squares ten to a hundred times slower and noisy, for both
libraries alike.
"""

import datetime
import gc
import importlib
import os
import platform
import sys
import time
import types

for variable in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(variable, '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from dmp_generator.demos import ellipsoid_arc  # noqa: E402
from dmp_generator.dmp import DmpParameters  # noqa: E402
from dmp_generator.generator import Generator, GeneratorConfig  # noqa: E402
from dmp_generator.learning import learn  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
import movement_primitives  # noqa: E402
import numpy as np  # noqa: E402
from results_file import command_line, publish, report_parser  # noqa: E402

TAU = 10.0
DT = 0.01
STEP_TARGET_US = 20.0
LEARN_TARGET_MS = 20.0
OBSTACLES = ((0.2, 0.95, -0.2), (-0.6, 0.4, 0.2))
RADIUS = 0.15
#: Timed steps between two (untimed) restarts of a DMP, so that none settles at its goal.
RESTART_EVERY = 1000


def _import_movement_primitives() -> tuple:
    """Import movement_primitives' ``DMP`` and ``CouplingTermObstacleAvoidance3D``.

    movement_primitives 0.9.1 declares no dependencies, yet its ``dmp`` package imports
    pytransform3d (for Cartesian DMPs and the obstacle coupling). Without pytransform3d the
    plain ``DMP`` is loaded from its own module, its package's ``__init__`` bypassed, and the
    obstacle coupling is None (reported as unavailable).
    """
    try:
        from movement_primitives.dmp import CouplingTermObstacleAvoidance3D, DMP
        return DMP, CouplingTermObstacleAvoidance3D
    except ModuleNotFoundError as error:
        if error.name != 'pytransform3d':
            raise
    package = types.ModuleType('movement_primitives.dmp')
    package.__path__ = [os.path.join(os.path.dirname(movement_primitives.__file__), 'dmp')]
    sys.modules['movement_primitives.dmp'] = package
    return importlib.import_module('movement_primitives.dmp._dmp').DMP, None


DMP, CouplingTermObstacleAvoidance3D = _import_movement_primitives()


class _TwoObstacles:
    """movement_primitives coupling: the sum of two point-obstacle steering terms."""

    def __init__(self) -> None:
        self._terms = [CouplingTermObstacleAvoidance3D(np.array(centre)) for centre in OBSTACLES]

    def coupling(self, y: np.ndarray, yd: np.ndarray) -> tuple:
        velocity, acceleration = self._terms[0].coupling(y, yd)
        for term in self._terms[1:]:
            more_velocity, more_acceleration = term.coupling(y, yd)
            velocity = velocity + more_velocity
            acceleration = acceleration + more_acceleration
        return velocity, acceleration


def _stats(samples_ns: list) -> dict:
    values = np.asarray(samples_ns, dtype=float) / 1000.0
    return {'median': float(np.median(values)), 'p99': float(np.percentile(values, 99))}


def _time_calls(call, repeats: int, restart=None) -> dict:
    """Time ``repeats`` calls of ``call`` with the GC paused; return the median and p99 in us.

    ``restart`` (untimed), when given, runs before the first call and every ``RESTART_EVERY``.
    """
    samples = []
    gc.disable()
    try:
        for k in range(repeats):
            if restart is not None and k % RESTART_EVERY == 0:
                restart()
            start = time.perf_counter_ns()
            call()
            samples.append(time.perf_counter_ns() - start)
    finally:
        gc.enable()
    return _stats(samples)


def _demo():
    return ellipsoid_arc(duration=TAU, n_samples=1000)


def bench_learning(repeats: int) -> dict:
    """Time learning on the 3-D, 1000-sample demonstration with 100 basis functions."""
    demo = _demo()
    parameters = DmpParameters(n_basis=100)
    theirs = DMP(n_dims=3, execution_time=TAU, dt=DT, n_weights_per_dim=100)
    return {
        'ours, forcing fit (Eq. 5.10-5.15)':
            _time_calls(lambda: learn(demo, parameters, fit='forcing'), repeats),
        'ours, trajectory fit': _time_calls(lambda: learn(demo, parameters, fit='trajectory'),
                                            repeats),
        'movement_primitives DMP.imitate':
            _time_calls(lambda: theirs.imitate(demo.times, demo.positions), repeats),
    }


def _time_generator(steps: int, obstacles: list) -> dict:
    demo = _demo()
    generator = Generator(GeneratorConfig(arc_table='5.2', demo_samples=1000,
                                          coupling='steering'))
    generator.set_obstacles(obstacles)
    clock = [0.0]

    def restart() -> None:
        generator.reset()
        generator.set_goal(demo.end, demo.start)
        generator.step(None, clock[0])

    def step() -> None:
        clock[0] += DT
        generator.step(None, clock[0])
    return _time_calls(step, steps, restart)


def _time_core(steps: int) -> dict:
    demo = _demo()
    dmp = learn(demo, DmpParameters(n_basis=100), fit='trajectory')
    state = [None]

    def restart() -> None:
        state[0] = dmp.start(demo.start, demo.end, TAU)
    return _time_calls(lambda: dmp.step(state[0], DT), steps, restart)


def _time_theirs(steps: int, coupling) -> dict:
    demo = _demo()
    dmp = DMP(n_dims=3, execution_time=TAU, dt=DT, n_weights_per_dim=100)
    dmp.imitate(demo.times, demo.positions)
    state = [demo.start.copy(), np.zeros(3)]

    def restart() -> None:
        dmp.configure(start_y=demo.start, goal_y=demo.end)
        dmp.reset()
        state[:] = [demo.start.copy(), np.zeros(3)]

    def step() -> None:
        state[:] = dmp.step(state[0], state[1], coupling_term=coupling)
    return _time_calls(step, steps, restart)


def bench_steps(steps: int) -> dict:
    """Time one online 3-D step, without and with two obstacles."""
    obstacles = [Ellipsoid.sphere(centre, RADIUS) for centre in OBSTACLES]
    return {
        'no obstacles': {
            'ours Generator.step': _time_generator(steps, []),
            'ours Dmp.step': _time_core(steps),
            'movement_primitives DMP.step': _time_theirs(steps, None),
        },
        'two obstacles': {
            'ours Generator.step': _time_generator(steps, obstacles),
            'movement_primitives DMP.step':
                _time_theirs(steps, _TwoObstacles()) if CouplingTermObstacleAvoidance3D
                else None,
        },
    }


def quality() -> dict:
    """Reproduction and settling on the Table 5.2 arc (from rest, tau = 10 s, 100 Hz)."""
    demo = ellipsoid_arc(duration=TAU, n_samples=1001)
    ours = learn(demo, DmpParameters(n_basis=100), fit='trajectory').rollout(
        demo.start, demo.end, TAU, DT, 1.5 * TAU).positions
    theirs_dmp = DMP(n_dims=3, execution_time=TAU, dt=DT, n_weights_per_dim=100)
    theirs_dmp.imitate(demo.times, demo.positions)
    theirs_dmp.configure(start_y=demo.start, goal_y=demo.end)
    theirs = theirs_dmp.open_loop(run_t=1.5 * TAU)[1]
    rows = {}
    for name, positions in (('ours (5.7, trajectory fit)', ours),
                            ('movement_primitives', theirs)):
        n = min(len(positions), 1501)
        error = np.linalg.norm(positions[:1001] - demo.positions, axis=1)
        after = np.linalg.norm(positions[1000:n] - demo.end, axis=1)
        rows[name] = {'rms_mm': 1e3 * float(np.sqrt(np.mean(error ** 2))),
                      'after_tau_mm': 1e3 * float(after.max())}
    return rows


def _report(learning: dict, steps: dict, rows: dict, command: str) -> str:
    baseline_learn = learning['movement_primitives DMP.imitate']['median']
    lines = [
        '# DMP generator benchmark',
        '',
        f'Command: `{command}`',
        '',
        f'Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}; '
        f'Python {platform.python_version()}, numpy {np.__version__}, movement_primitives '
        f'{movement_primitives.__version__}; {os.cpu_count()} cores shared with other jobs; '
        'BLAS on one thread.',
        '',
        '## Learning: 3-D, 1000 samples, 100 basis functions per dimension',
        '',
        '| implementation | median ms | p99 ms | median vs movement_primitives |',
        '|---|---|---|---|',
    ]
    for name, stats in learning.items():
        lines.append(f'| {name} | {stats["median"] / 1e3:.2f} | {stats["p99"] / 1e3:.2f} | '
                     f'{stats["median"] / baseline_learn:.2f} |')
    lines += ['', f'Target: learning <= {LEARN_TARGET_MS:.0f} ms.', '',
              '## One online step, 3-D, 100 Hz', '',
              '| case | implementation | median us | p99 us | median vs movement_primitives |',
              '|---|---|---|---|---|']
    for case, results in steps.items():
        theirs = results['movement_primitives DMP.step']
        for name, stats in results.items():
            if stats is None:
                lines.append(f'| {case} | {name} | unavailable: pytransform3d is not '
                             'installed | | |')
                continue
            ratio = f'{stats["median"] / theirs["median"]:.2f}' if theirs else 'n/a'
            lines.append(f'| {case} | {name} | {stats["median"]:.1f} | {stats["p99"]:.1f} | '
                         f'{ratio} |')
    lines += ['', f'Target: a 3-D step <= {STEP_TARGET_US:.0f} us median and faster than '
              'movement_primitives in the same run.', '',
              '## Quality on the Table 5.2 arc (from rest, tau = 10 s)', '',
              '| implementation | reproduction RMS mm | max distance to goal, tau..1.5 tau, mm |',
              '|---|---|---|']
    for name, row in rows.items():
        lines.append(f'| {name} | {row["rms_mm"]:.1f} | {row["after_tau_mm"]:.1f} |')
    return '\n'.join(lines) + '\n'


def main(argv: list | None = None) -> int:
    """Run the benchmark, print the report and write it to ``--output``."""
    parser = report_parser(__doc__, 'dmp.md')
    parser.add_argument('--repeats', type=int, default=200, help='learning repetitions')
    parser.add_argument('--steps', type=int, default=3000, help='timed steps per case')
    args = parser.parse_args(argv)
    command = command_line(__file__, argv, environment='')
    learning = bench_learning(args.repeats)
    steps = bench_steps(args.steps)
    rows = quality()
    report = _report(learning, steps, rows, command)
    publish(report, args.output)
    return 0


if __name__ == '__main__':
    sys.exit(main())
