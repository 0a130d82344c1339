"""Sim seconds per CPU second of one ``run(direct=True)``: for A/B runs of two source trees.

Run from the root of the tree to measure (its modules come first on ``sys.path``), alternating
the trees in the same session so that both see the same load:

    .venv/bin/python bench/direct_ab.py [--duration 3] [--record] [SCENARIO]

(run this file from the other tree's root to measure that tree with the same script). Prints the
wall real-time factor, the sim seconds per CPU second of this process and the number of
commands; ``--record`` records the run to MCAP in a temporary directory. A short run first
compiles or loads the kernels and is not measured. ``--split`` also prints where a cycle goes,
in CPU time of the loop's thread (``time.thread_time``, so that other processes' load does not
count): per cycle, each node's callbacks (the loop's ``node_time_s``, measured with that clock)
and, inside them, ``Controller.step``, the simulation's calls (``UR10Sim.set_command``,
``step``, ``state``, ``clearance``, ``contacts``) and ``Generator.step`` (the DMP), and
inside ``Controller.step`` the kinematics, each task type's rows, the solver and the blocked
monitor, each timed by a wrapper; the rest of the process's CPU time (``process_time``) is the
loop's (snapshot, dispatch) and any other thread's.
"""

import argparse
import os
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Tuple

sys.path.insert(0, os.getcwd())
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from dmp_generator.generator import Generator  # noqa: E402
from hqp_controller.blocked import BlockedMonitor  # noqa: E402
from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.hqp import HQPSolver  # noqa: E402
from hqp_controller.robot import RobotModel  # noqa: E402
from hqp_controller.tasks import TASK_TYPES  # noqa: E402
from hqp_dmp.direct import DirectLoop  # noqa: E402
from hqp_dmp.run import run  # noqa: E402
from hqp_dmp.scenario import resolve, Scenario  # noqa: E402
from ur10_sim_bridge.sim import UR10Sim  # noqa: E402

#: (class, method, label) of the calls ``--split`` times inside the nodes' callbacks.
TIMED: Tuple[Tuple[type, str, str], ...] = (
    (Controller, 'step', 'Controller.step'),
    (UR10Sim, 'set_command', 'simulation'), (UR10Sim, 'step', 'simulation'),
    (UR10Sim, 'state', 'simulation'), (UR10Sim, 'clearance', 'simulation'),
    (UR10Sim, 'contacts', 'simulation'),
    (Generator, 'step', 'Generator.step'),
    # Inside Controller.step: the kinematics, each task type's rows, the solver, the monitor.
    (RobotModel, 'forward', '  RobotModel.forward'),
    *((task, 'rows', f'  rows of {name}') for name, task in sorted(TASK_TYPES.items())),
    (HQPSolver, 'solve', '  HQPSolver.solve'),
    (BlockedMonitor, 'update', '  BlockedMonitor.update'),
)


def _timed(seconds: Dict[str, float]) -> List[Tuple[type, str, Callable]]:
    """Wrap the methods of ``TIMED`` to add their CPU time to ``seconds``; return the originals.

    A method called from inside another timed one (none of these do) would count twice.
    """
    originals = []
    clock = time.thread_time
    for cls, name, label in TIMED:
        method = getattr(cls, name)
        originals.append((cls, name, method))
        seconds.setdefault(label, 0.0)

        def wrapper(*args: Any, _method: Callable = method, _label: str = label,
                    **kwargs: Any) -> Any:
            started = clock()
            try:
                return _method(*args, **kwargs)
            finally:
                seconds[_label] += clock() - started
        setattr(cls, name, wrapper)
    return originals


def _split(summary: Dict[str, Any], seconds: Dict[str, float]) -> None:
    """Print the CPU time per cycle of the nodes and of the timed calls, us."""
    cycles = summary['command_count']
    cpu = summary['cpu_time_s']
    nodes = summary.get('node_time_s', {})
    print(f'{cycles} cycles, {summary["wall_time_s"] / cycles * 1e6:.0f} us wall and '
          f'{cpu / cycles * 1e6:.0f} us CPU per cycle')
    for name, value in nodes.items():
        print(f'  node {name}: {value / cycles * 1e6:.0f} us per cycle')
    print(f'  rest (loop, other threads): {(cpu - sum(nodes.values())) / cycles * 1e6:.0f} us')
    for label, value in seconds.items():
        if value:
            # Labels of the calls inside Controller.step start with two spaces.
            indent = '    ' if label.startswith('  ') else '  '
            print(f'{indent}of which {label.strip()}: {value / cycles * 1e6:.0f} us per cycle')


def main() -> None:
    """Run the scenario once untimed, once timed; print the factors."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('scenario', nargs='?', default='avoid_vortex')
    parser.add_argument('--duration', type=float, default=3.0, help='sim seconds')
    parser.add_argument('--record', action='store_true', help='record the run to MCAP')
    parser.add_argument('--split', action='store_true',
                        help='also print the time per cycle by node and by timed call')
    args = parser.parse_args()
    scenario = Scenario.load(resolve(args.scenario))
    run(scenario, record=False, duration=0.3, direct=True)
    seconds: Dict[str, float] = {}
    originals = _timed(seconds) if args.split else []
    if args.split:
        DirectLoop.clock = staticmethod(time.thread_time)
    with tempfile.TemporaryDirectory() as out:
        summary = run(scenario, out_dir=os.path.join(out, 'run') if args.record else None,
                      record=args.record, duration=args.duration, direct=True)
    print(f'real-time factor {summary["real_time_factor"]:.3f}, sim s per CPU s '
          f'{summary["sim_time_s"] / summary["cpu_time_s"]:.3f}, '
          f'{summary["command_count"]} commands')
    for cls, name, method in originals:
        setattr(cls, name, method)
    if args.split:
        _split(summary, seconds)


if __name__ == '__main__':
    main()
