"""Detours (beyond the thesis): a joint-space way out of a local minimum, planned when blocked.

The stacks of Chapters 3 and 4 are reactive: their hard avoidance rows (Eqs. 3.11-3.12) stop
the arm safely in front of what it cannot get round, and the fields of Section 4.3 steer tool0
only. An arm whose upper arm or forearm is held by an obstacle while tool0 is pulled straight
at the goal, or folded against the pedestal with the goal on the base's other side, comes to
rest in a local minimum of the whole arm (Fig. 3.13), and the blocked monitor
(``hqp_controller.blocked``) says so. A stack with a ``detour`` section then plans:

1. once the arm has been reported blocked for ``after`` seconds at rest (its posture averaged
   over the last ``REST_WINDOW`` moving by no more than ``still`` at any joint, tool0 coming
   no 1 cm closer to the goal; the goal not occupied: no configuration can reach that), a
   :class:`~hqp_controller.detour_planner.DetourPlanner`
   looks for a free configuration at the goal and a joint-space path to it, in
   ``checks_per_tick`` collision checks a tick (the obstacles as they were when it started,
   moving ones as their swept volume over ``horizon``; the margins above the stack's own safety
   distances, so following the path does not make the avoidance rows bind); a plan the arm,
   pushed about meanwhile, cannot join when it is found waits up to ``after`` for it to
   (:meth:`Detour._plan`);
2. the path is followed as a ``JointTarget`` of the reference task, every level above it still
   in force: the reference moves along the path at up to ``speed`` of each joint's speed limit,
   speeding up and slowing down within ``ramp`` of the acceleration limits, taking each corner
   at the rate whose velocity step the arm's acceleration absorbs within half of ``lag``
   (``hqp_controller.detour_path``), and waits (slows) while the arm lags it by more than
   ``lag``;
3. at the path's end the reference task tracks tool0 again: the goal itself, at rest
   (:meth:`Detour.hand_back`), until the goal changes or another plan starts. Progress is the
   arm's place along the path, in path time: the reference's path time less the arm's lag
   behind it, each joint's lag over its path speed (the path's own time scale,
   ``detour_path``). A path whose arm gets no ``STALL_ADVANCE`` further along it for
   ``stall_time`` (an avoidance row holding the arm: a moving obstacle came), or no further
   than its best for ``BEST_PATIENCE`` times that, is given up (:meth:`Detour._stalled`); an
   arm still closing in on a reference that waits for it (it was moving when the path started,
   and its stop overshot the start by more than ``lag``) is getting on, not stalled. One whose
   place moves on at less than a fifth of the path speed is reported blocked by what holds it
   (``hqp_controller.detour_progress``, through :meth:`Detour.note`).

At most ``attempts`` plans are made per goal (a new goal, 1 cm away or more, starts over).

Why the goal and not the tracked target after an arrival: the path ends at a configuration
with tool0 at the goal, reached at up to ``speed`` of the joints' limits along a way the
tracked target did not take. A closed-loop DMP target (``dmp_generator.generator``, §6.3.3)
restarts its position from tool0 every step but keeps its own velocity state, which relaxes
towards K (g - y) / D (Eq. 5.7, phase x near 0) with the time constant tau / D (0.24 s at the
sweep's tau 6 s): while the detour carried the arm up to 1.9 m about, that state followed where
tool0 had been, not where it is, and handed back at the goal it leads on past it (seed 71
scenes 119 and 378 on db8aa5c: at the goal, 0.79 and 0.46 cm, when their detours ended,
carried 1.4-2.0 cm off it at 10 cm/s, back within 1 cm 0.9-1.2 s later at the DMP's rate of
about 1 /s). The goal at rest is what that target converges to (Eq. 5.7: y -> g), tracked by
Eq. 3.4 (p_t = g, p_t' = 0) at the task's own gain; a new goal hands the arm back to it.
"""

from collections import deque
from dataclasses import dataclass, fields
import math
from typing import Any, Deque, Mapping, Optional, Sequence, Tuple

