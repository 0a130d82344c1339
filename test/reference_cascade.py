"""Independent reference: the cascade of QPs of Kanoun et al. 2011, solved with DAQP.

Level k is the QP ``min 1/2 ||v||^2`` over ``(x, v)`` subject to
``lower_k <= A_k x - v <= upper_k`` and, for every level j above, ``A_j x - w_j*`` inside
``[lower_j, upper_j]`` with ``w_j*`` the optimal slack found for level j. A final QP
``min 1/2 ||x||^2`` with every level held at its optimal slack picks the least-norm solution.
It shares no code with :mod:`hqp_controller.hqp`.
"""

from typing import List, Sequence, Tuple

import daqp
import numpy as np

_BIG = 1e30
_EQUALITY = 5
# DAQP needs a positive-definite Hessian, the level QPs are only semi-definite in x: they are
# solved by proximal-point passes ``min 1/2 ||v||^2 + eps/2 ||x - x_prev||^2``, each removing
# most of the bias the regularisation left in the one before, until x settles. A small eps
# needs few passes but DAQP sometimes misjudges such problems infeasible; larger ones follow.
_PROX_SCHEDULE = ((1e-8, 6), (1e-6, 40), (1e-4, 200))
_PROX_SETTLED = 1e-11
# Levels above are held at their optimal slack within this margin, so that the rounding of one
# QP's solution cannot make the next one infeasible, and so that duplicated or dependent
# equality rows of a level above never reach DAQP as (singular) equality constraints. Larger
# margins are tried only when DAQP reports the tighter one infeasible.
_HOLD_MARGINS = (1e-10, 1e-9, 1e-8)
_SETTINGS = ({'primal_tol': 1e-11, 'dual_tol': 1e-12}, {'primal_tol': 1e-10}, {})


X_TOL = 1e-6
SLACK_TOL = 1e-7
STRICTLY_BETTER = 1e-9


class ReferenceFailed(RuntimeError):
    """DAQP did not report an optimal solution."""


def _finite(bound: np.ndarray) -> np.ndarray:
    return np.clip(bound, -_BIG, _BIG)


def _solve(H: np.ndarray, f: np.ndarray, C: np.ndarray, lower: np.ndarray,
           upper: np.ndarray) -> Tuple[np.ndarray, int]:
    sense = np.where(lower == upper, _EQUALITY, 0).astype(np.int32)
    flag = 0
    # Tight tolerances first; DAQP occasionally misreports those as infeasible, so fall back.
    for settings in _SETTINGS:
        z, _, flag, info = daqp.solve(H, f, np.ascontiguousarray(C), _finite(upper),
                                      _finite(lower), sense, iter_limit=5000, **settings)
        if flag >= 1:
            return np.asarray(z), int(info['iterations'])
    raise ReferenceFailed(f'daqp exit flag {flag}')


def _level(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, fixed: List[np.ndarray],
           x_start: np.ndarray) -> Tuple[np.ndarray, int]:
    """Minimise one level's violation with the levels above held (``fixed`` = C, lo, up)."""
    n = A.shape[1]
    m = A.shape[0]
    C = np.vstack([np.hstack([A, -np.eye(m)]),
                   np.hstack([fixed[0], np.zeros((fixed[0].shape[0], m))])])
    lo = np.concatenate([lower, fixed[1]])
    up = np.concatenate([upper, fixed[2]])
    for eps, passes in _PROX_SCHEDULE:
        try:
            return _proximal(C, lo, up, n, m, eps, passes, x_start)
        except ReferenceFailed:
            continue
    raise ReferenceFailed('daqp failed for every proximal weight')


def _proximal(C: np.ndarray, lo: np.ndarray, up: np.ndarray, n: int, m: int, eps: float,
              passes: int, x: np.ndarray) -> Tuple[np.ndarray, int]:
    H = np.diag(np.concatenate([np.full(n, eps), np.ones(m)]))
    iterations = 0
    for _ in range(passes):
        f = np.concatenate([-eps * x, np.zeros(m)])
        z, its = _solve(H, f, C, lo, up)
        iterations += its
        settled = np.max(np.abs(z[:n] - x)) < _PROX_SETTLED * (1.0 + np.max(np.abs(x)))
        x = z[:n]
        if settled:
            break
    return x, iterations


