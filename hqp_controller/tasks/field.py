"""The ``field`` task: a force field of thesis chapter 4 on tool0 as an equality (Eq. 4.1).

The fields themselves are in :mod:`hqp_controller.fields` and the adaptive stream in
:mod:`hqp_controller.stream`; this module turns their velocity into rows.
"""

from dataclasses import fields as dataclass_fields
import inspect
import math
from typing import Any, Callable, Dict, Optional, Sequence

from hqp_controller import fields, stream
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.targets import Goal, JointTarget, Target
from hqp_controller.tasks.base import Rows, Task, TickState
from hqp_controller.tasks.reference import trajectory_tracking
import numpy as np


def field_task(jacobian: np.ndarray, force: np.ndarray, name: str) -> Rows:
    """Use a force field as an equality task J_v qd = f (Eq. 4.1).

    Args:
        jacobian: (3, n) linear Jacobian of the point the field acts on, m/rad.
        force: (3,) field value, used as the desired velocity of that point, m/s.
        name: the field's name.
    """
    force = np.asarray(force, dtype=float).reshape(-1)
    if force.shape != (3,) or not np.all(np.isfinite(force)):
        raise ValueError(f'field {name!r} must be 3 finite numbers, got {force}')
    return Rows.equality(jacobian, force, name)


# Each field as f(p, v, goal, obstacles, **parameters): tool0's position p and velocity v (m,
# m/s), the reference position, the obstacles.
FIELD_FUNCTIONS: Dict[str, Callable[..., fields.FieldOutput]] = {
    'repulsive': lambda p, v, g, obstacles, **kw: fields.repulsive_field(p, obstacles, **kw),
    'vortex': lambda p, v, g, obstacles, **kw: fields.vortex_field(p, g, obstacles, **kw),
    'dynamic': lambda p, v, g, obstacles, **kw: fields.dynamic_potential_field(
        p, v, obstacles, **kw),
    'log_barrier': lambda p, v, g, obstacles, **kw: fields.log_barrier_field(
        p, g, obstacles, **kw),
}
_FIELD_SIGNATURES = {
    'repulsive': fields.repulsive_field, 'vortex': fields.vortex_field,
    'dynamic': fields.dynamic_potential_field, 'log_barrier': fields.log_barrier_field,
}
#: Every ``kind`` of the field task.
FIELD_KINDS = tuple(sorted(FIELD_FUNCTIONS)) + ('stream',)


