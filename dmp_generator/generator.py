"""Generator: the DMP trajectory generator's behaviour, free of ROS (thesis Fig. 6.1, §6.3).

Each ``step(feedback, t)`` at 100 Hz returns the end-effector target (position, velocity,
acceleration). The DMP is learned once from the configured demonstration; ``set_goal`` plans a
motion from the current end-effector, or re-targets the running one: mid-motion the phase and
state carry on and the goal itself travels to the new one at no more than
``goal_velocity_limit``, so the target's velocity stays continuous. Obstacles enter as coupling
terms (Eq. 5.18 / 5.20). Closed loop, the DMP restarts every step from the measured position,
as the thesis does (§6.3.3); open loop it integrates its own state and uses the feedback only
for phase stopping (Eq. 5.8). The phase-stopping error is the distance between the feedback and
the previous target; closed loop that is one step of motion plus the controller's lag, so phase
stopping is meant for the open-loop mode.

The learned shape scales with the start and the goal (Eqs. 5.1, 5.5, 5.7): a reachable goal can
come with an arc that leaves the arm's reach (1.9 m from the shoulder for Table 6.1's arc and a
goal 0.2 m from its start, against the UR10's 1.34 m). The controller refuses such targets, and
the arm would stop there. With ``reach_clip`` (on in the node and config/dmp_generator.yaml; off
in the core, which also serves the thesis's abstract examples) a target beyond the reach sphere
(``hqp_controller.reach``, less ``reach_margin``) is projected onto it, its outward velocity and
acceleration removed: the arm follows the sphere until the path comes back inside, and
``clipped`` says by how much the path left it.

With ``orientation`` (beyond the thesis) a quaternion DMP (``dmp_generator.quaternion_dmp``)
learned from the demonstration's orientations plans the tool orientation on the same phase, so
both stop together under phase stopping (Eq. 5.8); ``orientation_target`` gives its output.
"""

import math

from dmp_generator.avoidance import ObstacleCoupling
from dmp_generator.dmp import DmpParameters, Rollout
from dmp_generator.generator_config import (ARC_TABLES, DEMOS, GeneratorConfig,
                                            load_demonstration, MAX_SHAPE_GAIN)
from dmp_generator.learning import learn
from dmp_generator.quaternion_dmp import OrientationGenerator, QuaternionDmp
from hqp_controller import rotations
from hqp_controller.reach import ur10_farthest
from hqp_controller.vector3 import as_point
import numpy as np

__all__ = ['ARC_TABLES', 'DEMOS', 'Generator', 'GeneratorConfig', 'load_demonstration',
           'MAX_SHAPE_GAIN']


