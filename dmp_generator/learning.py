"""Learning DMP weights from a demonstration by linear least squares (Eq. 5.10 - 5.15).

Two fits, both linear least squares in the weights w, one factorisation shared by all axes:

* ``forcing`` (the thesis, §5.2): solve the transformation system for the forcing term the
  demonstration needs at each sample (Eq. 5.10 for 5.1, Eq. 5.15 for 5.7; the same algebra for
  5.5 and 5.9) and regress the basis onto it (Eq. 5.11, 5.12, 5.14). Exact for a demonstration
  that starts and ends at rest, such as minimum jerk (Eq. 5.16).
* ``trajectory``: the DMP rollout from y0 *at rest* is affine in w, so the weights can minimise
  the position error of the integrated rollout itself against the demonstration, followed by a
  rest at the goal for ``settle`` tau. The ellipsoid arc (Eq. 5.17) starts and ends moving
  (0.16 m/s); a DMP released from rest lags it by centimetres (19 mm RMS) and, learned by the
  forcing fit, overshoots its goal by 17 cm after tau. This fit trades those errors off in the
  least-squares sense (1.2 mm RMS, within 7.3 mm of the goal after tau). Its model of the
  rollout is the integration scheme of ``Dmp.step`` at the demonstration's sample period
  (0.01 s, the controller's); at other rates the difference is the scheme's, second order in h.
"""

import math

from dmp_generator.basis import GaussianBasis
from dmp_generator.demos import Demonstration
from dmp_generator.dmp import Dmp
from dmp_generator.transformation import DmpParameters, input_terms, shape_scale, \
    spring_damper_transition
import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.signal import lfilter

FITS = ('forcing', 'trajectory')


def learn(demo: Demonstration, parameters: DmpParameters = DmpParameters(),
          fit: str = 'forcing', settle: float = 0.5, settle_weight: float = 1.5) -> Dmp:
    """Learn a DMP from a demonstration.

    For Eq. 5.1 / 5.5 the regressor carries the factor (g - y0) (Eq. 5.11): an axis with
    g == y0 gets zero weights (no movement there, as §5.1 says) and an axis with g close to
    y0 gets weights of size 1 / (g - y0), the instability the thesis points out.

    Args:
        demo: the demonstration, (P, D) positions; its duration is the learned tau.
        parameters: formulation and gains.
        fit: ``forcing`` (Eq. 5.10 - 5.15) or ``trajectory`` (module docstring).
        settle: for the trajectory fit, length of the rest at the goal after tau, in tau.
        settle_weight: for the trajectory fit, weight of the rest samples against the
            demonstration's (1.5 on the arc of Table 5.2: 1.2 mm RMS reproduction, within
            7.3 mm of the goal after tau; 1 gives 0.9 mm and 8.5 mm).

    Returns:
        The learned DMP.

    Raises:
        ValueError: on an unknown fit or a negative settle time.
    """
    if fit not in FITS:
        raise ValueError(f'fit must be one of {FITS}, got {fit!r}')
    if not (math.isfinite(settle) and settle >= 0.0):
        raise ValueError(f'settle must be finite and >= 0, got {settle}')
    if not (math.isfinite(settle_weight) and settle_weight > 0.0):
        raise ValueError(f'settle_weight must be finite and > 0, got {settle_weight}')
    if fit == 'forcing':
        regressor, target = _forcing_problem(demo, parameters)
    else:
        regressor, target = trajectory_problem(demo, parameters, settle)
        rest = slice(demo.times.size - 1, None)
        regressor[rest] *= settle_weight
        target[rest] *= settle_weight
    scaled = _least_squares(regressor, target)
    scale = shape_scale(parameters, demo.end, demo.start)
    weights = np.divide(scaled, scale, out=np.zeros_like(scaled), where=scale != 0.0)
    return Dmp(parameters, weights, demo.duration)


