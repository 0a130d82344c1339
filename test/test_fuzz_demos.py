"""Demonstrations too sparse for their basis functions are refused, not learned into nonsense.

A fit of ``n_basis`` weights to a few samples leaves the weights between the samples free: three
samples of a straight line learned with 100 basis functions gave targets at 1e14 m/s and a goal
error of 1e5 m. The generator now needs ``MIN_SAMPLES_PER_BASIS`` samples per basis function;
at that density the same line is learned into targets as slow as the line itself.
"""

from typing import Any

from dmp_generator.generator import Generator, GeneratorConfig
from dmp_generator.generator_config import MIN_SAMPLES_PER_BASIS
import numpy as np
import pytest

START = np.array([0.53, 0.57, -0.47])
GOAL = START + np.array([-0.2, 0.2, 0.1])


def _line(tmp_path: Any, samples: int) -> str:
    """Write a straight line of 0.2 m in 1 s (0.2 m/s) with ``samples`` rows; return the path."""
    t = np.linspace(0.0, 1.0, samples)
    path = str(tmp_path / f'line_{samples}.csv')
    np.savetxt(path, np.column_stack((t, 0.2 * t, np.zeros_like(t), np.zeros_like(t))),
               delimiter=',')
    return path


@pytest.mark.parametrize('samples', [3, 10, 199])
def test_a_demonstration_sparser_than_its_basis_is_refused_with_the_way_out(
        tmp_path: Any, samples: int) -> None:
    with pytest.raises(ValueError, match=f'has {samples} samples, fewer than '
                       f'{MIN_SAMPLES_PER_BASIS} per basis function .100.: record or resample'):
        Generator(GeneratorConfig.from_dict({'demo': 'csv', 'demo_path': _line(tmp_path, samples),
                                             'n_basis': 100}))


def test_at_the_needed_density_a_line_is_learned_into_slow_targets(tmp_path: Any) -> None:
    generator = Generator(GeneratorConfig.from_dict({
        'demo': 'csv', 'demo_path': _line(tmp_path, MIN_SAMPLES_PER_BASIS * 100), 'n_basis': 100,
        'tau': 2.0}))
    generator.set_goal(GOAL, START)
    speeds = []
    for k in range(400):
        position, velocity, _ = generator.step(None, 0.01 * k)
        assert np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))
        speeds.append(float(np.linalg.norm(velocity)))
    # 0.3 m in tau = 2 s: well under 1 m/s (the sparse fit reached 1e14 m/s).
    assert max(speeds) < 1.0
    assert np.linalg.norm(position - GOAL) < 0.01
