"""The active search of Algorithm 1 (Escande et al. 2014), compiled as one call (thesis Sec. 2.3).

:class:`hqp_controller.hqp.HQPSolver` validates the levels and keeps the warm-start memory;
:func:`search` runs the whole search of one call over the stacked rows. Each iteration solves
the equality-only HQP of the rows held at a bound (Eq. 2.25-2.32, :mod:`hqp_controller.hcod`),
then

* inner loop (:func:`_step_to_blocker`): if that optimum violates an inactive row, step towards
  it (Eq. 2.38) up to the first row that blocks (Eq. 2.39) and activate it at the bound it hits
  (rows already violated at the current point block at once, as in Escande's slack form, and
  those of one level are activated together);
* outer loop (:func:`_release`): otherwise compute the Lagrange multipliers of every active
  inequality row in every problem of the cascade (Eq. 2.35-2.37); the first problem in which a
  row's multiplier is non-zero decides (a strictly violated row's own multiplier is its slack,
  Eq. 2.23), and a row whose deciding multiplier has the wrong sign is released.

Anti-cycling: a row is only considered violated beyond ``feasibility_tol`` and a multiplier only
wrong beyond ``dual_tol``; ties go to the highest-priority level, then the row the optimum
violates most, then the lowest row index (Bland's rule); if an active set ever repeats within a
call, the outer loop switches to releasing the lowest-indexed candidate instead of the most
wrong one. The iteration cap is a last resort reported as not converged.

The call takes the levels' ``[A, lower, upper]`` blocks as up to ``MAX_BLOCKS`` separate
arguments (:func:`search_few`: up to ``FEW_BLOCKS``; a stack of more levels is concatenated
first) and writes its results into arrays the caller allocated: concatenating a few small blocks
and boxing the returned arrays cost more than the search of a warm call itself. Inside, every
array is a view of two allocations per call and the helpers are inlined (numba's
``inline='always'``): calls between numba functions are not inlined by LLVM and pass every
array as its fields, and a warm iteration made some 40 of them.
"""

from typing import Tuple

from hqp_controller.hcod import decompose_into, multipliers_into, primal_into
from hqp_controller.jit import (compiled, FLAGS, FLOAT, INDICES, INT, MATRIX, STATUS,
                                STATUS_MATRIX, VECTOR)
import numpy as np

#: Iteration cap of a search without rows to activate; see :class:`hqp.HQPSolver`.
DEFAULT_CAP = 100
#: Level blocks :func:`search` takes as separate arguments.
MAX_BLOCKS = 8
#: Level blocks :func:`search_few` takes: a stack of up to this many levels calls it.
FEW_BLOCKS = 4
_INACTIVE = 0
_UPPER = 1
_LOWER = -1
_EQUALITY = 2
#: What :func:`_ehqp_step` returns when a row blocked the step.
_BLOCKED = -2


@compiled(MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, INT, INDICES, MATRIX,
          VECTOR, VECTOR, INDICES, inline=True)
def _gather(b0: np.ndarray, b1: np.ndarray, b2: np.ndarray, b3: np.ndarray, b4: np.ndarray,
            b5: np.ndarray, b6: np.ndarray, b7: np.ndarray, count: int, ends: np.ndarray,
            A: np.ndarray, lo: np.ndarray, up: np.ndarray, level: np.ndarray) -> float:
    """Stack the first ``count`` blocks (m_k, n + 2) ``[A_k, lower_k, upper_k]``.

    Writes A (M, n), the bounds ``lo``, ``up`` (M,) and the level of each row ``level`` (M,)
    from the cumulative row counts ``ends`` (p,); the width of ``A`` is the number of
    variables (the unused blocks may have any width).

    Returns:
        ``max(1, max |A|)``.
    """
    blocks = (b0, b1, b2, b3, b4, b5, b6, b7)
    n = A.shape[1]
    magnitude = 1.0
    i = 0
    k = 0
    for b in range(count):
        block = blocks[b]
        for r in range(block.shape[0]):
            while ends[k] <= i:
                k += 1
            level[i] = k
            lo[i] = block[r, n]
            up[i] = block[r, n + 1]
            for j in range(n):
                A[i, j] = block[r, j]
                magnitude = max(magnitude, abs(block[r, j]))
            i += 1
    return magnitude


