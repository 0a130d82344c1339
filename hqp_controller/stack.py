"""A stack of tasks built from configuration and evaluated once per tick (Tables 4.3 and 4.4).

A stack is plain data: an ordered list of levels, each a list of named tasks with parameters,
usually loaded from ``config/stacks/<preset>.yaml``::

    name: table_4_4
    levels:
      - name: safety_bounds
        tasks: [{type: safety_bounds}]
      - name: collision_avoidance
        tasks: [{type: collision_avoidance, segments: true}]
      - name: obstacle_avoidance
        tasks: [{type: field, kind: stream, danger_distance: 0.1}]
      - name: tracking
        tasks: [{type: reference}]

Task types: ``safety_bounds``, ``workspace``, ``collision_avoidance``, ``environment_avoidance``
(the pedestal and floor of ``config/environment.yaml``), ``self_avoidance`` (non-adjacent
links apart), ``field`` (``kind``:
``repulsive``, ``vortex``, ``dynamic``, ``log_barrier``, ``stream``), ``reference`` (tracking or
attractor) and ``posture``. The solver returns the least-norm solution among the optima, so no
damping level is needed for a unique command.

Each task type is a small builder: it validates its parameters once, then turns a ``TickState``
into ``Rows`` every tick; the rows of one level are concatenated into one solver ``Level``.
"""

from dataclasses import dataclass, field, fields as dataclass_fields
import inspect
import os
import sys
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

from hqp_controller import fields, stream, tasks
from hqp_controller.environment_avoidance import EnvironmentAvoidanceTask
from hqp_controller.hqp import Level, unconstrained
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.robot import Kinematics, UR10Model
from hqp_controller.self_avoidance import SelfAvoidanceTask
from hqp_controller.targets import Goal, Target
import numpy as np
import yaml

# An install prefix of its own (colcon's install/hqp_dmp): <prefix>/lib/pythonX.Y/site-packages.
_INSTALL_PREFIX = os.path.abspath(os.path.join(os.path.dirname(__file__), *[os.pardir] * 4))
# The source tree's presets (editable installs, tests), then the installed share directory (the
# package's own prefix, then the interpreter's).
PRESET_DIRECTORIES = (
    os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config', 'stacks'),
    os.path.join(_INSTALL_PREFIX, 'share', 'hqp_dmp', 'config', 'stacks'),
    os.path.join(sys.prefix, 'share', 'hqp_dmp', 'config', 'stacks'),
)


#: Default latency of the avoidance rows, s: the oldest joint state the controller node acts on
#: (``state_timeout``, 50 ms) plus one control period until the command reaches the joints
#: (docs/latency_budget.md).
LATENCY = 0.06


@dataclass
class TickState:
    """What the tasks see of one tick.

    Attributes:
        robot: the model (limits).
        kinematics: positions and Jacobians at the measured q.
        qd_previous: (6,) previous command, rad/s.
        target: the reference (tracking target or goal), or None.
        obstacles: ellipsoids in base_link.
        t: time, s.
        dt: control period, s.
        kappa: default gain of the inequality tasks (Eqs. 3.5, 3.9, 3.11), in (0, 1].
        goal: (3,) the movement's goal (``/goal``) while tracking a trajectory towards it, m,
            or None; fields with ``goal: movement`` steer around obstacles towards it.
    """

    robot: UR10Model
    kinematics: Kinematics
    qd_previous: np.ndarray
    target: Optional[Union[Target, Goal]]
    obstacles: Sequence[Ellipsoid]
    t: float
    dt: float
    kappa: float
    goal: Optional[np.ndarray] = None


@dataclass
class LevelOutput:
    """The rows of one level this tick, and which of its fields are active.

    Attributes:
        name: the stack level's name.
        level: the solver level, or None when it constrains nothing this tick (no rows, or
            every bound infinite) and is left out of the solve.
        active_fields: names of the field tasks acting this tick.
        sources: per row of ``level``, the obstacle (``ns/id``) or environment shape
            (``environment/pedestal``) an avoidance row keeps the arm from, '' for other rows.
    """

    name: str
    level: Optional[Level]
    active_fields: List[str] = field(default_factory=list)
    sources: List[str] = field(default_factory=list)


