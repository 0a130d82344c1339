"""Hierarchical complete orthogonal decomposition and the equality-only HQP (eHQP).

Given the rows currently held as equalities (the active set, stacked level after level) and
their targets, :func:`decompose` factors them (Eq. 2.25-2.28), :func:`primal` returns the
lexicographic least-squares optimum of Eq. 2.16 restricted to those rows (Eq. 2.29-2.32) and
:func:`multipliers` the Lagrange multipliers of every problem of the cascade (Eq. 2.35-2.37).

The decomposition is one Householder QR of the stacked transposed active rows,
``[A_1; ...; A_p]^T``, highest priority first, with the column pivoting restricted to one level
at a time (Sec. 2.4, Eq. 2.40-2.42), kept row-wise as ``W = A_act Q``. After levels 1..k-1 have
used ``r`` reflectors, ``Q = H_1 ... H_r`` and entries ``r:`` of level k's rows of W are the
coordinates of ``A_k Z_{k-1}`` (``Z_{k-1}`` = the last ``n - r`` columns of Q): pivoting on the
largest remaining norm inside level k until it drops to the rank threshold is the
rank-revealing QR of ``(A_k Z_{k-1})^T`` (``dgeqp3``'s choice), giving ``Y_k`` = the next
``r_k`` columns of Q and ``L_k = A_k Y_k`` read off W (lower trapezoidal in pivot order). The
parts of a rank-deficient level's dependent rows left in ``Z_k`` (at most the threshold) are
dropped, as the HCOD does. A level with more rows than rank is solved in least squares through
a second QR ``L_k = U_k T_k`` (Eq. 2.26-2.27, 2.33), which also gives its least-norm
multipliers. Levels that come after the n directions are used up are pure slack.

Rank tolerance: a pivot ``|R_ii|`` counts as rank when it exceeds
``tol = rank_tol * max(1, largest |entry| of the stack's rows)`` (computed by the solver);
with the default ``rank_tol = 1e-9`` a direction is treated as already spent by higher levels
once less than a billionth of the stack's scale of it remains.

Everything is compiled with numba (see :func:`hqp_controller.jit.compiled`) and written as
plain loops over contiguous float64 rows: at these sizes (n <= 50, a few dozen rows) a numpy or
LAPACK call costs more than the arithmetic, and one eHQP with its multipliers is some 60 such
calls.
Array expressions and fancy indexing are avoided too: they cost compile time, not run time.
"""

from typing import Tuple

from hqp_controller.jit import compiled, FLOAT, INDICES, INT, MATRIX, VECTOR
import numpy as np


@compiled(MATRIX, VECTOR, VECTOR, INT, INT, INT, inline=True)
def _reflections(V: np.ndarray, beta: np.ndarray, x: np.ndarray, start: int, stop: int,
                 step: int) -> None:
    """Apply the reflections H_t = I - beta_t v_t v_t^T for t in ``range(start, stop, step)``.

    ``v_t`` is row t of ``V`` (nonzero from column t on); ``x`` is changed in place. A
    reflection with beta_t = 0 is the identity and is skipped.
    """
    n = x.shape[0]
    for t in range(start, stop, step):
        if beta[t] == 0.0:
            continue
        s = 0.0
        for i in range(t, n):
            s += V[t, i] * x[i]
        s *= beta[t]
        for i in range(t, n):
            x[i] -= s * V[t, i]


@compiled(MATRIX, VECTOR, VECTOR, INT, inline=True)
def apply_reflectors(V: np.ndarray, beta: np.ndarray, x: np.ndarray, count: int) -> None:
    """Apply the first ``count`` Householder reflections of Q^T to ``x``, in place.

    Args:
        V: (n, n) reflection vectors, row t nonzero from column t on.
        beta: (n,) their scale factors (H_t = I - beta_t v_t v_t^T).
        x: (n,) the vector, e.g. a row of A_k, in x coordinates on entry.
        count: reflections to apply, in order t = 0 .. count - 1.
    """
    _reflections(V, beta, x, 0, count, 1)


