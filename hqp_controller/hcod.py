"""Hierarchical complete orthogonal decomposition and the equality-only HQP (eHQP).

Given the rows currently held as equalities (the active set, stacked level after level) and
their targets, :func:`solve_pivoted` returns the lexicographic least-squares optimum of
Eq. 2.16 restricted to those rows (Eq. 2.29-2.32); its :meth:`PivotedSolution.multipliers`
gives the Lagrange multipliers of Eq. 2.35-2.37. This is the general path, exact for any
rank-deficient or duplicated rows; :mod:`hqp_controller.stacked_qr` is the fast path for the
common case where every level is full row rank in the space the levels above leave it.

The decomposition is the one of Eq. 2.25-2.28 / 2.40-2.42, built level by level: the
projection ``A_k Z_{k-1}`` of a level onto the null space left by the levels above is
factored by a column-pivoted QR of its transpose (``dgeqp3``, the rank-revealing LQ of
Sec. 2.4), which yields ``[Y_k Z_k] = Z_{k-1} Q`` (Eq. 2.42) and the lower-trapezoidal block
``L`` (``A_k Y_k`` up to a row permutation). When a level has more rows than rank, a second QR of
``L`` supplies the left basis ``[V_k U_k]`` of Eq. 2.27 so that both the primal least-squares and
the least-norm multipliers stay orthogonal.

Rank tolerance: a pivot ``|R_ii|`` of a projected level counts as rank when it exceeds
``tol = rank_tol * max(1, largest |entry| of the stack's rows)`` (computed by the solver);
with the default ``rank_tol = 1e-9`` a direction is treated as already spent by higher levels
once less than a billionth of the stack's scale of it remains. Only raw LAPACK/BLAS wrappers
are used because at these sizes (n <= 50, a few dozen rows) call overhead dominates.
"""

from typing import List, Optional, Sequence, Tuple

import numpy as np
from scipy.linalg import blas, lapack

_dgeqp3 = lapack.dgeqp3
_dgeqrf = lapack.dgeqrf
_dormqr = lapack.dormqr
# Triangular solves go through BLAS dtrsm: LAPACK's dtrtrs on a few right-hand sides sometimes
# wakes OpenBLAS's thread pool, which on a loaded machine costs milliseconds instead of 1 us.
_dtrsm = blas.dtrsm


class _LevelBlock:
    """The HCOD block of one level (Eq. 2.27) for its m active rows, rank r >= 1."""

    __slots__ = ('m', 'rank', 'perm', 'Y', 'R', 'qr2', 'tau2')

    def __init__(self, m: int, rank: int, perm: np.ndarray, Y: np.ndarray,
                 R: Optional[np.ndarray], qr2: Optional[np.ndarray],
                 tau2: Optional[np.ndarray]) -> None:
        self.m = m
        self.rank = rank
        self.perm = perm            # (m,) row i of L belongs to active row perm[i]
        self.Y = Y                  # (n, r) directions Y_k spent by the level
        self.R = R                  # (r, r) upper-triangular L^T block when m == r
        self.qr2 = qr2              # (m, r) Householder factors of L = U T when m > r
        self.tau2 = tau2

    def solve_transposed(self, rho: np.ndarray) -> np.ndarray:
        """Least-norm ``lam`` with ``(A_k Y_k)^T lam = -rho`` (Eq. 2.37), (m, K) for rho (r, K)."""
        if self.qr2 is None:
            lam_p = _dtrsm(1.0, self.R, rho)
        else:
            r = self.rank
            z = _dtrsm(1.0, self.qr2[:r, :r], rho, trans_a=1)
            padded = np.zeros((self.m, rho.shape[1]), order='F')
            padded[:r] = z
            lam_p, _, _ = _dormqr('L', 'N', self.qr2, self.tau2, padded, max(1, rho.shape[1]))
        lam = np.empty((self.m, rho.shape[1]))
        lam[self.perm] = -lam_p
        return lam


def _decompose(A_act: np.ndarray, e: np.ndarray, Z: np.ndarray,
               tol: float) -> Tuple[Optional[_LevelBlock], np.ndarray, np.ndarray]:
    """Factor one level in the null space ``Z`` of the levels above (Eq. 2.40-2.42).

    Args:
        A_act: (m, n) active rows of the level.
        e: (m,) residual target ``b_k - A_k x_{k-1}``.
        Z: (n, nz) orthonormal null-space basis ``Z_{k-1}``, nz >= 1.
        tol: absolute rank threshold for the pivots of this level.

    Returns:
        (block or None when the level adds no rank, primal step ``Y_k L^+ e`` (n,), Z_k).
    """
    m = A_act.shape[0]
    # (A Z)^T as a Fortran array: the transpose of a C-contiguous product is free.
    qr, jpvt, tau, _, _ = _dgeqp3((A_act @ Z).T)
    diag = np.abs(qr.diagonal())
    rank = int(np.count_nonzero(diag > tol))
    if rank == 0:
        return None, np.zeros(Z.shape[0]), Z
    perm = jpvt - 1
    ZQ, _, _ = _dormqr('R', 'N', qr[:, :rank], tau[:rank], Z, max(1, Z.shape[0]))
    Y = ZQ[:, :rank]
    e_p = e[perm]
    if m == rank:
        R = qr[:rank, :rank]
        y = _dtrsm(1.0, R, e_p[:, None], trans_a=1)[:, 0]
        return _LevelBlock(m, rank, perm, Y, R, None, None), Y @ y, ZQ[:, rank:]
    # More rows than rank: L = R1^T = U T, least squares through U (Eq. 2.26, 2.33).
    qr2, tau2, _, _ = _dgeqrf(np.triu(qr[:rank, :]).T)
    c, _, _ = _dormqr('L', 'T', qr2, tau2, e_p[:, None], 1)
    y = _dtrsm(1.0, qr2[:rank, :rank], c[:rank])[:, 0]
    block = _LevelBlock(m, rank, perm, Y, None, qr2, tau2)
    return block, Y @ y, ZQ[:, rank:]


