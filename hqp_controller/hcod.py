"""Hierarchical complete orthogonal decomposition and the equality-only HQP (eHQP).

Given, per level, the rows currently held as equalities (the active set) and their targets,
:func:`solve_ehqp` returns the lexicographic least-squares optimum of Eq. 2.16 restricted to
those rows (Eq. 2.29-2.32) and the factors needed for the Lagrange multipliers of
Eq. 2.35-2.37 (:func:`level_multipliers`).

The decomposition is the one of Eq. 2.25-2.28 / 2.40-2.42, built level by level: the
projection ``A_k Z_{k-1}`` of a level onto the null space left by the levels above is
factored by a column-pivoted QR of its transpose (``dgeqp3``, the rank-revealing LQ of
Sec. 2.4), which yields ``[Y_k Z_k] = Z_{k-1} Q`` (Eq. 2.42) and the lower-trapezoidal block
``L`` (``A_k Y_k`` up to a row permutation). When a level has more rows than rank, a second QR of
``L`` supplies the left basis ``[V_k U_k]`` of Eq. 2.27 so that both the primal least-squares and
the least-norm multipliers stay orthogonal.

Rank tolerance: a pivot ``|R_ii|`` of the projected level counts as rank when it exceeds
``rank_tol * max(1, largest row norm of the level's active rows)``; with the default
``rank_tol = 1e-9`` a direction is treated as already spent by higher levels once less than a
billionth of the level's scale of it remains. Only raw LAPACK wrappers are used because at
these sizes (n <= 50, a few dozen rows) call overhead, not arithmetic, dominates.
"""

from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np
from scipy.linalg import lapack

_dgeqp3 = lapack.dgeqp3
_dgeqrf = lapack.dgeqrf
_dormqr = lapack.dormqr
_dtrtrs = lapack.dtrtrs


@dataclass
class LevelFactor:
    """The HCOD block of one level for its active rows.

    Attributes:
        rows: (m,) indices of the active rows into the stacked row arrays.
        rank: r, rank of ``A_k Z_{k-1}`` (the level's contribution to the decomposition).
        perm: (m,) pivoting: position i of ``L`` belongs to active row ``perm[i]``.
        Y: (n, r) orthonormal directions ``Y_k`` spent by this level.
        R: (r, r) upper-triangular leading block of ``L^T`` (used when m == r).
        qr2: (m, r) Householder factors of ``L = U T`` when m > r, else None.
        tau2: (r,) Householder scalars of ``qr2``, else None.
    """

    rows: np.ndarray
    rank: int
    perm: np.ndarray
    Y: np.ndarray
    R: Optional[np.ndarray]
    qr2: Optional[np.ndarray]
    tau2: Optional[np.ndarray]


@dataclass
class EHQPSolution:
    """Lexicographic least-squares optimum of the active rows (Eq. 2.29-2.32).

    Attributes:
        x: (n,) the least-norm lexicographic optimum (``z_{p+1} = 0`` in Eq. 2.29).
        factors: one :class:`LevelFactor` per level, or None for a level without active rows.
        Z: (n, n - sum of ranks) basis of the directions left free by the whole stack.
    """

    x: np.ndarray
    factors: List[Optional[LevelFactor]]
    Z: np.ndarray


def _decompose_level(A_act: np.ndarray, e: np.ndarray, Z: np.ndarray, rank_tol: float):
    """Factor one level in the null space ``Z`` of the levels above (Eq. 2.40-2.42).

    Args:
        A_act: (m, n) active rows of the level.
        e: (m,) residual target ``b_k - A_k x_{k-1}``.
        Z: (n, nz) orthonormal null-space basis ``Z_{k-1}``.
        rank_tol: relative rank tolerance (see the module docstring).

    Returns:
        (factor fields, dx, Z_k): perm, rank, Y, R, qr2, tau2; the primal step
        ``Y_k L^+ e`` (n,); and the new null-space basis (n, nz - r).
    """
    m = A_act.shape[0]
    nz = Z.shape[1]
    perm = np.arange(m)
    if nz == 0:
        return perm, 0, Z[:, :0], None, None, None, None, Z
    # (A Z)^T as a Fortran array: the transpose of a C-contiguous product is free.
    MT = (A_act @ Z).T
    qr, jpvt, tau, _, _ = _dgeqp3(MT)
    perm = jpvt - 1
    kk = min(nz, m)
    scale = max(1.0, float(np.sqrt(np.max(np.einsum('ij,ij->i', A_act, A_act)))))
    rank = int(np.count_nonzero(np.abs(np.diagonal(qr)[:kk]) > rank_tol * scale))
    if rank == 0:
        return perm, 0, Z[:, :0], None, None, None, None, Z
    ZQ, _, _ = _dormqr('R', 'N', qr[:, :rank], tau[:rank], Z, max(1, Z.shape[0]))
    Y = ZQ[:, :rank]
    Z_next = ZQ[:, rank:]
    e_p = e[perm]
    if m == rank:
        R = qr[:rank, :rank]
        y, _ = _dtrtrs(R, e_p, lower=0, trans=1)
        return perm, rank, Y, R, None, None, Y @ y, Z_next
    # More rows than rank: L = R1^T = U T, least squares through U (Eq. 2.26, 2.33).
    L = np.triu(qr[:rank, :]).T
    qr2, tau2, _, _ = _dgeqrf(L)
    c, _, _ = _dormqr('L', 'T', qr2, tau2, e_p[:, None], 1)
    y, _ = _dtrtrs(qr2[:rank, :rank], c[:rank, 0], lower=0, trans=0)
    return perm, rank, Y, None, qr2, tau2, Y @ y, Z_next


