"""Random stacks of tasks for the HQP tests and the solver benchmark (fixed seeds by callers).

Every generator takes a ``numpy.random.Generator`` and a problem size and returns a list of
:class:`hqp_controller.hqp.Level`, highest priority first.
"""

from typing import Callable, Dict, List

from hqp_controller.hqp import Level
import numpy as np

INF = np.inf


def _box(rng: np.random.Generator, n: int, scale: float = 1.0, name: str = 'box') -> Level:
    lower = -rng.uniform(0.2, 1.0, n) * scale
    upper = rng.uniform(0.2, 1.0, n) * scale
    return Level.inequality(np.eye(n), lower, upper, name=name)


def _avoidance(rng: np.random.Generator, n: int, rows: int, box: Level,
               infeasible_share: float = 0.2) -> Level:
    """One-sided rows ``J x <= d``; some chosen below the box's reach (jointly infeasible)."""
    J = rng.normal(size=(rows, n))
    # Smallest J x over the box: rows with d below it cannot be met inside the box.
    reach = np.where(J > 0, J * box.lower, J * box.upper).sum(axis=1)
    d = rng.uniform(-0.6, 0.3, rows) * np.linalg.norm(J, axis=1)
    impossible = rng.random(rows) < infeasible_share
    d[impossible] = reach[impossible] - rng.uniform(0.05, 0.5, impossible.sum())
    return Level.inequality(J, np.full(rows, -INF), d, name='avoidance')


def thesis(rng: np.random.Generator, n: int) -> List[Level]:
    """Box, one-sided avoidance rows, 3-row tracking equality, posture (the thesis's stack)."""
    box = _box(rng, n)
    return [
        box,
        _avoidance(rng, n, 6, box),
        Level.equality(rng.normal(size=(3, n)), rng.normal(size=3) * 2.0, name='tracking'),
        Level.equality(np.eye(n), rng.normal(size=n), name='posture'),
    ]


def stacked_boxes(rng: np.random.Generator, n: int) -> List[Level]:
    """Position, velocity and acceleration boxes in one level, tracking, optional posture."""
    dt = 0.01
    centre = rng.normal(size=n) * 0.3
    rows = [np.eye(n), np.eye(n), np.eye(n) / (10.0 * dt)]
    lower = [centre - rng.uniform(0.1, 1.0, n), -rng.uniform(0.2, 1.0, n),
             -rng.uniform(1.0, 8.0, n)]
    upper = [centre + rng.uniform(0.1, 1.0, n), rng.uniform(0.2, 1.0, n),
             rng.uniform(1.0, 8.0, n)]
    levels = [
        Level.inequality(np.vstack(rows), np.concatenate(lower), np.concatenate(upper),
                         name='boxes'),
        Level.equality(rng.normal(size=(3, n)), rng.normal(size=3) * 2.0, name='tracking'),
    ]
    if rng.random() < 0.7:
        levels.append(Level.equality(np.eye(n), rng.normal(size=n), name='posture'))
    return levels


def rank_deficient(rng: np.random.Generator, n: int) -> List[Level]:
    """Rank-deficient and duplicated (inconsistent) equality rows under a box."""
    r = int(rng.integers(1, 4))
    low_rank = rng.normal(size=(5, r)) @ rng.normal(size=(r, n))
    dup = rng.normal(size=(1, n))
    duplicated = np.vstack([dup, dup, rng.normal(size=(2, n))])
    levels = [
        _box(rng, n, scale=2.0),
        Level.equality(low_rank, rng.normal(size=5), name='low_rank'),
        Level.equality(duplicated, rng.normal(size=4), name='duplicated'),
    ]
    if rng.random() < 0.5:
        levels.append(Level.equality(np.eye(n), rng.normal(size=n), name='posture'))
    return levels


