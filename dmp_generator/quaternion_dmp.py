"""A DMP of the tool orientation on unit quaternions (Ude, Nemec, Petric, Morimoto 2014).

Beyond the thesis, which plans positions only. The orientation q (x, y, z, w) follows the
modified formulation of Eq. 5.7 with the position difference g - y replaced by the quaternion
log error e(q) = 2 log(g * conj(q)) (the rotation vector from q to g, in base_link):

    tau eta' = K e(q) - D eta - K e(q0) x + K x f~(x),
    tau q'   = 1/2 eta * q,       i.e.  q_next = exp(h / (2 tau) eta) * q,

eta = tau omega the scaled angular velocity, f~ = sum(w Phi) / sum(Phi) the learned shape on
the shared phase x (Eq. 5.2, or Eq. 5.8 with phase stopping). The integration is exponential
(the product by exp keeps q a unit quaternion exactly); eta is advanced semi-implicitly in
``substeps`` sub-steps. e(q) is taken on the w >= 0 hemisphere (``rotations.log``), so q and
-q are one orientation and a goal given as -g is reached the short way: the double cover never
makes the motion turn through 2 pi.

The phase is not integrated here: ``step`` takes the phase interval the position DMP just
advanced (``Dmp.step``), so both share one phase and stop together under Eq. 5.8.

Learning (the forcing fit of Eq. 5.15 on quaternions): omega = 2 q' * conj(q) by finite
differences of the sign-continuous demonstration, and K x f~ = tau^2 omega' + D tau omega
- K e(q) + K e(q0) x regressed onto the basis.
"""

from dataclasses import dataclass
import math
from typing import Optional

from dmp_generator.basis import GaussianBasis
from dmp_generator.dmp import DmpParameters
from hqp_controller import rotations
import numpy as np


def angular_velocities(times: np.ndarray, quaternions: np.ndarray) -> tuple:
    """Angular velocity and acceleration of a sampled orientation path, in base_link.

    Args:
        times: (P,) s.
        quaternions: (P, 4) x, y, z, w.

    Returns:
        (P, 3) omega in rad/s and (P, 3) omega' in rad/s^2 (second-order finite differences).
    """
    q = rotations.continuous(quaternions)
    qdot = np.gradient(q, times, axis=0, edge_order=2)
    omega = np.array([2.0 * rotations.multiply(d, rotations.conjugate(p))[:3]
                      for d, p in zip(qdot, q)])
    return omega, np.gradient(omega, times, axis=0, edge_order=2)