@compiled(MATRIX, VECTOR, INDICES, MATRIX, VECTOR, INDICES, inline=True)
def _active_rows(A: np.ndarray, target: np.ndarray, rows: np.ndarray, W: np.ndarray,
                 b: np.ndarray, order: np.ndarray) -> None:
    """Copy the active ``rows`` of ``A`` (M, n) and their targets into ``W``, ``b``, ``order``."""
    n = A.shape[1]
    for j in range(rows.size):
        b[j] = target[rows[j]]
        order[j] = j
        for i in range(n):
            W[j, i] = A[rows[j], i]


@compiled(MATRIX, VECTOR, INDICES, MATRIX, VECTOR, INT, INT, INT, FLOAT, inline=True)
def _reflect_level(W: np.ndarray, b: np.ndarray, order: np.ndarray, V: np.ndarray,
                   beta: np.ndarray, c: int, m: int, used: int, tol: float) -> int:
    """Rank-revealing Householder QR of one level's rows ``c:c+m`` of W in ``Z_{k-1}``.

    Pivots on the largest remaining norm inside the level (Eq. 2.40-2.42) until it drops to
    ``tol`` or the ``n`` directions are used up; W, b, order (rows swapped), V and beta
    (reflectors ``used`` on) are updated in place.

    Returns:
        The level's rank (the reflectors added).
    """
    n = W.shape[1]
    i = 0
    while i < m and used < n:
        best = -1.0
        pivot = c + i
        for j in range(c + i, c + m):
            s = 0.0
            for t in range(used, n):
                s += W[j, t] * W[j, t]
            if s > best:
                best = s
                pivot = j
        norm = np.sqrt(best)
        if norm <= tol:
            break
        row = c + i
        if pivot != row:
            for t in range(n):
                W[row, t], W[pivot, t] = W[pivot, t], W[row, t]
            b[row], b[pivot] = b[pivot], b[row]
            order[row], order[pivot] = order[pivot], order[row]
        alpha = -norm if W[row, used] >= 0.0 else norm
        for t in range(used, n):
            V[used, t] = W[row, t]
        V[used, used] -= alpha
        vv = 0.0
        for t in range(used, n):
            vv += V[used, t] * V[used, t]
        bt = 2.0 / vv
        beta[used] = bt
        W[row, used] = alpha
        for t in range(used + 1, n):
            W[row, t] = 0.0
        for j in range(row + 1, c + m):
            s = 0.0
            for t in range(used, n):
                s += V[used, t] * W[j, t]
            s *= bt
            for t in range(used, n):
                W[j, t] -= s * V[used, t]
        used += 1
        i += 1
    return i


@compiled(MATRIX, VECTOR, INDICES, INDICES, FLOAT, MATRIX, VECTOR, INDICES, MATRIX, VECTOR,
          INDICES, INDICES, inline=True)
def decompose_into(A: np.ndarray, target: np.ndarray, rows: np.ndarray, counts: np.ndarray,
                   tol: float, W: np.ndarray, b: np.ndarray, order: np.ndarray, V: np.ndarray,
                   beta: np.ndarray, first: np.ndarray, rank: np.ndarray) -> None:
    """:func:`decompose` into the caller's arrays, of the shapes it returns (overwritten).

    The search calls it with views of one workspace: a warm call allocates nothing per
    iteration (some 30 small arrays otherwise, each about as dear as a reflection).
    """
    n = A.shape[1]
    p = counts.size
    _active_rows(A, target, rows, W, b, order)
    V[:, :] = 0.0
    beta[:] = 0.0
    first[:] = 0
    rank[:] = 0
    used = 0
    c = 0
    for k in range(p):
        m = counts[k]
        first[k] = used
        if used < n:
            # Bring the level's rows into Q coordinates: their entries from ``used`` on are
            # A_k Z_{k-1} (Eq. 2.41). Levels after the space is used up are left as they are.
            for j in range(c, c + m):
                apply_reflectors(V, beta, W[j], used)
        i = _reflect_level(W, b, order, V, beta, c, m, used, tol)
        used += i
        rank[k] = i
        # The dependent rows' parts left in Z_k are below the threshold: dropped (Eq. 2.27).
        for j in range(c + i, c + m):
            for t in range(used, n):
                W[j, t] = 0.0
        c += m


