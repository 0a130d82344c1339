"""The transformation system of a DMP (thesis ch. 5): gains, formulations and their maths.

``DmpParameters`` names the formulation (Eqs. 5.1, 5.5, 5.7, 5.9) and its gains; the functions
write its input u as u = a + gain c shape (``input_terms``, ``shape_scale``), the goal weight
of Eq. 5.9 (``goal_weight``) and the exact zero-order-hold step of the spring-damper
(``spring_damper_transition``). ``dmp_generator.dmp`` integrates it; ``dmp_generator.learning``
inverts it.
"""

from dataclasses import dataclass
import math

from hqp_controller.validation import positive
import numpy as np
from scipy.special import erf

FORMULATIONS = ('schaal', 'goal_separated', 'modified', 'prada')
# Table 5.1: x has decayed to 0.1 % of its initial value at t = tau.
DEFAULT_ALPHA_X = -math.log(0.001)
# Table 5.1: alpha_z = 25 for Eq. 5.1 and K = 200, D = 2 sqrt(K) for Eq. 5.7, i.e. alpha_z =
# D = 2 sqrt(200) with beta_z = alpha_z / 4 (K = alpha_z beta_z).
TABLE_5_1_ALPHA_Z = {'schaal': 25.0, 'goal_separated': 25.0,
                     'modified': 2.0 * math.sqrt(200.0), 'prada': 2.0 * math.sqrt(200.0)}


@dataclass(frozen=True)
class DmpParameters:
    """Gains and formulation of a DMP.

    Attributes:
        formulation: one of ``FORMULATIONS`` (Eq. 5.1, 5.5, 5.7, 5.9).
        n_basis: number of Gaussian basis functions N (Eq. 5.13).
        alpha_x: canonical system gain (Eq. 5.2).
        alpha_z: damping D = alpha_z, 1; ``None`` takes Table 5.1's value for the formulation.
        beta_z: stiffness ratio, K = alpha_z beta_z; ``None`` takes alpha_z / 4 (critical).
        alpha_c: phase-stopping gain of Eq. 5.8, 1/m^2; 0 gives the plain Eq. 5.2.
        prada_mu: centre of the goal-weighting switch of Eq. 5.9, in units of tau.
        prada_sigma: width of that switch, in units of tau.
    """

    formulation: str = 'modified'
    n_basis: int = 100
    alpha_x: float = DEFAULT_ALPHA_X
    alpha_z: float | None = None
    beta_z: float | None = None
    alpha_c: float = 0.0
    prada_mu: float = 0.85
    prada_sigma: float = 0.05

    def __post_init__(self) -> None:
        if self.formulation not in FORMULATIONS:
            raise ValueError(f'formulation must be one of {FORMULATIONS}, '
                             f'got {self.formulation!r}')
        if int(self.n_basis) != self.n_basis or self.n_basis < 2:
            raise ValueError(f'n_basis must be an integer >= 2, got {self.n_basis}')
        positive(self.alpha_x, 'alpha_x')
        if self.alpha_z is not None:
            positive(self.alpha_z, 'alpha_z')
        if self.beta_z is not None:
            positive(self.beta_z, 'beta_z')
        if not (math.isfinite(self.alpha_c) and self.alpha_c >= 0.0):
            raise ValueError(f'alpha_c must be finite and >= 0, got {self.alpha_c}')
        if not math.isfinite(self.prada_mu):
            raise ValueError(f'prada_mu must be finite, got {self.prada_mu}')
        positive(self.prada_sigma, 'prada_sigma')

    @property
    def damping(self) -> float:
        """D = alpha_z."""
        if self.alpha_z is None:
            return TABLE_5_1_ALPHA_Z[self.formulation]
        return float(self.alpha_z)

    @property
    def stiffness(self) -> float:
        """K = alpha_z beta_z."""
        beta_z = self.damping / 4.0 if self.beta_z is None else float(self.beta_z)
        return self.damping * beta_z