from hqp_controller.detour_path import TimedPath
from hqp_controller.detour_planner import DetourPlanner
from hqp_controller.detour_progress import DetourProgress
from hqp_controller.environment import load as load_environment
from hqp_controller.free_space import FreeSpace
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_controller.targets import JointTarget, Target
from hqp_controller.tasks.self_avoidance import SelfCollisionModel
from hqp_controller.validation import positive
import numpy as np

#: ``Detour.status`` while a path is planned.
PLANNING = 'planning'
#: ``Detour.status`` while a path is followed.
FOLLOWING = 'following'
#: Goal displacement, m, that makes a new goal (its attempts start over).
NEW_GOAL = 0.01
#: Approach to the goal, m, after which a blocked arm counts as progressing (not planned for).
PROGRESS = 0.01
#: Distance, rad (largest joint), from the path's end at which a detour has arrived.
ARRIVED = 0.02
#: Share of ``lag`` a corner of the path may leave behind (the rest is the tracking's own).
CORNER_LAG = 0.5
#: Advance, s of path time, of the arm's place along the path (:meth:`Detour._follow`) that
#: counts as progress for ``stall_time``.
STALL_ADVANCE = 0.01
#: Multiple of ``stall_time`` within which that place must rise above its best
#: (:meth:`Detour._stalled`).
BEST_PATIENCE = 3.0
#: Time, s, over which the posture of the rest test is averaged (:meth:`Detour._posture`): an
#: arm held in a local minimum can swing to and fro in place at its acceleration bounds (the
#: lower levels' solution flips sign across a posture, and the arm overshoots it by its
#: braking distance: seed 62 Panda scene 4, the wrist at 2.6 rad/s and +-0.19 rad, period
#: 0.5 s), which the instantaneous posture takes for motion; a steady drift moves the mean as
#: fast, half a window late.
REST_WINDOW = 1.0


@dataclass(frozen=True)
class DetourConfig:
    """A stack's ``detour`` section.

    Attributes:
        after: time, s, the arm is reported blocked before a detour is planned.
        checks_per_tick: collision checks of planning per control tick.
        max_checks: checks after which a plan is given up.
        speed: the path's speed, a fraction in (0, 1] of each joint's speed limit.
        ramp: the path's acceleration, a fraction in (0, 1] of each joint's acceleration limit.
        lag: rad, the largest joint lag behind the path's reference before it slows down.
        still: rad, the largest joint displacement of an arm blocked "at rest", of its posture
            averaged over ``REST_WINDOW`` (a blocked arm pushed to and fro between rows, or
            swinging in place, moves a little).
        stall_time: s without progress along the path before the detour is given up.
        attempts: plans per goal.
        obstacle_margin: m, capsule to obstacle clearance of the path (above the stack's).
        environment_margin: m, capsule to pedestal and floor clearance of the path.
        self_margin: m, hull to hull clearance of the path.
        horizon: s, moving obstacles are avoided as their swept volume over this time.
        seed: the planner's random seed (plans are deterministic).
    """

    after: float = 1.0
    checks_per_tick: int = 30
    max_checks: int = 20000
    speed: float = 0.5
    ramp: float = 0.5
    lag: float = 0.1
    still: float = 0.3
    stall_time: float = 1.0
    attempts: int = 2
    obstacle_margin: float = 0.05
    environment_margin: float = 0.04
    self_margin: float = 0.015
    horizon: float = 1.0
    seed: int = 0

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> 'DetourConfig':
        """Build and check a configuration from a stack's ``detour`` mapping.

        Raises:
            ValueError: an unknown key, or a value out of its range.
        """
        if not isinstance(mapping, Mapping):
            raise ValueError(f"a stack's detour must be a mapping, got {mapping!r}")
        names = {f.name: f.type for f in fields(cls)}
        unknown = sorted(set(mapping) - set(names))
        if unknown:
            raise ValueError(f'unknown detour parameters {unknown}; known: {sorted(names)}')
        values = {}
        for name, value in mapping.items():
            kind = int if names[name] in (int, 'int') else float
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                    kind is int and value != int(value)):
                raise ValueError(f'detour {name} must be a number, got {value!r}')
            values[name] = kind(value)
        config = cls(**values)
        for name in ('after', 'stall_time', 'lag', 'still', 'horizon'):
            positive(getattr(config, name), f'detour {name}')
        for name in ('speed', 'ramp'):
            if not 0.0 < getattr(config, name) <= 1.0:
                raise ValueError(f'detour {name} must be in (0, 1], got {getattr(config, name)}')
        for name in ('checks_per_tick', 'max_checks', 'attempts'):
            if getattr(config, name) < 1:
                raise ValueError(f'detour {name} must be >= 1, got {getattr(config, name)}')
        for name in ('obstacle_margin', 'environment_margin', 'self_margin'):
            if not getattr(config, name) >= 0.0:
                raise ValueError(f'detour {name} must be >= 0 m, got {getattr(config, name)}')
        return config