@compiled(MATRIX, VECTOR, INDICES, INDICES, FLOAT)
def decompose(A: np.ndarray, target: np.ndarray, rows: np.ndarray, counts: np.ndarray,
              tol: float) -> Tuple[np.ndarray, ...]:
    """Factor the active rows level by level (Eq. 2.25-2.28, 2.40-2.42).

    Allocates its results and calls :func:`decompose_into`.

    Args:
        A: (M, n) all rows of the stack, level after level.
        target: (M,) the value each row is held at when active.
        rows: (Ma,) int64 active rows, level after level.
        counts: (p,) int64 active rows of each level.
        tol: absolute rank threshold (see the module docstring).

    Returns:
        ``(W, b, order, V, beta, first, rank)``: W (Ma, n) the active rows in Q coordinates,
        ``A_act Q`` (zero beyond each level's rank), except those of the levels that start
        with no direction left (``first == n``: pure slack), which are kept as ``A_act``
        (transforming them costs most of the work on a full stack and only their gradient is
        needed, see :func:`multipliers`); b (Ma,) their targets, order (Ma,) the
        index into ``rows`` of each row of W (pivoting permutes within a level), V (n, n) and
        beta (n,) the Householder reflectors of Q (row t: vector t, zero before entry t),
        first (p,) the index of the first direction of each level and rank (p,) its rank.
    """
    n = A.shape[1]
    ma = rows.size
    W = np.empty((ma, n))
    b = np.empty(ma)
    order = np.empty(ma, dtype=np.int64)
    V = np.empty((n, n))
    beta = np.empty(n)
    first = np.empty(counts.size, dtype=np.int64)
    rank = np.empty(counts.size, dtype=np.int64)
    decompose_into(A, target, rows, counts, tol, W, b, order, V, beta, first, rank)
    return W, b, order, V, beta, first, rank


@compiled(MATRIX, INDICES, INDICES, INDICES, MATRIX, MATRIX, VECTOR, inline=True)
def _level_qr(W: np.ndarray, counts: np.ndarray, first: np.ndarray, rank: np.ndarray,
              T: np.ndarray, U: np.ndarray, tau: np.ndarray) -> None:
    """QR ``L_k = U_k T_k`` of every level with more rows than rank (Eq. 2.26-2.27).

    Writes ``T``, ``U`` (Ma, n) and ``tau`` (Ma,): for the level whose rows of W start at c,
    ``T[c:c+r_k, :r_k]`` is upper triangular, ``U[c:c+m_k, t]`` the Householder vector t (zero
    before row c + t) and ``tau[c + t]`` its factor; the other levels leave zeros.
    """
    T[:, :] = 0.0
    U[:, :] = 0.0
    tau[:] = 0.0
    c = 0
    for k in range(counts.size):
        m = counts[k]
        q = rank[k]
        r = first[k]
        if 0 < q < m:
            for a in range(m):
                for t in range(q):
                    T[c + a, t] = W[c + a, r + t]
            for t in range(q):
                s = 0.0
                for a in range(t, m):
                    s += T[c + a, t] * T[c + a, t]
                norm = np.sqrt(s)
                alpha = -norm if T[c + t, t] >= 0.0 else norm
                for a in range(t, m):
                    U[c + a, t] = T[c + a, t]
                U[c + t, t] -= alpha
                vv = 0.0
                for a in range(t, m):
                    vv += U[c + a, t] * U[c + a, t]
                bt = 2.0 / vv if vv > 0.0 else 0.0
                tau[c + t] = bt
                T[c + t, t] = alpha
                for a in range(t + 1, m):
                    T[c + a, t] = 0.0
                for j in range(t + 1, q):
                    s = 0.0
                    for a in range(t, m):
                        s += U[c + a, t] * T[c + a, j]
                    s *= bt
                    for a in range(t, m):
                        T[c + a, j] -= s * U[c + a, t]
        c += m


