"""Hierarchical quadratic programming with equalities and inequalities (thesis ch. 2).

A stack of :class:`Level` objects is solved in the lexicographic sense of Eq. 2.16 extended to
inequalities (Sec. 2.3): minimise ``||w_1||``, then ``||w_2||`` among the minimisers, and so on,
where ``w_k = A_k x - clip(A_k x, lower_k, upper_k)`` is the violation of level k. Among the
optima the least-norm ``x`` is returned. Infeasible levels never raise: they return their
least-squares violation and the levels below respect it.

Method (Algorithm 1, Escande et al. 2014): an active search over the rows of the whole stack.
Each iteration solves the equality-only HQP of the rows currently held at a bound
(:mod:`hqp_controller.hcod`, Eq. 2.25-2.32), then

* inner loop: if that optimum violates an inactive row, take the step of Eq. 2.38 with the
  step length of Eq. 2.39 up to the first row that blocks and activate it at the bound it hits
  (rows already violated at the current point block at once, as in Escande's slack form);
* outer loop: otherwise compute the Lagrange multipliers of every active inequality row in every
  problem of the cascade (Eq. 2.35-2.37); the first problem in which a row's multiplier is
  non-zero decides (a strictly violated row's own multiplier is its slack, Eq. 2.23), and a
  row whose deciding multiplier has the wrong sign is released.

The search stops when neither loop changes the active set. The first active set is the
equalities; later calls start from the active set of the previous call (warm start), stored per
(level name, row count) so that a level whose rows appear or disappear restarts cold.

Anti-cycling: a row is only considered violated beyond ``feasibility_tol`` and a multiplier only
wrong beyond ``dual_tol``, so rounding cannot re-activate a row just released; ties go to the
highest-priority level, then the row the optimum violates most, then the lowest row index
(Bland's rule); if an active set ever repeats within a call, the outer loop switches to
releasing the lowest-indexed candidate instead of the most wrong one. ``max_iterations`` is a
last resort reported by ``converged=False``.
"""

from dataclasses import dataclass, field
from typing import Dict, List, Sequence, Tuple

from hqp_controller.hcod import solve_ehqp, stack_multipliers
import numpy as np

_INACTIVE = 0
_UPPER = 1
_LOWER = -1
_EQUALITY = 2


class Level:
    """One priority level: ``lower <= A x <= upper`` row-wise.

    ``lower[i] == upper[i]`` marks an equality row; ``-inf`` / ``+inf`` bounds are allowed and a
    row with both bounds infinite constrains nothing.

    Attributes:
        A: (m, n) row matrix.
        lower: (m,) lower bounds.
        upper: (m,) upper bounds.
        name: identifier used in error messages and as the warm-start key.
    """

    def __init__(self, A: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 name: str = 'level') -> None:
        """Validate and store a level.

        Args:
            A: (m, n) row matrix, finite.
            lower: (m,) lower bounds, no NaN, never ``+inf``.
            upper: (m,) upper bounds, no NaN, never ``-inf``, ``upper >= lower``.
            name: level name.

        Raises:
            ValueError: naming the level and the row on a shape mismatch, NaN/Inf in ``A``,
                NaN bounds, an infinite equality target or ``lower > upper``.
        """
        self.name = str(name)
        A = np.array(A, dtype=float)
        if A.ndim != 2:
            raise ValueError(f"level '{self.name}': A must be 2-D (m, n), got shape {A.shape}")
        m = A.shape[0]
        lower = np.array(lower, dtype=float).reshape(-1)
        upper = np.array(upper, dtype=float).reshape(-1)
        for what, vec in (('lower', lower), ('upper', upper)):
            if vec.shape != (m,):
                raise ValueError(f"level '{self.name}': {what} must have shape ({m},) to match "
                                 f'A {A.shape}, got {vec.shape}')
        bad = ~np.isfinite(A)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise ValueError(f"level '{self.name}' row {row}: A[{row}, {col}] = "
                             f'{A[row, col]} is not finite')
        checks = (
            (np.isnan(lower), 'lower bound is NaN'),
            (np.isnan(upper), 'upper bound is NaN'),
            (lower > upper, 'lower bound exceeds upper bound'),
            (lower == np.inf, 'lower bound is +inf'),
            (upper == -np.inf, 'upper bound is -inf'),
        )
        for mask, message in checks:
            if mask.any():
                row = int(np.flatnonzero(mask)[0])
                raise ValueError(f"level '{self.name}' row {row}: {message} "
                                 f'(lower={lower[row]}, upper={upper[row]})')
        self.A = np.ascontiguousarray(A)
        self.lower = lower
        self.upper = upper

    @classmethod
    def equality(cls, A: np.ndarray, b: np.ndarray, name: str = 'level') -> 'Level':
        """Build ``A x = b`` (A (m, n), b (m,))."""
        b = np.array(b, dtype=float)
        return cls(A, b, b.copy(), name=name)

    @classmethod
    def inequality(cls, A: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                   name: str = 'level') -> 'Level':
        """Build ``lower <= A x <= upper`` (A (m, n), lower/upper (m,), +-inf allowed)."""
        return cls(A, lower, upper, name=name)

    @property
    def m(self) -> int:
        """Number of rows."""
        return self.A.shape[0]

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.A.shape[1]

    def __repr__(self) -> str:
        """Short description: name and shape."""
        return f"Level('{self.name}', m={self.m}, n={self.n})"