class Task:
    """Base of the task builders: validated parameters in, ``Rows`` per tick out."""

    type_name = ''
    defaults: Dict[str, Any] = {}

    def __init__(self, **params: Any) -> None:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f'task {self.type_name!r}: unknown parameter(s) {unknown}; '
                             f'known: {sorted(self.defaults)}')
        self.params = {**self.defaults, **params}
        self.name = str(self.params.get('name') or self.type_name)

    def rows(self, state: TickState) -> tasks.Rows:
        """Return this tick's rows."""
        raise NotImplementedError

    def reset(self) -> None:
        """Forget any state kept between ticks."""

    def _kappa(self, state: TickState) -> float:
        kappa = self.params.get('kappa')
        return state.kappa if kappa is None else float(kappa)


class SafetyBoundsTask(Task):
    """Joint acceleration, velocity and position bounds intersected (Eqs. 3.5-3.7)."""

    type_name = 'safety_bounds'
    defaults = {'name': None, 'position': True, 'velocity': True, 'acceleration': True,
                'kappa': None}

    def rows(self, state: TickState) -> tasks.Rows:
        """Intersect the enabled bounds, the acceleration ones hardest."""
        robot, p = state.robot, self.params
        rows = tasks.joint_bounds(state.kinematics.q, state.qd_previous, robot.q_min,
                                  robot.q_max, robot.qd_max, robot.qdd_max, self._kappa(state),
                                  state.dt, bool(p['position']), bool(p['velocity']),
                                  bool(p['acceleration']))
        rows.name = self.name
        return rows


class WorkspaceTask(Task):
    """Keep tool0 in a box (Eq. 3.9)."""

    type_name = 'workspace'
    defaults = {'name': None, 'p_min': None, 'p_max': None, 'kappa': None}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        if self.params['p_min'] is None or self.params['p_max'] is None:
            raise ValueError('workspace: p_min and p_max (3 numbers each, m) are required')
        self.p_min = np.asarray(self.params['p_min'], dtype=float)
        self.p_max = np.asarray(self.params['p_max'], dtype=float)

    def rows(self, state: TickState) -> tasks.Rows:
        """Return the box rows of tool0."""
        kin = state.kinematics
        return tasks.workspace_box(kin.tool_position, kin.tool_jacobian, self.p_min, self.p_max,
                                   self._kappa(state), state.dt)


class CollisionAvoidanceTask(Task):
    """Tool0 (Eq. 3.11) and link-segment (Eq. 3.12, Algorithm 2) avoidance rows.

    With ``braking`` (the default) the margins are derived rather than tuned
    (``tasks.Braking``): a row also bounds the closing speed to what the acceleration bounds of
    the level above can stop within the clearance after ``latency`` s, and it turns on at
    max(``activation``, v^2 / (2 a) + v ``latency``) + ``safety_distance`` for the closing speed
    v, so a link never reaches an obstacle because braking started too late. Each obstacle's
    ``margin`` (the distance it may have moved since it was seen, from the obstacle tracker) is
    added to its clearance. ``braking: false`` gives the thesis's rows alone.
    """

    type_name = 'collision_avoidance'
    defaults = {'name': None, 'segments': True, 'tool': True, 'tool_radius': 0.0,
                'safety_distance': 0.02, 'activation': 0.1, 'kappa': None, 'braking': True,
                'latency': LATENCY}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        latency = self.params['latency']
        if not (isinstance(latency, (int, float)) and 0.0 <= latency < 1.0):
            raise ValueError(f'collision_avoidance: latency must be a number of s in [0, 1), '
                             f'got {latency!r}')

    def rows(self, state: TickState) -> tasks.Rows:
        """Return one row per (control point or segment, obstacle) pair."""
        p = self.params
        safety = float(p['safety_distance'])
        braking = None
        if p['braking']:
            braking = tasks.Braking(state.qd_previous, state.robot.qdd_max, state.dt,
                                    float(p['latency']), safety)
        capsules = int(bool(p['tool'])) + (len(state.robot.segments) if p['segments'] else 0)
        obstacles = ObstacleSet.of(state.obstacles)
        # tasks.collision_avoidance's order: obstacle by obstacle, the spheres first.
        self.sources = [name for name in obstacles.row_names for _ in range(capsules)]
        return tasks.collision_avoidance(
            state.kinematics, obstacles, self._kappa(state), state.dt,
            safety_distance=safety, activation=float(p['activation']),
            segments=bool(p['segments']), tool=bool(p['tool']),
            tool_radius=float(p['tool_radius']), braking=braking)