class Detour:
    """Plans and follows detours for one controller (not thread-safe).

    Args:
        config: the stack's ``detour`` section.
        robot: the controller's arm (limits, kinematics).
        environment_file: the environment YAML the stack avoids (its pedestal also places the
            arm's collision hulls); '' for the source tree's ``config/environment.yaml``.
    """

    def __init__(self, config: DetourConfig, robot: RobotModel,
                 environment_file: str = '') -> None:
        self.config = config
        self.robot = robot
        self.environment = load_environment(environment_file or None)
        self._self_model = SelfCollisionModel(robot.description, environment_file)
        cap = robot.description.detour_self_margin
        #: The hull to hull margin of the paths, m: the stack's, at most the arm's own cap.
        self.self_margin = config.self_margin if cap is None else min(config.self_margin, cap)
        speeds = config.speed * robot.qd_max
        #: (n,) joint speeds along the path at full path speed, rad/s.
        self._speeds = speeds
        # The path time's acceleration, 1/s^2, that keeps every joint within ``ramp`` of its
        # acceleration limit at full path speed.
        self._path_acceleration = float(np.min(config.ramp * robot.qdd_max / speeds))
        #: Plans made and given up (counts over the controller's life).
        self.planned = 0
        self.failed = 0
        self.reset()

    def reset(self) -> None:
        """Forget the goal, its attempts and any detour under way."""
        self.status = ''
        self._goal: Optional[np.ndarray] = None
        self._attempts = 0
        self._blocked_since: Optional[float] = None
        self._blocked_at = np.zeros(self.robot.dof)
        self._blocked_distance = math.inf
        self._postures: Deque[Tuple[float, np.ndarray]] = deque()
        self._planner: Optional[DetourPlanner] = None
        self._found_at: Optional[float] = None
        self._path: Optional[TimedPath] = None
        self._progress: Optional[DetourProgress] = None
        #: Whether a path has arrived at this goal (no plan started since): see ``hand_back``.
        self.arrived = False

    def hand_back(self, target: Target, goal: Optional[np.ndarray]) -> Target:
        """Return the Cartesian target the reference task tracks once no path is followed.

        After a path has arrived at the goal (module docstring, item 3), the goal at rest
        (Eq. 3.4 with p_t = goal, p_t' = 0; the target's orientation kept), so a tracked target
        whose velocity was built up while the detour moved the arm does not carry it off the
        goal it has reached; otherwise ``target`` itself.

        Args:
            target: this tick's tracked target (e.g. the DMP's).
            goal: (3,) the movement's goal, m, or None.
        """
        if not self.arrived or goal is None or self.status:
            return target
        return Target(goal, np.zeros(3), target.orientation, target.angular_velocity)

    def reference(self, q: np.ndarray, tool: np.ndarray, goal: Optional[np.ndarray],
                  obstacles: Sequence[Ellipsoid], blocked: str, t: float,
                  dt: float) -> Optional[JointTarget]:
        """Return this tick's joint-space reference, or None when no detour is followed.

        Args:
            q: (n,) measured joint positions, rad.
            tool: (3,) tool0's position, m.
            goal: (3,) the movement's goal, m, or None (no detour without one).
            obstacles: the obstacles now, base_link.
            blocked: what the blocked monitor reported last tick ('' if nothing), less a goal
                occupied by an obstacle.
            t: time, s.
            dt: control period, s.
        """
        if goal is None:
            if self._goal is not None:
                self.reset()
            return None
        if self._goal is None or float(np.max(np.abs(goal - self._goal))) >= NEW_GOAL:
            self.reset()
            self._goal = np.array(goal, dtype=float)
        posture = self._posture(q, t, dt)
        if self.status == FOLLOWING:
            return self._follow(q, t, dt)
        if self.status == PLANNING:
            return self._plan(q, posture, t, dt, blocked)
        if not blocked:
            self._blocked_since = None
            return None
        distance = float(np.linalg.norm(tool - self._goal))
        if self._blocked_since is None or \
                float(np.max(np.abs(posture - self._blocked_at))) > self.config.still or \
                distance < self._blocked_distance - PROGRESS:
            # Only an arm at rest and making no progress is planned for: one pushed about by a
            # moving obstacle would have left the plan's start before it is followed, and one
            # still creeping closer (reported blocked, converging short of the goal) may yet
            # arrive on its own.
            self._blocked_since, self._blocked_at = t, posture
            self._blocked_distance = distance
        if t - self._blocked_since + 1e-9 < self.config.after or \
                self._attempts >= self.config.attempts:
            return None
        config = self.config
        space = FreeSpace(self.robot, list(obstacles), environment=self.environment,
                          obstacle_margin=config.obstacle_margin,
                          environment_margin=config.environment_margin,
                          self_margin=self.self_margin, horizon=config.horizon,
                          self_model=self._self_model)
        self._blocked_at = posture
        self._planner = DetourPlanner(space, q.copy(), self._goal,
                                      seed=config.seed + self._attempts,
                                      max_checks=config.max_checks)
        self.arrived = False
        self._attempts += 1
        self.planned += 1
        self.status = PLANNING
        return self._plan(q, posture, t, dt, blocked)

    def _posture(self, q: np.ndarray, t: float, dt: float) -> np.ndarray:
        """Return the (n,) posture, rad, averaged over the ticks of the last ``REST_WINDOW``.

        The rest test compares it, not ``q`` (``REST_WINDOW``). A new goal starts it over, and
        until its ticks span the window it is ``q`` itself: the mean of a window still filling
        moves at half the arm's speed, and would take a drifting arm for one at rest.
        """
        postures = self._postures
        postures.append((t, np.array(q, dtype=float)))
        while postures[0][0] <= t - REST_WINDOW + 1e-9:
            postures.popleft()
        if t - postures[0][0] < REST_WINDOW - dt - 1e-9:
            return postures[-1][1]
        return np.mean([p for _, p in postures], axis=0)

    def _plan(self, q: np.ndarray, posture: np.ndarray, t: float, dt: float,
              blocked: str) -> Optional[JointTarget]:
        """Advance the planner by a tick's checks; start following once it has a path.

        An arm that gets going on its own meanwhile (no longer reported blocked, and moved
        away from the plan's start) ends the planning, and the attempt is not counted: it is
        planned for again once blocked at rest for ``after``. One still blocked that is pushed
        about (by a moving obstacle, or creeping along one) keeps the planning's work: its path
        starts from where the arm is when the plan is found, if the joint-space segment there
        keeps the plan's margins (:meth:`_joined`). If it does not, the plan is kept for
        ``after`` more and joined on the first tick the arm can join it (a blocked arm pushed
        to and fro between rows swings back through the plan's start, a wrist at 1-2 rad/s
        over 0.3-0.5 rad, and a plan dropped at once is lost to the swing again and again);
        after that it is planned for again.
        """
        planner = self._planner
        moved = float(np.max(np.abs(posture - self._blocked_at))) > self.config.still
        if moved and not blocked:
            self._drop_plan()
            return None
        planner.advance(self.config.checks_per_tick)
        if planner.plan is not None:
            path = self._joined(q, planner)
            if path is None:
                if self._found_at is None:
                    self._found_at = t
                if t - self._found_at + 1e-9 >= self.config.after:
                    self._drop_plan()
                return None
            self._start(path, t, dt)
            return self._follow(q, t, dt)
        if planner.failed:
            self._give_up()
        return None

    def _joined(self, q: np.ndarray, planner: DetourPlanner) -> Optional[np.ndarray]:
        """Return the plan's path (K, n) rad from ``q``, None if ``q`` cannot join its start.

        The segment from ``q`` to the plan's start keeps the shallower of their levels (as the
        planner's own edges do: no deeper into a margin than its ends); checked at once, as a
        drift of ``still`` rad is a few samples.
        """
        path = planner.plan.path
        drift = float(np.max(np.abs(q - path[0])))
        if drift <= 1e-9:
            return path
        if drift > self.config.still:
            clearances = planner.space.clearances(q)
            level = np.minimum([clearances.obstacles, clearances.environment,
                                clearances.self_collision], 0.0)
            if not planner.space.segment_free(q, path[0],
                                              threshold=np.minimum(level, planner.plan.levels[0])):
                return None
        return np.vstack((q, path))

    def _drop_plan(self) -> None:
        """End the planning without counting the attempt."""
        self._attempts -= 1
        self.planned -= 1
        self._end()

    def _start(self, path: np.ndarray, t: float, dt: float) -> None:
        """Follow ``path`` (K, n) rad, timed at the path speed (``hqp_controller.detour_path``).

        Its progress is judged over windows of 1 s (``hqp_controller.detour_progress``).
        """
        self._path = TimedPath(path, self._speeds, self.robot.qdd_max,
                               CORNER_LAG * self.config.lag)
        self._progress = DetourProgress(max(2, round(1.0 / dt)), dt)
        self._tau = 0.0
        self._rate = 0.0
        self._position = self._low = self._best = 0.0
        self._progress_time = self._best_time = t
        self._planner = None
        self._found_at = None
        self.status = FOLLOWING

    def _follow(self, q: np.ndarray, t: float, dt: float) -> Optional[JointTarget]:
        """Return the path's reference this tick; None once arrived, or given up when stalled.

        The arm's place along the path (module docstring, item 3) is recorded for ``note``.
        """
        path = self._path
        total = path.total
        here = path.point(self._tau)
        lag = float(np.max(np.abs(q - here)))
        if self._tau >= total and lag <= ARRIVED:
            self._end()
            self.arrived = True
            return None
        accel = self._path_acceleration
        if lag > self.config.lag:
            rate = max(0.0, self._rate - accel * dt)
        else:
            rate = min(1.0, self._rate + accel * dt)
        # Slow down in time to take each corner at its rate and to stop at the path's end.
        rate = min(rate, path.rate_limit(self._tau, accel))
        tau = min(total, self._tau + rate * dt)
        if self._stalled(self._tau - float(np.max(np.abs(q - here) / self._speeds)), t):
            self._give_up()
            return None
        following = path.point(tau)
        self._tau, self._rate = tau, rate
        return JointTarget(following, (following - here) / dt)

    def _stalled(self, position: float, t: float) -> bool:
        """Record the arm's place along the path (s of path time) at ``t`` (s): stalled yet.

        Progress is a rise of ``STALL_ADVANCE`` above the lowest place since the last progress
        (an arm closing in on the path after being carried past its start gets on), and none
        for ``stall_time`` stalls the path. So that an arm pushed to and fro does not get on
        for ever, the path stalls too once its place has not risen ``STALL_ADVANCE`` above its
        best for ``BEST_PATIENCE`` times ``stall_time``.
        """
        self._position = position
        if position >= self._low + STALL_ADVANCE:
            self._low, self._progress_time = position, t
        self._low = min(self._low, position)
        if position >= self._best + STALL_ADVANCE:
            self._best, self._best_time = position, t
        stall = self.config.stall_time
        return t - self._progress_time >= stall or t - self._best_time >= BEST_PATIENCE * stall

    def note(self, binding: Sequence[str], limits: Sequence[str]) -> str:
        """Record what held this tick's solve; what blocks the detour followed ('' if none).

        Args:
            binding: sources of the tick's active avoidance rows, one per row.
            limits: other limits acting this tick.

        Returns:
            '' unless a path is followed and has not been getting on
            (``hqp_controller.detour_progress``): then what held it.
        """
        if self.status != FOLLOWING or self._progress is None:
            return ''
        return self._progress.update(self._position, binding, limits)

    def _give_up(self) -> None:
        """Stop planning or following, counted as failed."""
        self.failed += 1
        self._end()

    def _end(self) -> None:
        """Stop planning or following; another attempt needs the arm blocked again."""
        self.status = ''
        self._planner = None
        self._found_at = None
        self._path = None
        self._progress = None
        self._blocked_since = None
