"""A stack of tasks built from configuration and evaluated once per tick (Tables 4.3 and 4.4).

A stack is plain data: an ordered list of levels, each a list of named tasks with parameters,
usually loaded from ``config/stacks/<preset>.yaml`` (``hqp_controller.stack_presets``)::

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

Task types (``hqp_controller.tasks.TASK_TYPES``, one module per family): ``safety_bounds``,
``workspace``, ``collision_avoidance``, ``environment_avoidance`` (the pedestal and floor of
``config/environment.yaml``), ``field`` (``kind``: ``repulsive``, ``vortex``, ``dynamic``,
``log_barrier``, ``stream``), ``reference`` (tracking or attractor), ``posture``,
``orientation``, ``pose`` and ``orientation_cone``. The solver returns the least-norm solution
among the optima, so no damping level is needed for a unique command.

Each task validates its parameters once, then turns a ``TickState`` into ``Rows`` every tick;
this module only assembles them: the rows of one level are concatenated into one solver
``Level``.

A stack may also carry a ``detour`` mapping (beyond the thesis: ``hqp_controller.detour``), the
parameters of a joint-space path planned when the arm is blocked in a local minimum, and a
``pinch_escape`` mapping (``hqp_controller.pinch_escape``): a link's way out of two obstacles
closing on it.
"""

from dataclasses import dataclass, field
from typing import Any, List, Mapping, Optional, Sequence

from hqp_controller.hqp import Level, pack_rows, unconstrained
from hqp_controller.jit import entry_point
from hqp_controller.robot_description import RobotDescription
from hqp_controller.tasks import TASK_TYPES
from hqp_controller.tasks.base import Rows, Task, TickState
from hqp_controller.tasks.field import FIELD_KINDS, FieldTask
import numpy as np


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


@dataclass
class LevelSpec:
    """One level of a stack: a name, its tasks and (derived) those of them that are fields."""

    name: str
    tasks: List[Task]
    field_tasks: List[FieldTask] = field(init=False)

    def __post_init__(self) -> None:
        self.field_tasks = [task for task in self.tasks if isinstance(task, FieldTask)]


class Stack:
    """An ordered list of levels, highest priority first.

    Args:
        levels: the levels.
        name: the stack's name (e.g. the preset).
        detour: the ``detour`` section (``hqp_controller.detour.DetourConfig``'s fields), or
            None: the controller plans no detours.
        pinch_escape: the ``pinch_escape`` section (``hqp_controller.pinch_escape``), or None.
    """

    def __init__(self, levels: Sequence[LevelSpec], name: str = '',
                 detour: Optional[Mapping[str, Any]] = None,
                 pinch_escape: Optional[Mapping[str, Any]] = None) -> None:
        if not levels:
            raise ValueError('a stack needs at least one level')
        names = [level.name for level in levels]
        if len(set(names)) != len(names):
            raise ValueError(f'level names must be unique, got {names}')
        self.levels = list(levels)
        self.name = name
        if detour is not None and not isinstance(detour, Mapping):
            raise ValueError(f"a stack's detour must be a mapping, got {detour!r}")
        self.detour = None if detour is None else dict(detour)
        if pinch_escape is not None and not isinstance(pinch_escape, Mapping):
            raise ValueError(f"a stack's pinch_escape must be a mapping, got {pinch_escape!r}")
        self.pinch_escape = None if pinch_escape is None else dict(pinch_escape)

    @classmethod
    def from_config(cls, config: Mapping[str, Any],
                    overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
                    robot: Optional[RobotDescription] = None) -> 'Stack':
        """Build a stack from a mapping ``{name, levels: [{name, tasks: [{type, ...}]}], detour}``.

        Args:
            config: the stack description.
            overrides: per task type and per field kind (applied in that order), parameters
                that replace the preset's, e.g. ``{'stream': {'danger_distance': 0.2}}``; types
                or kinds absent from this stack are ignored.
            robot: the arm the stack controls, given to the tasks built for one arm
                (``Task.takes_robot``, e.g. ``self_avoidance``'s hulls); None: the UR10.

        Raises:
            ValueError: on an unknown task type, parameter or malformed description.
        """
        overrides = overrides or {}
        types = TASK_TYPES
        known = set(types) | set(FIELD_KINDS)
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
                if type_name not in types:
                    raise ValueError(f'unknown task type {type_name!r} in level {index}; '
                                     f'known: {sorted(types)}')
                spec.update(overrides.get(type_name, {}))
                if 'kind' in spec:
                    spec.update(overrides.get(spec['kind'], {}))
                if getattr(types[type_name], 'takes_robot', False):
                    spec['robot'] = robot
                built.append(types[type_name](**spec))
            levels.append(LevelSpec(str(level.get('name', f'level_{index}')), built))
        return cls(levels, str(config.get('name', '')), config.get('detour'),
                   config.get('pinch_escape'))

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
        n = state.kinematics.q.size
        for level in self.levels:
            parts = [task.rows(state) for task in level.tasks]
            solver_level = _level(parts, level.name, n, skip_unconstrained)
            sources: List[str] = []
            if solver_level is not None:
                # A skipped level has no rows: far obstacles cost no copy of their names.
                for task, part in zip(level.tasks, parts):
                    sources += _sources(task, part)
            active = ([task.name for task in level.field_tasks if task.active]
                      if level.field_tasks else [])
            outputs.append(LevelOutput(level.name, solver_level, active, sources))
        return outputs