@compiled(VECTOR, VECTOR, inline=True)
def _default_cap(lo: np.ndarray, up: np.ndarray) -> int:
    """Return ``DEFAULT_CAP`` plus two per inequality row with a finite bound.

    A cold search may activate each such row and release it again.
    """
    bounded = 0
    for i in range(lo.size):
        if lo[i] != up[i] and (lo[i] > -np.inf or up[i] < np.inf):
            bounded += 1
    return DEFAULT_CAP + 2 * bounded


@compiled(VECTOR, VECTOR, STATUS, FLOAT, VECTOR, VECTOR, VECTOR, inline=True)
def _start(lo: np.ndarray, up: np.ndarray, status: np.ndarray, feasibility_tol: float,
           target: np.ndarray, ub: np.ndarray, lb: np.ndarray) -> None:
    """Mark the equalities and drop remembered bounds that became infinite (``status``, in place).

    Equalities come from the current bounds, not from memory. Writes ``target``, ``ub``, ``lb``
    (M,): the value each row is held at when active, and the bounds beyond which an inactive row
    counts as violated (infinite for active rows, which never block).
    """
    for i in range(lo.size):
        if lo[i] == up[i]:
            status[i] = _EQUALITY
        elif status[i] == _EQUALITY:
            status[i] = _INACTIVE
        target[i] = lo[i] if status[i] == _LOWER else up[i]
        if np.isinf(target[i]):
            status[i] = _INACTIVE
        ub[i] = up[i] + feasibility_tol if status[i] == _INACTIVE else np.inf
        lb[i] = lo[i] - feasibility_tol if status[i] == _INACTIVE else -np.inf


@compiled(STATUS, INDICES, INDICES, INDICES, inline=True)
def _held(status: np.ndarray, level: np.ndarray, rows: np.ndarray, counts: np.ndarray) -> int:
    """Write the held rows into ``rows`` and their number per level into ``counts``."""
    held = 0
    for k in range(counts.size):
        counts[k] = 0
    for i in range(status.size):
        if status[i] != _INACTIVE:
            rows[held] = i
            held += 1
            counts[level[i]] += 1
    return held


@compiled(VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, INDICES, STATUS, VECTOR, VECTOR,
          VECTOR, VECTOR, inline=True)
def _step_to_blocker(Ax: np.ndarray, Ax_star: np.ndarray, lo: np.ndarray, up: np.ndarray,
                     ub: np.ndarray, lb: np.ndarray, level: np.ndarray, status: np.ndarray,
                     target: np.ndarray, x: np.ndarray, x_star: np.ndarray,
                     taus: np.ndarray) -> bool:
    """Inner loop: step towards ``x_star`` up to the first blocking row (Eq. 2.38-2.39).

    ``x``, ``Ax``, ``status``, ``target``, ``ub`` and ``lb`` are updated in place: the row that
    blocks first is activated at the bound it hits. A row already beyond its bound at the
    current point blocks at once (step 0, as in Escande's slack form); all such rows of the
    deciding level are activated together, which saves one iteration each. Ties go to the
    highest-priority level, then the row the optimum violates most, then the lowest index.
    ``taus`` (M,) is scratch space.

    Returns:
        True when a row blocked (``x_star`` violates an inactive row), False otherwise.
    """
    total = Ax.size
    taus[:] = np.inf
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
          VECTOR, VECTOR, INDICES, STATUS, FLOAT, MATRIX, MATRIX, VECTOR, VECTOR, MATRIX,
          inline=True)
