"""Dynamic Movement Primitives: canonical and transformation systems (thesis ch. 5).

Every formulation is written as one linear spring-damper per degree of freedom driven by an
input that depends on the phase only,

    tau v' = -K_e y - D v + u(x),     tau y' = v,

with y the position (m) and v = tau y' the scaled velocity (z of Eq. 5.1):

* ``schaal`` (Eq. 5.1 with 5.3): K_e = alpha_z beta_z, D = alpha_z,
  u = K g + f(x), f = (g - y0) x sum(w Phi) / sum(Phi).
* ``goal_separated`` (Eq. 5.5 with 5.6): the same equation, written with K and D and the goal
  factor (g - y0) outside the forcing term f~.
* ``modified`` (Eq. 5.7, Pastor / Hoffmann): K_e = K, u = K g - K (g - y0) x + K f~(x); the
  shape no longer scales with g - y0, so y0 == g still yields the learned shape.
* ``prada`` (Eq. 5.9): K_e = (1 - w_g) + w_g K, u = (1 - w_g)(f_w(x) + y0) + w_g K g, with
  w_g the Gaussian cumulative distribution of the phase time (mean ``prada_mu``, deviation
  ``prada_sigma``, in units of tau) and f_w = sum(w Phi) / sum(Phi) without the x factor.

All degrees of freedom share one phase x (§5.1), from the canonical system (Eq. 5.2) or its
phase-stopping form (Eq. 5.8, printed there without the minus sign of a decaying phase):

    tau x' = -alpha_x x / (1 + alpha_c |y_actual - y|^2).

Integration scheme (one step of length h): the phase is advanced exactly with the tracking
error held over the step; the input u is evaluated at the phase of the step's midpoint in time;
the spring-damper is then advanced with its exact zero-order-hold discretisation (closed-form
2x2 matrix exponential). The linear part is therefore unconditionally stable at any rate and
the scheme is second-order accurate in h for the phase-driven input. Coupling terms (obstacle
avoidance, Eq. 5.18 / 5.20) are added to u with their value at the start of the step; the
generator sub-steps when they need finer resolution.
"""

from dataclasses import dataclass
import math

from dmp_generator.basis import GaussianBasis
from dmp_generator.transformation import DmpParameters, FORMULATIONS, goal_weight, \
    spring_damper_transition
from hqp_controller.validation import positive
import numpy as np

# The formulations and gains live in dmp_generator.transformation; they are named here too,
# beside the DMP that runs them.
__all__ = ['Dmp', 'DmpParameters', 'DmpState', 'FORMULATIONS', 'Rollout']


@dataclass
class DmpState:
    """The integrated state of a DMP (plain floats, one per degree of freedom, for speed).

    Attributes:
        position: D positions y, m.
        scaled_velocity: D scaled velocities v = tau y', m.
        acceleration: D accelerations y'', m/s^2, of the last step.
        phase: the shared phase x, 1 at the start, decaying towards 0.
        goal: D goal coordinates g, m.
        start: D start coordinates y0, m.
        tau: timescale, s.
    """

    position: list
    scaled_velocity: list
    acceleration: list
    phase: float
    goal: list
    start: list
    tau: float

    @property
    def velocity(self) -> np.ndarray:
        """(D,) velocity y' = v / tau, m/s."""
        return np.array(self.scaled_velocity) / self.tau

    def retime(self, tau: float) -> None:
        """Change the timescale mid-motion keeping the velocity y' continuous.

        Args:
            tau: new timescale, s, > 0.
        """
        tau = positive(tau, 'tau')
        ratio = tau / self.tau
        self.scaled_velocity = [v * ratio for v in self.scaled_velocity]
        self.tau = tau


