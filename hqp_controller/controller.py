"""The 100 Hz kinematic controller: state in, joint velocities out (thesis Fig. 6.1, Alg. 3).

``Controller.step`` runs one tick: kinematics of the measured q, the stack's rows, the HQP solve,
the safe exit when the active search does not converge, and a last guard that keeps the command
finite, within the velocity bounds (Eq. 3.6) and within the acceleration bounds (Eq. 3.7) of the
previous command, whatever happened before it.

A stack with a ``detour`` section (beyond the thesis) plans a joint-space path when the arm is
blocked in a local minimum and follows it under every level, and once it has arrived tracks
the goal at rest instead of the target (``Detour.hand_back``, ``hqp_controller.detour``); one
with a ``pinch_escape`` section holds an escape from obstacles closing on a link from opposite
sides right below the hard avoidance level, or one certified clear right below its
``verified_after`` level (``hqp_controller.pinch_escape``).
"""

from dataclasses import fields as dataclass_fields
import math
import time
from typing import Any, Dict, Mapping, Optional, Sequence, Union

from hqp_controller.blocked import BlockedMonitor, goal_clearance, JOINT_LIMITS, occupying
from hqp_controller.controller_kernels import clip_command, level_summary
from hqp_controller.controller_types import ControllerConfig, ControlOutput, EndEffector, Solve
from hqp_controller.detour import Detour, DetourConfig, FOLLOWING
from hqp_controller.hqp import HQPSolver, Level, LevelViews
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.pinch_escape import PinchEscape, PinchEscapeConfig
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import load, RobotDescription
from hqp_controller.stack import LevelOutput, Stack
from hqp_controller.stack_presets import load_stack
from hqp_controller.targets import Goal, Target
from hqp_controller.tasks.base import TickState
import numpy as np

__all__ = ['Controller', 'ControllerConfig', 'ControlOutput', 'EndEffector']