def kanoun_cascade(levels: Sequence[Tuple[np.ndarray, np.ndarray, np.ndarray]],
                   n: int) -> Tuple[np.ndarray, List[np.ndarray], int]:
    """Solve a stack by the cascade of QPs.

    Args:
        levels: per level ``(A (m, n), lower (m,), upper (m,))``, highest priority first.
        n: number of variables.

    Returns:
        (x (n,), per-level optimal slacks (m_k,), total DAQP iterations).

    Raises:
        ReferenceFailed: DAQP failed even with the widest holding margin.
    """
    for margin in _HOLD_MARGINS:
        try:
            return _cascade(levels, n, margin)
        except ReferenceFailed:
            continue
    raise ReferenceFailed(f'daqp failed with every holding margin {_HOLD_MARGINS}')


def _cascade(levels: Sequence[Tuple[np.ndarray, np.ndarray, np.ndarray]], n: int,
             margin: float) -> Tuple[np.ndarray, List[np.ndarray], int]:
    fixed = [np.zeros((0, n)), np.zeros(0), np.zeros(0)]
    slacks: List[np.ndarray] = []
    iterations = 0
    x = np.zeros(n)
    for A, lower, upper in levels:
        if A.shape[0] == 0:
            slacks.append(np.zeros(0))
            continue
        x, its = _level(A, lower, upper, fixed, x)
        iterations += its
        # The slack actually reached at x, so the held set contains x whatever DAQP's rounding.
        v = violation(A, lower, upper, x)
        slacks.append(v)
        # Rows the level meets keep their own bounds; only violated rows are held at
        # (bound + slack), widened by the margin.
        widen = np.where(v == 0.0, 0.0, margin)
        fixed = [np.vstack([fixed[0], A]), np.concatenate([fixed[1], lower + v - widen]),
                 np.concatenate([fixed[2], upper + v + widen])]
    if fixed[0].shape[0]:
        x, its = _solve(np.eye(n), np.zeros(n), fixed[0], fixed[1], fixed[2])
        iterations += its
    return x, slacks, iterations


def plain_cascade(levels: Sequence[Tuple[np.ndarray, np.ndarray, np.ndarray]],
                  n: int) -> np.ndarray:
    """Run the cascade as Python HQP packages do: one DAQP QP per level, no refinement.

    Each level QP carries the small weight ``1e-6 ||x||^2`` that makes it strictly convex;
    the levels above are held at their slacks as in :func:`kanoun_cascade`. This is the
    benchmark baseline, not the test reference.

    Args:
        levels: per level ``(A (m, n), lower (m,), upper (m,))``, highest priority first.
        n: number of variables.

    Returns:
        (n,) the last level's solution.

    Raises:
        ReferenceFailed: DAQP did not solve one of the level QPs.
    """
    eps = _PROX_SCHEDULE[1][0]
    margin = _HOLD_MARGINS[1]
    fixed = [np.zeros((0, n)), np.zeros(0), np.zeros(0)]
    x = np.zeros(n)
    for A, lower, upper in levels:
        m = A.shape[0]
        C = np.vstack([np.hstack([A, -np.eye(m)]),
                       np.hstack([fixed[0], np.zeros((fixed[0].shape[0], m))])])
        H = np.diag(np.concatenate([np.full(n, eps), np.ones(m)]))
        z, _ = _solve(H, np.zeros(n + m), C, np.concatenate([lower, fixed[1]]),
                      np.concatenate([upper, fixed[2]]))
        x = z[:n]
        v = z[n:]
        fixed = [np.vstack([fixed[0], A]), np.concatenate([fixed[1], lower + v - margin]),
                 np.concatenate([fixed[2], upper + v + margin])]
    return x


