"""Tests of the HQP solver against independent references (issue 2)."""

import os
import subprocess
import sys
from typing import List, Sequence

from hqp_controller.hcod import decompose, multipliers, primal
from hqp_controller.hqp import HQPSolver, Level
from hqp_controller.jit import compiled
import numpy as np
import pytest
from random_stacks import BENCH_SHAPES, FAMILIES, SlowlyVaryingStack
from reference_cascade import compare_to_reference, kanoun_cascade, ReferenceFailed

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIZES = (6, 7, 12, 30)
# 6 families x 4 sizes x 16 seeds = 384 random stacks against the reference.
SEEDS_PER_CASE = 16


def _as_tuples(levels: Sequence[Level]):
    return [(lv.A, lv.lower, lv.upper) for lv in levels]


@pytest.mark.parametrize('n', SIZES)
@pytest.mark.parametrize('family', sorted(FAMILIES))
def test_matches_kanoun_cascade(family: str, n: int) -> None:
    """Random stacks of every family agree with the cascade of QPs solved by DAQP."""
    disagreements = []
    compared = 0
    for seed in range(SEEDS_PER_CASE):
        levels = FAMILIES[family](np.random.default_rng([seed, n]), n)
        result = HQPSolver(n, max_iterations=1000).solve(levels)
        assert result.converged, f'seed {seed}: no convergence in {result.iterations}'
        try:
            x_ref, _, _ = kanoun_cascade(_as_tuples(levels), n)
        except ReferenceFailed:
            continue
        compared += 1
        problem = compare_to_reference(levels, result.x, x_ref)
        if problem:
            disagreements.append(f'seed {seed}: {problem}')
    assert not disagreements, '\n'.join(disagreements)
    # The reference may fail on a rare degenerate stack; it must not fail often.
    assert compared >= SEEDS_PER_CASE - 2


@pytest.mark.parametrize('seed', range(4))
def test_reference_comparison_rejects_wrong_solutions(seed: int) -> None:
    """The comparator (and its certificate) flags solutions that are lexicographically worse."""
    n = 7
    levels = FAMILIES['thesis'](np.random.default_rng([seed, 77]), n)
    x_ref, _, _ = kanoun_cascade(_as_tuples(levels), n)
    # Optimal for the stack without its box: violates the box, which the optimum does not.
    no_box = HQPSolver(n).solve(levels[1:]).x
    assert compare_to_reference(levels, no_box, x_ref) != ''
    # Lower priorities first: optimal for the reversed stack, not for this one.
    reversed_order = HQPSolver(n).solve(levels[::-1]).x
    assert compare_to_reference(levels, reversed_order, x_ref) != ''


def _pinv(M: np.ndarray, scale: float) -> np.ndarray:
    """Pseudo-inverse dropping singular values below 1e-9 * scale (absolute, not relative)."""
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    keep = s > 1e-9 * scale
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def _closed_form(levels: Sequence[Level], n: int) -> np.ndarray:
    """Eq. 2.12: x_p = sum_k Z_{k-1} (A_k Z_{k-1})^+ (b_k - A_k x_{k-1}), SVD null spaces."""
    x = np.zeros(n)
    Z = np.eye(n)
    stacked = np.zeros((0, n))
    for lv in levels:
        scale = max(1.0, np.abs(lv.A).max())
        x = x + Z @ _pinv(lv.A @ Z, scale) @ (lv.lower - lv.A @ x)
        stacked = np.vstack([stacked, lv.A / scale])
        _, s, Vt = np.linalg.svd(stacked)
        rank = int(np.count_nonzero(s > 1e-9))
        Z = Vt[rank:].T
    return x


@pytest.mark.parametrize('seed', range(40))
def test_equality_only_matches_closed_form(seed: int) -> None:
    """Equality-only stacks (rank-deficient, duplicated, over-determined) give Eq. 2.12."""
    rng = np.random.default_rng(seed)
    n = int(rng.choice([3, 6, 7, 12, 30]))
    levels = []
    for k in range(int(rng.integers(1, 5))):
        m = int(rng.integers(1, n + 2))
        r = int(rng.integers(1, min(m, n) + 1))
        A = rng.normal(size=(m, r)) @ rng.normal(size=(r, n))
        if m > 1 and rng.random() < 0.5:
            A[-1] = A[0]
        levels.append(Level.equality(A, rng.normal(size=m), name=f'eq{k}'))
    result = HQPSolver(n).solve(levels)
    expected = _closed_form(levels, n)
    assert result.converged and result.iterations == 1
    np.testing.assert_allclose(result.x, expected, atol=1e-8 * (1 + np.abs(expected).max()))