def _release(W: np.ndarray, order: np.ndarray, V: np.ndarray, beta: np.ndarray,
             counts: np.ndarray, first: np.ndarray, rank: np.ndarray, y: np.ndarray,
             T: np.ndarray, U: np.ndarray, tau: np.ndarray, residual: np.ndarray,
             rows: np.ndarray, status: np.ndarray, dual_tol: float, scratch: np.ndarray,
             G: np.ndarray, z: np.ndarray, u: np.ndarray, lam: np.ndarray) -> Tuple[int, int]:
    """Outer loop: the active inequality rows whose deciding multiplier has the wrong sign.

    The first problem of the cascade in which a row's multiplier is non-zero decides (a
    strictly violated row's own multiplier is its slack, Eq. 2.23). ``scratch`` (p + 1, Ma),
    ``G``, ``z``, ``u`` are the scratch space of :func:`hcod.multipliers_into`; ``lam``
    (Ma, p + 1) receives the multipliers.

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
    multipliers_into(W, order, V, beta, counts, first, rank, y, T, U, tau, residual, scratch, G,
                     z, u, lam)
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


@compiled(MATRIX, VECTOR, VECTOR, inline=True)
def _times(A: np.ndarray, x: np.ndarray, Ax: np.ndarray) -> None:
    """``Ax = A x`` (M,), in place."""
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * x[j]
        Ax[i] = s


@compiled(VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, INDICES, VECTOR, inline=True)
def _move_to(x_star: np.ndarray, Ax_star: np.ndarray, x: np.ndarray, Ax: np.ndarray,
             target: np.ndarray, rows: np.ndarray, residual: np.ndarray) -> None:
    """Take the full step (``x = x_star``, ``Ax = Ax_star``); the held ``rows``' residuals."""
    x[:] = x_star
    Ax[:] = Ax_star
    for a in range(rows.size):
        residual[a] = Ax[rows[a]] - target[rows[a]]


@compiled(STATUS_MATRIX, INT, STATUS)
def _repeated(seen: np.ndarray, n_seen: int, status: np.ndarray) -> bool:
    """Whether ``status`` equals one of the first ``n_seen`` rows of ``seen``; record it."""
    same = False
    for past in range(n_seen):
        same = True
        for i in range(status.size):
            if seen[past, i] != status[i]:
                same = False
                break
        if same:
            break
    for i in range(status.size):
        seen[n_seen, i] = status[i]
    return same


@compiled(VECTOR, VECTOR, VECTOR, STATUS, VECTOR, FLAGS, inline=True)
def _finish(Ax: np.ndarray, lo: np.ndarray, up: np.ndarray, status: np.ndarray,
            w: np.ndarray, active: np.ndarray) -> None:
    """Write the slacks ``w = A x - clip(A x, lo, up)`` (M,) and the held rows ``active``."""
    for i in range(Ax.size):
        w[i] = Ax[i] - min(max(Ax[i], lo[i]), up[i])
        active[i] = status[i] != _INACTIVE


@compiled(VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, VECTOR, INDICES, STATUS, VECTOR, VECTOR,
          VECTOR, VECTOR, inline=True)
def _origin_blocked(Ax: np.ndarray, Ax_star: np.ndarray, lo: np.ndarray, up: np.ndarray,
                    ub: np.ndarray, lb: np.ndarray, level: np.ndarray, status: np.ndarray,
                    target: np.ndarray, x: np.ndarray, origin: np.ndarray,
                    taus: np.ndarray) -> bool:
    """Nothing held: the optimum is x = 0 (``Ax_star`` zeroed) unless that violates a row.

    ``origin`` (n,) and ``taus`` (M,) are scratch space.

    Returns:
        Whether a row blocked the step to it (:func:`_step_to_blocker`); otherwise x = 0.
    """
    Ax_star[:] = 0.0
    origin[:] = 0.0
    if _step_to_blocker(Ax, Ax_star, lo, up, ub, lb, level, status, target, x, origin, taus):
        return True
    x[:] = 0.0
    return False


@compiled(INT, INT, INT)
def _iteration_floats(total: int, n: int, p: int) -> int:
    """Floats of the workspace of one eHQP iteration with up to ``total`` rows held."""
    return 3 * total * n + 6 * total + 2 * (p + 1) * total + n * n + (p + 5) * n


@compiled(MATRIX, VECTOR, INDICES, INDICES, FLOAT, FLOAT, VECTOR, VECTOR, VECTOR, VECTOR, VECTOR,
          VECTOR, INDICES, STATUS, VECTOR, VECTOR, INDICES, inline=True)