@compiled(MATRIX, MATRIX, MATRIX, VECTOR, VECTOR, VECTOR, INT, INT, INT, INT, inline=True)
def _level_optimum(W: np.ndarray, T: np.ndarray, U: np.ndarray, tau: np.ndarray,
                   e: np.ndarray, y: np.ndarray, c: int, m: int, q: int, r: int) -> None:
    """Meet one level's residual target ``e[c:c+m]`` with ``y[r:r+q]`` (Eq. 2.29-2.33).

    By a forward substitution with ``L_k`` (full row rank, ``q == m``) or in least squares
    through ``L_k = U_k T_k``; ``e`` is overwritten in the second case.
    """
    if q == m:
        # L_k = W[c:c+q, r:r+q] is lower triangular.
        for a in range(q):
            s = e[c + a]
            for t in range(a):
                s -= W[c + a, r + t] * y[r + t]
            y[r + a] = s / W[c + a, r + a]
        return
    for t in range(q):
        s = 0.0
        for a in range(t, m):
            s += U[c + a, t] * e[c + a]
        s *= tau[c + t]
        for a in range(t, m):
            e[c + a] -= s * U[c + a, t]
    for a in range(q - 1, -1, -1):
        s = e[c + a]
        for t in range(a + 1, q):
            s -= T[c + a, t] * y[r + t]
        y[r + a] = s / T[c + a, a]


@compiled(MATRIX, VECTOR, VECTOR, VECTOR, inline=True)
def _from_q(V: np.ndarray, beta: np.ndarray, y: np.ndarray, x: np.ndarray) -> None:
    """``x = Q y`` (n,): the reflectors of ``V`` (n, n), ``beta`` (n,) applied last to first."""
    n = y.size
    for i in range(n):
        x[i] = y[i]
    _reflections(V, beta, x, n - 1, -1, -1)


@compiled(MATRIX, VECTOR, MATRIX, VECTOR, INDICES, INDICES, INDICES, MATRIX, MATRIX, VECTOR,
          VECTOR, VECTOR, VECTOR, inline=True)
def primal_into(W: np.ndarray, b: np.ndarray, V: np.ndarray, beta: np.ndarray,
                counts: np.ndarray, first: np.ndarray, rank: np.ndarray, T: np.ndarray,
                U: np.ndarray, tau: np.ndarray, y: np.ndarray, e: np.ndarray,
                x: np.ndarray) -> None:
    """:func:`primal` into the caller's ``T``, ``U`` (Ma, n), ``tau`` (Ma,), ``y``, ``x`` (n,).

    ``e`` (Ma,) is scratch space.
    """
    _level_qr(W, counts, first, rank, T, U, tau)
    y[:] = 0.0
    c = 0
    for k in range(counts.size):
        m = counts[k]
        q = rank[k]
        r = first[k]
        if q > 0:
            # Without a direction the level is pure slack (its rows may not be in Q
            # coordinates).
            for j in range(c, c + m):
                s = b[j]
                for t in range(r):
                    s -= W[j, t] * y[t]
                e[j] = s
            _level_optimum(W, T, U, tau, e, y, c, m, q, r)
        c += m
    _from_q(V, beta, y, x)


