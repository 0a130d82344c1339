"""Trace chosen hard avoidance rows tick by tick: when each turns on and when it cannot be met.

``contact_conflicts.py`` analyses two ticks (the onset of the last infeasible stretch before
the first contact, and the contact). When the hard level is infeasible long before the contact
(seed 67's scenes 234 and 348: from 0.25-0.65 s, contacts at 1.57-3.2 s) its onset is about
other rows than the ones that touch. This follows the rows of the given sources
(``scenario/<i>``) and capsules from the tick each first has a finite bound: its lower bound
(Eqs. 3.11-3.12 with the braking bound, m/s), the command's value on it, its top speed
sum_i |(n^T J)_i| qd_max_i, and ``alone``: the least violation of that row alone with the
levels above it held exactly (``contact_conflicts.least_violation``; > 0: no command within
the joint bounds, Eqs. 3.5-3.7, and the self level meets it this tick). One line per row when
it turns on, every ``--every`` s and at every tick with a contact, until ``--until`` s. Perfect
perception, in process (``contact_oracle.run_oracle``).

Usage::

    .venv/bin/python bench/contact_rows.py --seed 67 --index 348 \
        --sources scenario/2,scenario/3 --until 1.7 [--stack PATH]
"""

import argparse
import sys
from typing import Any

from contact_conflicts import Conflicts, HARD, least_violation
from contact_oracle import HARD_SLACK, run_oracle
from hqp_controller.controller import Controller
import numpy as np


class RowTrace(Conflicts):
    """The observer of ``run_oracle``: prints the watched rows (module docstring).

    Args:
        sources: row sources to follow, e.g. ``('scenario/2',)``.
        capsules: capsule names to follow (``tool0`` and the robot's segment names).
        every: s between the lines of a row that is on.
        until: s after which the run ends.
    """

    def __init__(self, sources: tuple[str, ...], capsules: tuple[str, ...], every: float,
                 until: float) -> None:
        super().__init__()
        self.sources, self.capsules = sources, capsules
        self.every, self.until = every, until
        self.lines: list[str] = []
        self._on: set[tuple[str, str]] = set()

    def __call__(self, now: float, controller: Controller, output: Any,
                 contact: bool) -> bool:
        """Print this tick's watched rows that turn on, are due or touch; True ends the run."""
        if self._first_tick(controller):
            return False
        levels = self.captured['levels']
        names = [level.name for level in levels]
        if HARD in names:
            index = names.index(HARD)
            hard, above = levels[index], levels[:index]
            sources = next(o.sources for o in self.captured['outputs'] if o.name == HARD)
            capsules = ('tool0',) + controller.robot.segment_names
            due = abs(now / self.every - round(now / self.every)) < 1e-6
            for i in np.flatnonzero(np.isfinite(hard.lower)):
                source = sources[i] if i < len(sources) else ''
                capsule = capsules[i % len(capsules)]
                if source not in self.sources or capsule not in self.capsules:
                    continue
                first = (source, capsule) not in self._on
                self._on.add((source, capsule))
                if first or due or contact:
                    self._line(now, output, controller, hard, above, i, source, capsule,
                               first, contact)
        return now > self.until

    def _line(self, now: float, output: Any, controller: Controller, hard: Any, above: list,
              i: int, source: str, capsule: str, first: bool, contact: bool) -> None:
        """Print and keep one row's line."""
        alone = least_violation(above, hard.A[[i]], hard.lower[[i]])
        top = float(np.abs(hard.A[i]) @ controller.robot.qd_max)
        line = (f'{now:5.2f} {"on " if first else "   "}{source:12s} {capsule:10s} lower '
                f'{hard.lower[i]:+.3f} got {hard.A[i] @ output.command:+.3f} top {top:.3f} m/s '
                f'alone {alone:.4f} | level {output.diagnostics.get(HARD_SLACK, 0.0):.3f}'
                f'{" contact" if contact else ""}')
        self.lines.append(line)
        print(line, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run one scene with the trace; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--index', type=int, required=True)
    parser.add_argument('--sources', required=True, help='e.g. scenario/2,scenario/3')
    parser.add_argument('--capsules', default='upper_arm,forearm')
    parser.add_argument('--every', type=float, default=0.1)
    parser.add_argument('--until', type=float, default=4.0)
    parser.add_argument('--stack', default='', help='preset name or YAML path')
    options = parser.parse_args(argv)
    trace = RowTrace(tuple(options.sources.split(',')), tuple(options.capsules.split(',')),
                     options.every, options.until)
    result = run_oracle(options.seed, options.index, options.stack, settle=6.0, observe=trace)
    print(result.line())
    return 0


if __name__ == '__main__':
    sys.exit(main())
