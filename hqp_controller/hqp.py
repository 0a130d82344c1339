"""Hierarchical quadratic programming with equalities and inequalities (thesis ch. 2).

A stack of :class:`Level` objects is solved in the lexicographic sense of Eq. 2.16 extended to
inequalities (Sec. 2.3): minimise ``||w_1||``, then ``||w_2||`` among the minimisers, and so on,
where ``w_k = A_k x - clip(A_k x, lower_k, upper_k)`` is the violation of level k. Among the
optima the least-norm ``x`` is returned. Infeasible levels never raise: they return their
least-squares violation and the levels below respect it.

Method (Algorithm 1, Escande et al. 2014): an active search over the rows of the whole stack.
Each iteration solves the equality-only HQP of the rows currently held at a bound
(Eq. 2.25-2.32, the HCOD of :mod:`hqp_controller.hcod`), then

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
releasing the lowest-indexed candidate instead of the most wrong one. The iteration cap is a
last resort reported by ``converged=False``.

The whole search of one call is a single numba-compiled function (``cache=True``, so a fresh
process loads it from ``__pycache__`` or numba's per-user cache instead of compiling it):
each warm iteration is otherwise some 60 numpy / LAPACK calls on matrices of a few dozen
entries, whose call overhead, not their arithmetic, is the cost. Python keeps the input
validation, the warm-start memory and the result.
"""

from dataclasses import dataclass, field
from itertools import accumulate
from typing import Dict, List, Optional, Sequence, Tuple

from hqp_controller.hcod import decompose, multipliers, primal
from hqp_controller.jit import compiled, entry_point, FLOAT, INDICES, INT, MATRIX, STATUS, VECTOR
import numpy as np

#: Iteration cap of a solver without rows to activate; see :class:`HQPSolver`.
DEFAULT_CAP = 100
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
        self.name = name if type(name) is str else str(name)
        if not (type(A) is _ARRAY and A.dtype is _FLOAT64 and A.ndim == 2):
            A = np.asarray(A, dtype=float)
            if A.ndim != 2:
                raise ValueError(f"level '{self.name}': A must be 2-D (m, n), got shape "
                                 f'{A.shape}')
        m, n = A.shape
        if not (type(lower) is _ARRAY and lower.dtype is _FLOAT64 and lower.ndim == 1):
            lower = np.asarray(lower, dtype=float).reshape(-1)
        if not (type(upper) is _ARRAY and upper.dtype is _FLOAT64 and upper.ndim == 1):
            upper = np.asarray(upper, dtype=float).reshape(-1)
        if lower.shape[0] != m or upper.shape[0] != m:
            what, vec = ('lower', lower) if lower.shape != (m,) else ('upper', upper)
            raise ValueError(f"level '{self.name}': {what} must have shape ({m},) to match "
                             f'A {A.shape}, got {vec.shape}')
        # One copy holds rows and bounds side by side, so that a solve stacks all levels with
        # a single concatenation; A, lower and upper are views of it. One compiled pass copies
        # and finds whether any row is bad (NaN compares False); the numpy checks of
        # _raise_invalid only run then, to name the culprit.
        block = np.empty((m, n + 2))
        self.rows_and_bounds = block
        self.A = block[:, :n]
        self.lower = block[:, n]
        self.upper = block[:, n + 1]
        # The entry point skips numba's dispatch: the arguments are C-contiguous float64.
        contiguous = np.ascontiguousarray
        if _PACK(A if A.flags.c_contiguous else contiguous(A),
                 lower if lower.flags.c_contiguous else contiguous(lower),
                 upper if upper.flags.c_contiguous else contiguous(upper), block) >= 0:
            self._raise_invalid(np.isfinite(self.A))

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
        # No copy here: the constructor copies both bounds into its own block.
        b = np.asarray(b, dtype=float)
        return cls(A, b, b, name=name)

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