class ReferenceTask(Task):
    """The last task: tracking of a ``Target`` (Eq. 3.4) or attraction to a ``Goal`` (4.2-4.5).

    ``mode`` ``auto`` follows the reference's type; ``tracking`` or ``attractor`` force one law
    (a ``Goal`` is tracked as a still target; a ``Target`` attracts to its position).
    """

    type_name = 'reference'
    defaults = {'name': None, 'mode': 'auto', 'tracking_gain': 10.0, 'attractor_gain': 1.0,
                'attractor_shape': 'combined', 'attractor_radius': 0.3}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        if self.params['mode'] not in ('auto', 'tracking', 'attractor'):
            mode = self.params['mode']
            raise ValueError(f'reference mode must be auto, tracking or attractor, got {mode!r}')
        if self.params['attractor_shape'] not in tasks.ATTRACTOR_SHAPES:
            raise ValueError(f'attractor_shape must be one of {tasks.ATTRACTOR_SHAPES}')

    def rows(self, state: TickState) -> tasks.Rows:
        """Return the three tool0 rows, or none without a reference."""
        kin, p, target = state.kinematics, self.params, state.target
        if target is None:
            return tasks.Rows.empty(6, self.name)
        attract = p['mode'] == 'attractor' or (p['mode'] == 'auto' and isinstance(target, Goal))
        if attract:
            rows = tasks.goal_attractor(kin.tool_position, kin.tool_jacobian, target.position,
                                        float(p['attractor_gain']), p['attractor_shape'],
                                        float(p['attractor_radius']))
        else:
            velocity = getattr(target, 'velocity', np.zeros(3))
            rows = tasks.trajectory_tracking(kin.tool_position, kin.tool_jacobian,
                                             target.position, velocity, float(p['tracking_gain']))
        rows.name = self.name
        return rows


