"""One priority level of an HQP stack: ``lower <= A x <= upper``, copied and validated once.

A :class:`Level` keeps its rows and bounds side by side in one block ``[A, lower, upper]``, which
the solver (:mod:`hqp_controller.hqp`) hands to the compiled search as it is; :func:`pack_rows`
is the compiled pass that copies rows into a block and validates them (a stack's level built
from several tasks' rows packs each task's rows straight into the level's block).
"""

from typing import Tuple

from hqp_controller.jit import compiled, entry_point, INT, MATRIX, VECTOR
import numpy as np

__all__ = ['Level', 'pack_rows', 'unconstrained']


class Level:
    """One priority level: ``lower <= A x <= upper`` row-wise.

    ``lower[i] == upper[i]`` marks an equality row; ``-inf`` / ``+inf`` bounds are allowed and a
    row with both bounds infinite constrains nothing. The arrays are copied and validated once;
    treat a Level as immutable (build a new one per control tick). ``A``, ``lower`` and
    ``upper`` are views of ``rows_and_bounds``.

    Attributes:
        name: identifier used in error messages and as the warm-start key.
        rows_and_bounds: (m, n + 2) ``[A, lower, upper]``.
        signature: ``(name, rows_and_bounds.shape)``, what a solver compares with its last
            call's levels.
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
        # One copy holds rows and bounds side by side, so that a solve hands the block to the
        # search as it is; A, lower and upper are views of it. One compiled pass copies
        # and finds whether any row is bad (NaN compares False); the numpy checks of
        # _raise_invalid only run then, to name the culprit.
        block = np.empty((m, n + 2))
        self.rows_and_bounds = block
        self.signature = (self.name, (m, n + 2))
        # The entry point skips numba's dispatch: the arguments are C-contiguous float64.
        contiguous = np.ascontiguousarray
        if _PACK(A if A.flags.c_contiguous else contiguous(A),
                 lower if lower.flags.c_contiguous else contiguous(lower),
                 upper if upper.flags.c_contiguous else contiguous(upper), block, 0)[0] >= 0:
            self._raise_invalid(np.isfinite(self.A))

    @classmethod
    def from_block(cls, block: np.ndarray, name: str = 'level') -> 'Level':
        """Wrap ``block`` (m, n + 2) ``[A, lower, upper]``, already packed by :func:`pack_rows`.

        No copy; a block with bad rows (``pack_rows`` found one) raises the ValueError of the
        constructor.
        """
        level = cls.__new__(cls)
        level.name = name if type(name) is str else str(name)
        level.rows_and_bounds = block
        level.signature = (level.name, block.shape)
        return level

    # A, lower and upper are views of the block made when read: a solve reads only the block.
    @property
    def A(self) -> np.ndarray:
        """(m, n) row matrix (a view of ``rows_and_bounds``)."""
        return self.rows_and_bounds[:, :-2]

    @property
    def lower(self) -> np.ndarray:
        """(m,) lower bounds (a view of ``rows_and_bounds``)."""
        return self.rows_and_bounds[:, -2]

    @property
    def upper(self) -> np.ndarray:
        """(m,) upper bounds (a view of ``rows_and_bounds``)."""
        return self.rows_and_bounds[:, -1]

    def check(self) -> None:
        """Raise the ValueError naming the first bad row, if any (see the constructor)."""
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
        return self.rows_and_bounds.shape[0]

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.rows_and_bounds.shape[1] - 2

    def __repr__(self) -> str:
        """Short description: name and shape."""
        return f"Level('{self.name}', m={self.m}, n={self.n})"


@compiled(MATRIX, VECTOR, VECTOR, MATRIX, INT)
def pack_rows(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, block: np.ndarray,
              offset: int) -> Tuple[int, bool]:
    """Copy ``[A, lower, upper]`` (m rows) into rows ``offset:offset + m`` of ``block``.

    Returns:
        ``(bad, free)``: the first row (of A) a Level rejects, or -1, and whether every bound is
        infinite (the rows constrain nothing). A row is bad when A has a NaN or an infinite
        entry, or unless ``lower <= upper``, ``lower < +inf`` and ``upper > -inf`` (false for
        NaN bounds).
    """
    n = A.shape[1]
    bad = -1
    free = True
    for i in range(A.shape[0]):
        row = offset + i
        for j in range(n):
            value = A[i, j]
            block[row, j] = value
            if bad < 0 and not np.isfinite(value):
                bad = i
        low = lower[i]
        up = upper[i]
        block[row, n] = low
        block[row, n + 1] = up
        if bad < 0 and not (low <= up and low < np.inf and up > -np.inf):
            bad = i
        if low != -np.inf or up != np.inf:
            free = False
    return bad, free


@compiled(VECTOR, VECTOR)
def unconstrained(lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether rows with bounds ``lower`` (m,) and ``upper`` (m,) constrain nothing.

    True without rows or when every bound is infinite (-inf below, +inf above).
    """
    for i in range(lower.size):
        if lower[i] != -np.inf or upper[i] != np.inf:
            return False
    return True


_ARRAY = np.ndarray
_FLOAT64 = np.dtype(np.float64)
# The hot path calls the kernel's machine code directly (jit.entry_point): its arguments are
# built with exactly the compiled types.
_PACK = entry_point(pack_rows)