def conflicting(rng: np.random.Generator, n: int) -> List[Level]:
    """Equality levels that ask for more than a higher inequality level allows."""
    G = rng.normal(size=(n // 2 + 2, n))
    limits = rng.uniform(0.1, 0.5, G.shape[0])
    target = rng.normal(size=n) * 3.0
    return [
        Level.inequality(G, -limits, limits, name='corridor'),
        Level.equality(np.eye(n)[: max(1, n // 3)], target[: max(1, n // 3)], name='reach'),
        Level.equality(rng.normal(size=(2, n)), rng.normal(size=2) * 3.0, name='secondary'),
        Level.equality(np.eye(n), np.zeros(n), name='posture'),
    ]


def two_sided(rng: np.random.Generator, n: int) -> List[Level]:
    """Levels of general two-sided rows, some degenerate (equal bounds) or open on one side."""
    levels = []
    for k in range(int(rng.integers(2, 5))):
        m = int(rng.integers(1, n + 3))
        A = rng.normal(size=(m, n))
        centre = rng.normal(size=m)
        width = rng.uniform(0.0, 1.0, m)
        width[rng.random(m) < 0.15] = 0.0
        lower = centre - width
        upper = centre + width
        lower[rng.random(m) < 0.15] = -INF
        upper[rng.random(m) < 0.15] = INF
        levels.append(Level(A, lower, upper, name=f'general{k}'))
    if rng.random() < 0.5:
        levels.append(Level.equality(np.eye(n), rng.normal(size=n), name='posture'))
    return levels


def degenerate_inequalities(rng: np.random.Generator, n: int) -> List[Level]:
    """Low-rank and duplicated two-sided rows, some equalities: the pivoted HCOD's ground."""
    levels = []
    for k in range(int(rng.integers(1, 4))):
        m = int(rng.integers(1, 8))
        if rng.random() < 0.5:
            A = rng.normal(size=(m, 2)) @ rng.normal(size=(2, n))
        else:
            A = rng.normal(size=(m, n))
        A = np.vstack([A, A[:1]])
        lower = rng.normal(size=m + 1) - 0.5
        upper = lower + rng.uniform(0.0, 1.0, m + 1)
        lower[rng.random(m + 1) < 0.2] = -INF
        upper[rng.random(m + 1) < 0.2] = INF
        equal = (rng.random(m + 1) < 0.2) & np.isfinite(lower)
        upper[equal] = lower[equal]
        levels.append(Level(A, lower, upper, name=f'degenerate{k}'))
    return levels


FAMILIES: Dict[str, Callable[[np.random.Generator, int], List[Level]]] = {
    'thesis': thesis,
    'stacked_boxes': stacked_boxes,
    'rank_deficient': rank_deficient,
    'conflicting': conflicting,
    'two_sided': two_sided,
    'degenerate_inequalities': degenerate_inequalities,
}


class SlowlyVaryingStack:
    """A stack whose data drift smoothly with time, as in a 100 Hz control loop.

    Rows and bounds are ``base + amplitude * sin(omega t + phase)`` element-wise with random
    phases, so consecutive steps (dt = 0.01 s) differ by about ``amplitude * omega * dt``.

    Args:
        rng: random generator (fixed seed by the caller).
        n: number of variables.
        box_rows: number of box rows (a multiple of n: that many stacked boxes).
        avoidance_rows: one-sided general inequality rows.
        equality_rows: rows of the tracking equality level.
        posture: whether to add the posture level (identity equality).
    """

    def __init__(self, rng: np.random.Generator, n: int, box_rows: int, avoidance_rows: int,
                 equality_rows: int, posture: bool = True) -> None:
        """Draw the base data and the drift of every entry."""
        self.n = n
        boxes = box_rows // n
        self.box_A = np.vstack([np.eye(n) * s for s in (1.0, 1.0, 5.0)[:boxes]])
        self.box_half = rng.uniform(0.3, 1.0, box_rows)
        self.box_centre = rng.normal(size=box_rows) * 0.2
        self.J = rng.normal(size=(avoidance_rows, n))
        self.dJ = rng.normal(size=(avoidance_rows, n)) * 0.1
        self.d = rng.uniform(-0.4, 0.4, avoidance_rows) * np.linalg.norm(self.J, axis=1)
        self.T = rng.normal(size=(equality_rows, n))
        self.dT = rng.normal(size=(equality_rows, n)) * 0.1
        self.b = rng.normal(size=equality_rows) * 1.5
        self.posture = posture
        self.q = rng.normal(size=n) * 0.5
        self.phase = rng.uniform(0, 2 * np.pi, 4)
        self.omega = rng.uniform(0.5, 2.0, 4)

    def at(self, step: int, dt: float = 0.01) -> List[Level]:
        """Return the stack at control step ``step``."""
        s = np.sin(self.omega * step * dt + self.phase)
        levels = [
            Level.inequality(self.box_A, self.box_centre - self.box_half,
                             self.box_centre + self.box_half, name='box'),
            Level.inequality(self.J + s[0] * self.dJ, np.full(self.d.size, -INF),
                             self.d + 0.2 * s[1], name='avoidance'),
            Level.equality(self.T + s[2] * self.dT, self.b * (1.0 + 0.3 * s[3]),
                           name='tracking'),
        ]
        if self.posture:
            levels.append(Level.equality(np.eye(self.n), self.q, name='posture'))
        return levels


BENCH_SHAPES = {
    'a': {'n': 6, 'box_rows': 6, 'avoidance_rows': 6, 'equality_rows': 3},
    'b': {'n': 6, 'box_rows': 18, 'avoidance_rows': 14, 'equality_rows': 3},
    'c': {'n': 30, 'box_rows': 30, 'avoidance_rows': 20, 'equality_rows': 12},
}