def log_error(goal: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Return e(q) = 2 log(g * conj(q)) (3,), rad: the shortest rotation vector from q to g."""
    return 2.0 * rotations.log(rotations.multiply(goal, rotations.conjugate(q)))


@dataclass
class QuaternionState:
    """The integrated state of an orientation DMP.

    Attributes:
        orientation: (4,) q, x y z w, its sign continuous from step to step.
        scaled_velocity: (3,) eta = tau omega, rad.
        acceleration: (3,) omega' of the last step, rad/s^2.
        goal: (4,) g.
        start: (4,) q0.
        tau: timescale, s.
    """

    orientation: np.ndarray
    scaled_velocity: np.ndarray
    acceleration: np.ndarray
    goal: np.ndarray
    start: np.ndarray
    tau: float

    @property
    def angular_velocity(self) -> np.ndarray:
        """(3,) omega = eta / tau, rad/s in base_link."""
        return self.scaled_velocity / self.tau

    def retime(self, tau: float) -> None:
        """Change the timescale keeping omega continuous (as ``DmpState.retime``)."""
        if not (math.isfinite(tau) and tau > 0.0):
            raise ValueError(f'tau must be finite and > 0, got {tau}')
        self.scaled_velocity = self.scaled_velocity * (tau / self.tau)
        self.tau = float(tau)


class QuaternionDmp:
    """A learned orientation DMP (module docstring).

    Attributes:
        parameters: gains (``stiffness`` K, ``damping`` D, ``alpha_x``, ``n_basis``); only the
            ``modified`` formulation (Eq. 5.7) is defined on quaternions.
        weights: (N, 3) learned weights.
        demo_duration: timescale the weights were learned at, s.
        substeps: sub-steps of each ``step``.
    """

    def __init__(self, parameters: DmpParameters, weights: np.ndarray, demo_duration: float,
                 substeps: int = 4) -> None:
        """Assemble from learned weights (N, 3).

        Raises:
            ValueError: another formulation, weights of the wrong shape, or bad numbers.
        """
        if parameters.formulation != 'modified':
            raise ValueError(f'the quaternion DMP follows Eq. 5.7 (formulation modified), '
                             f'got {parameters.formulation!r}')
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (parameters.n_basis, 3) or not np.all(np.isfinite(weights)):
            raise ValueError(f'weights must be finite ({parameters.n_basis}, 3), '
                             f'got {weights.shape}')
        if not (math.isfinite(demo_duration) and demo_duration > 0.0):
            raise ValueError(f'demo_duration must be > 0 s, got {demo_duration}')
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f'substeps must be an integer >= 1, got {substeps}')
        self.parameters = parameters
        self.weights = weights
        self.demo_duration = float(demo_duration)
        self.substeps = int(substeps)
        self.basis = GaussianBasis(parameters.n_basis, parameters.alpha_x)
        self._weights_and_ones = np.column_stack((weights, np.ones(weights.shape[0])))

    @classmethod
    def learn(cls, times: np.ndarray, quaternions: np.ndarray,
              parameters: DmpParameters = DmpParameters(), substeps: int = 4
              ) -> 'QuaternionDmp':
        """Learn from a demonstrated orientation path (forcing fit, module docstring).

        Args:
            times: (P,) s from 0, strictly increasing.
            quaternions: (P, 4) x, y, z, w (any signs).
            parameters: gains and basis (formulation ``modified``).
            substeps: integration sub-steps of ``step``.
        """
        times = np.asarray(times, dtype=float) - float(times[0])
        q = rotations.continuous(quaternions)
        if q.shape != (times.size, 4) or times.size < 3:
            raise ValueError(f'quaternions must be (P, 4) with P = {times.size} >= 3 samples')
        tau = float(times[-1])
        omega, omega_dot = angular_velocities(times, q)
        goal, start = q[-1], q[0]
        x = np.exp(-parameters.alpha_x * times / tau)
        K, D = parameters.stiffness, parameters.damping
        errors = np.array([log_error(goal, p) for p in q])
        target = tau * tau * omega_dot + D * tau * omega - K * errors \
            + K * x[:, None] * log_error(goal, start)
        features = GaussianBasis(parameters.n_basis, parameters.alpha_x).normalised(x)
        regressor = features * (K * x)[:, None]
        gram = regressor.T @ regressor
        diagonal = np.diag_indices_from(gram)
        gram[diagonal] += 1e-10 * gram[diagonal] + 1e-300
        weights = np.linalg.solve(gram, regressor.T @ target)
        return cls(parameters, weights, tau, substeps)

    def start(self, start: np.ndarray, goal: np.ndarray, tau: Optional[float] = None,
              angular_velocity: Optional[np.ndarray] = None) -> QuaternionState:
        """Begin a motion from ``start`` towards ``goal`` (quaternions x, y, z, w).

        Args:
            start: (4,) q0.
            goal: (4,) g.
            tau: timescale, s; None uses the demonstration's.
            angular_velocity: (3,) initial omega, rad/s; None starts at rest.
        """
        tau = self.demo_duration if tau is None else float(tau)
        if not (math.isfinite(tau) and tau > 0.0):
            raise ValueError(f'tau must be finite and > 0, got {tau}')
        q0 = rotations.as_quaternion(start, 'start orientation')
        g = rotations.as_quaternion(goal, 'goal orientation')
        omega = np.zeros(3) if angular_velocity is None else \
            np.asarray(angular_velocity, dtype=float).reshape(3)
        return QuaternionState(q0.copy(), tau * omega, np.zeros(3), g, q0, tau)

    def shape(self, phase: float) -> np.ndarray:
        """Return f~(x) (3,), the learned shape at phase x."""
        sums = self.basis.numerator_denominator(phase, self._weights_and_ones)
        return np.array(sums[:3]) / max(sums[3], 1e-300)

    def step(self, state: QuaternionState, dt: float, phase_start: float,
             phase_end: float) -> None:
        """Advance ``state`` by ``dt`` in place while the shared phase goes start -> end.

        The phase over each sub-step is interpolated geometrically between the two (the
        canonical system decays exponentially over the step, Eq. 5.2 / 5.8).

        Args:
            state: the state to advance.
            dt: step, s, >= 0 (0 only evaluates the acceleration).
            phase_start: the phase at the start of the step.
            phase_end: the phase at its end (``Dmp.step``'s result).
        """
        p = self.parameters
        K, D, tau = p.stiffness, p.damping, state.tau
        e0 = log_error(state.goal, state.start)
        n = self.substeps if dt > 0.0 else 1
        h = dt / n
        ratio = (phase_end / phase_start) if phase_start > 0.0 else 1.0
        q, eta = state.orientation, state.scaled_velocity
        for k in range(n):
            x = phase_start * ratio ** ((k + 0.5) / n)
            drive = K * log_error(state.goal, q) - D * eta - K * x * e0 + K * x * self.shape(x)
            state.acceleration = drive / (tau * tau)
            eta = eta + h / tau * drive
            q_next = rotations.multiply(rotations.exp(0.5 * h / tau * eta), q)
            q = q_next / np.linalg.norm(q_next)
        state.orientation, state.scaled_velocity = q, eta

    def rollout(self, start: np.ndarray, goal: np.ndarray, tau: Optional[float] = None,
                dt: float = 0.01, duration: Optional[float] = None) -> tuple:
        """Integrate open loop on the plain canonical system (Eq. 5.2).

        Returns:
            (times (S,), quaternions (S, 4), angular velocities (S, 3) rad/s).
        """
        state = self.start(start, goal, tau)
        duration = state.tau if duration is None else float(duration)
        steps = int(round(duration / dt))
        times = np.arange(steps + 1) * dt
        quaternions = np.empty((steps + 1, 4))
        omegas = np.empty((steps + 1, 3))
        quaternions[0], omegas[0] = state.orientation, state.angular_velocity
        phase = 1.0
        for k in range(1, steps + 1):
            nxt = phase * math.exp(-self.parameters.alpha_x * dt / state.tau)
            self.step(state, dt, phase, nxt)
            phase = nxt
            quaternions[k], omegas[k] = state.orientation, state.angular_velocity
        return times, quaternions, omegas


class OrientationGenerator:
    """The orientation half of the generator: goals, re-targeting and stepping on the phase.

    As the position goal does (``Generator``), a goal orientation changed mid-motion travels to
    the new one along the shortest rotation at no more than ``goal_angular_velocity_limit``
    rad/s, so the target's angular velocity stays continuous.

    Args:
        dmp: the learned orientation DMP.
        default_goal: (4,) goal used when a goal position comes without an orientation (the
            demonstration's last orientation).
        goal_angular_velocity_limit: rad/s.
    """

    def __init__(self, dmp: QuaternionDmp, default_goal: np.ndarray,
                 goal_angular_velocity_limit: float) -> None:
        if not (math.isfinite(goal_angular_velocity_limit) and goal_angular_velocity_limit > 0):
            raise ValueError(f'goal_angular_velocity_limit must be > 0 rad/s, '
                             f'got {goal_angular_velocity_limit}')
        self.dmp = dmp
        self.default_goal = rotations.as_quaternion(default_goal, 'default goal orientation')
        self.limit = float(goal_angular_velocity_limit)
        self.state: Optional[QuaternionState] = None
        self.goal: Optional[np.ndarray] = None

    def start(self, start: np.ndarray, goal: Optional[np.ndarray], tau: float) -> None:
        """Begin a motion from ``start`` (4,) to ``goal`` (4,) or the default goal."""
        omega = None if self.state is None else self.state.angular_velocity
        goal = self.default_goal if goal is None else rotations.as_quaternion(goal, 'goal')
        self.state = self.dmp.start(start, goal, tau, omega)
        self.goal = self.state.goal.copy()

    def retarget(self, goal: Optional[np.ndarray]) -> None:
        """Set the goal the running motion's goal travels to (None keeps it)."""
        if goal is not None:
            self.goal = rotations.as_quaternion(goal, 'goal orientation')

    def step(self, dt: float, phase_start: float, phase_end: float,
             feedback: Optional[np.ndarray] = None) -> None:
        """Move the goal, then advance the DMP over the shared phase interval.

        Args:
            dt: s.
            phase_start: the position DMP's phase before its step.
            phase_end: its phase after.
            feedback: (4,) measured orientation to restart from (closed loop), or None.
        """
        state = self.state
        if feedback is not None:
            q = rotations.as_quaternion(feedback, 'feedback orientation')
            state.orientation = q if q @ state.orientation >= 0.0 else -q
        gap = log_error(self.goal, state.goal)
        angle = float(np.linalg.norm(gap))
        if angle > 0.0:
            fraction = min(1.0, self.limit * dt / angle)
            moved = rotations.multiply(rotations.exp(0.5 * fraction * gap), state.goal)
            state.goal = moved / np.linalg.norm(moved)
        self.dmp.step(state, dt, phase_start, phase_end)

    def error_to_goal(self) -> float:
        """Return the angle (rad) from the current orientation to the goal set."""
        return rotations.angle_between(self.state.orientation, self.goal)

    @property
    def target(self) -> tuple:
        """(orientation (4,), angular velocity (3,) rad/s, angular acceleration (3,) rad/s^2)."""
        state = self.state
        return state.orientation.copy(), state.angular_velocity, state.acceleration.copy()
