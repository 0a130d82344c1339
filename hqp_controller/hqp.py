"""Hierarchical quadratic programming with equalities and inequalities (thesis ch. 2).

A stack of :class:`Level` objects is solved in the lexicographic sense of Eq. 2.16 extended to
inequalities (Sec. 2.3): minimise ``||w_1||``, then ``||w_2||`` among the minimisers, and so on,
where ``w_k = A_k x - clip(A_k x, lower_k, upper_k)`` is the violation of level k. Among the
optima the least-norm ``x`` is returned. Infeasible levels never raise: they return their
least-squares violation and the levels below respect it.

Method (Algorithm 1, Escande et al. 2014): an active search over the rows of the whole stack.
Each iteration solves the equality-only HQP of the rows currently held at a bound
(Eq. 2.25-2.32: one stacked QR, :mod:`hqp_controller.stacked_qr`, when no level is
rank-deficient, else the pivoted HCOD of :mod:`hqp_controller.hcod`), then

* inner loop: if that optimum violates an inactive row, take the step of Eq. 2.38 with the
  step length of Eq. 2.39 up to the first row that blocks and activate it at the bound it hits
  (rows already violated at the current point block at once, as in Escande's slack form, and
  those of one level are activated together);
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
from itertools import accumulate
from typing import Dict, List, Sequence, Tuple

from hqp_controller.hcod import solve_pivoted
from hqp_controller.stacked_qr import solve_stacked
import numpy as np

_INACTIVE = 0
_UPPER = 1
_LOWER = -1
_EQUALITY = 2


class Level:
    """One priority level: ``lower <= A x <= upper`` row-wise.

    ``lower[i] == upper[i]`` marks an equality row; ``-inf`` / ``+inf`` bounds are allowed and a
    row with both bounds infinite constrains nothing. The arrays are copied and validated once;
    treat a Level as immutable (build a new one per control tick).

    Attributes:
        A: (m, n) row matrix.
        lower: (m,) lower bounds.
        upper: (m,) upper bounds.
        name: identifier used in error messages and as the warm-start key.
        rows_and_bounds: (m, n + 2) ``[A, lower, upper]``.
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
        A = np.asarray(A, dtype=float)
        if A.ndim != 2:
            raise ValueError(f"level '{self.name}': A must be 2-D (m, n), got shape {A.shape}")
        m, n = A.shape
        lower = np.asarray(lower, dtype=float).reshape(-1)
        upper = np.asarray(upper, dtype=float).reshape(-1)
        for what, vec in (('lower', lower), ('upper', upper)):
            if vec.shape != (m,):
                raise ValueError(f"level '{self.name}': {what} must have shape ({m},) to match "
                                 f'A {A.shape}, got {vec.shape}')
        # One copy holds rows and bounds side by side, so that a solve stacks all levels with
        # a single concatenation; A, lower and upper are views of it.
        block = np.empty((m, n + 2))
        block[:, :n] = A
        block[:, n] = lower
        block[:, n + 1] = upper
        self.rows_and_bounds = block
        self.A = block[:, :n]
        self.lower = block[:, n]
        self.upper = block[:, n + 1]
        # Cheap checks first (NaN compares False); the detailed ones only to name the culprit.
        finite = np.isfinite(self.A)
        ordered = self.lower <= self.upper
        ordered &= self.lower < np.inf
        ordered &= self.upper > -np.inf
        if np.count_nonzero(finite) < finite.size or np.count_nonzero(ordered) < m:
            self._raise_invalid(finite)

    def _raise_invalid(self, finite: np.ndarray) -> None:
        """Raise the ValueError naming the first bad row of this level."""
        if not finite.all():
            row, col = np.argwhere(~finite)[0]
            raise ValueError(f"level '{self.name}' row {row}: A[{row}, {col}] = "
                             f'{self.A[row, col]} is not finite')
        lower, upper = self.lower, self.upper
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
        converged: False when ``max_iterations`` was hit before optimality; ``x`` is then the
            last active-search iterate (the safe exit is the caller's policy).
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
        max_iterations: cap on active-search iterations (eHQP solves) per call.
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
        self.reset()

    def reset(self) -> None:
        """Forget the stored active set: the next call starts cold (equalities only)."""
        self._memory: Dict[Tuple, np.ndarray] = {}
        self._last_keys: Tuple = ()
        self._last_status = np.zeros(0, dtype=np.int8)

    def _keys(self, levels: Sequence[Level]) -> Tuple[Tuple[Tuple, ...], List[int]]:
        """Validate the levels; return their warm-start keys and row counts."""
        keys = []
        sizes = []
        for index, level in enumerate(levels):
            if not isinstance(level, Level):
                raise ValueError(f'level {index} is a {type(level).__name__}, not a Level')
            m, columns = level.A.shape
            if columns != self.n:
                raise ValueError(f"level '{level.name}' (index {index}): A has {columns} "
                                 f'columns, the solver has n={self.n}')
            keys.append((level.name, m))
            sizes.append(m)
        if len(set(keys)) < len(keys):
            # Same name and size twice: tell them apart by their order of appearance.
            seen: Dict[Tuple, int] = {}
            for i, key in enumerate(keys):
                seen[key] = seen.get(key, -1) + 1
                keys[i] = key + (seen[key],)
        return tuple(keys), sizes

    def _remembered(self, keys: Tuple, sizes: List[int]) -> np.ndarray:
        """Return the stored active set for this stack; levels whose key changed start cold."""
        if keys == self._last_keys:
            return self._last_status.copy()
        if self._last_keys:
            start = 0
            for key, m in zip(self._last_keys, self._last_sizes):
                self._memory[key] = self._last_status[start:start + m]
                start += m
        zeros = np.zeros
        parts = [self._memory.get(key, None) for key in keys]
        parts = [zeros(m, dtype=np.int8) if part is None else part
                 for part, m in zip(parts, sizes)]
        return np.concatenate(parts) if parts else zeros(0, dtype=np.int8)

    def solve(self, levels: Sequence[Level]) -> HQPResult:
        """Solve the stack ``levels`` (highest priority first).

        Args:
            levels: the priority levels, each with ``n`` columns.

        Returns:
            The lexicographic optimum, slacks, active rows and convergence report.

        Raises:
            ValueError: a level is not a :class:`Level` or has the wrong number of columns.
        """
        levels = tuple(levels)
        keys, sizes = self._keys(levels)
        stack = _Stack(levels, sizes, self.n, self.rank_tol)
        status = self._remembered(keys, sizes)
        # Equalities are taken from the current bounds, not from memory.
        status[status == _EQUALITY] = _INACTIVE
        status[stack.lo == stack.up] = _EQUALITY
        x, Ax, iterations, converged = self._search(stack, status)
        self._last_keys = keys
        self._last_sizes = sizes
        self._last_status = status
        w = Ax - np.minimum(np.maximum(Ax, stack.lo), stack.up)
        active = status != _INACTIVE
        slack = []
        held_rows = []
        start = 0
        for m in sizes:
            slack.append(w[start:start + m])
            held_rows.append(active[start:start + m])
            start += m
        return HQPResult(x=x, slack=slack, active=held_rows, iterations=iterations,
                         converged=converged, names=[lv.name for lv in levels])

    def _search(self, stack: '_Stack', status: np.ndarray):
        """Run the active search of Algorithm 1 from ``status`` (updated in place).

        Returns:
            (x (n,), A x (M,), iterations, converged).
        """
        n = self.n
        A, lo, up = stack.A, stack.lo, stack.up
        # x^(0) = 0 (Sec. 2.3): rows the start violates block at once, the others only when
        # the step reaches them, which activates far fewer rows than starting at the first
        # eHQP optimum would.
        x = np.zeros(n)
        Ax = np.zeros(A.shape[0])
        target = np.where(status == _LOWER, lo, up)
        inactive = status == _INACTIVE
        # A remembered bound may have become infinite: that row starts inactive.
        stale = np.isinf(target)
        stale &= ~inactive
        if np.count_nonzero(stale):
            status[stale] = _INACTIVE
            inactive |= stale
        # Bounds of the inactive rows, with the tolerance; active rows never block.
        ub = np.where(inactive, up + self.feasibility_tol, np.inf)
        lb = np.where(inactive, lo - self.feasibility_tol, -np.inf)
        seen = set()
        bland = False
        for iteration in range(1, self.max_iterations + 1):
            rows = status.nonzero()[0]
            solution = stack.ehqp(target, rows) if rows.size else None
            x_star = np.zeros(n) if solution is None else solution.x
            Ax_star = A @ x_star
            violated = Ax_star > ub
            violated |= Ax_star < lb
            if np.count_nonzero(violated):
                row, step, upper = self._blocking(violated.nonzero()[0], Ax, Ax_star, stack)
                x = x + step * (x_star - x)
                Ax = Ax + step * (Ax_star - Ax)
                status[row] = np.where(upper, _UPPER, _LOWER)
                target[row] = np.where(upper, up[row], lo[row])
                ub[row] = np.inf
                lb[row] = -np.inf
                continue
            x, Ax = x_star, Ax_star
            if solution is None:
                return x, Ax, iteration, True
            row = self._release_candidate(stack, solution, Ax_star[rows] - solution.b, status,
                                          rows, bland)
            if row < 0:
                return x, Ax, iteration, True
            status[row] = _INACTIVE
            ub[row] = up[row] + self.feasibility_tol
            lb[row] = lo[row] - self.feasibility_tol
            signature = status.tobytes()
            if signature in seen:
                bland = True
            seen.add(signature)
        return x, Ax, self.max_iterations, False

    @staticmethod
    def _blocking(candidates: np.ndarray, Ax: np.ndarray, Ax_star: np.ndarray,
                  stack: '_Stack'):
        """Step length (Eq. 2.39) and the first row(s) to block the step (Eq. 2.38).

        Returns:
            (row index or indices, step length in [0, 1], whether each blocks at its upper
            bound).
        """
        target = Ax_star[candidates]
        up = stack.up[candidates]
        upper = target > up
        bound = np.where(upper, up, stack.lo[candidates])
        start = Ax[candidates]
        # A row already beyond its bound at the current point blocks at once.
        inside = np.where(upper, start <= bound, start >= bound)
        tau = np.zeros(candidates.size)
        np.divide(bound - start, target - start, out=tau, where=inside)
        np.minimum(tau, 1.0, out=tau)
        np.maximum(tau, 0.0, out=tau)
        if candidates.size == 1:
            return int(candidates[0]), float(tau[0]), bool(upper[0])
        excess = np.abs(target - bound)
        level = stack.level_of(candidates)
        pick = np.lexsort((candidates, -excess, level, tau))[0]
        if tau[pick] == 0.0:
            # Rows of that level violated at the current point and at the optimum all block
            # at once: activating them together saves one iteration each.
            same = (tau == 0.0) & (level == level[pick])
            return candidates[same], 0.0, upper[same]
        return int(candidates[pick]), float(tau[pick]), bool(upper[pick])

    def _release_candidate(self, stack: '_Stack', solution, residual: np.ndarray,
                           status: np.ndarray, rows: np.ndarray, bland: bool) -> int:
        """Pick the active inequality row whose deciding multiplier has the wrong sign.

        Returns:
            Its index into the stacked rows, or -1 when every multiplier is right.
        """
        held = status[rows]
        ineq = held * held == 1
        if not np.count_nonzero(ineq):
            return -1
        lam = solution.multipliers(stack.A, residual, stack.level_of(rows))
        # The first problem with a non-zero multiplier decides (columns before a row's own
        # level are exactly zero); equality rows are masked out at the end.
        first = (np.abs(lam) > self.dual_tol).argmax(axis=1)
        deciding = lam[np.arange(first.size), first]
        deciding *= held
        wrong = deciding < -self.dual_tol
        wrong &= ineq
        wrong = wrong.nonzero()[0]
        if wrong.size == 0:
            return -1
        candidates = rows[wrong]
        if bland:
            return int(candidates.min())
        pick = np.lexsort((deciding[wrong], first[wrong]))[0]
        return int(candidates[pick])


class _Stack:
    """The rows of all levels stacked for one solve, and the eHQP of an active set.

    The rank threshold is ``rank_tol * max(1, largest |entry| of the stacked rows)``.
    """

    __slots__ = ('A', 'lo', 'up', 'ends', 'tol')

    def __init__(self, levels: Sequence[Level], sizes: List[int], n: int,
                 rank_tol: float) -> None:
        if sum(sizes):
            stacked = np.concatenate([lv.rows_and_bounds for lv in levels])
            self.A = stacked[:, :n]
            self.lo = stacked[:, n]
            self.up = stacked[:, n + 1]
            magnitude = np.maximum.reduce(np.abs(stacked[:, :n]), axis=None)
            self.tol = rank_tol * max(1.0, float(magnitude))
        else:
            self.A = np.zeros((0, n))
            self.lo = self.up = np.zeros(0)
            self.tol = rank_tol
        self.ends = np.array(list(accumulate(sizes)), dtype=int)

    def level_of(self, rows: np.ndarray) -> np.ndarray:
        """Return the level of each of the stacked ``rows``."""
        return self.ends.searchsorted(rows, side='right')

    def ehqp(self, target: np.ndarray, rows: np.ndarray):
        """Solve the eHQP of the active ``rows`` (stacked QR, else the pivoted HCOD)."""
        counts = []
        start = 0
        for end in rows.searchsorted(self.ends).tolist():
            counts.append(end - start)
            start = end
        solution = solve_stacked(self.A, target, rows, counts, self.tol)
        if solution is None:
            solution = solve_pivoted(self.A, target, rows, counts, self.tol)
        return solution