class Controller:
    """The HQP stack-of-tasks controller of an arm (the UR10 unless ``config.robot`` says).

    Args:
        config: a ``ControllerConfig``, a mapping of its fields, or a stack preset name / path.
        **overrides: fields of ``ControllerConfig`` replacing those of ``config``.
    """

    def __init__(self, config: Union[ControllerConfig, Mapping[str, Any], str, None] = None,
                 **overrides: Any) -> None:
        if config is None:
            config = ControllerConfig()
        elif isinstance(config, str):
            config = ControllerConfig(stack=config)
        elif isinstance(config, Mapping):
            config = ControllerConfig.from_mapping(config)
        elif not isinstance(config, ControllerConfig):
            raise ValueError(f'config must be a ControllerConfig, mapping or preset, got '
                             f'{config!r}')
        if overrides:
            values = {f.name: getattr(config, f.name) for f in dataclass_fields(ControllerConfig)}
            values.update(overrides)
            config = ControllerConfig.from_mapping(values)
        self.config = config
        self.dt = config.dt
        description = config.robot if isinstance(config.robot, RobotDescription) else load(
            config.robot, config.tool_frame)
        self.robot = RobotModel(description, q_min=config.q_min,
                                q_max=config.q_max, qd_max=config.qd_max,
                                qdd_max=config.qdd_max)
        if isinstance(config.stack, str):
            self.stack = load_stack(config.stack, config.task_parameters, robot=description)
        else:
            self.stack = Stack.from_config(config.stack, config.task_parameters, description)
        self.solver = HQPSolver(self.robot.dof, max_iterations=int(config.max_iterations))
        self._diagnostic_keys = {level.name: (f'rows_{level.name}', f'active_{level.name}',
                                              f'slack_{level.name}')
                                 for level in self.stack.levels}
        self._level_zeros: Dict[str, Any] = {}
        for rows, active, slack in self._diagnostic_keys.values():
            self._level_zeros.update({rows: 0, active: 0, slack: 0.0})
        self._step_limit = self.robot.qdd_max * self.dt
        self.safe_exit_count = 0
        self.safe_exit_streak = 0
        self.clamp_count = 0
        self.ticks = 0
        self._blocked = BlockedMonitor(window=max(2, round(config.rate)))
        # A goal nearer an obstacle than this is out of tool0's reach by more than the
        # monitor's tolerance: blocked by that obstacle at once.
        self.goal_clearance = (goal_clearance(self.stack, self.robot)
                               - self._blocked.tolerance)
        self._obstacles = ObstacleSet()
        self.detour: Optional[Detour] = None
        # The environment file the stack's tasks read (an installed package passes its own).
        given = config.task_parameters.get('environment_avoidance') or {}
        environment_file = str(given.get('environment') or '')
        if self.stack.detour is not None:
            self.detour = Detour(DetourConfig.from_mapping(self.stack.detour), self.robot,
                                 environment_file)
        self.escape: Optional[PinchEscape] = None
        self._escape_at = self._verified_at = 0
        if self.stack.pinch_escape is not None:
            self.escape = PinchEscape(PinchEscapeConfig.from_mapping(self.stack.pinch_escape),
                                      self.robot, environment_file)
            self._escape_at = self._escape_index(self.escape.config.after_level)
            verified = self.escape.config.verified_after
            self._verified_at = self._escape_index(verified) if verified else self._escape_at
            self._diagnostic_keys['pinch_escape'] = ('rows_pinch_escape', 'active_pinch_escape',
                                                     'slack_pinch_escape')
            self._level_zeros.update({'rows_pinch_escape': 0, 'active_pinch_escape': 0,
                                      'slack_pinch_escape': 0.0})
        self._slacks: Dict[str, float] = {}
        self._unoccupied_block = ''
        self.reset()

    def _escape_index(self, after: str) -> int:
        """Return the stack position the escape level is inserted at (after level ``after``)."""
        names = [level.name for level in self.stack.levels]
        if after not in names or 'pinch_escape' in names:
            raise ValueError(f'pinch_escape after_level {after!r} must name a level of the '
                             f'stack {names}, and no level may be called pinch_escape')
        return names.index(after) + 1

    @property
    def previous_command(self) -> np.ndarray:
        """The last command sent, (n,) rad/s."""
        return self._qd_previous.copy()

    def reset(self, q: Optional[Sequence[float]] = None,
              qd: Optional[Sequence[float]] = None) -> None:
        """Start over: forget previous commands, the solver's active set and the fields' state.

        Args:
            q: (n,) current joint positions, rad (checked only).
            qd: (n,) current joint velocities, rad/s, the baseline of the acceleration bound
                (default 0: the robot is at rest); clipped to the velocity bounds.
        """
        if q is not None:
            self._check_vector(q, 'q')
        start = np.zeros(self.robot.dof) if qd is None else self._check_vector(qd, 'qd')
        self._qd_previous = np.clip(start, -self.robot.qd_max, self.robot.qd_max)
        self._qd_before = self._qd_previous.copy()
        self.safe_exit_streak = 0
        self.solver.reset()
        self.stack.reset()
        self._blocked.reset()
        self._unoccupied_block = ''
        self._slacks = {}
        if self.detour is not None:
            self.detour.reset()
        if self.escape is not None:
            self.escape.reset()

    def _check_vector(self, value: Sequence[float], what: str) -> np.ndarray:
        array = np.asarray(value, dtype=float).reshape(-1)
        if array.shape != (self.robot.dof,) or not np.all(np.isfinite(array)):
            raise ValueError(f'{what} must be {self.robot.dof} finite numbers, got {value!r}')
        return array

    def step(self, q: Sequence[float], target: Optional[Union[Target, Goal]],
             obstacles: Union[ObstacleSet, Sequence[Ellipsoid]] = (), t: float = 0.0,
             goal: Optional[Sequence[float]] = None) -> ControlOutput:
        """Run one control tick.

        Args:
            q: (n,) measured joint positions, rad, UR driver order (may be outside the limits).
            target: a ``Target`` (tracking, Eq. 3.4), a ``Goal`` (attractor, Eqs. 4.2-4.5) or
                None (hold still within the bounds).
            obstacles: ellipsoids in base_link, as an ``ObstacleSet`` or a sequence (whose
                set is rebuilt only when its ellipsoid objects change).
            t: time, s.
            goal: (3,) the goal of the movement being tracked, m, or None; only fields
                configured with ``goal: movement`` use it.

        Returns:
            The command, the end-effector pose and diagnostics: ``solve_time_us``,
            ``tick_time_us`` (wall time), ``tick_cpu_us`` (this thread's CPU time: the wall
            time less any preemption by other processes), ``iterations``, ``converged``,
            ``rows_<level>`` and ``active_<level>`` (active rows), ``slack_<level>`` (norm of the
            level's violation), ``active_fields`` (comma-separated), ``safe_exit`` (the policy
            used, '' if none; ``zero`` after ``safe_exit_ticks`` consecutive ones),
            ``safe_exit_streak``, ``clamped`` and ``scale`` (the last-resort scaling),
            ``blocked_by`` (the obstacle ``ns/id`` occupying the goal, or the obstacle or
            ``environment/<shape>`` whose avoidance rows hold the arm short of its goal, else
            ``joint_limits``, ``field/<name>`` or ``no_progress``; '' if none:
            ``hqp_controller.blocked``),
            ``goal_distance`` (tool0 to the goal, else to the reference, m; NaN without
            either), with a detour stack ``detour`` ('', ``planning`` or ``following``),
            ``detours_planned`` and ``detours_failed``, with a pinch escape ``pinch_escape``
            ('' or ``escaping``), ``pinch_escapes`` (escapes taken) and
            ``pinch_escape_clearance`` (the escape's predicted least clearance, m),
            ``pinch_escape_verified`` (whether it is certified clear), and
            running counts.

        Raises:
            ValueError: q not n finite numbers, or a target or obstacle of the wrong type.
        """
        started, cpu_started = time.perf_counter(), time.thread_time()
        obstacles, goal = self._checked_inputs(target, obstacles, goal)
        kinematics = self.robot.forward(q)  # raises ValueError unless q is n finite numbers
        reference = target
        if self.detour is not None:
            joint_target = self.detour.reference(kinematics.q, kinematics.tool_position,
                                                 _movement_goal(target, goal),
                                                 obstacles, self._unoccupied_block, float(t),
                                                 self.dt)
            if joint_target is not None:
                reference = joint_target
            elif isinstance(target, Target):
                reference = self.detour.hand_back(target, _movement_goal(target, goal))
        state = TickState(self.robot, kinematics, self._qd_previous, reference, obstacles,
                          float(t), self.dt, self.config.kappa, goal)
        diagnostics: Dict[str, Any] = {'stack': self.stack.name, 'error': ''}
        escape = None if self.escape is None else self.escape.level(
            kinematics.q, self._qd_previous, obstacles, self._slacks, float(t), self.dt)
        solve = self._solve(state, diagnostics, escape)
        if self.escape is not None:
            self._slacks = {name: diagnostics.get(f'slack_{name}', 0.0)
                            for name in self.escape.config.watch}
            diagnostics['pinch_escape'] = self.escape.status
            diagnostics['pinch_escapes'] = self.escape.escapes
            diagnostics['pinch_escape_clearance'] = self.escape.clearance
            diagnostics['pinch_escape_verified'] = self.escape.verified
        command, safe_exit, scale = self._command(solve.solution, solve.converged)
        clamped = scale < 1.0
        self.clamp_count += int(clamped)
        self.ticks += 1
        self._qd_before = self._qd_previous
        self._qd_previous = command
        diagnostics.update({
            'solve_time_us': solve.time * 1e6, 'iterations': int(solve.iterations),
            'converged': bool(solve.converged), 'safe_exit': safe_exit,
            'clamped': bool(clamped), 'scale': float(scale),
            'safe_exit_count': self.safe_exit_count, 'safe_exit_streak': self.safe_exit_streak,
            'clamp_count': self.clamp_count, 'ticks': self.ticks,
            'tick_time_us': (time.perf_counter() - started) * 1e6,
            'tick_cpu_us': (time.thread_time() - cpu_started) * 1e6,
        })
        diagnostics['blocked_by'] = self._blocked_by(kinematics.tool_position, target, goal,
                                                     obstacles, solve)
        diagnostics['goal_distance'] = self._blocked.distance
        if self.detour is not None:
            self._detour_diagnostics(diagnostics, solve)
        end_effector = EndEffector(kinematics.tool_position, kinematics.tool_quaternion)
        return ControlOutput(command.copy(), diagnostics, end_effector)

    def _checked_inputs(self, target: Optional[Union[Target, Goal]],
                        obstacles: Union[ObstacleSet, Sequence[Ellipsoid]],
                        goal: Optional[Sequence[float]]) -> tuple:
        """Return the obstacles as a set and the goal as (3,) m or None; refuse bad types."""
        if target is not None and not isinstance(target, (Target, Goal)):
            raise ValueError(f'target must be a Target, a Goal or None, got {target!r}')
        obstacles = self._obstacle_set(obstacles)
        if goal is not None:
            goal = np.asarray(goal, dtype=float).reshape(-1)
            if goal.shape != (3,) or not np.all(np.isfinite(goal)):
                raise ValueError(f'goal must be 3 finite numbers, got {goal!r}')
        return obstacles, goal

    def _solve(self, state: TickState, diagnostics: Dict[str, Any],
               escape: Optional[Level] = None) -> Solve:
        """Build the stack's rows and solve them; fill the levels' diagnostics.

        ``escape``, a pinch escape's level, is solved right below its ``after_level`` (its
        ``verified_after`` while it is certified clear).

        A degenerate tick (a ValueError, LinAlgError or FloatingPointError of the rows or the
        solver) is recorded in ``diagnostics['error']`` and gives no solution: the safe exit
        takes over, since it must not stop a moving robot abruptly.
        """
        solve = Solve()
        try:
            outputs = self.stack.build(state)
            if escape is not None:
                at = self._verified_at if self.escape.verified else self._escape_at
                outputs.insert(at, LevelOutput('pinch_escape', escape))
            kept = [output for output in outputs if output.level is not None]
            levels = [output.level for output in kept]
            solve_started = time.perf_counter()
            result = self.solver.solve(levels)
            solve.time = time.perf_counter() - solve_started
            solve.solution, solve.converged = result.x, result.converged
            solve.iterations = result.iterations
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as error:
            diagnostics['error'] = f'{type(error).__name__}: {error}'
            diagnostics['active_fields'] = ''
            return solve
        counts = self._level_diagnostics(diagnostics, levels, result)
        fields_on = [name for output in outputs for name in output.active_fields]
        diagnostics['active_fields'] = ','.join(fields_on)
        solve.limits.extend(f'field/{name}' for name in fields_on)
        for index, (output, count) in enumerate(zip(kept, counts)):
            if not count:
                continue
            if output.name == 'safety_bounds':
                # A stopped arm binds these only at a joint's position limit (Eq. 3.5).
                solve.limits.append(JOINT_LIMITS)
            sources = output.sources
            if any(sources):
                solve.binding.extend(sources[i] for i in np.flatnonzero(result.active[index])
                                     if sources[i])
        return solve

    def _level_diagnostics(self, diagnostics: Dict[str, Any], levels: Sequence[Any],
                           result: Any) -> np.ndarray:
        """``rows_<level>``, ``active_<level>`` and ``slack_<level>`` of every level.

        Returns:
            (p,) the number of active rows of each solved level.
        """
        keys = self._diagnostic_keys
        # Every level of the stack has an output, in order: the same zeros every tick.
        diagnostics.update(self._level_zeros)
        active, slack = result.active, result.slack
        if type(active) is LevelViews and type(slack) is LevelViews and active.flat.size:
            summary = np.empty((2, len(levels)))
            level_summary(active.flat, slack.flat, active.ends, summary)
            counts, norms = summary[0].tolist(), summary[1].tolist()
        else:
            counts = [np.count_nonzero(rows) for rows in active]
            norms = [math.sqrt(w @ w) for w in slack]
        for level, count, norm in zip(levels, counts, norms):
            names = keys[level.name]
            diagnostics[names[0]] = level.m
            diagnostics[names[1]] = int(count)
            diagnostics[names[2]] = norm
        return counts

    def _command(self, solution: Optional[np.ndarray], converged: bool) -> tuple:
        """Return the command within the bounds: the solution, else the safe exit (Alg. 3).

        Returns:
            The command (n,) rad/s, the safe exit used ('' if none) and the last-resort scale
            of ``_enforce_bounds`` (1.0 when none was needed).
        """
        safe_exit = ''
        command = _EMPTY if solution is None else self._clip_command(solution)
        if command is _EMPTY or not converged or command is _NOT_FINITE:
            self.safe_exit_streak += 1
            safe_exit = (self.config.safe_exit
                         if self.safe_exit_streak <= self.config.safe_exit_ticks else 'zero')
            solution = self._safe_exit(safe_exit)
            self.safe_exit_count += 1
            command = self._clip_command(solution)
        else:
            self.safe_exit_streak = 0
        if command is _NOT_FINITE or command is _OUTSIDE:
            command, scale = self._enforce_bounds(solution)
        else:
            scale = 1.0
        return command, safe_exit, scale

    def _blocked_by(self, tool: np.ndarray, target: Optional[Union[Target, Goal]],
                    goal: Optional[np.ndarray], obstacles: ObstacleSet, solve: Solve) -> str:
        """Update the blocked monitor with this tick; what blocks the arm, '' if nothing.

        The goal is the movement's, else the reference. Only a goal that stays put (a movement
        goal, an attractor's) is checked for an obstacle occupying it: a tracked target passing
        through an obstacle's margin on its way is not the end of the movement.
        """
        goal = _movement_goal(target, goal)
        aim = goal if goal is not None else (None if target is None else target.position)
        occupied = '' if goal is None else occupying(goal, obstacles, self.goal_clearance)
        blocked = self._blocked.update(tool, aim, solve.binding, solve.limits, occupied)
        self._unoccupied_block = '' if occupied else blocked
        return blocked

    def _detour_diagnostics(self, diagnostics: Dict[str, Any], solve: Solve) -> None:
        """Add the detour's state to the diagnostics.

        An arm on its way round is not blocked, unless its path has not been getting on (what
        held it: ``Detour.note``).
        """
        detour = self.detour
        diagnostics['detour'] = detour.status
        diagnostics['detours_planned'] = detour.planned
        diagnostics['detours_failed'] = detour.failed
        if detour.status == FOLLOWING:
            # The monitor starts afresh at the detour's end: its windows would otherwise hold
            # the way round (away from the goal, at times) against the arm.
            self._blocked.reset()
            diagnostics['blocked_by'] = detour.note(solve.binding, solve.limits)

    def _obstacle_set(self, obstacles: Union[ObstacleSet, Sequence[Ellipsoid]]) -> ObstacleSet:
        """Return ``obstacles`` as a set, rebuilding its arrays only when the obstacles change.

        A caller passing the same ellipsoid objects tick after tick (a node between two
        ``/obstacles`` messages) gets the set built at the first of those ticks.
        """
        if isinstance(obstacles, ObstacleSet):
            return obstacles
        if not isinstance(obstacles, (list, tuple)):
            obstacles = list(obstacles)
        cached = self._obstacles
        if not cached.same_items(obstacles):
            cached = self._obstacles = ObstacleSet(obstacles)
        return cached

    def _safe_exit(self, policy: str) -> np.ndarray:
        """Algorithm 3's safe exit value x* for ``policy``."""
        if policy == 'zero':
            return np.zeros(self.robot.dof)
        if policy == 'hold':
            return self._qd_previous.copy()
        change = np.clip(self._qd_previous - self._qd_before, -self._step_limit, self._step_limit)
        return self._qd_previous + change

    def _bounds(self) -> tuple:
        """Return the box the command must lie in: Eq. 3.6 intersected with Eq. 3.7."""
        lower = np.maximum(-self.robot.qd_max, self._qd_previous - self._step_limit)
        upper = np.minimum(self.robot.qd_max, self._qd_previous + self._step_limit)
        return lower, upper

    def _clip_command(self, command: np.ndarray) -> np.ndarray:
        """Clip ``command`` into the bounds: the fast path of :meth:`_enforce_bounds`.

        Returns:
            The clipped command (6,) rad/s when it was within 1e-9 rad/s of the bounds (the
            result ``_enforce_bounds`` gives at scale 1), else ``_NOT_FINITE`` (some entry is
            NaN or infinite) or ``_OUTSIDE`` (the change must be scaled: ``_enforce_bounds``).
        """
        if type(command) is not np.ndarray or command.dtype != np.float64 or \
                command.shape != (6,):
            # Not what the solver returns: the general path decides (or raises).
            return _OUTSIDE if np.isfinite(command).all() else _NOT_FINITE
        clipped = np.empty(6)
        state = clip_command(np.ascontiguousarray(command), self._qd_previous,
                             self.robot.qd_max, self._step_limit, clipped)
        return clipped if state == 0 else (_NOT_FINITE if state < 0 else _OUTSIDE)

    def _enforce_bounds(self, command: np.ndarray) -> tuple:
        """Scale the change from the previous command uniformly until it fits the bounds.

        The previous command is inside the box (it passed here), so the segment from it to the
        new command leaves the box at most once; the largest scale keeping it inside preserves
        the direction of the change. Violations within solver round-off (1e-9 rad/s) are clipped
        without counting.

        Returns:
            The command (n,) rad/s and the scale applied (1.0 when none was needed).
        """
        lower, upper = self._bounds()
        clipped = np.minimum(np.maximum(command, lower), upper)
        if np.abs(clipped - command).max() <= 1e-9:  # False with a NaN
            return clipped, 1.0
        command = np.where(np.isfinite(command), command, self._qd_previous)
        change = command - self._qd_previous
        room = np.where(change > 0.0, upper - self._qd_previous, lower - self._qd_previous)
        with np.errstate(divide='ignore', invalid='ignore'):
            ratios = np.where(np.abs(change) > 0.0, room / change, np.inf)
        scale = float(min(1.0, max(0.0, np.min(ratios))))
        return np.clip(self._qd_previous + scale * change, lower, upper), scale

    def stop_command(self) -> np.ndarray:
        """Decelerate towards zero as fast as the acceleration bound allows (for a watchdog).

        Returns:
            (n,) the next command, rad/s; repeated calls reach zero within
            max(|qd|) / (qdd_max dt) ticks.
        """
        command = self._qd_previous - np.clip(self._qd_previous, -self._step_limit,
                                              self._step_limit)
        # Round-off of the repeated subtraction would leave ~1e-17 rad/s for one more tick.
        command[np.abs(command) <= 1e-9 * self._step_limit] = 0.0
        self._qd_before = self._qd_previous
        self._qd_previous = command
        return command.copy()


def _movement_goal(target: Optional[Union[Target, Goal]],
                   goal: Optional[np.ndarray]) -> Optional[np.ndarray]:
    """Return the movement's goal (3,) m: ``goal``, else an attractor's, else None."""
    if goal is None and isinstance(target, Goal):
        return target.position
    return goal


# What Controller._clip_command returns instead of a command (compared by identity).
_NOT_FINITE = np.full(6, np.nan)
_OUTSIDE = np.full(6, np.nan)
_EMPTY = np.zeros(0)
