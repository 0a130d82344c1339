"""Cold solves converge with the default cap, and warm starts are kept per stack position."""

from hqp_controller.hqp import DEFAULT_CAP, HQPSolver, Level
import numpy as np
import pytest
from random_stacks import SlowlyVaryingStack

# (n, box rows, avoidance rows, tracking rows): the benchmark's shapes (c) scaled up to n = 60,
# where a fixed cap of 100 iterations stopped cold searches before optimality.
COLD_SHAPES = [(6, 6, 6, 3), (6, 18, 14, 3), (30, 30, 20, 12), (45, 45, 30, 18),
               (60, 60, 40, 24)]


@pytest.mark.parametrize('n, box, avoidance, tracking', COLD_SHAPES)
def test_cold_solves_converge_with_the_default_cap(n: int, box: int, avoidance: int,
                                                   tracking: int) -> None:
    """First solves of random stacks up to n = 60 reach the optimum within the default cap."""
    iterations = []
    for trajectory in range(20):
        stack = SlowlyVaryingStack(np.random.default_rng([trajectory, 7]), n, box, avoidance,
                                   tracking)
        levels = stack.at(0)
        result = HQPSolver(n).solve(levels)
        reference = HQPSolver(n, max_iterations=100000).solve(levels)
        assert result.converged
        assert reference.converged
        np.testing.assert_allclose(result.x, reference.x, atol=1e-9)
        iterations.append(result.iterations)
    if n == 60:
        # The shape that needs the scaled cap: a fixed 100 would not have been enough.
        assert max(iterations) > DEFAULT_CAP


def test_an_explicit_cap_is_still_a_hard_limit() -> None:
    """max_iterations given explicitly stops the search there, as before."""
    stack = SlowlyVaryingStack(np.random.default_rng([0, 17, 60]), 60, 60, 40, 24)
    result = HQPSolver(60, max_iterations=5).solve(stack.at(0))
    assert not result.converged
    assert result.iterations == 5


def test_levels_with_the_default_name_keep_separate_warm_starts() -> None:
    """Two same-sized levels left at the default name are keyed apart, by their position.

    The upper box binds the first coordinate from above, the lower one (same size, same default
    name) the second from below; each warm solve starts from its own level's active set and
    needs a single iteration, with the cold result.
    """
    n = 3
    solver = HQPSolver(n)
    for step in range(20):
        drift = 0.01 * step
        levels = [Level(np.eye(n), [-1.0, -1.0, -1.0], [0.5 + drift, 1.0, 1.0]),
                  Level(np.eye(n), [-1.0, 0.4 + drift, -1.0], [1.0, 1.0, 1.0]),
                  Level.equality(np.eye(n), [2.0, -2.0, 0.0])]
        warm = solver.solve(levels)
        cold = HQPSolver(n).solve(levels)
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-12)
        np.testing.assert_allclose(warm.x, [0.5 + drift, 0.4 + drift, 0.0], atol=1e-12)
        if step:
            assert warm.iterations == 1
    assert len(set(solver.warm_start_keys)) == 3