def _ehqp_step(A: np.ndarray, target: np.ndarray, held_rows: np.ndarray, counts: np.ndarray,
               tol: float, dual_tol: float, Ax: np.ndarray, Ax_star: np.ndarray,
               lo: np.ndarray, up: np.ndarray, ub: np.ndarray, lb: np.ndarray,
               level: np.ndarray, status: np.ndarray, x: np.ndarray, floats: np.ndarray,
               ints: np.ndarray) -> Tuple[int, int]:
    """One iteration with rows held: the eHQP optimum, the step to it, the rows to release.

    Args:
        A, target: the stacked rows and their targets; ``held_rows`` (h,) the held ones,
            ``counts`` (p,) per level.
        tol, dual_tol: the rank tolerance (scaled) and the dual tolerance.
        Ax, Ax_star, lo, up, ub, lb, level, status, x: as for :func:`_step_to_blocker`.
        floats, ints: workspace of at least ``_iteration_floats(M, n, p)`` floats and
            ``M + 2 p`` ints, overwritten: the iteration's arrays are views of it.

    Returns:
        ``(_BLOCKED, _BLOCKED)`` when a row blocked the step (and is now held); otherwise the
        candidates of :func:`_release` (lowest-indexed, most wrong; -1: the optimum is reached).
    """
    n = A.shape[1]
    ma = held_rows.size
    p = counts.size
    total = Ax.size
    at = 0
    W = floats[at:at + ma * n].reshape((ma, n))
    at += ma * n
    T = floats[at:at + ma * n].reshape((ma, n))
    at += ma * n
    U = floats[at:at + ma * n].reshape((ma, n))
    at += ma * n
    V = floats[at:at + n * n].reshape((n, n))
    at += n * n
    lam = floats[at:at + (p + 1) * ma].reshape((p + 1, ma))
    at += (p + 1) * ma
    out = floats[at:at + (p + 1) * ma].reshape((ma, p + 1))
    at += (p + 1) * ma
    G = floats[at:at + (p + 1) * n].reshape((p + 1, n))
    at += (p + 1) * n
    b, tau, e, residual, u = (floats[at:at + ma], floats[at + ma:at + 2 * ma],
                              floats[at + 2 * ma:at + 3 * ma], floats[at + 3 * ma:at + 4 * ma],
                              floats[at + 4 * ma:at + 5 * ma])
    at += 5 * ma
    beta, y, x_star, z = (floats[at:at + n], floats[at + n:at + 2 * n],
                          floats[at + 2 * n:at + 3 * n], floats[at + 3 * n:at + 4 * n])
    at += 4 * n
    taus = floats[at:at + total]
    order, first, rank = ints[:ma], ints[ma:ma + p], ints[ma + p:ma + 2 * p]
    decompose_into(A, target, held_rows, counts, tol, W, b, order, V, beta, first, rank)
    primal_into(W, b, V, beta, counts, first, rank, T, U, tau, y, e, x_star)
    _times(A, x_star, Ax_star)
    if _step_to_blocker(Ax, Ax_star, lo, up, ub, lb, level, status, target, x, x_star, taus):
        return _BLOCKED, _BLOCKED
    _move_to(x_star, Ax_star, x, Ax, target, held_rows, residual)
    return _release(W, order, V, beta, counts, first, rank, y, T, U, tau, residual, held_rows,
                    status, dual_tol, lam, G, z, u, out)


@compiled(MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, MATRIX, INT, INDICES, STATUS,
          INT, FLOAT, FLOAT, FLOAT, VECTOR, VECTOR, FLAGS)
