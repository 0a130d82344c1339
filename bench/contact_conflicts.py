"""Why a link touched: which rows of the hard avoidance level could not be met together.

Runs a sweep scene as ``contact_oracle.py`` does (perfect perception, in process) and looks at
the hard level (``collision_avoidance``: obstacle and environment rows) at the tick its
infeasibility last began before the first obstacle contact, and at the contact. For each of
those ticks, with the levels above it (``safety_bounds``: Eqs. 3.5-3.7, ``self_avoidance``)
held as hard constraints, a linear programme gives the least uniform violation s of the hard
rows (min s: A_i qd >= l_i - s, s >= 0): s > 0 means no command within the bounds meets them all,
whatever the solver does. Then, for every row with a finite bound: whether it alone can be met
within the levels above (``alone``: s of that row alone), and whether dropping it makes the rest
feasible (``drop``). A row infeasible alone is a failure of its own braking bound (or of a level
above taking its joints); a level that is feasible without one row and infeasible with it is a
conflict of that row with the others (a pinch, two rows wanting one joint each way).

The analysis starts at the second tick (it wraps the controller's solver on the first
observation), and the run stops at the first contact (its line's numbers are up to there). Rows
are named by their source (``scenario/<i>``, ``environment/<shape>``) and, for obstacle rows, by
the capsule (tool0, then the link segments; the rows of ``collision_avoidance`` go obstacle by
obstacle, capsule by capsule).

Usage::

    .venv/bin/python bench/contact_conflicts.py --seed 61 --indices 70,86,138,171
"""

import argparse
import sys
from typing import Any

from contact_oracle import HARD_SLACK, INFEASIBLE, run_oracle
from contact_scenes import parse_indices
from hqp_controller.controller import Controller
import numpy as np
from scipy.optimize import linprog

#: Name of the hard avoidance level in the shipped stacks.
HARD = 'collision_avoidance'


def _inequalities(level: Any) -> tuple[np.ndarray, np.ndarray]:
    """Return G (k, n), h (k,) with G qd <= h for the finite bounds of ``level``."""
    lower, upper = np.isfinite(level.lower), np.isfinite(level.upper)
    G = np.vstack([-level.A[lower], level.A[upper]])
    h = np.concatenate([-level.lower[lower], level.upper[upper]])
    return G, h


def least_violation(above: list, A: np.ndarray, lower: np.ndarray) -> float:
    """Least s >= 0 with A qd >= lower - s for some qd meeting every level of ``above``.

    Args:
        above: the solver levels above, each met exactly (1e-7 of tolerance).
        A: (m, n) rows.
        lower: (m,) their lower bounds (finite).

    Returns:
        s, in the rows' units (m/s); NaN when the levels above cannot be met at all.
    """
    n = A.shape[1]
    parts = [_inequalities(level) for level in above]
    G = np.vstack([g for g, _ in parts] + [np.zeros((0, n))])
    h = np.concatenate([v + 1e-7 for _, v in parts] + [np.zeros(0)])
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    A_ub = np.vstack([np.hstack([G, np.zeros((len(G), 1))]),
                      np.hstack([-A, -np.ones((len(A), 1))])])
    result = linprog(cost, A_ub=A_ub, b_ub=np.concatenate([h, -lower]),
                     bounds=[(None, None)] * n + [(0.0, None)])
    return float(result.x[-1]) if result.success else float('nan')


class Conflicts:
    """The observer of ``run_oracle``: analyses the hard level's onsets and the first contact."""

    def __init__(self) -> None:
        """Start with nothing captured and the hard level taken as feasible."""
        self.captured: dict = {}
        self.onset: list[str] = []
        self.report: list[str] = []
        self.feasible = True

    def _first_tick(self, controller: Controller) -> bool:
        """Wrap the controller's solve and build on the first tick (nothing captured yet)."""
        if 'levels' in self.captured:
            return False
        self._wrap(controller)
        self.captured['levels'] = None
        return True

    def _wrap(self, controller: Controller) -> None:
        solve, build = controller.solver.solve, controller.stack.build

        def solving(levels: Any) -> Any:
            self.captured['levels'] = levels
            return solve(levels)

        def building(state: Any, *args: Any, **kwargs: Any) -> Any:
            outputs = build(state, *args, **kwargs)
            self.captured['outputs'] = outputs
            return outputs
        controller.solver.solve = solving
        controller.stack.build = building

    def __call__(self, now: float, controller: Controller, output: Any,
                 contact: bool) -> bool:
        """Analyse this tick if it starts an infeasible stretch or touches; True ends the run."""
        if self._first_tick(controller):
            return False
        infeasible = output.diagnostics.get(HARD_SLACK, 0.0) > INFEASIBLE
        if infeasible and self.feasible:
            self.onset = [f'hard level infeasible from t = {now:.2f} s'] + self.analyse(
                controller, output)
        self.feasible = not infeasible
        if contact:
            self.report = self.onset + [f'first contact at t = {now:.2f} s'] + self.analyse(
                controller, output)
            return True
        return False

    def analyse(self, controller: Controller, output: Any) -> list[str]:
        """Lines: the least violation, and each bound row's ``alone`` and ``drop`` values."""
        levels = self.captured['levels']
        names = [level.name for level in levels]
        if HARD not in names:
            return ['  (no hard level this tick)']
        index = names.index(HARD)
        hard, above = levels[index], levels[:index]
        sources = next(o.sources for o in self.captured['outputs'] if o.name == HARD)
        capsules = ('tool0',) + controller.robot.segment_names
        rows = np.flatnonzero(np.isfinite(hard.lower))
        least = least_violation(above, hard.A[rows], hard.lower[rows])
        lines = [f'  least violation within {names[:index]}: {least:.4f} m/s; command '
                 f'|qd|/qd_max max {np.max(np.abs(output.command) / controller.robot.qd_max):.2f}']
        for i in rows:
            others = [j for j in rows if j != i]
            alone = least_violation(above, hard.A[[i]], hard.lower[[i]])
            drop = least_violation(above, hard.A[others], hard.lower[others]) if others else 0.0
            source = sources[i] if i < len(sources) else ''
            capsule = '' if source.startswith('environment/') else capsules[i % len(capsules)]
            top = float(np.abs(hard.A[i]) @ controller.robot.qd_max)
            lines.append(f'  row {i:3d} {source:22s} {capsule:10s} lower {hard.lower[i]:+.3f} '
                         f'got {hard.A[i] @ output.command:+.3f} top {top:.3f} m/s | alone '
                         f'{alone:.4f} drop {drop:.4f}')
        return lines


def main(argv: list[str] | None = None) -> int:
    """Run the scenes and print each one's analysis; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--indices', required=True, help='e.g. 70,86')
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--settle', type=float, default=6.0)
    options = parser.parse_args(argv)
    for index in parse_indices(options.indices):
        observer = Conflicts()
        result = run_oracle(options.seed, index, duration=options.duration,
                            settle=options.settle, observe=observer)
        print(result.line())
        print('\n'.join(observer.report or ['  no contact']), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