def spring_damper_transition(h: float, tau: float, stiffness: float, damping: float) -> tuple:
    """Exact zero-order-hold discretisation of tau v' = -K y - D v + u, tau y' = v.

    Closed-form exponential of the 2x2 system matrix M = (h / tau) [[0, 1], [-K, -D]]:
    exp(M) = e^s (c I + S (M - s I)) with s = tr(M) / 2, q^2 = s^2 - det(M), c = cosh q and
    S = sinh(q) / q (cos and sin for q^2 < 0, their limits for q^2 = 0).

    Args:
        h: step, s, >= 0.
        tau: timescale, s, > 0.
        stiffness: K, > 0.
        damping: D, >= 0.

    Returns:
        (phi00, phi01, phi10, phi11, gamma0, gamma1): [y, v]_next = Phi [y, v] + Gamma u.
    """
    a = h / tau
    s = -0.5 * damping * a
    q2 = a * a * (0.25 * damping * damping - stiffness)
    if q2 > 1e-12:
        q = math.sqrt(q2)
        c, sinc = math.cosh(q), math.sinh(q) / q
    elif q2 < -1e-12:
        q = math.sqrt(-q2)
        c, sinc = math.cos(q), math.sin(q) / q
    else:
        c, sinc = 1.0 + 0.5 * q2, 1.0 + q2 / 6.0
    e = math.exp(s)
    phi00 = e * (c - sinc * s)
    phi01 = e * sinc * a
    phi10 = -e * sinc * stiffness * a
    phi11 = e * (c - sinc * (damping * a + s))
    gamma0 = (1.0 - phi11 - damping * phi01) / stiffness
    return phi00, phi01, phi10, phi11, gamma0, phi01


def goal_weight(phase: float, alpha_x: float, mu: float, sigma: float) -> float:
    """Evaluate w_g of Eq. 5.9, the normal CDF of the phase time -ln(x) / alpha_x.

    Args:
        phase: phase x in (0, 1].
        alpha_x: canonical system gain.
        mu: switch centre, units of tau.
        sigma: switch width, units of tau.

    Returns:
        w_g in [0, 1]: 0 follows the shape, 1 the goal attractor.
    """
    elapsed = -math.log(phase) / alpha_x
    return 0.5 * (1.0 + math.erf((elapsed - mu) / (sigma * math.sqrt(2.0))))


def shape_scale(parameters: DmpParameters, goal: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Per-axis factor of the learned shape: g - y0 for Eq. 5.1 / 5.5, 1 otherwise.

    Args:
        parameters: formulation and gains.
        goal: (D,) g, m.
        start: (D,) y0, m.

    Returns:
        (D,) factors c, so that u = a + gain c shape.
    """
    if parameters.formulation in ('schaal', 'goal_separated'):
        return np.asarray(goal, dtype=float) - start
    return np.ones(np.shape(goal))


def input_terms(parameters: DmpParameters, phase: np.ndarray, goal: np.ndarray,
                start: np.ndarray) -> tuple:
    """Split the input u of the module docstring into u = a + gain c shape, at P phases.

    ``shape`` is sum(w Phi) / sum(Phi) per degree of freedom and c is ``shape_scale``;
    ``Dmp.step`` inlines the same expressions for one phase, for speed.

    Args:
        parameters: formulation and gains.
        phase: (P,) phases x.
        goal: (D,) g, m.
        start: (D,) y0, m.

    Returns:
        (stiffness K_e (P,), a (P, D), gain (P,)): the shape's phase gain is x for Eq. 5.1 /
        5.5, K x for Eq. 5.7 and 1 - w_g for Eq. 5.9.
    """
    x = np.asarray(phase, dtype=float).reshape(-1)
    stiffness = np.full(x.shape, parameters.stiffness)
    if parameters.formulation == 'modified':
        a = parameters.stiffness * (goal - (goal - start) * x[:, None])
        return stiffness, a, parameters.stiffness * x
    if parameters.formulation == 'prada':
        elapsed = -np.log(x) / parameters.alpha_x
        w_g = 0.5 * (1.0 + erf((elapsed - parameters.prada_mu)
                               / (parameters.prada_sigma * math.sqrt(2.0))))
        a = (1.0 - w_g)[:, None] * start + (w_g * parameters.stiffness)[:, None] * goal
        return (1.0 - w_g) + w_g * parameters.stiffness, a, 1.0 - w_g
    return stiffness, np.tile(parameters.stiffness * goal, (x.size, 1)), x