@compiled(MATRIX, VECTOR, VECTOR, MATRIX)
def _pack(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, block: np.ndarray) -> int:
    """Copy ``[A, lower, upper]`` into ``block`` (m, n + 2); the first row Level rejects, or -1.

    A row is bad when A has a NaN or an infinite entry, or unless ``lower <= upper``,
    ``lower < +inf`` and ``upper > -inf`` (false for NaN bounds).
    """
    n = A.shape[1]
    bad = -1
    for i in range(A.shape[0]):
        for j in range(n):
            value = A[i, j]
            block[i, j] = value
            if bad < 0 and not np.isfinite(value):
                bad = i
        low = lower[i]
        up = upper[i]
        block[i, n] = low
        block[i, n + 1] = up
        if bad < 0 and not (low <= up and low < np.inf and up > -np.inf):
            bad = i
    return bad


@compiled(VECTOR, VECTOR)
def unconstrained(lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether rows with bounds ``lower`` (m,) and ``upper`` (m,) constrain nothing.

    True without rows or when every bound is infinite (-inf below, +inf above).
    """
    for i in range(lower.size):
        if lower[i] != -np.inf or upper[i] != np.inf:
            return False
    return True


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
        max_iterations: cap on active-search iterations (eHQP solves) per call; by default
            ``DEFAULT_CAP`` plus two per inequality row with a finite bound, since a cold
            search may activate each such row and release it again (measured on random
            stacks: cold searches take up to 0.75 iterations per stacked row at n = 60, where
            a fixed cap of 100 stopped 4 of 10).
        rank_tol: relative rank tolerance of the decomposition (see :mod:`hcod`).
        feasibility_tol: a row counts as violated beyond this distance to its bound.
        dual_tol: a multiplier counts as non-zero beyond this magnitude.
    """

    def __init__(self, n: int, max_iterations: Optional[int] = None, rank_tol: float = 1e-9,
                 feasibility_tol: float = 1e-9, dual_tol: float = 1e-9) -> None:
        """Create a solver for ``n`` variables."""
        if int(n) < 1:
            raise ValueError(f'n must be >= 1, got {n}')
        if max_iterations is not None and int(max_iterations) < 1:
            raise ValueError(f'max_iterations must be >= 1 or None, got {max_iterations}')
        self.n = int(n)
        self.max_iterations = None if max_iterations is None else int(max_iterations)
        self.rank_tol = float(rank_tol)
        self.feasibility_tol = float(feasibility_tol)
        self.dual_tol = float(dual_tol)
        self.reset()

    def reset(self) -> None:
        """Forget the stored active set: the next call starts cold (equalities only)."""
        self._memory: Dict[Tuple, np.ndarray] = {}
        self._last_keys: Tuple = ()
        self._last_sizes: Tuple[int, ...] = ()
        self._last_status = np.zeros(0, dtype=np.int8)
        self._last_ends = np.zeros(0, dtype=np.int64)
        self._last_starts: List[int] = []
        self._last_slices: Tuple[slice, ...] = ()
        self._last_names: List[str] = []
        self._last_signature: Optional[Tuple] = None

    def _keys(self, levels: Sequence[Level]) -> Tuple[Tuple[Tuple, ...], Tuple[int, ...]]:
        """Validate the levels; return their warm-start keys and row counts.

        A level's key is (position, name, rows): two levels at different places of the stack
        never share warm-start memory, whatever their names.
        """
        width = self.n + 2
        try:
            keys = tuple([(index, level.name, level.rows_and_bounds.shape[0])
                          for index, level in enumerate(levels)
                          if isinstance(level, Level) and level.rows_and_bounds.shape[1] == width])
        except AttributeError:
            keys = ()
        if len(keys) != len(levels):
            for index, level in enumerate(levels):
                if not isinstance(level, Level):
                    raise ValueError(f'level {index} is a {type(level).__name__}, not a Level')
                if level.A.shape[1] != self.n:
                    raise ValueError(f"level '{level.name}' (index {index}): A has "
                                     f'{level.A.shape[1]} columns, the solver has n={self.n}')
        if keys == self._last_keys:
            return self._last_keys, self._last_sizes
        return keys, tuple([key[2] for key in keys])

    def _remembered(self, keys: Tuple, sizes: Tuple[int, ...]) -> np.ndarray:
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
        # A controller's stack keeps its names and sizes from tick to tick: then the keys, the
        # level boundaries and the remembered active set of the last call are reused as they
        # are, and only the levels' own shapes are compared (their widths were checked then).
        signature = tuple([(level.name, level.rows_and_bounds.shape) for level in levels
                           if isinstance(level, Level)])
        if signature == self._last_signature and len(signature) == len(levels):
            status = self._last_status
        else:
            keys, sizes = self._keys(levels)
            status = self._remembered(keys, sizes)
            totals = list(accumulate(sizes))
            self._last_keys, self._last_sizes = keys, sizes
            self._last_ends = np.array(totals, dtype=np.int64)
            self._last_starts = [0] + totals[:-1]
            self._last_slices = tuple([slice(a, a + m)
                                       for a, m in zip(self._last_starts, sizes)])
            self._last_names = [level.name for level in levels]
            self._last_signature = signature
        if len(levels) > 1:
            block = np.concatenate([lv.rows_and_bounds for lv in levels])
        elif levels:
            block = levels[0].rows_and_bounds
        else:
            block = np.zeros((0, self.n + 2))
        cap = self.max_iterations
        # status is updated in place: it becomes the remembered active set of the next call.
        x, w, active, iterations, converged = _SEARCH(block, self._last_ends, status,
                                                      -1 if cap is None else int(cap),
                                                      self.rank_tol, self.feasibility_tol,
                                                      self.dual_tol)
        self._last_status = status
        slices = self._last_slices
        return HQPResult(x, [w[part] for part in slices], [active[part] for part in slices],
                         iterations, converged, self._last_names.copy())


@compiled(VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, INDICES, STATUS, VECTOR, VECTOR,
          VECTOR)
def _step_to_blocker(Ax: np.ndarray, Ax_star: np.ndarray, lo: np.ndarray, up: np.ndarray,
                     ub: np.ndarray, lb: np.ndarray, level: np.ndarray, status: np.ndarray,
                     target: np.ndarray, x: np.ndarray, x_star: np.ndarray) -> bool:
    """Inner loop: step towards ``x_star`` up to the first blocking row (Eq. 2.38-2.39).

    ``x``, ``Ax``, ``status``, ``target``, ``ub`` and ``lb`` are updated in place: the row that
    blocks first is activated at the bound it hits. A row already beyond its bound at the
    current point blocks at once (step 0, as in Escande's slack form); all such rows of the
    deciding level are activated together, which saves one iteration each. Ties go to the
    highest-priority level, then the row the optimum violates most, then the lowest index.

    Returns:
        True when a row blocked (``x_star`` violates an inactive row), False otherwise.
    """
    total = Ax.size
    taus = np.full(total, np.inf)
    pick = -1
    best_tau = 0.0
    best_level = 0
    best_excess = 0.0
    for i in range(total):
        if not (Ax_star[i] > ub[i] or Ax_star[i] < lb[i]):
            continue
        upper = Ax_star[i] > up[i]
        bound = up[i] if upper else lo[i]
        start = Ax[i]
        tau = 0.0
        if (start <= bound) if upper else (start >= bound):
            tau = min(max((bound - start) / (Ax_star[i] - start), 0.0), 1.0)
        taus[i] = tau
        excess = abs(Ax_star[i] - bound)
        if (pick < 0 or tau < best_tau or (tau == best_tau and (
                level[i] < best_level or (level[i] == best_level and excess > best_excess)))):
            pick = i
            best_tau = tau
            best_level = level[i]
            best_excess = excess
    if pick < 0:
        return False
    if best_tau > 0.0:
        for j in range(x.size):
            x[j] += best_tau * (x_star[j] - x[j])
        for i in range(total):
            Ax[i] += best_tau * (Ax_star[i] - Ax[i])
    for i in range(total):
        # At step 0 every row of that level already violated at x blocks with the pick.
        if i == pick or (best_tau == 0.0 and taus[i] == 0.0 and level[i] == best_level):
            upper = Ax_star[i] > up[i]
            status[i] = _UPPER if upper else _LOWER
            target[i] = up[i] if upper else lo[i]
            ub[i] = np.inf
            lb[i] = -np.inf
    return True


@compiled(MATRIX, INDICES, MATRIX, VECTOR, INDICES, INDICES, INDICES, VECTOR, MATRIX, MATRIX,
          VECTOR, VECTOR, INDICES, STATUS, FLOAT)
def _release(W: np.ndarray, order: np.ndarray, V: np.ndarray, beta: np.ndarray,
             counts: np.ndarray, first: np.ndarray, rank: np.ndarray, y: np.ndarray,
             T: np.ndarray, U: np.ndarray, tau: np.ndarray, residual: np.ndarray,
             rows: np.ndarray, status: np.ndarray, dual_tol: float) -> Tuple[int, int]:
    """Outer loop: the active inequality rows whose deciding multiplier has the wrong sign.

    The first problem of the cascade in which a row's multiplier is non-zero decides (a
    strictly violated row's own multiplier is its slack, Eq. 2.23).

    Returns:
        ``(lowest, best)``: indices into the stacked rows of the lowest-indexed wrong row (the
        Bland choice) and of the one decided earliest, then most wrong; -1 when every
        multiplier is right.
    """
    inequalities = 0
    for a in range(rows.size):
        inequalities += status[rows[a]] * status[rows[a]] == 1
    if inequalities == 0:
        return -1, -1
    lam = multipliers(W, order, V, beta, counts, first, rank, y, T, U, tau, residual)
    lowest = -1
    best = -1
    best_first = 0
    best_deciding = 0.0
    for a in range(rows.size):
        held = status[rows[a]]
        if held * held != 1:
            continue
        deciding_problem = 0
        for k in range(lam.shape[1]):
            if abs(lam[a, k]) > dual_tol:
                deciding_problem = k
                break
        deciding = lam[a, deciding_problem] * held
        if deciding >= -dual_tol:
            continue
        if lowest < 0:
            lowest = rows[a]
        if best < 0 or deciding_problem < best_first or (
                deciding_problem == best_first and deciding < best_deciding):
            best = rows[a]
            best_first = deciding_problem
            best_deciding = deciding
    return lowest, best


@compiled(VECTOR, VECTOR, VECTOR)
def _slack(Ax: np.ndarray, lo: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``w = A x - clip(A x, lo, up)`` (M,)."""
    w = np.empty(Ax.size)
    for i in range(Ax.size):
        w[i] = Ax[i] - min(max(Ax[i], lo[i]), up[i])
    return w


@compiled(MATRIX, INDICES, STATUS, INT, FLOAT, FLOAT, FLOAT)
def _search(block: np.ndarray, ends: np.ndarray, status: np.ndarray, max_iterations: int,
            rank_tol: float, feasibility_tol: float,
            dual_tol: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, int, bool]:
    """Run the active search of Algorithm 1 on the stacked rows (``status`` updated in place).

    Args:
        block: (M, n + 2) the levels' ``[A, lower, upper]`` stacked.
        ends: (p,) int64 cumulative row counts of the levels.
        status: (M,) int8 remembered active set (``_INACTIVE``, ``_UPPER``, ``_LOWER``); on
            return the final one, equalities marked ``_EQUALITY``.
        max_iterations: cap on eHQP solves; -1: ``DEFAULT_CAP`` plus two per inequality row
            with a finite bound.
        rank_tol, feasibility_tol, dual_tol: the tolerances of :class:`HQPSolver`.

    Returns:
        ``(x, w, active, iterations, converged)``: x (n,), w (M,) the slacks
        ``A x - clip(A x, lo, up)``, active (M,) bool the rows held at the solution.
    """
    total = block.shape[0]
    n = block.shape[1] - 2
    p = ends.size
    A = np.empty((total, n))
    lo = np.empty(total)
    up = np.empty(total)
    level = np.empty(total, dtype=np.int64)
    magnitude = 1.0
    k = 0
    for i in range(total):
        while ends[k] <= i:
            k += 1
        level[i] = k
        lo[i] = block[i, n]
        up[i] = block[i, n + 1]
        for j in range(n):
            A[i, j] = block[i, j]
            magnitude = max(magnitude, abs(block[i, j]))
    tol = rank_tol * magnitude
    if max_iterations < 0:
        bounded = 0
        for i in range(total):
            if lo[i] != up[i] and (lo[i] > -np.inf or up[i] < np.inf):
                bounded += 1
        max_iterations = DEFAULT_CAP + 2 * bounded
    # Equalities come from the current bounds, not from memory; a remembered bound that has
    # become infinite starts inactive. x^(0) = 0 (Sec. 2.3): rows the start violates block at
    # once, the others only when the step reaches them, which activates far fewer rows than
    # starting at the first eHQP optimum would.
    target = np.empty(total)
    ub = np.empty(total)
    lb = np.empty(total)
    for i in range(total):
        if lo[i] == up[i]:
            status[i] = _EQUALITY
        elif status[i] == _EQUALITY:
            status[i] = _INACTIVE
        target[i] = lo[i] if status[i] == _LOWER else up[i]
        if np.isinf(target[i]):
            status[i] = _INACTIVE
        # Bounds of the inactive rows, with the tolerance; active rows never block.
        ub[i] = up[i] + feasibility_tol if status[i] == _INACTIVE else np.inf
        lb[i] = lo[i] - feasibility_tol if status[i] == _INACTIVE else -np.inf
    x = np.zeros(n)
    Ax = np.zeros(total)
    Ax_star = np.zeros(total)
    counts = np.zeros(p, dtype=np.int64)
    rows = np.empty(total, dtype=np.int64)
    seen = np.empty((max_iterations, total), dtype=np.int8)
    n_seen = 0
    bland = 0
    for iteration in range(1, max_iterations + 1):
        held = 0
        for k in range(p):
            counts[k] = 0
        for i in range(total):
            if status[i] != _INACTIVE:
                rows[held] = i
                held += 1
                counts[level[i]] += 1
        active = rows[:held].copy()
        if held == 0:
            # Nothing held: the optimum is x = 0 unless that violates a row.
            for i in range(total):
                Ax_star[i] = 0.0
            start = np.zeros(n)
            if _step_to_blocker(Ax, Ax_star, lo, up, ub, lb, level, status, target, x, start):
                continue
            return np.zeros(n), _slack(Ax_star, lo, up), status != _INACTIVE, iteration, True
        W, b, order, V, beta, first, rank = decompose(A, target, active, counts, tol)
        x_star, y, T, U, tau = primal(W, b, V, beta, counts, first, rank)
        for i in range(total):
            s = 0.0
            for j in range(n):
                s += A[i, j] * x_star[j]
            Ax_star[i] = s
        if _step_to_blocker(Ax, Ax_star, lo, up, ub, lb, level, status, target, x, x_star):
            continue
        for j in range(n):
            x[j] = x_star[j]
        for i in range(total):
            Ax[i] = Ax_star[i]
        residual = np.empty(held)
        for a in range(held):
            residual[a] = Ax[active[a]] - target[active[a]]
        lowest, best = _release(W, order, V, beta, counts, first, rank, y, T, U, tau, residual,
                                active, status, dual_tol)
        row = lowest if bland else best
        if row < 0:
            return x, _slack(Ax, lo, up), status != _INACTIVE, iteration, True
        status[row] = _INACTIVE
        ub[row] = up[row] + feasibility_tol
        lb[row] = lo[row] - feasibility_tol
        for past in range(n_seen):
            same = True
            for i in range(total):
                if seen[past, i] != status[i]:
                    same = False
                    break
            if same:
                bland = 1
                break
        for i in range(total):
            seen[n_seen, i] = status[i]
        n_seen += 1
    return x, _slack(Ax, lo, up), status != _INACTIVE, max_iterations, False


_ARRAY = np.ndarray
_FLOAT64 = np.dtype(np.float64)
# The hot paths call the kernels' machine code directly (jit.entry_point): their arguments
# are built here with exactly the compiled types.
_PACK = entry_point(_pack)
_SEARCH = entry_point(_search)
