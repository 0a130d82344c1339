"""Time environment_avoidance's braking reach: the numpy path before and the compiled one.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/static_reach.py [--samples 3000]
        [--output bench/results/static_reach.md]

At seeded random UR10 configurations and previous commands, the clearance beyond which no row of
``environment_avoidance`` can be on (``Braking.reach`` of a static shape) is computed both ways,
interleaved, each timed on its own: before, ``Braking.reach`` on
``closing_speed_bound`` (below) over the concatenated Jacobians of the control
segments (what ``_shape_rows`` did every tick, about twelve numpy calls); after,
``environment_avoidance._static_reach`` (one compiled call, ``controller_kernels.
arm_closing_speed``, and plain floats, on the capsules' own Jacobians, with no concatenation).
Reported: median and p99 of each, their ratio, and the largest relative difference of the two
results. The garbage collector is paused while timing.
"""

import gc
import math
import os
import sys
import time
from typing import Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from hqp_controller.robot import RobotModel  # noqa: E402
from hqp_controller.tasks import environment_avoidance as task  # noqa: E402
from hqp_controller.tasks.braking import Braking  # noqa: E402
import numpy as np  # noqa: E402
from provenance import report_head  # noqa: E402
from results_file import command_line, publish, report_parser  # noqa: E402

ACTIVATION = 0.15


def closing_speed_bound(obstacle_velocities: np.ndarray, start_j: np.ndarray,
                        end_j: np.ndarray, braking: Braking) -> float:
    """Bound any capsule point's closing speed next tick, m/s, with numpy (the old path).

    Args:
        obstacle_velocities: (O, 3) obstacle velocities, m/s, O >= 1.
        start_j: (S, 3, n) linear Jacobians of the capsule starts, m/rad.
        end_j: (S, 3, n) linear Jacobians of the capsule ends, m/rad.
        braking: the braking bound (previous command and acceleration bounds).
    """
    jacobians = np.concatenate((start_j, end_j))
    velocities = jacobians @ braking.qd_previous
    speed = math.sqrt(float(np.max(np.einsum('sk,sk->s', velocities, velocities))))
    columns = np.sqrt(np.einsum('skj,skj->sj', jacobians, jacobians))
    step = float(np.max(columns @ braking.qdd_max)) * braking.dt
    obstacle = obstacle_velocities
    return speed + step + math.sqrt(float(np.max(np.einsum('ok,ok->o', obstacle, obstacle))))


def _stats(samples: List[float]) -> Dict[str, float]:
    values = np.asarray(samples, dtype=float)
    return {'median': float(np.median(values)), 'p99': float(np.percentile(values, 99))}


def measure(samples: int) -> Dict[str, object]:
    """Time both ways at ``samples`` seeded configurations; return their statistics."""
    model = RobotModel()
    rng = np.random.default_rng(2026)
    qdd = np.asarray(model.qdd_max, dtype=float)
    qd_max = np.asarray(model.qd_max, dtype=float)
    before: List[float] = []
    after: List[float] = []
    worst = 0.0
    gc.disable()
    try:
        for _ in range(samples):
            kin = model.forward(rng.uniform(-3.0, 3.0, 6))
            braking = Braking(rng.uniform(-1.0, 1.0, 6) * qd_max, qdd, 0.01, 0.02, 0.02, qd_max)
            span = (0, len(kin.capsule_starts))
            t0 = time.perf_counter_ns()
            start_j, end_j = task._control_jacobians(kin, *span)
            old = braking.reach(ACTIVATION,
                                closing_speed_bound(np.zeros((1, 3)), start_j, end_j, braking))
            t1 = time.perf_counter_ns()
            new = task._static_reach(braking, ACTIVATION, kin, span)
            t2 = time.perf_counter_ns()
            before.append((t1 - t0) / 1e3)
            after.append((t2 - t1) / 1e3)
            worst = max(worst, abs(old - new) / abs(old))
    finally:
        gc.enable()
    return {'before': _stats(before), 'after': _stats(after), 'worst': worst,
            'samples': samples}


def report(result: Dict[str, object], command: str) -> str:
    """Return the markdown report of ``measure``'s result."""
    before, after = result['before'], result['after']
    lines = report_head("environment_avoidance's braking reach: numpy path vs compiled",
                        command) + [
        f"{result['samples']} seeded UR10 configurations and previous commands, the two ways "
        'interleaved at each (module docstring of `bench/static_reach.py`).',
        '',
        '| way | median (us) | p99 (us) |',
        '|---|---|---|',
        f"| before: `Braking.reach` on `closing_speed_bound` (numpy) | {before['median']:.1f} | "
        f"{before['p99']:.1f} |",
        f"| after: `_static_reach` (compiled) | {after['median']:.1f} | {after['p99']:.1f} |",
        '',
        f"Ratio after / before: median {after['median'] / before['median']:.2f}, p99 "
        f"{after['p99'] / before['p99']:.2f}. Largest relative difference of the two reaches: "
        f"{result['worst']:.1e} (summation order in the kernel; the reach only decides which "
        'rows are certainly off).',
        '',
    ]
    return '\n'.join(lines)


def main() -> None:
    """Parse arguments, measure, write the report."""
    parser = report_parser(__doc__, 'static_reach.md')
    parser.add_argument('--samples', type=int, default=3000)
    args = parser.parse_args()
    result = measure(args.samples)
    publish(report(result, command_line(__file__)), args.output)


if __name__ == '__main__':
    main()