@dataclass(frozen=True)
class Rollout:
    """A sampled DMP trajectory.

    Attributes:
        times: (S,) s from the start.
        positions: (S, D) m.
        velocities: (S, D) m/s.
        accelerations: (S, D) m/s^2.
        phases: (S,) phase x.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    phases: np.ndarray


class Dmp:
    """A learned DMP of D degrees of freedom sharing one phase.

    Attributes:
        parameters: the formulation and gains.
        basis: the Gaussian basis (Eq. 5.4, 5.13).
        weights: (N, D) learned weights w (Eq. 5.12).
        demo_duration: timescale the weights were learned at, s.
    """

    def __init__(self, parameters: DmpParameters, weights: np.ndarray,
                 demo_duration: float) -> None:
        """Assemble a DMP from weights already learned.

        Args:
            parameters: formulation and gains.
            weights: (N, D) with N = parameters.n_basis.
            demo_duration: the demonstration's duration, s.

        Raises:
            ValueError: on weights of the wrong shape or not finite.
        """
        weights = np.asarray(weights, dtype=float)
        if weights.ndim != 2 or weights.shape[0] != parameters.n_basis:
            raise ValueError(f'weights must be ({parameters.n_basis}, D), got {weights.shape}')
        if not np.all(np.isfinite(weights)):
            raise ValueError('weights must be finite')
        self.parameters = parameters
        self.basis = GaussianBasis(parameters.n_basis, parameters.alpha_x)
        self.weights = weights
        self.demo_duration = positive(demo_duration, 'demo_duration')
        self._weights_and_ones = np.column_stack((weights, np.ones(weights.shape[0])))
        self._stiffness = parameters.stiffness
        self._damping = parameters.damping
        self._transition_key = None
        self._transition = None

    @property
    def n_dims(self) -> int:
        """Number of degrees of freedom D."""
        return int(self.weights.shape[1])

    def shape(self, phase: np.ndarray) -> np.ndarray:
        """Evaluate sum_i w_i Phi_i(x) / sum_i Phi_i(x), the learned shape, per phase.

        Args:
            phase: (P,) phase values.

        Returns:
            (P, D) values, in the units of the formulation's forcing term.
        """
        return self.basis.normalised(phase) @ self.weights

    def start(self, start: object, goal: object, tau: float | None = None,
              velocity: object | None = None) -> DmpState:
        """Begin a motion from ``start`` towards ``goal``.

        Args:
            start: (D,) y0, m.
            goal: (D,) g, m.
            tau: timescale, s; ``None`` uses the demonstration's duration.
            velocity: (D,) initial velocity, m/s; ``None`` starts at rest.

        Returns:
            The state at phase 1.

        Raises:
            ValueError: on vectors of the wrong size or not finite, or a bad tau.
        """
        tau = self.demo_duration if tau is None else positive(tau, 'tau')
        y0 = self._vector(start, 'start')
        g = self._vector(goal, 'goal')
        ydot = [0.0] * self.n_dims if velocity is None else self._vector(velocity, 'velocity')
        return DmpState(position=list(y0), scaled_velocity=[tau * v for v in ydot],
                        acceleration=[0.0] * self.n_dims, phase=1.0, goal=g, start=y0,
                        tau=tau)

    def _vector(self, value: object, what: str) -> list:
        array = np.asarray(value, dtype=float).reshape(-1)
        if array.shape != (self.n_dims,) or not np.all(np.isfinite(array)):
            raise ValueError(f'{what} must be a finite vector of {self.n_dims}, got {value}')
        return array.tolist()

    def _transition_for(self, h: float, tau: float, stiffness: float) -> tuple:
        key = (h, tau, stiffness)
        if key != self._transition_key:
            self._transition = spring_damper_transition(h, tau, stiffness, self._damping)
            self._transition_key = key
        return self._transition

    def step(self, state: DmpState, dt: float, coupling: list | None = None,
             tracking_error_sq: float = 0.0) -> None:
        """Advance ``state`` by ``dt`` in place (scheme in the module docstring).

        ``dt = 0`` leaves position, velocity and phase alone and evaluates the acceleration.

        Args:
            state: the state to advance.
            dt: step, s, >= 0.
            coupling: D coupling terms p(y, v) added to tau v' (Eq. 5.18 / 5.20), or None.
            tracking_error_sq: |y_actual - y|^2 for phase stopping (Eq. 5.8), m^2.
        """
        p = self.parameters
        tau = state.tau
        rate = p.alpha_x * dt / (tau * (1.0 + p.alpha_c * tracking_error_sq))
        x_mid = state.phase * math.exp(-0.5 * rate)
        state.phase *= math.exp(-rate)
        sums = self.basis.numerator_denominator(x_mid, self._weights_and_ones)
        inv_sum = 1.0 / max(sums[-1], 1e-300)
        stiffness, damping = self._stiffness, self._damping
        formulation = p.formulation
        if formulation == 'prada':
            w_g = goal_weight(x_mid, p.alpha_x, p.prada_mu, p.prada_sigma)
            stiffness = (1.0 - w_g) + w_g * self._stiffness
        phi00, phi01, phi10, phi11, gamma0, gamma1 = self._transition_for(dt, tau, stiffness)
        inv_tau_sq = 1.0 / (tau * tau)
        position, velocity, acceleration = state.position, state.scaled_velocity, \
            state.acceleration
        for d in range(len(position)):
            g, y0 = state.goal[d], state.start[d]
            shape = sums[d] * inv_sum
            if formulation == 'modified':
                u = stiffness * (g - (g - y0) * x_mid + x_mid * shape)
            elif formulation == 'prada':
                u = (1.0 - w_g) * (shape + y0) + w_g * self._stiffness * g
            else:
                u = stiffness * g + (g - y0) * x_mid * shape
            if coupling is not None:
                u += coupling[d]
            y, v = position[d], velocity[d]
            y_next = phi00 * y + phi01 * v + gamma0 * u
            v_next = phi10 * y + phi11 * v + gamma1 * u
            position[d] = y_next
            velocity[d] = v_next
            acceleration[d] = (u - stiffness * y_next - damping * v_next) * inv_tau_sq

    def rollout(self, start: object, goal: object, tau: float | None = None,
                dt: float = 0.01, duration: float | None = None,
                velocity: object | None = None) -> Rollout:
        """Integrate open loop from ``start`` to ``goal`` without couplings.

        Args:
            start: (D,) y0, m.
            goal: (D,) g, m.
            tau: timescale, s; ``None`` uses the demonstration's duration.
            dt: step, s.
            duration: length of the rollout, s; ``None`` runs for tau.
            velocity: (D,) initial velocity, m/s; ``None`` starts at rest.

        Returns:
            The sampled trajectory, including the initial state.
        """
        state = self.start(start, goal, tau, velocity)
        dt = positive(dt, 'dt')
        duration = state.tau if duration is None else positive(duration, 'duration')
        n_steps = int(round(duration / dt))
        positions = np.empty((n_steps + 1, self.n_dims))
        velocities = np.empty_like(positions)
        accelerations = np.empty_like(positions)
        phases = np.empty(n_steps + 1)
        self.step(state, 0.0)
        positions[0], velocities[0], phases[0] = state.position, state.velocity, state.phase
        accelerations[0] = state.acceleration
        for k in range(1, n_steps + 1):
            self.step(state, dt)
            positions[k], velocities[k] = state.position, state.velocity
            accelerations[k], phases[k] = state.acceleration, state.phase
        return Rollout(np.arange(n_steps + 1) * dt, positions, velocities, accelerations, phases)