class PivotedSolution:
    """Lexicographic least-squares optimum of the active rows and its HCOD (Eq. 2.29-2.32).

    Attributes:
        x: (n,) the least-norm lexicographic optimum (``z_{p+1} = 0`` in Eq. 2.29).
        rows: (Ma,) the active rows, level after level.
        counts: active rows per level.
        b: (Ma,) their targets.
    """

    def __init__(self, x: np.ndarray, rows: np.ndarray, counts: Sequence[int], b: np.ndarray,
                 blocks: List[Optional[_LevelBlock]]) -> None:
        """Store the optimum and the per-level blocks (None: no active row or no rank)."""
        self.x = x
        self.b = b
        self.rows = rows
        self.counts = counts
        self._blocks = blocks

    def multipliers(self, A: np.ndarray, residual: np.ndarray,
                    level_of_active: np.ndarray) -> np.ndarray:
        """Multipliers of the active rows in every problem of the cascade (Eq. 2.35-2.37).

        Problem k (0-based) minimises level k's residual with the levels above held at their
        optimum; problem p is the least-norm tie-break ``min ||x||``. Its gradient
        ``g_k = A_k^T w_k`` (Eq. 2.23: ``lambda_k = w_k``) is explained level by level upwards,
        each level taking the part along its own directions ``Y_j`` (Eq. 2.36) and passing the
        rest on. All problems are processed together as the columns of one matrix.

        Args:
            A: (M, n) all rows of the stack.
            residual: (Ma,) ``A x - b`` of the active rows (their slacks ``w``), in ``rows``
                order.
            level_of_active: (Ma,) the level of each active row; levels above the first one
                holding an active inequality row are left at zero.

        Returns:
            (Ma, p + 1): column k holds the multipliers of the active rows in problem k
            (column k of level k's rows is ``w_k``; columns before a row's level are zero).
        """
        p = len(self.counts)
        first_level = int(level_of_active[0]) if level_of_active.size else p
        lam = np.zeros((self.rows.size, p + 1))
        G = np.zeros((A.shape[1], p + 1), order='F')
        G[:, p] = self.x
        starts = np.concatenate(([0], np.cumsum(self.counts))).astype(int)
        for k in range(first_level, p):
            a, b = starts[k], starts[k + 1]
            if b > a:
                lam[a:b, k] = residual[a:b]
                G[:, k] = A[self.rows[a:b]].T @ residual[a:b]
        for j in range(p - 1, first_level - 1, -1):
            block = self._blocks[j]
            if block is None:
                continue
            a, b = starts[j], starts[j + 1]
            # (G^T Y)^T is Fortran-ordered, which the BLAS wrapper takes without a copy.
            lam_j = block.solve_transposed((G[:, j + 1:].T @ block.Y).T)
            lam[a:b, j + 1:] = lam_j
            G[:, j + 1:] += A[self.rows[a:b]].T @ lam_j
        return lam


def solve_pivoted(A: np.ndarray, target: np.ndarray, rows: np.ndarray, counts: Sequence[int],
                  tol: float) -> PivotedSolution:
    """Solve the equality-only hierarchy of the active rows with the pivoted HCOD.

    Args:
        A: (M, n) all rows of the stack, level after level.
        target: (M,) the value each row is held at when active.
        rows: (Ma,) active rows, level after level.
        counts: number of active rows of each level.
        tol: absolute rank threshold (see the module docstring).

    Returns:
        The optimum with its decomposition.
    """
    n = A.shape[1]
    x = np.zeros(n)
    Z = np.eye(n)
    blocks: List[Optional[_LevelBlock]] = []
    start = 0
    for m in counts:
        block = None
        if m and Z.shape[1]:
            level_rows = rows[start:start + m]
            A_act = A[level_rows]
            block, dx, Z = _decompose(A_act, target[level_rows] - A_act @ x, Z, tol)
            if block is not None:
                x = x + dx
        blocks.append(block)
        start += m
    return PivotedSolution(x, rows, counts, target[rows], blocks)
