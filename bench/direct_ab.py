"""Sim seconds per CPU second of one ``run(direct=True)``: for A/B runs of two source trees.

Run from the root of the tree to measure (its modules come first on ``sys.path``), alternating
the trees in the same session so that both see the same load:

    .venv/bin/python bench/direct_ab.py [--duration 3] [--record] [SCENARIO]

(run this file from the other tree's root to measure that tree with the same script). Prints the
wall real-time factor, the sim seconds per CPU second of this process and the number of
commands; ``--record`` records the run to MCAP in a temporary directory. A short run first
compiles or loads the kernels and is not measured.
"""

import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.getcwd())
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from hqp_dmp.run import run  # noqa: E402
from hqp_dmp.scenario import resolve, Scenario  # noqa: E402


def main() -> None:
    """Run the scenario once untimed, once timed; print the factors."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('scenario', nargs='?', default='avoid_vortex')
    parser.add_argument('--duration', type=float, default=3.0, help='sim seconds')
    parser.add_argument('--record', action='store_true', help='record the run to MCAP')
    args = parser.parse_args()
    scenario = Scenario.load(resolve(args.scenario))
    run(scenario, record=False, duration=0.3, direct=True)
    with tempfile.TemporaryDirectory() as out:
        summary = run(scenario, out_dir=os.path.join(out, 'run') if args.record else None,
                      record=args.record, duration=args.duration, direct=True)
    print(f'real-time factor {summary["real_time_factor"]:.3f}, sim s per CPU s '
          f'{summary["sim_time_s"] / summary["cpu_time_s"]:.3f}, '
          f'{summary["command_count"]} commands')


if __name__ == '__main__':
    main()