@compiled(MATRIX, VECTOR, MATRIX, VECTOR, INDICES, INDICES, INDICES)
def primal(W: np.ndarray, b: np.ndarray, V: np.ndarray, beta: np.ndarray, counts: np.ndarray,
           first: np.ndarray, rank: np.ndarray) -> Tuple[np.ndarray, ...]:
    """Lexicographic least-squares optimum of the active rows (Eq. 2.29-2.33).

    Level by level in Q coordinates ``y = Q^T x``: the level's residual target
    ``e_k = b_k - (rows above) y`` is met by :func:`_level_optimum`; ``y`` is zero beyond the
    last direction (``z_{p+1} = 0`` in Eq. 2.29: the least-norm optimum).

    Args:
        W, b, V, beta, first, rank: from :func:`decompose`.
        counts: (p,) active rows of each level.

    Returns:
        ``(x, y, T, U, tau)``: x (n,) the optimum, y (n,) its Q coordinates, and the level QRs
        of :func:`_level_qr` for :func:`multipliers`.
    """
    ma, n = W.shape
    T = np.empty((ma, n))
    U = np.empty((ma, n))
    tau = np.empty(ma)
    y = np.empty(n)
    x = np.empty(n)
    primal_into(W, b, V, beta, counts, first, rank, T, U, tau, y, np.empty(ma), x)
    return x, y, T, U, tau


@compiled(MATRIX, INDICES, MATRIX, VECTOR, INDICES, INDICES, INDICES, VECTOR, MATRIX, MATRIX,
          inline=True)
def _own_gradients(W: np.ndarray, order: np.ndarray, V: np.ndarray, beta: np.ndarray,
                   counts: np.ndarray, first: np.ndarray, rank: np.ndarray,
                   residual: np.ndarray, lam: np.ndarray, G: np.ndarray) -> None:
    """Problem k's multipliers of level k's rows, ``w_k`` (Eq. 2.23), and its gradient.

    Fills ``lam[k]`` at level k's rows and ``G[k] = W_k^T w_k`` (n,) in Q coordinates, for
    every level k (rows kept in x coordinates are transformed, see :func:`decompose`).
    """
    n = W.shape[1]
    c = 0
    for k in range(counts.size):
        height = first[k] + rank[k]
        for j in range(c, c + counts[k]):
            w = residual[order[j]]
            lam[k, j] = w
            for t in range(height):
                G[k, t] += W[j, t] * w
        if first[k] == n:
            apply_reflectors(V, beta, G[k], n)
        c += counts[k]


@compiled(MATRIX, MATRIX, MATRIX, VECTOR, MATRIX, MATRIX, VECTOR, VECTOR, INT, INT, INT, INT,
          INT, inline=True)
def _explain(W: np.ndarray, T: np.ndarray, U: np.ndarray, tau: np.ndarray, lam: np.ndarray,
             G: np.ndarray, z: np.ndarray, u: np.ndarray, col: int, c: int, m: int, q: int,
             r: int) -> None:
    """Level j's least-norm multipliers in problem ``col`` (Eq. 2.36-2.37), passed upwards.

    ``(A_j Y_j)^T lambda = -rho`` for the part ``rho`` of ``G[col]`` along the level's
    directions ``r:r+q``; then ``W_j^T lambda`` is added to ``G[col]`` for the levels above.
    ``z`` (n,) and ``u`` (Ma,) are scratch space.
    """
    if q == m:
        # (A_j Y_j)^T = W[c:c+q, r:r+q]^T is upper triangular.
        for a in range(q - 1, -1, -1):
            s = -G[col, r + a]
            for t in range(a + 1, q):
                s -= W[c + t, r + a] * lam[col, c + t]
            lam[col, c + a] = s / W[c + a, r + a]
    else:
        # (A_j Y_j)^T = T^T U^T: lambda = U [T^-T (-rho); 0].
        for a in range(q):
            s = -G[col, r + a]
            for t in range(a):
                s -= T[c + t, a] * z[t]
            z[a] = s / T[c + a, a]
        for a in range(m):
            u[a] = z[a] if a < q else 0.0
        for t in range(q - 1, -1, -1):
            s = 0.0
            for a in range(t, m):
                s += U[c + a, t] * u[a]
            s *= tau[c + t]
            for a in range(t, m):
                u[a] -= s * U[c + a, t]
        for a in range(m):
            lam[col, c + a] = u[a]
    for jj in range(c, c + m):
        s = lam[col, jj]
        for t in range(r + q):
            G[col, t] += W[jj, t] * s