def compare_to_reference(levels: Sequence, x: np.ndarray, x_ref: np.ndarray) -> str:
    """Say how x is worse than the reference, '' when it agrees or is lexicographically no worse.

    Agreement: x to ``X_TOL`` and every level's ``||w_k||`` to ``SLACK_TOL``. Otherwise x must
    be lexicographically no worse: at the first level where the norms differ by more than
    ``SLACK_TOL`` x is the smaller, or x is smaller by ``STRICTLY_BETTER`` (relative) at some
    level before any level where it is larger (that proves the reference inexact there: x's
    slacks are evaluated exactly at x), or all norms agree and x has no larger norm. When none
    of these holds, :func:`certify` decides: the cascade's own holding margins can let it gain
    more than ``SLACK_TOL`` below a level on very sensitive stacks.

    Args:
        levels: objects with ``A`` (m, n), ``lower``, ``upper`` (m,) and ``name``.
        x: (n,) the solution under test.
        x_ref: (n,) the reference solution.

    Returns:
        '' or a description of the disagreement.
    """
    mine = [np.linalg.norm(violation(lv.A, lv.lower, lv.upper, x)) for lv in levels]
    ref = [np.linalg.norm(violation(lv.A, lv.lower, lv.upper, x_ref)) for lv in levels]
    problem = ''
    for k, (a, b) in enumerate(zip(mine, ref)):
        if a < b - STRICTLY_BETTER * (1.0 + b):
            return ''
        if a > b + SLACK_TOL:
            problem = f'level {k} ({levels[k].name}): ||w|| {a:.10g} > reference {b:.10g}'
            break
    if not problem:
        if np.max(np.abs(x - x_ref), initial=0.0) <= X_TOL:
            return ''
        if np.linalg.norm(x) <= np.linalg.norm(x_ref) + SLACK_TOL:
            return ''
        problem = (f'x differs by {np.max(np.abs(x - x_ref)):.3g} with a larger norm '
                   f'{np.linalg.norm(x):.10g} > {np.linalg.norm(x_ref):.10g}')
    failure = certify(levels, x)
    return f'{problem}; {failure}' if failure else ''


def certify(levels: Sequence, x: np.ndarray) -> str:
    """Check the lexicographic optimality of x level by level with DAQP.

    For each level k, the reference QP minimises level k's violation with every level above
    held exactly at the slack x has there; x is certified when no level can be improved by
    more than ``SLACK_TOL`` and no smaller x keeps every level at x's slacks.

    Args:
        levels: objects with ``A`` (m, n), ``lower``, ``upper`` (m,) and ``name``.
        x: (n,) the solution under test.

    Returns:
        '' when certified, else what could be improved.
    """
    n = x.size
    fixed = [np.zeros((0, n)), np.zeros(0), np.zeros(0)]
    for k, lv in enumerate(levels):
        mine = violation(lv.A, lv.lower, lv.upper, x)
        if lv.A.shape[0]:
            try:
                better, _ = _level(lv.A, lv.lower, lv.upper, fixed, x)
            except ReferenceFailed:
                return f'certificate: DAQP failed on level {k}'
            reached = violation(lv.A, lv.lower, lv.upper, better)
            gain = np.linalg.norm(mine) - np.linalg.norm(reached)
            if gain > SLACK_TOL:
                return f'certificate: level {k} ({lv.name}) can be lowered by {gain:.3g}'
        fixed = [np.vstack([fixed[0], lv.A]), np.concatenate([fixed[1], lv.lower + mine]),
                 np.concatenate([fixed[2], lv.upper + mine])]
    try:
        smallest, _ = _solve(np.eye(n), np.zeros(n), fixed[0], fixed[1], fixed[2])
    except ReferenceFailed:
        return 'certificate: DAQP failed on the least-norm problem'
    if np.linalg.norm(x) > np.linalg.norm(smallest) + SLACK_TOL:
        return f'certificate: a smaller x exists ({np.linalg.norm(smallest):.10g})'
    return ''


def violation(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Slack ``A x - clip(A x, lower, upper)`` of one level at ``x``, (m,)."""
    Ax = A @ x
    return Ax - np.clip(Ax, lower, upper)
