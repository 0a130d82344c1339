"""CPU of a ``long_hold`` search against the ``hold`` family's search, on one frozen state.

``PinchEscape.prolonged`` (the 27 directions held ``long_hold`` s, the best ``tries``
certified) runs only when an evaluation found no certified escape; ``PinchEscape.unpinched``
(the same for ``hold``) is the search it follows. Both are timed (``time.thread_time``) on the
frozen scene's state (the arm at rest, the obstacles at t = 0, the default stack), alternately,
``--repeat`` times each; prints median and p99 in ms and their ratio.

Usage::

    .venv/bin/python bench/long_hold_cost.py [--scene test/data/prolonged_sweep_71_0276.yaml]
        [--repeat 20]
"""

import argparse
from dataclasses import replace
import sys
import time

from contact_oracle import controller_for
from hqp_controller.pinch_escape import PinchEscape
from hqp_dmp.scenario import Scenario
import numpy as np
import yaml


def main(argv: list[str] | None = None) -> int:
    """Time both searches and print their medians, p99s and ratios; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scene', default='test/data/prolonged_sweep_71_0276.yaml')
    parser.add_argument('--repeat', type=int, default=20)
    options = parser.parse_args(argv)
    with open(options.scene, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    scenario = Scenario.from_dict(data)
    controller = controller_for(scenario)
    escape = PinchEscape(controller.escape.config, controller.robot)
    obstacles = [replace(o, name=f'scenario/{i}')
                 for i, o in enumerate(scenario.obstacles_at(0.0))]
    q0, rest = np.asarray(data['initial_q'], dtype=float), np.zeros(controller.robot.dof)
    searches = {'hold (unpinched)': escape.unpinched, 'long_hold (prolonged)': escape.prolonged}
    spent: dict = {name: [] for name in searches}
    for _ in range(options.repeat):
        for name, search in searches.items():
            started = time.thread_time()
            search(q0, rest, obstacles)
            spent[name].append(1e3 * (time.thread_time() - started))
    base = float(np.median(spent['hold (unpinched)']))
    print('| search | runs | median ms | p99 ms | median / hold median |')
    print('|---|---|---|---|---|')
    for name, values in spent.items():
        print(f'| {name} | {len(values)} | {np.median(values):.1f} | '
              f'{np.percentile(values, 99):.1f} | {np.median(values) / base:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
