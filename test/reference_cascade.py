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
# DAQP needs a positive-definite Hessian: a small weight on x keeps the level QPs strictly
# convex (1e-12 makes them too ill-conditioned for DAQP's tolerances) while moving their slack
# by far less than the tests' tolerances.
_X_WEIGHT = 1e-8
# Levels above are held at their optimal slack within this margin, so that the rounding of one
# QP's solution cannot make the next one infeasible.
_HOLD_MARGIN = 1e-9
_SETTINGS = ({'primal_tol': 1e-10, 'dual_tol': 1e-12}, {'primal_tol': 1e-10}, {})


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


def kanoun_cascade(levels: Sequence[Tuple[np.ndarray, np.ndarray, np.ndarray]],
                   n: int) -> Tuple[np.ndarray, List[np.ndarray], int]:
    """Solve a stack by the cascade of QPs.

    Args:
        levels: per level ``(A (m, n), lower (m,), upper (m,))``, highest priority first.
        n: number of variables.

    Returns:
        (x (n,), per-level optimal slacks (m_k,), total DAQP iterations).
    """
    fixed_rows: List[np.ndarray] = []
    fixed_lower: List[np.ndarray] = []
    fixed_upper: List[np.ndarray] = []
    slacks: List[np.ndarray] = []
    iterations = 0
    for A, lower, upper in levels:
        m = A.shape[0]
        if m == 0:
            slacks.append(np.zeros(0))
            continue
        C = [np.hstack([A, -np.eye(m)])]
        lo = [lower]
        up = [upper]
        for R, rl, ru in zip(fixed_rows, fixed_lower, fixed_upper):
            C.append(np.hstack([R, np.zeros((R.shape[0], m))]))
            lo.append(rl)
            up.append(ru)
        H = np.diag(np.concatenate([np.full(n, _X_WEIGHT), np.ones(m)]))
        z, its = _solve(H, np.zeros(n + m), np.vstack(C), np.concatenate(lo), np.concatenate(up))
        iterations += its
        v = z[n:]
        slacks.append(v)
        fixed_rows.append(A)
        equal = lower == upper
        fixed_lower.append(np.where(equal, lower + v, lower + v - _HOLD_MARGIN))
        fixed_upper.append(np.where(equal, upper + v, upper + v + _HOLD_MARGIN))
    if fixed_rows:
        C = np.vstack(fixed_rows)
        x, its = _solve(np.eye(n), np.zeros(n), C, np.concatenate(fixed_lower),
                        np.concatenate(fixed_upper))
        iterations += its
    else:
        x = np.zeros(n)
    return x, slacks, iterations


def violation(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Slack ``A x - clip(A x, lower, upper)`` of one level at ``x``, (m,)."""
    Ax = A @ x
    return Ax - np.clip(Ax, lower, upper)
