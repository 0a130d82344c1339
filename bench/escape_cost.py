"""CPU of a pinch-escape search tick: this tree's ``PinchEscape`` against a baseline tree's.

Runs campaign scenes with perfect perception (``contact_oracle.run_oracle``, in process, this
tree) and records the arguments of every search call the controller's escape makes
(``decide``, ``unpinched``, ``certify``), grouped by tick. Then it replays each search tick's
calls on two escapes built alike, this tree's ``hqp_controller.pinch_escape`` and the
baseline's (the module loaded from ``--baseline``'s file, every other module this tree's),
alternating which goes first, and times each tick's calls (``time.process_time``). The answers
must be the same: each call's result (candidate directions, target, clearance and mean; a
certificate's bound) compared exactly (``==`` on the floats).

Usage::

    .venv/bin/python bench/escape_cost.py --baseline /tmp/base --scenes 61:86,61:138
"""

import argparse
import copy
import importlib.util
import os
import sys
import time
from typing import Any, Dict, List, Tuple

from contact_oracle import run_oracle
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
METHODS = ('decide', 'unpinched', 'certify')
KINDS = ('sustained', 'decision', 'recheck')


Calls = List[Tuple[str, tuple]]


def record(seed: int, index: int, settle: float) -> Tuple[List[Calls], Any, Any]:
    """Run one scene; return its search ticks (the (method, arguments) of each tick's calls).

    Also the escape's configuration and robot, to build the escapes the ticks are replayed on.
    """
    ticks: List[List[Tuple[str, tuple]]] = []
    current: List[Tuple[str, tuple]] = []
    state: Dict[str, Any] = {}

    def wrap(escape: Any, name: str) -> None:
        method = getattr(escape, name)

        def recorded(*args: Any) -> Any:
            if not state.get('inner'):
                current.append((name, copy.deepcopy(args)))
            outer = state.get('inner', False)
            state['inner'] = True
            try:
                return method(*args)
            finally:
                state['inner'] = outer

        setattr(escape, name, recorded)

    def observe(now: float, controller: Any, output: Any, contact: bool) -> bool:
        if not state.get('wrapped'):
            for name in METHODS:
                wrap(controller.escape, name)
            state['wrapped'] = True
            state['config'] = controller.escape.config
            state['robot'] = controller.escape.robot
        if current:
            ticks.append(list(current))
            current.clear()
        return False

    run_oracle(seed, index, settle=settle, observe=observe)
    return ticks, state['config'], state['robot']


def _load(path: str, name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _result(value: Any) -> Any:
    """Return a call's result as comparable plain values."""
    if value is None or isinstance(value, float):
        return value
    return (value.directions, value.target.tobytes(), value.clearance, value.mean)


def kind(calls: List[Tuple[str, tuple]]) -> str:
    """Return a tick's kind: a search without a pinch, a pinch decision, or a recheck."""
    names = {name for name, _ in calls}
    return 'sustained' if 'unpinched' in names else 'decision' if 'decide' in names else \
        'recheck'


def _replay(escape: Any, calls: List[Tuple[str, tuple]]) -> Tuple[float, list]:
    started = time.process_time()
    results = [getattr(escape, name)(*args) for name, args in calls]
    return time.process_time() - started, [_result(r) for r in results]


def main() -> None:
    """Record the scenes' search ticks, replay them on both trees, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline', required=True, help='root of the tree to compare with')
    parser.add_argument('--scenes', required=True, help='seed:index,... e.g. 61:86,67:234')
    parser.add_argument('--settle', type=float, default=6.0)
    parser.add_argument('--repeat', type=int, default=1, help='replays of every tick')
    options = parser.parse_args()
    load = os.getloadavg()[0]
    baseline = _load(os.path.join(options.baseline, 'hqp_controller', 'pinch_escape.py'),
                     'baseline_pinch_escape')
    from hqp_controller import pinch_escape
    times: Dict[str, Dict[str, List[float]]] = {k: {'baseline': [], 'this tree': []}
                                                for k in KINDS}
    rows = []
    same = total = 0
    for item in options.scenes.split(','):
        seed, index = (int(part) for part in item.split(':'))
        ticks, config, robot = record(seed, index, options.settle)
        escapes = {'baseline': baseline.PinchEscape(baseline.PinchEscapeConfig(
            **{f: getattr(config, f) for f in config.__dataclass_fields__}), robot),
            'this tree': pinch_escape.PinchEscape(config, robot)}
        if ticks:
            # Kernels compiled at their first call are not measured: the first tick replayed
            # once untimed on escapes of their own (the timed ones keep no state from it).
            _replay(baseline.PinchEscape(escapes['baseline'].config, robot), ticks[0])
            _replay(pinch_escape.PinchEscape(config, robot), ticks[0])
        scene = {k: {name: [] for name in escapes} for k in KINDS}
        for position, calls in enumerate(ticks):
            for _ in range(options.repeat):
                order = list(escapes) if position % 2 == 0 else list(reversed(escapes))
                answers = {}
                for name in order:
                    spent, answers[name] = _replay(escapes[name], calls)
                    scene[kind(calls)][name].append(spent)
                    times[kind(calls)][name].append(spent)
                total += 1
                same += answers['baseline'] == answers['this tree']
        rows.extend((item, k, scene[k]) for k in KINDS)
    print(f'Command: `{" ".join([".venv/bin/python"] + sys.argv)}`; load average {load:.2f} '
          f'before, {os.getloadavg()[0]:.2f} after.')
    print()
    print('| scene | tick | replays | baseline median ms | p99 | this tree median ms | p99 | '
          'ratio of medians | ratio p99 |')
    print('|---|---|---|---|---|---|---|---|---|')
    for item, k, scene in rows + [('all', k, times[k]) for k in KINDS]:
        if not scene['baseline']:
            continue
        a, b = np.asarray(scene['baseline']) * 1e3, np.asarray(scene['this tree']) * 1e3
        print(f'| {item} | {k} | {len(a)} | {np.median(a):.2f} | {np.percentile(a, 99):.2f} | '
              f'{np.median(b):.2f} | {np.percentile(b, 99):.2f} | '
              f'{np.median(b) / np.median(a):.3f} | '
              f'{np.percentile(b, 99) / np.percentile(a, 99):.3f} |')
    print()
    print(f'Same results (every call, exact) on {same} of {total} replayed search ticks.')


if __name__ == '__main__':
    main()