class PostureTask(Task):
    """Last-level regularisation towards a rest posture (gain 0: plain damping).

    qd = gain (q_rest - q) over all joints; with a ``tolerance`` (rad, a number or one per joint)
    a joint within it of ``q_rest`` is only damped (qd = 0, the least-norm solution the level
    would give anyway) and one beyond it is pulled back to its edge: the arm is left alone in
    mid-range and kept from winding up towards its +-2 pi limits, where a pinned joint blocks
    tracking.
    """

    type_name = 'posture'
    defaults = {'name': None, 'gain': 0.0, 'q_rest': None, 'tolerance': 0.0}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        tolerance = np.asarray(self.params['tolerance'], dtype=float)
        if tolerance.shape not in ((), (6,)) or not np.all(tolerance >= 0.0) or \
                not np.all(np.isfinite(tolerance)):
            raise ValueError(f'posture: tolerance must be a number of rad >= 0 or 6 of them, '
                             f'got {self.params["tolerance"]!r}')
        self.tolerance = tolerance

    def rows(self, state: TickState) -> tasks.Rows:
        """Return qd = gain (q_rest - q) over all joints, beyond the tolerance only."""
        q = state.kinematics.q
        if self.params['q_rest'] is None:
            return tasks.posture(q, q, float(self.params['gain']))
        error = np.asarray(self.params['q_rest'], dtype=float) - q
        excess = np.sign(error) * np.maximum(np.abs(error) - self.tolerance, 0.0)
        return tasks.posture(q, q + excess, float(self.params['gain']))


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
    jerk the acceleration bounds of Fig. 4.26 only cap).
    """

    type_name = 'field'

    def __init__(self, kind: str = '', name: Optional[str] = None,
                 attraction_gain: Optional[float] = None, attraction_radius: float = 0.3,
                 goal: str = 'reference', onset: float = 0.0, tracking_gain: float = 10.0,
                 **params: Any) -> None:
        if goal not in ('reference', 'movement'):
            raise ValueError(f'field goal must be reference or movement, got {goal!r}')
        if not (onset >= 0.0 and np.isfinite(onset)):
            raise ValueError(f'field onset must be a finite number of s >= 0, got {onset!r}')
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
        if self._stream is not None:
            self._stream.reset()

    @staticmethod
    def _beyond(point: np.ndarray, obstacles: Sequence[Ellipsoid], distance: float) -> bool:
        """Whether ``point`` is farther than ``distance`` (m) from every obstacle surface.

        |p - c| minus the bounding radius is a lower bound of the distance to the surface
        (``ObstacleSet.beyond``: compiled, safe for huge coordinates).
        """
        return ObstacleSet.of(obstacles).beyond(point, distance)

    def rows(self, state: TickState) -> tasks.Rows:
        """Return the three field rows, unbounded while the field is inactive."""
        kin = state.kinematics
        goal = None if state.target is None else state.target.position
        if goal is not None and self.goal_source == 'movement' and state.goal is not None:
            goal = np.asarray(state.goal, dtype=float)
        velocity = None
        if goal is None or not state.obstacles:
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
                attraction = tasks.attractive_field(goal - kin.tool_position, gain, 'combined',
                                                    radius)
                params = {**params, 'attraction': attraction}
            velocity_now = kin.tool_jacobian @ state.qd_previous
            output = FIELD_FUNCTIONS[self.kind](kin.tool_position, velocity_now, goal,
                                                state.obstacles, **params)
            self.active, velocity = bool(output.active), output.velocity
        if self.onset > 0.0:
            velocity = self._blend(state, velocity if self.active else None)
        elif not self.active:
            velocity = None
        if velocity is None:
            infinite = np.full(3, np.inf)
            return tasks.Rows(kin.tool_jacobian.copy(), -infinite, infinite, self.name)
        return tasks.field_task(kin.tool_jacobian, velocity, self.name)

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
            reference = tasks.trajectory_tracking(kin.tool_position, kin.tool_jacobian,
                                                  target.position, target.velocity,
                                                  self.tracking_gain).lower
        else:
            reference = kin.tool_jacobian @ state.qd_previous
        return self._weight * self._last + (1.0 - self._weight) * reference


TASK_TYPES = {cls.type_name: cls for cls in (SafetyBoundsTask, WorkspaceTask,
                                             CollisionAvoidanceTask, EnvironmentAvoidanceTask,
                                             SelfAvoidanceTask, ReferenceTask, PostureTask,
                                             FieldTask)}


@dataclass
class LevelSpec:
    """One level of a stack: a name, its tasks and (derived) those of them that are fields."""

    name: str
    tasks: List[Task]
    field_tasks: List['FieldTask'] = field(init=False)

    def __post_init__(self) -> None:
        self.field_tasks = [task for task in self.tasks if isinstance(task, FieldTask)]


class Stack:
    """An ordered list of levels, highest priority first.

    Args:
        levels: the levels.
        name: the stack's name (e.g. the preset).
    """

    def __init__(self, levels: Sequence[LevelSpec], name: str = '') -> None:
        if not levels:
            raise ValueError('a stack needs at least one level')
        names = [level.name for level in levels]
        if len(set(names)) != len(names):
            raise ValueError(f'level names must be unique, got {names}')
        self.levels = list(levels)
        self.name = name

    @classmethod
    def from_config(cls, config: Mapping[str, Any],
                    overrides: Optional[Mapping[str, Mapping[str, Any]]] = None) -> 'Stack':
        """Build a stack from a mapping ``{name, levels: [{name, tasks: [{type, ...}]}]}``.

        Args:
            config: the stack description.
            overrides: per task type and per field kind (applied in that order), parameters
                that replace the preset's, e.g. ``{'stream': {'danger_distance': 0.2}}``; types
                or kinds absent from this stack are ignored.

        Raises:
            ValueError: on an unknown task type, parameter or malformed description.
        """
        overrides = overrides or {}
        known = set(TASK_TYPES) | set(FIELD_FUNCTIONS) | {'stream'}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f'overrides for unknown task types or field kinds {unknown}; '
                             f'known: {sorted(known)}')
        if not isinstance(config, Mapping) or 'levels' not in config:
            raise ValueError('a stack configuration needs a "levels" list')
        levels = []
        for index, level in enumerate(config['levels']):
            if not isinstance(level, Mapping) or not level.get('tasks'):
                raise ValueError(f'level {index} needs a non-empty "tasks" list')
            built = []
            for spec in level['tasks']:
                spec = dict(spec)
                type_name = spec.pop('type', None)
                if type_name not in TASK_TYPES:
                    raise ValueError(f'unknown task type {type_name!r} in level {index}; '
                                     f'known: {sorted(TASK_TYPES)}')
                spec.update(overrides.get(type_name, {}))
                if 'kind' in spec:
                    spec.update(overrides.get(spec['kind'], {}))
                built.append(TASK_TYPES[type_name](**spec))
            levels.append(LevelSpec(str(level.get('name', f'level_{index}')), built))
        return cls(levels, str(config.get('name', '')))

    @classmethod
    def load(cls, preset: str,
             overrides: Optional[Mapping[str, Mapping[str, Any]]] = None) -> 'Stack':
        """Load a preset name (``config/stacks/<name>.yaml``) or a YAML file path."""
        candidates = [preset] + [os.path.join(d, f'{preset}.yaml') for d in PRESET_DIRECTORIES]
        for path in candidates:
            if os.path.isfile(path):
                with open(path) as stream:
                    return cls.from_config(yaml.safe_load(stream), overrides)
        raise ValueError(f'no stack preset or file {preset!r}; presets: {presets()}')

    def reset(self) -> None:
        """Reset every task's state."""
        for level in self.levels:
            for task in level.tasks:
                task.reset()

    def build(self, state: TickState, skip_unconstrained: bool = True) -> List[LevelOutput]:
        """Evaluate every task and return one solver level per stack level.

        Args:
            state: this tick.
            skip_unconstrained: leave out (``level=None``) the levels whose rows all have
                infinite bounds, e.g. avoidance with every obstacle far: they cannot change the
                solution, and the solver's warm start is keyed by level name and size, so the
                level's active set restarts cold only when it had none.
        """
        outputs = []
        for level in self.levels:
            parts = [task.rows(state) for task in level.tasks]
            rows = parts[0] if len(parts) == 1 else tasks.Rows.concatenate(parts, level.name)
            sources = [source for task, part in zip(level.tasks, parts)
                       for source in _sources(task, part)]
            active = ([task.name for task in level.field_tasks if task.active]
                      if level.field_tasks else [])
            lower, upper = rows.lower, rows.upper
            if skip_unconstrained and unconstrained(np.ascontiguousarray(lower),
                                                    np.ascontiguousarray(upper)):
                outputs.append(LevelOutput(level.name, None, active, sources))
            else:
                outputs.append(LevelOutput(level.name, Level(rows.A, lower, upper, level.name),
                                           active, sources))
        return outputs


def _sources(task: Any, rows: tasks.Rows) -> List[str]:
    """Per row of ``rows``, what the task's row avoids ('' for tasks that avoid nothing)."""
    sources = getattr(task, 'sources', None)
    if sources is not None and len(sources) == rows.size:
        return list(sources)
    return [''] * rows.size


def presets() -> List[str]:
    """Names of the stack presets in ``config/stacks``."""
    names = set()
    for directory in PRESET_DIRECTORIES:
        if os.path.isdir(directory):
            names.update(n[:-5] for n in os.listdir(directory) if n.endswith('.yaml'))
    return sorted(names)
