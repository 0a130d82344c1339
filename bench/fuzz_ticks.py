"""Time ``Controller.step`` on the fuzz test's random scenes (issue 9), against a same-run twin.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/fuzz_ticks.py [--ticks 6000]
        [--output bench/results/fuzz_ticks.md]

The scenes are those of ``test/test_fuzz.py`` (its obstacle and reference generators, seeded):
up to 12 ellipsoids around the tool of every shape the fuzz test makes, needle-thin (1-10 mm)
and arm-swallowing (1-5 m) ones included, moving up to 3 m/s; references near and far; states
that jump. Five stack / safe-exit / iteration-cap configurations in turn, 400 ticks each. At
every tick a twin controller of the same configuration is stepped right after at the same
state and reference with no obstacles: the same-run baseline. The garbage collector is paused
while timing.
"""

import gc
import os
import sys
import time
from typing import Dict, List

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for path in (ROOT, os.path.join(ROOT, 'test')):
    if path not in sys.path:
        sys.path.insert(0, path)

from hqp_controller.controller import Controller  # noqa: E402
import numpy as np  # noqa: E402
from results_file import command_line, machine_line, positive, publish, report_parser  # noqa: E402
from test_fuzz import _random_obstacle, _random_reference, random_events  # noqa: E402

CONFIGURATIONS = [('table_4_4', 'predict'), ('table_4_4', 'zero'), ('table_4_3', 'hold'),
                  ('collision_avoidance', 'predict'), ('goal_attractor', 'zero')]


def run(ticks: int, seed: int = 20261212) -> Dict[str, List[float]]:
    """Step random scenes ``ticks`` times; return our and the twin's tick times, µs."""
    rng = np.random.default_rng(seed)
    ours: List[float] = []
    twin_times: List[float] = []
    obstacle_counts: List[int] = []
    gc.disable()
    try:
        while len(ours) < ticks:
            stack, policy = CONFIGURATIONS[rng.integers(len(CONFIGURATIONS))]
            cap = int(rng.choice([1, 3, 100]))
            controller = Controller(stack, safe_exit=policy, max_iterations=cap)
            twin = Controller(stack, safe_exit=policy, max_iterations=cap)
            robot, dt = controller.robot, controller.dt
            q = rng.uniform(robot.q_min * 0.5, robot.q_max * 0.5)
            qd = rng.uniform(-robot.qd_max, robot.qd_max)
            controller.reset(q, qd)
            twin.reset(q, qd)
            tool = robot.tool_position(q)
            obstacles = [_random_obstacle(rng, tool) for _ in range(rng.integers(0, 13))]
            reference = _random_reference(rng, tool)
            t = 0.0
            for _ in range(min(400, ticks - len(ours))):
                q, reference, obstacles, t = random_events(rng, robot, q, reference, obstacles,
                                                           t, dt)
                started = time.perf_counter()
                output = controller.step(q, reference, obstacles, t)
                middle = time.perf_counter()
                twin.step(q, reference, [], t)
                ended = time.perf_counter()
                ours.append((middle - started) * 1e6)
                twin_times.append((ended - middle) * 1e6)
                obstacle_counts.append(len(obstacles))
                q = q + output.command * dt
    finally:
        gc.enable()
    return {'ours': ours, 'twin': twin_times, 'obstacles': obstacle_counts}


def report(result: Dict[str, List[float]], command: str) -> str:
    """Format ``result`` as the markdown of ``bench/results/fuzz_ticks.md``."""
    ours, twin = np.array(result['ours']), np.array(result['twin'])

    def row(name: str, values: np.ndarray) -> str:
        return (f'| {name} | {np.median(values):.0f} | {np.percentile(values, 99):.0f} | '
                f'{np.percentile(values, 99.9):.0f} | {values.max():.0f} | '
                f'{100.0 * np.mean(values > 5000.0):.2f} |')

    lines = [
        "# Controller ticks on the fuzz test's random scenes",
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        f'{len(ours)} ticks; obstacles per tick: mean {np.mean(result["obstacles"]):.1f}, '
        f'max {max(result["obstacles"])}. Twin: the same controller configuration at the same '
        'state and reference with no obstacles, stepped right after.',
        '',
        '| step | median (us) | p99 (us) | p99.9 (us) | max (us) | ticks > 5 ms (%) |',
        '|---|---|---|---|---|---|',
        row('Controller.step, random obstacles', ours),
        row('twin, no obstacles (baseline)', twin),
        '',
        f'Ratio: median {np.median(ours) / np.median(twin):.2f}, p99 '
        f'{np.percentile(ours, 99) / np.percentile(twin, 99):.2f}.',
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = report_parser(__doc__, 'fuzz_ticks.md')
    parser.add_argument('--ticks', type=positive(), default=6000)
    args = parser.parse_args()
    command = command_line(__file__)
    text = report(run(args.ticks), command)
    publish(text, args.output)


if __name__ == '__main__':
    main()