def _least_squares(regressor: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Solve min |regressor w - target|^2 per column through the normal equations (Eq. 5.12).

    A ridge of 1e-10 of each diagonal entry keeps (X^T X) invertible where a basis function
    hardly reaches any sample, at no visible cost in accuracy; being relative, it does not
    penalise the large weights the last basis functions need where the gain x is small. The
    (N, N) system is cheap where an SVD of the (P, N) regressor is not (docs/measurements.md).
    """
    gram = regressor.T @ regressor
    diagonal = np.diag_indices_from(gram)
    gram[diagonal] += 1e-10 * gram[diagonal] + 1e-300
    return cho_solve(cho_factor(gram), regressor.T @ target)


def _forcing_problem(demo: Demonstration, parameters: DmpParameters) -> tuple:
    """Regressor (P, N) and targets (P, D) of the forcing fit."""
    tau = demo.duration
    velocities, accelerations = demo.derivatives()
    y, y0, g = demo.positions, demo.start, demo.end
    phase = np.exp(-parameters.alpha_x * demo.times / tau)
    features = GaussianBasis(parameters.n_basis, parameters.alpha_x).normalised(phase)
    # tau v' + D v with v = tau y': what the spring-damper and the input must balance.
    target = tau * tau * accelerations + parameters.damping * tau * velocities
    stiffness, a, gains = input_terms(parameters, phase, g, y0)
    target += stiffness[:, None] * y - a
    return features * gains[:, None], target


def trajectory_problem(demo: Demonstration, parameters: DmpParameters,
                       settle: float) -> tuple:
    """Sensitivities (M, N) of the rollout positions to w and targets (M, D) minus the free part.

    The rollout obeys [y, v]_{j+1} = Phi_j [y, v]_j + Gamma_j (a_j + gain_j c Phi_hat_j w):
    writing y = y0 + e, e starts at rest at 0 and is driven by a_j - K_e,j y0 and by
    gain_j Phi_hat_j, so y_j = y0 + free_j + c (S_j @ w).
    """
    tau = demo.duration
    y0, g = demo.start, demo.end
    step = float(np.median(np.diff(demo.times)))
    n_tail = int(round(settle * tau / step))
    times = np.concatenate((demo.times, tau + step * np.arange(1, n_tail + 1)))
    targets = np.vstack((demo.positions, np.tile(g, (n_tail, 1))))
    steps = np.diff(times)
    mid_phase = np.exp(-parameters.alpha_x * (times[:-1] + 0.5 * steps) / tau)
    features = GaussianBasis(parameters.n_basis, parameters.alpha_x).normalised(mid_phase)
    stiffness, a, gains = input_terms(parameters, mid_phase, g, y0)
    drives = a - stiffness[:, None] * y0
    inputs = np.hstack((drives, features * gains[:, None]))
    response = _zero_state_positions(inputs, steps, stiffness, tau, parameters.damping)
    free, sensitivity = response[:, :y0.size], response[:, y0.size:]
    return sensitivity, targets[1:] - y0 - free


def _zero_state_positions(inputs: np.ndarray, steps: np.ndarray, stiffness: np.ndarray,
                          tau: float, damping: float) -> np.ndarray:
    """Positions after each step of the spring-damper started at rest at 0, per input column.

    Args:
        inputs: (M, C) input u held over each step, one column per independent input.
        steps: (M,) step lengths, s.
        stiffness: (M,) K_e over each step.
        tau: timescale, s.
        damping: D.

    Returns:
        (M, C) position after step j in row j.
    """
    uniform = np.ptp(steps) <= 1e-12 * steps[0] and np.ptp(stiffness) == 0.0
    if uniform:
        # A time-invariant discretisation is the second-order filter C (zI - Phi)^-1 Gamma.
        p00, p01, p10, p11, g0, g1 = spring_damper_transition(float(steps[0]), tau,
                                                              float(stiffness[0]), damping)
        numerator = [g0, p01 * g1 - p11 * g0]
        denominator = [1.0, -(p00 + p11), p00 * p11 - p01 * p10]
        return lfilter(numerator, denominator, inputs, axis=0)
    y = np.zeros(inputs.shape[1])
    v = np.zeros(inputs.shape[1])
    positions = np.empty_like(inputs)
    for j, h in enumerate(steps):
        p00, p01, p10, p11, g0, g1 = spring_damper_transition(float(h), tau,
                                                              float(stiffness[j]), damping)
        y, v = p00 * y + p01 * v + g0 * inputs[j], p10 * y + p11 * v + g1 * inputs[j]
        positions[j] = y
    return positions