def _level(parts: Sequence[Optional[Rows]], name: str, n: int,
           skip_unconstrained: bool) -> Optional[Level]:
    """One solver level from the rows of a level's tasks, or None when it is skipped.

    The rows are packed straight into the level's block, with the validation and the test for
    infinite bounds in the same compiled pass; rows not already C-contiguous float64 of ``n``
    columns take :func:`_level_of_rows`, which gives the same level (or error).
    """
    kept = [part for part in parts if part is not None]
    m = 0
    for part in kept:
        A, lower, upper = part.A, part.lower, part.upper
        if not (type(A) is _ARRAY and type(lower) is _ARRAY and type(upper) is _ARRAY
                and A.dtype is _FLOAT64 and lower.dtype is _FLOAT64 and upper.dtype is _FLOAT64
                and A.ndim == 2 and A.shape[1] == n and lower.shape == upper.shape == A.shape[:1]
                and A.flags.c_contiguous and lower.flags.c_contiguous
                and upper.flags.c_contiguous):
            return _level_of_rows(parts, name, n, skip_unconstrained)
        m += A.shape[0]
    block = np.empty((m, n + 2))
    offset, bad, free = 0, False, True
    for part in kept:
        part_bad, part_free = _PACK(part.A, part.lower, part.upper, block, offset)
        bad = bad or part_bad >= 0
        free = free and part_free
        offset += part.A.shape[0]
    if skip_unconstrained and free:
        return None
    level = Level.from_block(block, name)
    if bad:
        level.check()
    return level


def _level_of_rows(parts: Sequence[Optional[Rows]], name: str, n: int,
                   skip_unconstrained: bool) -> Optional[Level]:
    """:func:`_level` for rows of other types or layouts: concatenated, then copied."""
    # A level is unconstrained when each of its parts is: then its rows need no concatenation.
    if skip_unconstrained and all(_unconstrained(part) for part in parts):
        return None
    rows = parts[0] if len(parts) == 1 else Rows.concatenate(parts, name, n)
    return Level(rows.A, rows.lower, rows.upper, name)


def _unconstrained(rows: Optional[Rows]) -> bool:
    """Whether ``rows`` (None or empty allowed) constrain nothing: every bound is infinite."""
    if rows is None:
        return True
    return unconstrained(np.ascontiguousarray(rows.lower, dtype=float),
                         np.ascontiguousarray(rows.upper, dtype=float))


_PACK = entry_point(pack_rows)
_ARRAY = np.ndarray
_FLOAT64 = np.dtype(np.float64)


def _sources(task: Task, rows: Rows) -> Sequence[str]:
    """Per row of ``rows``, what the task's row avoids ('' for tasks that avoid nothing)."""
    sources = task.sources
    if len(sources) == rows.size:
        return sources  # copied by the caller's list +=
    return [''] * rows.size