@compiled(MATRIX, INDICES, MATRIX, VECTOR, INDICES, INDICES, INDICES, VECTOR, MATRIX, MATRIX,
          VECTOR, VECTOR, MATRIX, MATRIX, VECTOR, VECTOR, MATRIX, inline=True)
def multipliers_into(W: np.ndarray, order: np.ndarray, V: np.ndarray, beta: np.ndarray,
                     counts: np.ndarray, first: np.ndarray, rank: np.ndarray, y: np.ndarray,
                     T: np.ndarray, U: np.ndarray, tau: np.ndarray, residual: np.ndarray,
                     lam: np.ndarray, G: np.ndarray, z: np.ndarray, u: np.ndarray,
                     out: np.ndarray) -> None:
    """:func:`multipliers` into the caller's ``out`` (Ma, p + 1).

    ``lam`` (p + 1, Ma), ``G`` (p + 1, n), ``z`` (n,) and ``u`` (Ma,) are scratch space.
    """
    ma, n = W.shape
    p = counts.size
    # Problem-major: lam[k] and G[k] are the multipliers and gradient of problem k.
    lam[:, :] = 0.0
    G[:, :] = 0.0
    _own_gradients(W, order, V, beta, counts, first, rank, residual, lam, G)
    for t in range(n):
        G[p, t] = y[t]
    c = ma
    for j in range(p - 1, -1, -1):
        c -= counts[j]
        if rank[j] == 0:
            continue
        for col in range(j + 1, p + 1):
            _explain(W, T, U, tau, lam, G, z, u, col, c, counts[j], rank[j], first[j])
    for j in range(ma):
        for k in range(p + 1):
            out[order[j], k] = lam[k, j]


@compiled(MATRIX, INDICES, MATRIX, VECTOR, INDICES, INDICES, INDICES, VECTOR, MATRIX, MATRIX,
          VECTOR, VECTOR)
def multipliers(W: np.ndarray, order: np.ndarray, V: np.ndarray, beta: np.ndarray,
                counts: np.ndarray, first: np.ndarray, rank: np.ndarray, y: np.ndarray,
                T: np.ndarray, U: np.ndarray, tau: np.ndarray,
                residual: np.ndarray) -> np.ndarray:
    """Multipliers of the active rows in every problem of the cascade (Eq. 2.35-2.37).

    Problem k (0-based) minimises level k's residual with the levels above held at their
    optimum; problem p is the least-norm tie-break ``min ||x||``. Its gradient, in Q
    coordinates ``W_k^T w_k`` (Eq. 2.23: ``lambda_k = w_k``), or ``y`` for problem p, is
    explained level by level upwards (:func:`_explain`): level j takes the least-norm
    ``lambda`` with ``(A_j Y_j)^T lambda = -rho`` for the part ``rho`` along its own directions
    and passes ``W_j^T lambda`` on to the levels above. All problems are processed together.

    Args:
        W, order, V, beta, first, rank: from :func:`decompose`.
        counts: (p,) active rows of each level.
        y, T, U, tau: from :func:`primal`.
        residual: (Ma,) ``A x - b`` of the active rows (their slacks ``w``), in ``rows`` order.

    Returns:
        (Ma, p + 1) in ``rows`` order: column k holds the multipliers in problem k (column k of
        level k's rows is ``w_k``; columns before a row's level are zero).
    """
    ma, n = W.shape
    p = counts.size
    out = np.empty((ma, p + 1))
    multipliers_into(W, order, V, beta, counts, first, rank, y, T, U, tau, residual,
                     np.empty((p + 1, ma)), np.empty((p + 1, n)), np.empty(n), np.empty(ma),
                     out)
    return out
