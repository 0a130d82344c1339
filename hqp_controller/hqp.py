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
(position, level name, row count) so that a level whose rows appear or disappear restarts cold.
Anti-cycling and the iteration cap (a last resort reported by ``converged=False``) are those of
:mod:`hqp_controller.active_search`.

The whole search of one call is a single numba-compiled function (``cache=True``, so a fresh
process loads it from ``__pycache__`` or numba's per-user cache instead of compiling it):
each warm iteration is otherwise some 60 numpy / LAPACK calls on matrices of a few dozen
entries, whose call overhead, not their arithmetic, is the cost. Python keeps the input
validation, the warm-start memory and the result.
"""

from collections import abc
from dataclasses import dataclass, field
from itertools import accumulate
from operator import attrgetter
from typing import Dict, List, Optional, Sequence, Tuple, Union

from hqp_controller.active_search import DEFAULT_CAP, FEW_BLOCKS, MAX_BLOCKS, search, search_few
from hqp_controller.hqp_level import Level, pack_rows, unconstrained
from hqp_controller.jit import entry_point
import numpy as np

__all__ = ['DEFAULT_CAP', 'HQPResult', 'HQPSolver', 'Level', 'LevelViews', 'pack_rows',
           'unconstrained']


class LevelViews(abc.Sequence):
    """Per level, a view of one array over the stacked rows, made when it is read.

    A solve returns its slacks and active rows as one array each over the stacked rows; the
    per-level views are sliced on access, since a caller that reads them all pays the slicing
    anyway and one that reads few (or only ``flat``) need not.

    Attributes:
        flat: (M,) the array over all rows, level after level.
        slices: per level, its rows of ``flat``.
        ends: (p,) int64, the cumulative row counts (each slice's stop).
    """

    __slots__ = ('flat', 'slices', 'ends')

    def __init__(self, flat: np.ndarray, slices: Tuple[slice, ...], ends: np.ndarray) -> None:
        """Wrap ``flat`` (M,) cut into ``slices`` ending at ``ends``."""
        self.flat = flat
        self.slices = slices
        self.ends = ends

    def __len__(self) -> int:
        """Return the number of levels."""
        return len(self.slices)

    def __getitem__(self, index: Union[int, slice]) -> Union[np.ndarray, List[np.ndarray]]:
        """Return the view of level ``index`` (a list of views for a slice of levels)."""
        if isinstance(index, slice):
            return [self.flat[part] for part in self.slices[index]]
        return self.flat[self.slices[index]]

    def __repr__(self) -> str:
        """Show the views as a list would."""
        return repr(list(self))


@dataclass(slots=True)
class HQPResult:
    """Outcome of :meth:`HQPSolver.solve`.

    Attributes:
        x: (n,) solution.
        slack: per level, (m_k,) ``w_k = A_k x - clip(A_k x, lower_k, upper_k)`` (from a solve,
            a :class:`LevelViews`, whose ``flat`` holds all of them).
        active: per level, (m_k,) bool, rows held as equality at the solution (from a solve,
            a :class:`LevelViews`).
        iterations: active-search iterations (eHQP solves) used.
        converged: False when ``max_iterations`` was hit before optimality; ``x`` is then the
            last active-search iterate (the safe exit is the caller's policy).
        names: the level names, in priority order.
    """

    x: np.ndarray
    slack: Sequence[np.ndarray]
    active: Sequence[np.ndarray]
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
        self._last_total = 0
        self._last_slices: Tuple[slice, ...] = ()
        self._last_names: List[str] = []
        self._last_signature: Optional[Tuple] = None

    @property
    def warm_start_keys(self) -> Tuple:
        """The last stack's warm-start keys, one (position, name, rows) per level."""
        return self._last_keys

    def _keys(self, levels: Sequence[Level]) -> Tuple[Tuple[Tuple, ...], Tuple[int, ...]]:
        """Validate the levels; return their warm-start keys and row counts.

        A level's key is (position, name, rows): two levels at different places of the stack
        never share warm-start memory, whatever their names.

        Raises:
            ValueError: a level is not a :class:`Level` or has the wrong number of columns.
        """
        for index, level in enumerate(levels):
            if not isinstance(level, Level):
                raise ValueError(f'level {index} is a {type(level).__name__}, not a Level')
            if level.A.shape[1] != self.n:
                raise ValueError(f"level '{level.name}' (index {index}): A has "
                                 f'{level.A.shape[1]} columns, the solver has n={self.n}')
        keys = tuple([(index, level.name, level.m) for index, level in enumerate(levels)])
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

    def _new_stack(self, levels: Sequence[Level]) -> None:
        """Validate a stack whose names or shapes differ from the last call's; take its layout.

        Its keys, level boundaries and remembered active set are kept for the calls that
        follow with the same names and shapes (a controller's, tick after tick).
        """
        keys, sizes = self._keys(levels)
        self._last_status = self._remembered(keys, sizes)
        totals = list(accumulate(sizes))
        self._last_keys, self._last_sizes = keys, sizes
        self._last_ends = np.array(totals, dtype=np.int64)
        self._last_total = totals[-1] if totals else 0
        self._last_slices = tuple([slice(a - m, a) for a, m in zip(totals, sizes)])
        self._last_names = [level.name for level in levels]
        self._last_signature = tuple([level.signature for level in levels])

    def solve(self, levels: Sequence[Level]) -> HQPResult:
        """Solve the stack ``levels`` (highest priority first).

        Args:
            levels: the priority levels, each with ``n`` columns.

        Returns:
            The lexicographic optimum, slacks, active rows and convergence report.

        Raises:
            ValueError: a level is not a :class:`Level` or has the wrong number of columns.
        """
        if type(levels) is not list and type(levels) is not tuple:
            levels = tuple(levels)
        try:
            signature = tuple(map(_SIGNATURE, levels))
        except AttributeError:
            signature = None
        if signature != self._last_signature or signature is None:
            self._new_stack(levels)
        count = len(levels)
        if count <= FEW_BLOCKS:
            kernel = _SEARCH_FEW
            blocks = [*map(_BLOCK, levels), *_PADDING[count:FEW_BLOCKS]]
        elif count <= MAX_BLOCKS:
            kernel = _SEARCH
            blocks = [*map(_BLOCK, levels), *_PADDING[count:]]
        else:
            kernel = _SEARCH_FEW
            blocks = [np.concatenate(list(map(_BLOCK, levels))), *_PADDING[1:FEW_BLOCKS]]
            count = 1
        total = self._last_total
        x = _EMPTY(self.n)
        w = _EMPTY(total)
        active = _EMPTY(total, _BOOL)
        cap = self.max_iterations
        # The remembered active set is updated in place: it is the next call's start.
        iterations = kernel(*blocks, count, self._last_ends, self._last_status,
                            -1 if cap is None else cap, self.rank_tol, self.feasibility_tol,
                            self.dual_tol, x, w, active)
        slices, ends = self._last_slices, self._last_ends
        return HQPResult(x, LevelViews(w, slices, ends), LevelViews(active, slices, ends),
                         abs(iterations), iterations > 0, self._last_names.copy())


# The hot paths call the kernels' machine code directly (jit.entry_point): their arguments
# are built here with exactly the compiled types.
_SEARCH = entry_point(search)
_SEARCH_FEW = entry_point(search_few)
_SIGNATURE = attrgetter('signature')
_BLOCK = attrgetter('rows_and_bounds')
_EMPTY = np.empty
_BOOL = np.dtype(np.bool_)
# What fills the search's unused block arguments.
_PADDING = (np.zeros((0, 2)),) * MAX_BLOCKS
