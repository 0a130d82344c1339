"""Fast eHQP: one unpivoted QR of all active rows, valid when no level is rank-deficient.

Householder QR of the stacked transposed active rows, highest priority first,
``[A_1; ...; A_p]^T = Q R``, orthogonalises every row against all the rows before it. When
each level's rows are linearly independent in the space the levels above leave (every pivot
``|R_ii|`` above the level's rank threshold until the n directions are used up), this is the
HCOD of Eq. 2.28 with ``Y_k`` = the columns of Q of level k's pivots, ``Z_p`` = the remaining
ones, and ``A_k Y_k = L_k`` read off R: the eHQP primal (Eq. 2.29-2.32) is a block forward
substitution in Q coordinates and the multipliers (Eq. 2.35-2.37) a block back substitution.
The level that uses up the last directions may hold more rows than it gets directions; it is
solved in least squares through a QR of its block ``L_k`` (Eq. 2.26, 2.33), and the levels
after it have no direction left (pure slack).

Any other rank deficiency (duplicated rows, rows dependent on higher levels before the space
is used up, zero rows) makes :func:`solve_stacked` return None and the caller falls back to
the pivoted decomposition of :mod:`hqp_controller.hcod`. One QR replaces p of them, which is
what makes warm-started solves cheap at the sizes of a robot controller.
"""

from functools import lru_cache
from typing import Optional, Sequence

import numpy as np
from scipy.linalg import blas, lapack

_dgeqrf = lapack.dgeqrf
_dorgqr = lapack.dorgqr
_dormqr = lapack.dormqr
# BLAS dtrsm rather than LAPACK dtrtrs: see hcod.py (thread-pool wake-ups on a loaded machine).
_dtrsm = blas.dtrsm


@lru_cache(maxsize=256)
def _upper(rows: int, cols: int) -> np.ndarray:
    """(rows, cols) float mask of the upper trapezoid (np.triu costs ~4 us per call)."""
    return np.triu(np.ones((rows, cols)))


class StackedSolution:
    """eHQP optimum from the stacked QR.

    The active rows split into a square prefix (the levels that fit entirely in the space the
    levels above leave, ``lead`` rows, one Q direction each), at most one saturated level that
    gets the last ``n - lead`` directions for more rows, and pure-slack levels after it.

    Attributes:
        x: (n,) the least-norm lexicographic optimum of the active rows.
        rows: (Ma,) the active rows, level after level.
        counts: active rows per level.
        b: (Ma,) their targets.
    """

    def __init__(self, x: np.ndarray, rows: np.ndarray, counts: Sequence[int], b: np.ndarray,
                 qr: np.ndarray, y: np.ndarray, lead: int, saturated: Optional[tuple]) -> None:
        """Store the optimum and the factors."""
        self.x = x
        self.b = b
        self.rows = rows
        self.counts = counts
        self._qr = qr
        self._y = y
        self._lead = lead
        self._saturated = saturated

    def multipliers(self, A: np.ndarray, residual: np.ndarray,
                    level_of_active: np.ndarray) -> np.ndarray:
        """Multipliers of the active rows in every problem of the cascade (Eq. 2.35-2.37).

        Same contract as :meth:`hqp_controller.hcod.PivotedSolution.multipliers`, computed in
        Q coordinates, where the gradient of problem k is ``Q^T A_k^T w_k = R_k w_k`` (R_k:
        level k's columns of R) and that of the least-norm problem is ``Q^T x = y``. The
        level-by-level recursion of Eq. 2.37 over the square prefix is one back substitution
        with its triangular block: a problem's gradient has no component along its own
        level's directions or below (least-squares optimality), so the triangular solve
        assigns nothing to its level or the levels after it.

        Args:
            A: (M, n) all rows of the stack (unused: R holds the rows in Q coordinates).
            residual: (Ma,) slacks ``w`` of the active rows, in ``rows`` order.
            level_of_active: (Ma,) the level of each active row.

        Returns:
            (Ma, p + 1) multipliers, column k for problem k (p: least-norm).
        """
        p = len(self.counts)
        total = self.rows.size
        R = self._qr * _upper(*self._qr.shape)
        lam = np.zeros((total, p + 1))
        lam[np.arange(total), level_of_active] = residual
        G = R @ lam
        G[:, p] = self._y
        lead = self._lead
        if self._saturated is not None:
            level, P = self._saturated
            m = P.shape[0]
            lam_s = P @ G[lead:, level + 1:]
            lam[lead:lead + m, level + 1:] -= lam_s
            G[:, level + 1:] -= R[:, lead:lead + m] @ lam_s
        if lead:
            lam[:lead] -= _dtrsm(1.0, R[:lead, :lead], np.asfortranarray(G[:lead]))
        return lam


def solve_stacked(A: np.ndarray, target: np.ndarray, rows: np.ndarray, counts: Sequence[int],
                  tol: float) -> Optional[StackedSolution]:
    """Solve the equality-only hierarchy of the active rows by one stacked QR.

    Args:
        A: (M, n) all rows of the stack, level after level.
        target: (M,) the value each row is held at when active.
        rows: (Ma,) active rows, level after level (at least one).
        counts: number of active rows of each level.
        tol: absolute rank threshold (see :mod:`hqp_controller.hcod`).

    Returns:
        The optimum, or None when a level is rank-deficient before the space is used up.
    """
    n = A.shape[1]
    # A[rows] is a fresh C-contiguous array: its transpose is the Fortran (n, Ma) input.
    qr, tau, _, _ = _dgeqrf(A[rows].T, overwrite_a=1)
    diag = np.abs(qr.diagonal())
    if np.count_nonzero(diag > tol) < diag.size:
        return None
    lead = 0
    level = -1
    for k, m in enumerate(counts):
        if lead + m > n:
            level = k
            break
        lead += m
    b = target[rows]
    y = np.zeros(n)
    if lead:
        y[:lead] = _dtrsm(1.0, qr[:lead, :lead], b[:lead, None], trans_a=1)[:, 0]
    saturated = None
    r = n - lead
    if level >= 0 and r:
        # The level that uses up the space: least squares through L = U T (Eq. 2.26, 2.33).
        m = counts[level]
        rhs = b[lead:lead + m]
        if lead:
            rhs = rhs - qr[:lead, lead:lead + m].T @ y[:lead]
        # P = (L^T)^+ = U T^{-T} from L = U T serves the primal (y = P^T rhs) and the
        # multipliers (lam = -P rho) alike.
        qr2, tau2, _, _ = _dgeqrf((qr[lead:, lead:lead + m] * _upper(r, m)).T)
        U, _, _ = _dorgqr(qr2, tau2)
        P = _dtrsm(1.0, qr2[:r, :r], U, side=1, trans_a=1)
        y[lead:] = P.T @ rhs
        saturated = (level, P)
    x, _, _ = _dormqr('L', 'N', qr[:, :diag.size], tau, y[:, None], 1)
    return StackedSolution(x[:, 0], rows, counts, b, qr, y, lead, saturated)