@dataclass
class HQPResult:
    """Outcome of :meth:`HQPSolver.solve`.

    Attributes:
        x: (n,) solution.
        slack: per level, (m_k,) ``w_k = A_k x - clip(A_k x, lower_k, upper_k)``.
        active: per level, (m_k,) bool, rows held as equality at the solution.
        iterations: active-search iterations (eHQP solves) used.
        converged: False when ``max_iterations`` was hit before optimality.
        names: the level names, in priority order.
    """

    x: np.ndarray
    slack: List[np.ndarray]
    active: List[np.ndarray]
    iterations: int
    converged: bool
    names: List[str] = field(default_factory=list)

    @property
    def slack_norms(self) -> List[float]:
        """Per-level Euclidean norm of the slack ``||w_k||``."""
        return [float(np.linalg.norm(w)) for w in self.slack]


class HQPSolver:
    """Active-search HQP solver that keeps its active set between calls (warm start).

    Args:
        n: number of variables.
        max_iterations: cap on active-search iterations per call.
        rank_tol: relative rank tolerance of the decomposition (see :mod:`hcod`).
        feasibility_tol: a row counts as violated beyond this distance to its bound.
        dual_tol: a multiplier counts as non-zero beyond this magnitude.
    """

    def __init__(self, n: int, max_iterations: int = 100, rank_tol: float = 1e-9,
                 feasibility_tol: float = 1e-9, dual_tol: float = 1e-9) -> None:
        """Create a solver for ``n`` variables."""
        if int(n) < 1:
            raise ValueError(f'n must be >= 1, got {n}')
        if int(max_iterations) < 1:
            raise ValueError(f'max_iterations must be >= 1, got {max_iterations}')
        self.n = int(n)
        self.max_iterations = int(max_iterations)
        self.rank_tol = float(rank_tol)
        self.feasibility_tol = float(feasibility_tol)
        self.dual_tol = float(dual_tol)
        self._memory: Dict[Tuple[str, int, int], np.ndarray] = {}

    def reset(self) -> None:
        """Forget the stored active set: the next call starts cold (equalities only)."""
        self._memory = {}

    def _check(self, levels: Sequence[Level]) -> None:
        for index, level in enumerate(levels):
            if not isinstance(level, Level):
                raise ValueError(f'level {index} is a {type(level).__name__}, not a Level')
            if level.n != self.n:
                raise ValueError(f"level '{level.name}' (index {index}): A has {level.n} "
                                 f'columns, the solver has n={self.n}')

    def _keys(self, levels: Sequence[Level]) -> List[Tuple[str, int, int]]:
        seen: Dict[Tuple[str, int], int] = {}
        keys = []
        for level in levels:
            base = (level.name, level.m)
            seen[base] = seen.get(base, -1) + 1
            keys.append((level.name, level.m, seen[base]))
        return keys

    def solve(self, levels: Sequence[Level]) -> HQPResult:
        """Solve the stack ``levels`` (highest priority first).

        Args:
            levels: the priority levels, each with ``n`` columns.

        Returns:
            The lexicographic optimum, slacks, active rows and convergence report.

        Raises:
            ValueError: a level is not a :class:`Level` or has the wrong number of columns.
        """
        levels = list(levels)
        self._check(levels)
        keys = self._keys(levels)
        sizes = [lv.m for lv in levels]
        offsets = np.concatenate(([0], np.cumsum(sizes))).astype(int)
        total = int(offsets[-1])
        A = (np.concatenate([lv.A for lv in levels]) if total else np.zeros((0, self.n)))
        lo = np.concatenate([lv.lower for lv in levels]) if total else np.zeros(0)
        up = np.concatenate([lv.upper for lv in levels]) if total else np.zeros(0)
        level_of = np.repeat(np.arange(len(levels)), sizes)
        status = self._initial_status(keys, offsets, lo, up)
        x, status, iterations, converged = self._search(A, lo, up, level_of, status,
                                                        len(levels))
        for k, key in enumerate(keys):
            self._memory[key] = status[offsets[k]:offsets[k + 1]].copy()
        Ax = A @ x
        w = Ax - np.clip(Ax, lo, up)
        active = status != _INACTIVE
        return HQPResult(
            x=x,
            slack=[w[offsets[k]:offsets[k + 1]] for k in range(len(levels))],
            active=[active[offsets[k]:offsets[k + 1]] for k in range(len(levels))],
            iterations=iterations,
            converged=converged,
            names=[lv.name for lv in levels],
        )

    def _initial_status(self, keys: List[Tuple[str, int, int]], offsets: np.ndarray,
                        lo: np.ndarray, up: np.ndarray) -> np.ndarray:
        status = np.zeros(lo.size, dtype=np.int8)
        for k, key in enumerate(keys):
            stored = self._memory.get(key)
            if stored is not None:
                status[offsets[k]:offsets[k + 1]] = stored
        # A remembered bound may have become infinite, or an equality may have opened up.
        status[(status == _UPPER) & ~np.isfinite(up)] = _INACTIVE
        status[(status == _LOWER) & ~np.isfinite(lo)] = _INACTIVE
        status[status == _EQUALITY] = _INACTIVE
        status[lo == up] = _EQUALITY
        return status

    def _search(self, A: np.ndarray, lo: np.ndarray, up: np.ndarray, level_of: np.ndarray,
                status: np.ndarray, p: int):
        """Run the active search of Algorithm 1 from ``status``.

        Returns:
            (x (n,), final status (M,), iterations, converged).
        """
        # x^(0) = 0 (Sec. 2.3): rows the start violates block at once, the others only when
        # the step reaches them, which activates far fewer rows than starting at the first
        # eHQP optimum would.
        x = np.zeros(self.n)
        Ax = np.zeros(A.shape[0])
        seen = set()
        bland = False
        ftol = self.feasibility_tol
        for iteration in range(1, self.max_iterations + 1):
            target = np.where(status == _LOWER, lo, up)
            groups = [np.flatnonzero((status != _INACTIVE) & (level_of == k)) for k in range(p)]
            sol = solve_ehqp(A, target, groups, self.rank_tol)
            x_star = sol.x
            Ax_star = A @ x_star
            inactive = status == _INACTIVE
            over = inactive & (Ax_star > up + ftol)
            under = inactive & (Ax_star < lo - ftol)
            blocking = np.flatnonzero(over | under)
            if blocking.size:
                bound = np.where(over[blocking], up[blocking], lo[blocking])
                start = Ax[blocking]
                travel = Ax_star[blocking] - start
                # Eq. 2.39; a row already beyond its bound at the current point blocks at once.
                inside = np.where(over[blocking], start <= bound, start >= bound)
                tau = np.zeros(blocking.size)
                np.divide(bound - start, travel, out=tau, where=inside)
                np.clip(tau, 0.0, 1.0, out=tau)
                excess = np.where(over[blocking], Ax_star[blocking] - up[blocking],
                                  lo[blocking] - Ax_star[blocking])
                order = np.lexsort((blocking, -excess, level_of[blocking], tau))
                pick = order[0]
                row = blocking[pick]
                step = tau[pick]
                x = x + step * (x_star - x)
                Ax = Ax + step * (Ax_star - Ax)
                status[row] = _UPPER if over[row] else _LOWER
                continue
            x, Ax = x_star, Ax_star
            row = self._release_candidate(A, sol, Ax_star - target, status, level_of, p, bland)
            if row < 0:
                return x, status, iteration, True
            status[row] = _INACTIVE
            signature = status.tobytes()
            if signature in seen:
                bland = True
            seen.add(signature)
        return x, status, self.max_iterations, False

    def _release_candidate(self, A: np.ndarray, sol, residual: np.ndarray, status: np.ndarray,
                           level_of: np.ndarray, p: int, bland: bool) -> int:
        """Pick the active inequality row whose deciding multiplier has the wrong sign.

        Returns:
            Its index into the stacked rows, or -1 when every multiplier is right.
        """
        ineq = (status == _UPPER) | (status == _LOWER)
        if not ineq.any():
            return -1
        first_level = int(level_of[ineq].min())
        lams = stack_multipliers(A, sol, residual, first_level)
        rows, lam = [], []
        for k in range(first_level, p):
            if lams[k] is not None:
                rows.append(sol.factors[k].rows)
                lam.append(lams[k])
        rows = np.concatenate(rows)
        lam = np.concatenate(lam)
        keep = status[rows] != _EQUALITY
        rows, lam = rows[keep], lam[keep]
        sign = status[rows].astype(float)[:, None]
        nonzero = np.abs(lam) > self.dual_tol
        decides = nonzero.any(axis=1)
        first = np.argmax(nonzero, axis=1)
        deciding = sign[:, 0] * lam[np.arange(rows.size), first]
        wrong = decides & (deciding < 0.0)
        if not wrong.any():
            return -1
        cand = np.flatnonzero(wrong)
        if bland:
            return int(rows[cand].min())
        order = np.lexsort((deciding[cand], first[cand]))
        return int(rows[cand[order[0]]])