class Generator:
    """The DMP trajectory generator stepped at the controller's rate."""

    def __init__(self, config: GeneratorConfig = GeneratorConfig()) -> None:
        """Learn the DMP from the configured demonstration.

        Args:
            config: demonstration, formulation, gains and couplings.
        """
        self.config = config
        self.demonstration = load_demonstration(config)
        self.dmp = learn(self.demonstration, config.dmp_parameters(), fit=config.fit)
        self.orientation: OrientationGenerator | None = None
        if config.orientation:
            demo = self.demonstration
            parameters = DmpParameters(n_basis=config.n_basis, alpha_x=config.alpha_x,
                                       alpha_c=config.alpha_c)
            self.orientation = OrientationGenerator(
                QuaternionDmp.learn(demo.times, demo.orientations, parameters),
                demo.orientations[-1], config.goal_angular_velocity_limit)
        self._coupling = ObstacleCoupling(config.coupling_parameters())
        self._end_phase = math.exp(-config.alpha_x)
        self._tau = config.tau
        self._state = None
        self._goal = None
        self._last_time = None
        self._finished = False
        self._reach = None
        if config.reach_clip:
            center, farthest = ur10_farthest(self.config.robot)
            self._reach = (center.tolist(), farthest - config.reach_margin)
        self.clipped = 0.0
        self.clip_steps = 0

    @property
    def reach(self) -> tuple | None:
        """(centre (3,) m, radius m) of the sphere targets are clipped to, or None."""
        return None if self._reach is None else (np.array(self._reach[0]), self._reach[1])

    @property
    def active(self) -> bool:
        """Whether a goal has been set."""
        return self._state is not None

    @property
    def finished(self) -> bool:
        """Whether the motion is past tau and within ``goal_tolerance`` of its goal."""
        return self._finished

    @property
    def goal(self) -> np.ndarray | None:
        """(3,) the goal last set, m, or None."""
        return None if self._goal is None else np.array(self._goal)

    @property
    def phase(self) -> float | None:
        """The phase x of the running motion, or None before a goal."""
        return None if self._state is None else self._state.phase

    @property
    def orientation_target(self) -> tuple | None:
        """The orientation target of the last step, or None without ``orientation`` or a motion.

        A tuple (orientation (4,) x y z w, angular velocity (3,) rad/s, angular acceleration
        (3,) rad/s^2).
        """
        if self.orientation is None or self.orientation.state is None:
            return None
        return self.orientation.target

    def set_goal(self, goal: object, start: object | None = None,
                 orientation: object | None = None,
                 start_orientation: object | None = None) -> None:
        """Plan towards ``goal``, or re-target the running motion.

        With no motion or a finished one, a new motion starts at ``start`` (the current
        end-effector) or, without it, at the last target, from the last target's velocity.
        Mid-motion ``start`` is ignored: the state and phase carry on and the goal moves to the
        new one at ``goal_velocity_limit``. The goal a finished motion has reached (within
        ``goal_tolerance``) is not planned again: with y0 == g, Eq. 5.7 would replay the
        learned shape as an excursion, which is not what a re-sent goal asks for.

        Args:
            goal: (3,) m.
            start: (3,) m, or None.
            orientation: (4,) goal orientation x, y, z, w (with ``orientation``); None keeps
                the running goal, or for a new motion takes the demonstration's last one.
            start_orientation: (4,) the current tool orientation, the start of a new motion;
                None starts from the last orientation target, else the demonstration's first.

        Raises:
            ValueError: on vectors that are not finite 3-vectors, no start at all, or (Eq. 5.1 /
                5.5) a goal that would scale the learned shape by more than
                ``MAX_SHAPE_GAIN`` along some axis.
        """
        goal = as_point(goal, 'goal').tolist()
        if start is not None:
            start = as_point(start, 'start')
        if self._state is not None and not self._finished:
            self._check_shape_gain(goal, self._state.start)
            self._goal = goal
            if self.orientation is not None:
                self.orientation.retarget(orientation)
            return
        if self._finished and math.dist(goal, self._goal) <= self.config.goal_tolerance and \
                (self.orientation is None or orientation is None or
                 self._orientation_reached(orientation)):
            return
        if start is None:
            if self._state is None:
                raise ValueError('the first goal needs a start position')
            start = np.array(self._state.position)
        self._check_shape_gain(goal, start)
        velocity = None if self._state is None else self._state.velocity
        self._state = self.dmp.start(start, goal, self._tau, velocity)
        self.dmp.step(self._state, 0.0)
        if self.orientation is not None:
            plan = self.orientation
            if start_orientation is None:
                start_orientation = (self.demonstration.orientations[0] if plan.state is None
                                     else plan.state.orientation)
            plan.start(start_orientation, orientation, self._tau)
            plan.step(0.0, 1.0, 1.0)
        self._goal = goal
        self._finished = False
        self.clip_steps = 0

    def _orientation_reached(self, orientation: object) -> bool:
        goal = rotations.as_quaternion(orientation, 'goal orientation')
        return rotations.angle_between(goal, self.orientation.goal) <= \
            self.config.goal_orientation_tolerance

    def _check_shape_gain(self, goal: list, start: object) -> None:
        """Refuse goals that Eq. 5.1 / 5.5 would turn into a blown-up shape (§5.1).

        Their forcing term is (g - y0) times weights learned as 1 / (g_demo - y0_demo): along
        an axis the demonstration hardly moves (y of the arc), any other g - y0 multiplies the
        shape by orders of magnitude. Eq. 5.7 has no such factor.
        """
        if self.config.formulation not in ('schaal', 'goal_separated'):
            return
        span = np.asarray(goal) - np.asarray(start, dtype=float)
        demo_span = self.demonstration.end - self.demonstration.start
        shaped = np.any(self.dmp.weights != 0.0, axis=0)
        gain = np.abs(span[shaped]) / np.abs(demo_span[shaped])
        if np.any(gain > MAX_SHAPE_GAIN):
            raise ValueError(f'formulation {self.config.formulation!r} would scale the learned '
                             f'shape by {gain.max():.3g} (g - y0 = {span.tolist()} against '
                             f'{demo_span.tolist()} demonstrated); use formulation '
                             f"'modified' (Eq. 5.7)")

    def reset(self) -> None:
        """Drop the motion (no goal, not active); the learned DMP and the obstacles stay."""
        self._state = None
        self._goal = None
        self._last_time = None
        self._finished = False

    def set_obstacles(self, obstacles: list) -> None:
        """Replace the obstacles the coupling term avoids.

        Args:
            obstacles: list of ``hqp_controller.obstacles.Ellipsoid``.
        """
        self._coupling.set_obstacles(list(obstacles))

    def set_tau(self, tau: float) -> None:
        """Change the timescale of the running motion and of the next ones.

        Args:
            tau: s, > 0.
        """
        if not (math.isfinite(tau) and tau > 0.0):
            raise ValueError(f'tau must be finite and > 0, got {tau}')
        self._tau = float(tau)
        if self._state is not None:
            self._state.retime(float(tau))
        if self.orientation is not None and self.orientation.state is not None:
            self.orientation.state.retime(float(tau))

    def nominal_path(self, dt: float = 0.01, duration: float | None = None) -> Rollout:
        """Roll out the current motion without obstacles and without feedback (for plots).

        Args:
            dt: sample period, s.
            duration: length, s; ``None`` runs for tau.

        Returns:
            The rollout from the motion's start to its goal.

        Raises:
            ValueError: before a goal has been set.
        """
        if self._state is None:
            raise ValueError('no motion planned yet')
        return self.dmp.rollout(self._state.start, self._goal, self._state.tau, dt, duration)

    def step(self, feedback_position: object | None, t: float,
             feedback_orientation: object | None = None) -> tuple:
        """Advance to time ``t`` and return the target.

        The step is t minus the previous call's t: 0 on the first call after construction,
        when t does not advance or when it runs backwards (a restarted clock); at most
        ``max_dt``.

        Args:
            feedback_position: (3,) measured end-effector position, m, or None.
            t: time, s.
            feedback_orientation: (4,) measured tool orientation, or None; closed loop, the
                orientation DMP restarts from it as the position DMP does from the position.

        Returns:
            (position, velocity, acceleration), each (3,), m, m/s, m/s^2; clipped to the reach
            sphere with ``reach_clip`` (``clipped`` is then how far beyond it the DMP was, m,
            and ``clip_steps`` counts the clipped steps of this motion).

        Raises:
            ValueError: before any goal, or on a bad feedback or time.
        """
        if not math.isfinite(t):
            raise ValueError(f't must be finite, got {t}')
        if self._state is None:
            raise ValueError('step before set_goal: no motion to generate')
        feedback = None if feedback_position is None else \
            as_point(feedback_position, 'feedback_position').tolist()
        dt = 0.0 if self._last_time is None else min(max(t - self._last_time, 0.0),
                                                     self.config.max_dt)
        self._last_time = t
        state = self._state
        if dt > 0.0:
            error_sq = 0.0
            if feedback is not None:
                error_sq = sum((f - y) ** 2 for f, y in zip(feedback, state.position))
                if self.config.closed_loop:
                    state.position = list(feedback)
            self._move_goal(dt)
            h = dt / self.config.substeps
            restart = feedback_orientation if self.config.closed_loop else None
            for _ in range(self.config.substeps):
                coupling = self._coupling(state.position, state.scaled_velocity, state.tau) \
                    if self._coupling.active else None
                phase = state.phase
                self.dmp.step(state, h, coupling, error_sq)
                if self.orientation is not None:
                    self.orientation.step(h, phase, state.phase, restart)
                    restart = None
            self._update_finished()
        return self._clip(np.array(state.position), np.array(state.velocity),
                          np.array(state.acceleration))

    def _clip(self, position: np.ndarray, velocity: np.ndarray,
              acceleration: np.ndarray) -> tuple:
        """Project a target beyond the reach sphere onto it, without outward motion."""
        self.clipped = 0.0
        if self._reach is None:
            return position, velocity, acceleration
        center, radius = self._reach
        offset = position - center
        distance = float(np.linalg.norm(offset))
        if distance <= radius:
            return position, velocity, acceleration
        self.clipped = distance - radius
        self.clip_steps += 1
        outward = offset / distance
        velocity = velocity - max(0.0, float(velocity @ outward)) * outward
        acceleration = acceleration - max(0.0, float(acceleration @ outward)) * outward
        return center + radius * outward, velocity, acceleration

    def _move_goal(self, dt: float) -> None:
        """Move the DMP's goal towards the goal set, by at most goal_velocity_limit dt."""
        current, target = self._state.goal, self._goal
        gap = math.sqrt(sum((b - a) ** 2 for a, b in zip(current, target)))
        if gap == 0.0:
            return
        fraction = min(1.0, self.config.goal_velocity_limit * dt / gap)
        self._state.goal = [a + fraction * (b - a) for a, b in zip(current, target)]

    def _update_finished(self) -> None:
        state = self._state
        if state.phase > self._end_phase or state.goal != self._goal:
            self._finished = False
            return
        distance = math.sqrt(sum((y - g) ** 2 for y, g in zip(state.position, self._goal)))
        self._finished = distance <= self.config.goal_tolerance and (
            self.orientation is None
            or self.orientation.error_to_goal() <= self.config.goal_orientation_tolerance)