def search(b0: np.ndarray, b1: np.ndarray, b2: np.ndarray, b3: np.ndarray, b4: np.ndarray,
           b5: np.ndarray, b6: np.ndarray, b7: np.ndarray, count: int, ends: np.ndarray,
           status: np.ndarray, max_iterations: int, rank_tol: float, feasibility_tol: float,
           dual_tol: float, x: np.ndarray, w: np.ndarray, active: np.ndarray) -> int:
    """Run the active search of Algorithm 1 on the stacked rows (``status`` updated in place).

    Args:
        b0, b1, b2, b3, b4, b5, b6, b7: the levels' (m_k, n + 2) ``[A_k, lower_k, upper_k]``,
            the first ``count`` of them used, in priority order (one block may hold several
            levels: ``ends`` tells them apart).
        count: blocks used.
        ends: (p,) int64 cumulative row counts of the levels.
        status: (M,) int8 remembered active set (``_INACTIVE``, ``_UPPER``, ``_LOWER``); on
            return the final one, equalities marked ``_EQUALITY``.
        max_iterations: cap on eHQP solves; -1: :func:`_default_cap`.
        rank_tol, feasibility_tol, dual_tol: the tolerances of :class:`hqp.HQPSolver`.
        x: (n,) out: the solution.
        w: (M,) out: the slacks ``A x - clip(A x, lo, up)``.
        active: (M,) out: the rows held at the solution.

    Returns:
        The iterations (eHQP solves) used, negated when the cap stopped the search.
    """
    n = x.size
    p = ends.size
    total = status.size
    # Two allocations for the call: every array of the search is a view of them.
    floats = np.empty(total * n + 7 * total + n + _iteration_floats(total, n, p))
    ints = np.empty(3 * total + 3 * p, dtype=np.int64)
    A = floats[:total * n].reshape((total, n))
    at = total * n
    lo, up, target = floats[at:at + total], floats[at + total:at + 2 * total], floats[
        at + 2 * total:at + 3 * total]
    at += 3 * total
    ub, lb = floats[at:at + total], floats[at + total:at + 2 * total]
    at += 2 * total
    Ax, Ax_star = floats[at:at + total], floats[at + total:at + 2 * total]
    at += 2 * total
    origin = floats[at:at + n]
    work = floats[at + n:]
    level, rows, counts = ints[:total], ints[total:2 * total], ints[2 * total:2 * total + p]
    iteration_ints = ints[2 * total + p:]
    magnitude = _gather(b0, b1, b2, b3, b4, b5, b6, b7, count, ends, A, lo, up, level)
    max_iterations = _default_cap(lo, up) if max_iterations < 0 else max_iterations
    _start(lo, up, status, feasibility_tol, target, ub, lb)
    # x^(0) = 0 (Sec. 2.3): rows the start violates block at once, the others only when the
    # step reaches them, which activates far fewer rows than starting at the first eHQP optimum.
    x[:] = 0.0
    Ax[:] = 0.0
    Ax_star[:] = 0.0
    # The active sets after each release, to detect a cycle (allocated at the first release:
    # most warm calls release nothing).
    seen = np.empty((0, total), dtype=np.int8)
    n_seen, bland = 0, False
    for iteration in range(1, max_iterations + 1):
        held = _held(status, level, rows, counts)
        if held == 0:
            if _origin_blocked(Ax, Ax_star, lo, up, ub, lb, level, status, target, x, origin,
                               work[:total]):
                continue
            _finish(Ax_star, lo, up, status, w, active)
            return iteration
        lowest, best = _ehqp_step(A, target, rows[:held], counts, rank_tol * magnitude,
                                  dual_tol, Ax, Ax_star, lo, up, ub, lb, level, status, x, work,
                                  iteration_ints)
        if lowest == _BLOCKED:
            continue
        row = lowest if bland else best
        if row < 0:
            _finish(Ax, lo, up, status, w, active)
            return iteration
        status[row] = _INACTIVE
        ub[row], lb[row] = up[row] + feasibility_tol, lo[row] - feasibility_tol
        if n_seen == 0:
            seen = np.empty((max_iterations, total), dtype=np.int8)
        bland = _repeated(seen, n_seen, status) or bland
        n_seen += 1
    _finish(Ax, lo, up, status, w, active)
    return -max_iterations


@compiled(MATRIX, MATRIX, MATRIX, MATRIX, INT, INDICES, STATUS, INT, FLOAT, FLOAT, FLOAT, VECTOR,
          VECTOR, FLAGS)
def search_few(b0: np.ndarray, b1: np.ndarray, b2: np.ndarray, b3: np.ndarray, count: int,
               ends: np.ndarray, status: np.ndarray, max_iterations: int, rank_tol: float,
               feasibility_tol: float, dual_tol: float, x: np.ndarray, w: np.ndarray,
               active: np.ndarray) -> int:
    """:func:`search` with up to ``FEW_BLOCKS`` blocks (the arguments are those of ``search``).

    Each array argument of a call from Python costs some 60 ns to unbox: a stack of four
    levels or fewer (most controller stacks, after their unconstrained levels are skipped)
    saves the four unused blocks.
    """
    unused = np.empty((0, 2))
    return search(b0, b1, b2, b3, unused, unused, unused, unused, count, ends, status,
                  max_iterations, rank_tol, feasibility_tol, dual_tol, x, w, active)