def solve_ehqp(A: np.ndarray, b: np.ndarray, groups: Sequence[np.ndarray],
               rank_tol: float) -> EHQPSolution:
    """Solve the equality-only hierarchy of the active rows (Eq. 2.29-2.32).

    Args:
        A: (M, n) all rows of the stack, stacked level after level.
        b: (M,) the target of each row (the bound it is held at when active).
        groups: per level, the (m_k,) indices of its active rows into ``A``.
        rank_tol: relative rank tolerance (see the module docstring).

    Returns:
        The optimum, the per-level factors and the final null-space basis.
    """
    n = A.shape[1]
    x = np.zeros(n)
    Z = np.eye(n)
    factors: List[Optional[LevelFactor]] = []
    for rows in groups:
        if rows.size == 0 or Z.shape[1] == 0:
            factors.append(None if rows.size == 0 else LevelFactor(
                rows, 0, np.arange(rows.size), Z[:, :0], None, None, None))
            continue
        A_act = A[rows]
        e = b[rows] - A_act @ x
        perm, rank, Y, R, qr2, tau2, dx, Z_next = _decompose_level(A_act, e, Z, rank_tol)
        factors.append(LevelFactor(rows, rank, perm, Y, R, qr2, tau2))
        if rank:
            x = x + dx
            Z = Z_next
    return EHQPSolution(x, factors, Z)


def level_multipliers(factor: LevelFactor, rho: np.ndarray) -> np.ndarray:
    """Least-norm multipliers of a level's active rows for given Y-components (Eq. 2.37).

    Solves ``(A_j Y_j)^T lam = -rho`` with the smallest ``lam``: ``lam = -U_j L_j^{-T} rho``.

    Args:
        factor: the level's HCOD block (rank r >= 1).
        rho: (r, K) components ``Y_j^T g`` of K gradients.

    Returns:
        (m, K) multipliers, one row per active row of the level in ``factor.rows`` order.
    """
    m = factor.rows.size
    r = factor.rank
    if factor.qr2 is None:
        lam_p, _ = _dtrtrs(factor.R, rho, lower=0, trans=0)
    else:
        z, _ = _dtrtrs(factor.qr2[:r, :r], rho, lower=0, trans=1)
        padded = np.zeros((m, rho.shape[1]))
        padded[:r] = z
        lam_p, _, _ = _dormqr('L', 'N', factor.qr2, factor.tau2, padded, max(1, rho.shape[1]))
    lam = np.empty((m, rho.shape[1]))
    lam[factor.perm] = -lam_p
    return lam


def stack_multipliers(A: np.ndarray, solution: EHQPSolution, residual: np.ndarray,
                      first_level: int) -> List[Optional[np.ndarray]]:
    """Lagrange multipliers of every active row in every problem of the cascade (Eq. 2.35-2.37).

    Problem k (0-based) minimises level k's residual with the levels above held at their
    optimum; problem p is the least-norm tie-break ``min ||x||``. Its gradient
    ``g_k = A_k^T w_k`` (Eq. 2.23: ``lambda_k = w_k``) is explained level by level upwards,
    each level taking the part along its own directions ``Y_j`` (Eq. 2.36) and passing the rest
    on. All problems are processed together as columns of one matrix.

    Args:
        A: (M, n) all rows of the stack.
        solution: the eHQP optimum and factors.
        residual: (M,) ``A x - b`` at the optimum (the active rows' slacks ``w``).
        first_level: levels above it get no multipliers (they hold no active inequality).

    Returns:
        Per level, an (m_k, p + 1) array: column k is the multiplier of the level's active rows
        in problem k (column k of level k is ``w_k``, columns before k are zero); None for
        levels without active rows or above ``first_level``.
    """
    factors = solution.factors
    p = len(factors)
    n = A.shape[1]
    G = np.zeros((n, p + 1))
    G[:, p] = solution.x
    for k in range(first_level, p):
        f = factors[k]
        if f is not None:
            G[:, k] = A[f.rows].T @ residual[f.rows]
    out: List[Optional[np.ndarray]] = [None] * p
    for j in range(p - 1, first_level - 1, -1):
        f = factors[j]
        if f is None:
            continue
        lam = np.zeros((f.rows.size, p + 1))
        lam[:, j] = residual[f.rows]
        if f.rank:
            rho = f.Y.T @ G[:, j + 1:]
            lam_j = level_multipliers(f, rho)
            lam[:, j + 1:] = lam_j
            G[:, j + 1:] += A[f.rows].T @ lam_j
        out[j] = lam
    return out