@pytest.mark.parametrize('seed', range(30))
def test_ehqp_optimum_and_multipliers(seed: int) -> None:
    """The HCOD eHQP gives Eq. 2.12 and multipliers that cancel every problem's gradient.

    Stationarity of problem k of the cascade (Eq. 2.35-2.37): ``A_k^T w_k`` (``x`` for the
    least-norm problem p) plus ``A_j^T lambda_j`` of the levels above is zero, with
    ``lambda_k = w_k`` and no multiplier on the levels below; levels are full rank,
    rank-deficient, duplicated, over-determined or empty.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.choice([3, 6, 7, 12]))
    counts = rng.integers(0, n + 3, size=int(rng.integers(1, 5)))
    blocks = []
    for m in counts:
        rank = int(rng.integers(1, n + 1)) if seed % 3 == 0 else n
        blocks.append(rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n)))
    A = np.vstack(blocks)
    if seed % 5 == 0 and A.shape[0] > 1:
        A[-1] = A[0]
    target = rng.normal(size=A.shape[0])
    rows = np.arange(A.shape[0])
    W, b, order, V, beta, first, rank = decompose(A, target, rows, counts, 1e-9)
    x, y, T, U, tau = primal(W, b, V, beta, counts, first, rank)
    level = np.repeat(np.arange(counts.size), counts)
    levels = [Level.equality(A[level == k], target[level == k], name=f'eq{k}')
              for k in range(counts.size) if counts[k]]
    np.testing.assert_allclose(x, _closed_form(levels, n), atol=1e-8)
    residual = A @ x - target
    lam = multipliers(W, order, V, beta, counts, first, rank, y, T, U, tau, residual)
    assert lam.shape == (A.shape[0], counts.size + 1)
    for k in range(counts.size + 1):
        held = level <= k
        gradient = A[held].T @ lam[held, k] + (x if k == counts.size else 0.0)
        np.testing.assert_allclose(gradient, 0.0, atol=1e-8)
        assert not lam[~held, k].any()
        if k < counts.size:
            np.testing.assert_array_equal(lam[level == k, k], residual[level == k])


@pytest.mark.parametrize('shape', sorted(BENCH_SHAPES))
def test_warm_start_matches_cold_and_needs_about_one_iteration(shape: str) -> None:
    """Along slowly varying problems warm results equal cold ones in ~1 iteration."""
    spec = dict(BENCH_SHAPES[shape])
    n = spec.pop('n')
    warm = HQPSolver(n)
    warm_iterations = []
    cold_iterations = []
    for trajectory in range(3):
        stack = SlowlyVaryingStack(np.random.default_rng([trajectory, n]), n, **spec)
        warm.reset()
        for step in range(60):
            levels = stack.at(step)
            w = warm.solve(levels)
            c = HQPSolver(n).solve(levels)
            assert w.converged and c.converged
            np.testing.assert_allclose(w.x, c.x, atol=1e-9)
            if step:
                warm_iterations.append(w.iterations)
            cold_iterations.append(c.iterations)
    assert np.mean(warm_iterations) <= 1.5
    assert np.mean(warm_iterations) < np.mean(cold_iterations)


def test_warm_start_survives_rows_appearing_reordering_and_vanishing() -> None:
    """A level whose rows change between calls still gets the cold-start optimum."""
    rng = np.random.default_rng(7)
    n = 6
    solver = HQPSolver(n)
    box = Level.inequality(np.eye(n), -np.full(n, 0.5), np.full(n, 0.5), name='box')
    J = rng.normal(size=(10, n))
    d = rng.uniform(-0.3, 0.1, 10)
    posture = Level.equality(np.eye(n), rng.normal(size=n) * 2, name='posture')
    for call in range(30):
        rows = rng.permutation(10)[: int(rng.integers(0, 11))]
        avoid = Level.inequality(J[rows], np.full(rows.size, -np.inf), d[rows], name='avoid')
        levels = [box, avoid, posture]
        warm = solver.solve(levels)
        cold = HQPSolver(n).solve(levels)
        assert warm.converged
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-9)


def test_reset_forgets_the_active_set() -> None:
    """After reset() the solver behaves exactly like a new one."""
    spec = dict(BENCH_SHAPES['b'])
    n = spec.pop('n')
    stack = SlowlyVaryingStack(np.random.default_rng(3), n, **spec)
    solver = HQPSolver(n)
    for step in range(20):
        solver.solve(stack.at(step))
    solver.reset()
    again = solver.solve(stack.at(20))
    fresh = HQPSolver(n).solve(stack.at(20))
    assert again.iterations == fresh.iterations
    np.testing.assert_array_equal(again.x, fresh.x)


def _degenerate_stack(rng: np.random.Generator, n: int) -> List[Level]:
    """Many rows tight at one vertex, duplicated, plus a target pulling through them."""
    vertex = rng.normal(size=n) * 0.2
    G = rng.normal(size=(4 * n, n))
    G = np.vstack([G, G[: n]])
    bound = G @ vertex
    return [
        Level.inequality(G, np.full(G.shape[0], -np.inf), bound, name='fan'),
        Level.inequality(np.eye(n), vertex - 0.1, vertex + 0.1, name='box'),
        Level.equality(np.eye(n), vertex + rng.normal(size=n) * 3, name='posture'),
    ]


@pytest.mark.parametrize('seed', range(12))
def test_degenerate_vertices_do_not_cycle(seed: int) -> None:
    """Degenerate stacks (many tight rows, duplicates) converge and match the reference."""
    n = (6, 7, 12)[seed % 3]
    levels = _degenerate_stack(np.random.default_rng(seed), n)
    result = HQPSolver(n).solve(levels)
    assert result.converged, f'no convergence in {result.iterations} iterations'
    x_ref, _, _ = kanoun_cascade(_as_tuples(levels), n)
    assert compare_to_reference(levels, result.x, x_ref) == ''


@pytest.mark.parametrize('shape', sorted(BENCH_SHAPES))
def test_benchmark_shapes_converge_cold_within_default_cap(shape: str) -> None:
    """Cold starts on the benchmark shapes converge within the default iteration cap."""
    spec = dict(BENCH_SHAPES[shape])
    n = spec.pop('n')
    for trajectory in range(10):
        stack = SlowlyVaryingStack(np.random.default_rng([trajectory, 99]), n, **spec)
        result = HQPSolver(n).solve(stack.at(0))
        assert result.converged


def test_iteration_cap_reports_not_converged() -> None:
    """Hitting max_iterations returns converged=False with the cap as iteration count."""
    n = 6
    levels = _degenerate_stack(np.random.default_rng(0), n)
    full = HQPSolver(n).solve(levels)
    assert full.converged and full.iterations > 2
    capped = HQPSolver(n, max_iterations=2).solve(levels)
    assert not capped.converged
    assert capped.iterations == 2


@pytest.mark.parametrize('target, bound, expected', [(5.0, 1.0, 1.0), (-5.0, -2.0, -2.0)])
def test_two_sided_row_activates_at_the_bound_it_hits(target: float, bound: float,
                                                      expected: float) -> None:
    """A two-sided row is held at whichever of its bounds the optimum presses on."""
    A = np.array([[1.0, 1.0]])
    levels = [Level.inequality(A, [-2.0], [1.0], name='sum'),
              Level.equality(np.eye(2), [target, target], name='posture')]
    result = HQPSolver(2).solve(levels)
    assert result.active[0].tolist() == [True]
    assert A[0] @ result.x == pytest.approx(expected, abs=1e-12)
    assert result.slack[0][0] == pytest.approx(0.0, abs=1e-12)


def test_infeasible_level_keeps_least_squares_violation_and_lower_levels_respect_it() -> None:
    """Conflicting rows share the violation; a lower level cannot trade it away."""
    levels = [
        Level.inequality(np.array([[1.0, 0.0], [1.0, 0.0]]), [-np.inf, 2.0], [1.0, np.inf],
                         name='conflict'),
        Level.equality(np.eye(2), [0.0, 3.0], name='posture'),
    ]
    result = HQPSolver(2).solve(levels)
    np.testing.assert_allclose(result.x, [1.5, 3.0], atol=1e-12)
    np.testing.assert_allclose(result.slack[0], [0.5, -0.5], atol=1e-12)
    assert result.slack_norms[0] == pytest.approx(np.sqrt(0.5))


def test_no_full_rank_level_returns_least_norm_solution() -> None:
    """Without a final full-rank level the least-norm optimum is returned."""
    rng = np.random.default_rng(11)
    n = 7
    A = rng.normal(size=(3, n))
    b = rng.normal(size=3)
    result = HQPSolver(n).solve([Level.equality(A, b, name='task')])
    np.testing.assert_allclose(result.x, np.linalg.pinv(A) @ b, atol=1e-10)


def test_empty_zero_and_duplicate_rows() -> None:
    """Empty levels, zero rows and duplicate rows are handled and reported consistently."""
    n = 3
    levels = [
        Level(np.zeros((0, n)), [], [], name='empty'),
        Level(np.zeros((2, n)), [1.0, -np.inf], [1.0, np.inf], name='zero'),
        Level.inequality(np.array([[1.0, 0, 0], [1.0, 0, 0]]), [-np.inf, -np.inf], [0.5, 0.5],
                         name='duplicates'),
        Level.equality(np.eye(n), [1.0, 2.0, 3.0], name='posture'),
    ]
    result = HQPSolver(n).solve(levels)
    assert result.converged
    np.testing.assert_allclose(result.x, [0.5, 2.0, 3.0], atol=1e-12)
    assert result.slack[0].shape == (0,) and result.active[0].shape == (0,)
    np.testing.assert_allclose(result.slack[1], [-1.0, 0.0])
    assert result.names == ['empty', 'zero', 'duplicates', 'posture']


def test_slack_is_distance_outside_the_bounds() -> None:
    """res.slack is A x - clip(A x, lower, upper) and res.active marks held rows."""
    n = 12
    levels = FAMILIES['thesis'](np.random.default_rng(5), n)
    result = HQPSolver(n).solve(levels)
    for lv, w, active in zip(levels, result.slack, result.active):
        Ax = lv.A @ result.x
        np.testing.assert_allclose(w, Ax - np.clip(Ax, lv.lower, lv.upper), atol=1e-12)
        held = np.minimum(np.abs(Ax - lv.lower), np.abs(Ax - lv.upper))
        assert np.all((held[active] < 1e-8) | (np.abs(w[active]) > 0))


@pytest.mark.parametrize('seed', range(3))
def test_fifty_variables(seed: int) -> None:
    """Stacks with n = 50 variables agree with the reference."""
    n = 50
    levels = FAMILIES['thesis'](np.random.default_rng(seed), n)
    result = HQPSolver(n, max_iterations=1000).solve(levels)
    assert result.converged
    x_ref, _, _ = kanoun_cascade(_as_tuples(levels), n)
    assert compare_to_reference(levels, result.x, x_ref) == ''


@pytest.mark.parametrize('make, message', [
    (lambda: Level(np.eye(2), [0.0], [1.0, 1.0], name='track'), "level 'track'"),
    (lambda: Level(np.eye(2), [0.0, 2.0], [1.0, 1.0], name='box'),
     "level 'box' row 1: lower bound exceeds upper bound"),
    (lambda: Level(np.eye(2), [0.0, np.nan], [1.0, 1.0], name='box'),
     "level 'box' row 1: lower bound is NaN"),
    (lambda: Level(np.eye(2), [0.0, 0.0], [np.nan, 1.0], name='box'),
     "level 'box' row 0: upper bound is NaN"),
    (lambda: Level(np.array([[1.0, 0.0], [np.nan, 0.0]]), [0, 0], [1, 1], name='jac'),
     "level 'jac' row 1"),
    (lambda: Level(np.array([[np.inf, 0.0]]), [0], [1], name='jac'), "level 'jac' row 0"),
    (lambda: Level(np.ones(3), [0], [1], name='flat'), "level 'flat'"),
    (lambda: Level.equality(np.eye(2), [np.inf, 0.0], name='goal'), "level 'goal' row 0"),
    (lambda: HQPSolver(3).solve([Level(np.eye(2), [0, 0], [1, 1], name='small')]),
     "level 'small' (index 0): A has 2 columns, the solver has n=3"),
])
def test_bad_input_raises_value_error_naming_level_and_row(make, message: str) -> None:
    """Bad input raises a ValueError that names the level (and row)."""
    with pytest.raises(ValueError, match=message.replace('(', r'\(').replace(')', r'\)')):
        make()


def test_fresh_process_imports_and_solves() -> None:
    """A new interpreter imports the solver and solves (compiled kernels load or compile)."""
    code = ('import numpy as np\n'
            'from hqp_controller.hqp import HQPSolver, Level\n'
            'box = Level.inequality(np.eye(2), [-1.0, -1.0], [1.0, 1.0], name="box")\n'
            'goal = Level.equality(np.eye(2), [3.0, 0.5], name="goal")\n'
            'print(HQPSolver(2).solve([box, goal]).x.tolist())\n')
    env = {key: value for key, value in os.environ.items() if not key.startswith('NUMBA_')}
    env['PYTHONPATH'] = ROOT
    done = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '[1.0, 0.5]'


def test_kernels_compile_where_numba_cannot_cache() -> None:
    """Without a cache location (here: source from a string) compiled() still compiles."""
    namespace: dict = {}
    exec('def double(v):\n    return 2.0 * v\n', namespace)
    assert compiled('f')(namespace['double'])(1.5) == 3.0