class FieldTask(Task):
    """A force field of chapter 4 on tool0 as an equality task J_v qd = f (Eq. 4.1).

    While the field is inactive its rows are kept with infinite bounds so they constrain nothing
    (an equality J_v qd = 0 would freeze the end-effector) and the level keeps its size.
    ``kind`` is ``repulsive`` (4.7-4.8), ``vortex`` (4.9-4.11), ``dynamic`` (4.13-4.15),
    ``log_barrier`` (4.17-4.18) or ``stream`` (4.21-4.24); the other parameters are passed to the
    field function of :mod:`hqp_controller.fields` (or to ``stream.StreamConfig``). For the
    vortex, ``attraction_gain`` (1/s) and ``attraction_radius`` (m) add the combined attractive
    field towards the reference as the f_a that Eq. 4.11 blends with the vortices.

    Two options (both off by default) make a field usable under a tracked DMP trajectory:
    ``goal: movement`` takes the movement's goal (``TickState.goal``) as the field's goal instead
    of the reference, which while tracking is a point just ahead of the end-effector, so the
    stream's angle test (Fig. 4.18) never fires; ``onset`` (s) blends the field's velocity in
    and out over that time with the reference task's law (Eq. 3.4 for a target, the current
    velocity for a goal), so that switching the equality on or off is no velocity step (the
    jerk the acceleration bounds of Fig. 4.26 only cap). A joint target (a detour) rests the
    field at once: its path starts at the arm's configuration, and a field fading out above the
    joint tracking would carry the arm off it before it starts (seed 67, scene 278).

    ``stall_time`` (s, 0: off) gives up a field that does not bring tool0 closer to its goal:
    once it has acted that long without tool0 getting ``STALL_PROGRESS`` nearer the goal than
    its best since the field switched on, it stays off until tool0, moved by the levels below,
    gets that much nearer than that best (or the goal changes). A stream going round an obstacle
    on the goal's side brings tool0 closer almost all the way round (the distance to a goal
    behind the obstacle falls monotonically along the circle); one that keeps it circling a
    cluster of obstacles, or pinned by the avoidance rows above, would hold the reference task
    off for ever, and a silent circle becomes either an arrival or an arm held short by the
    avoidance rows, which the blocked monitor names. Only for stacks whose avoidance rows keep
    the links clear on their own: a field that is the only avoidance must never give up.
    """

    type_name = 'field'

    def __init__(self, kind: str = '', name: Optional[str] = None,
                 attraction_gain: Optional[float] = None, attraction_radius: float = 0.3,
                 goal: str = 'reference', onset: float = 0.0, tracking_gain: float = 10.0,
                 stall_time: float = 0.0, **params: Any) -> None:
        if goal not in ('reference', 'movement'):
            raise ValueError(f'field goal must be reference or movement, got {goal!r}')
        if not (onset >= 0.0 and np.isfinite(onset)):
            raise ValueError(f'field onset must be a finite number of s >= 0, got {onset!r}')
        if not (stall_time >= 0.0 and np.isfinite(stall_time)):
            raise ValueError(f'field stall_time must be a finite number of s >= 0, got '
                             f'{stall_time!r}')
        self.stall_time = float(stall_time)
        self._stall = _Stall()
        self.goal_source = goal
        self.onset = float(onset)
        self.tracking_gain = float(tracking_gain)
        self._weight = 0.0
        self._last: Optional[np.ndarray] = None
        self.kind = kind
        self.params = dict(params)
        self.name = str(name or kind)
        self.active = False
        self._stream = None
        self._attraction = None
        if kind == 'stream':
            if attraction_gain is not None:
                raise ValueError('attraction_gain applies to the vortex field only')
            accepted = {f.name for f in dataclass_fields(stream.StreamConfig)}
            unknown = sorted(set(params) - accepted)
            if unknown:
                raise ValueError(f'field stream: unknown parameter(s) {unknown}; '
                                 f'known: {sorted(accepted)}')
            self._stream = stream.AdaptiveStream(stream.StreamConfig(**params))
            return
        if kind not in FIELD_FUNCTIONS:
            raise ValueError(f"field kind must be one of {sorted(FIELD_FUNCTIONS) + ['stream']}, "
                             f'got {kind!r}')
        signature = inspect.signature(_FIELD_SIGNATURES[kind])
        accepted = set(signature.parameters) - {'p', 'goal', 'obstacles', 'velocity',
                                                'attraction'}
        unknown = sorted(set(params) - accepted)
        if unknown:
            raise ValueError(f'field {kind!r}: unknown parameter(s) {unknown}; '
                             f'known: {sorted(accepted)}')
        if attraction_gain is not None:
            if kind != 'vortex':
                raise ValueError('attraction_gain applies to the vortex field only')
            self._attraction = (float(attraction_gain), float(attraction_radius))

    def reset(self) -> None:
        """Forget the stream's state and any blending in progress."""
        self._weight = 0.0
        self._last = None
        self._stall = _Stall()
        if self._stream is not None:
            self._stream.reset()

    @staticmethod
    def _beyond(point: np.ndarray, obstacles: Sequence[Ellipsoid], distance: float) -> bool:
        """Whether ``point`` is farther than ``distance`` (m) from every obstacle surface.

        |p - c| minus the bounding radius is a lower bound of the distance to the surface
        (``ObstacleSet.beyond``: compiled, safe for huge coordinates).
        """
        return ObstacleSet.of(obstacles).beyond(point, distance)

    def rows(self, state: TickState) -> Rows:
        """Return the three field rows, unbounded while the field is inactive."""
        kin = state.kinematics
        # A joint target (a detour) has no Cartesian goal: the fields rest while it is followed.
        goal = state.target.position if isinstance(state.target, (Target, Goal)) else None
        if goal is not None and self.goal_source == 'movement' and state.goal is not None:
            goal = np.asarray(state.goal, dtype=float)
        velocity = None
        if goal is None or not state.obstacles or self._given_up(kin.tool_position, goal):
            if self.active and self._stream is not None:
                self._stream.reset()
            self.active = False
        elif self._stream is not None:
            # An inactive stream activates within danger_distance only; an active one is
            # released beyond release_distance (StreamConfig): outside, skip the geometry.
            config = self._stream.config
            reach = config.effective_release_distance if self.active else config.danger_distance
            if self._beyond(kin.tool_position, state.obstacles, reach):
                if self.active:
                    self._stream.reset()
                self.active = False
            else:
                output = self._stream.update(kin.tool_position, goal, state.obstacles)
                self.active, velocity = bool(output.active), output.velocity
        else:
            params = self.params
            if self._attraction is not None:
                gain, radius = self._attraction
                attraction = fields.attractive_field(goal - kin.tool_position, gain, 'combined',
                                                     radius)
                params = {**params, 'attraction': attraction}
            velocity_now = kin.tool_jacobian @ state.qd_previous
            output = FIELD_FUNCTIONS[self.kind](kin.tool_position, velocity_now, goal,
                                                state.obstacles, **params)
            self.active, velocity = bool(output.active), output.velocity
        if self.stall_time > 0.0 and goal is not None:
            self._stall.tick(self.active, kin.tool_position, goal, state.t, self.stall_time)
        if isinstance(state.target, JointTarget):
            # A detour starts where the arm is, at rest: a field fading out over ``onset``
            # would drive tool0 on, above the joint tracking, and the arm away from the path.
            self._weight, self._last = 0.0, None
        elif self.onset > 0.0:
            velocity = self._blend(state, velocity if self.active else None)
        elif not self.active:
            velocity = None
        if velocity is None:
            return Rows(kin.tool_jacobian.copy(), _NO_LOWER.copy(), _NO_UPPER.copy(), self.name)
        return field_task(kin.tool_jacobian, velocity, self.name)

    def _given_up(self, tool: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the field is given up (``stall_time``) at tool0 ``tool`` (3,) m."""
        return self.stall_time > 0.0 and self._stall.given_up(tool, goal)

    def _blend(self, state: TickState, velocity: Optional[np.ndarray]) -> Optional[np.ndarray]:
        """Move the field's weight towards 1 (active) or 0 over ``onset``; the blended velocity.

        While released and fading out, the last active field velocity is blended out.
        """
        step = state.dt / self.onset
        if velocity is not None:
            self._last = np.asarray(velocity, dtype=float)
            self._weight = min(1.0, self._weight + step)
        else:
            # Round-off of repeated steps must not leave a sliver of weight: snap it to zero.
            self._weight = max(0.0, self._weight - step)
            if self._weight < 1e-9:
                self._weight = 0.0
        if self._weight <= 0.0 or self._last is None:
            return None
        kin, target = state.kinematics, state.target
        if isinstance(target, Target):
            reference = trajectory_tracking(kin.tool_position, kin.tool_jacobian,
                                            target.position, target.velocity,
                                            self.tracking_gain).lower
        else:
            reference = kin.tool_jacobian @ state.qd_previous
        return self._weight * self._last + (1.0 - self._weight) * reference


#: Approach to the goal, m, that counts as progress for ``stall_time``.
STALL_PROGRESS = 0.01


class _Stall:
    """A field's record for ``stall_time``: its best goal distance while it acts.

    ``given_up_at`` is NaN while the field may act, else the best distance (m) tool0 must beat
    by ``STALL_PROGRESS`` for it to act again.
    """

    def __init__(self) -> None:
        self.goal: Optional[np.ndarray] = None
        self.best = math.inf
        self.since: Optional[float] = None
        self.given_up_at = math.nan

    def given_up(self, tool: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the field stays off: given up, and tool0 no nearer the same goal since."""
        if math.isnan(self.given_up_at):
            return False
        if (self.goal is None or np.abs(goal - self.goal).max() > 1e-3
                or _distance(tool, goal) < self.given_up_at - STALL_PROGRESS):
            self.__init__()
            return False
        return True

    def tick(self, active: bool, tool: np.ndarray, goal: np.ndarray, t: float,
             stall_time: float) -> None:
        """Record one tick at time ``t`` (s); give up after ``stall_time`` s without progress."""
        if not active:
            if math.isnan(self.given_up_at):
                self.since, self.best = None, math.inf
            return
        distance = _distance(tool, goal)
        if self.since is None or distance < self.best - STALL_PROGRESS:
            self.goal, self.best, self.since = np.array(goal, dtype=float), distance, t
        elif t - self.since >= stall_time:
            self.given_up_at = self.best


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    offset = a - b
    return math.sqrt(offset @ offset)


# The bounds of an inactive field's three rows (copied: Rows are the caller's to keep).
_NO_LOWER = np.full(3, -np.inf)
_NO_UPPER = np.full(3, np.inf)
