"""Escapes of a sustained hard-level infeasibility: outcome and per-tick CPU, oracle scenes.

Runs campaign scenes with perfect perception (``contact_oracle.run_oracle``, in process) and,
through its ``observe`` hook, times the pinch escape's own call (``PinchEscape.level``) and
reads every tick's CPU (the controller's ``tick_cpu_us``, ``time.thread_time``). A tick is
*sustained* when it evaluated an escape without a pinch (``PinchEscape.unpinched``), a
*decision* when it evaluated a pinch, a *recheck* when it re-certified an escape under way,
else *plain*. ``--every S...`` overrides the stack's ``pinch_escape.sustained_every`` (0: off,
the tree before it) from the first tick on, so both are measured in one run; ``--sustained``
its ``sustained``.

Usage::

    .venv/bin/python bench/sustained_escape.py --seed 61 --indices 86,138 --every 0 0.2
"""

import argparse
from dataclasses import replace
import time
from typing import Any, Dict, List

from contact_oracle import run_oracle
from contact_scenes import parse_indices
import numpy as np

DT = 0.01
KINDS = ('plain', 'decision', 'recheck', 'sustained')


def run(seed: int, index: int, every: float, sustained: float,
        settle: float) -> Dict[str, Any]:
    """Run one scene with ``pinch_escape.sustained_every`` = ``every`` s; return its numbers."""
    ticks: Dict[str, List[float]] = {kind: [] for kind in KINDS}
    shares: Dict[str, List[float]] = {kind: [] for kind in KINDS}
    state: Dict[str, Any] = {}

    def observe(now: float, controller: Any, output: Any, contact: bool) -> bool:
        escape = controller.escape
        if not state:
            escape.config = replace(escape.config, sustained=sustained, sustained_every=every)
            level = escape.level
            spent = [0.0]

            def timed(*args: Any, **kwargs: Any) -> Any:
                started = time.thread_time()
                try:
                    return level(*args, **kwargs)
                finally:
                    spent[0] = time.thread_time() - started

            escape.level = timed
            state.update(spent=spent, counts=(escape.evaluations, escape.sustained_evaluations,
                                              escape._checked))
            return False
        counts = (escape.evaluations, escape.sustained_evaluations, escape._checked)
        before, state['counts'] = state['counts'], counts
        if counts[1] != before[1]:
            kind = 'sustained'
        elif counts[0] != before[0]:
            kind = 'decision'
        elif counts[2] != before[2]:
            kind = 'recheck'
        else:
            kind = 'plain'
        ticks[kind].append(output.diagnostics['tick_cpu_us'] * 1e-6)
        shares[kind].append(state['spent'][0])
        state['sustained_escapes'] = escape.sustained_escapes
        return False

    result = run_oracle(seed, index, settle=settle, observe=observe)
    return {'result': result, 'ticks': ticks, 'escape': shares,
            'sustained_escapes': state.get('sustained_escapes', 0)}


def main() -> None:
    """Run the scenes for every ``--sustained`` value and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--indices', required=True, help='e.g. 86,138')
    parser.add_argument('--every', type=float, nargs='+', default=[0.0, 0.2],
                        help='pinch_escape.sustained_every values, s (0: off)')
    parser.add_argument('--sustained', type=float, default=0.0,
                        help='pinch_escape.sustained, s')
    parser.add_argument('--settle', type=float, default=6.0)
    options = parser.parse_args()
    runs = [(index, value, run(options.seed, index, value, options.sustained, options.settle))
            for index in parse_indices(options.indices) for value in options.every]
    print('| scene | every s | least clearance cm | contact steps | first contact s | '
          'escapes (without a pinch) |')
    print('|---|---|---|---|---|---|')
    for index, value, numbers in runs:
        r = numbers['result']
        first = '' if r.first_contact is None else f'{r.first_contact:.2f}'
        print(f'| {index} | {value:g} | {r.min_clearance * 100:.2f} | {r.contact_steps} | '
              f'{first} | {r.escapes} ({numbers["sustained_escapes"]}) |')
    print()
    print('| scene | every s | ticks | count | tick CPU median ms | p99 ms | max ms | '
          'median / plain median | escape CPU median ms | p99 ms | over the period |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for index, value, numbers in runs:
        base = float(np.median(numbers['ticks']['plain']))
        for kind in KINDS:
            values = np.asarray(numbers['ticks'][kind])
            if not len(values):
                continue
            shares = np.asarray(numbers['escape'][kind])
            print(f'| {index} | {value:g} | {kind} | {len(values)} | '
                  f'{np.median(values) * 1e3:.2f} | {np.percentile(values, 99) * 1e3:.2f} | '
                  f'{values.max() * 1e3:.2f} | {np.median(values) / base:.1f} | '
                  f'{np.median(shares) * 1e3:.2f} | {np.percentile(shares, 99) * 1e3:.2f} | '
                  f'{int(np.sum(values > DT))} |')


if __name__ == '__main__':
    main()
