"""Scenario files: what a run does, when, as a user would do it on the topics.

A scenario is a YAML mapping (see ``config/scenarios/avoid_vortex.yaml``)::

    name: avoid_vortex                # defaults to the file name
    description: free text
    frame: how the thesis's coordinates map to base_link (free text)
    duration: 20.0                    # s of sim time
    robot: ur10                       # ur10 | ur5 | ur3 | panda | URDF path -> every node
    initial_q: [n floats]             # rad, the robot's joint order -> sim_bridge initial_q
    stack: table_4_4                  # controller stack preset -> controller stack
    mode: tracking                    # tracking (/dmp/target) | attractor (/goal) -> controller
    dmp: {demo: ..., formulation: ..., tau: ...}       # -> dmp_generator parameters
    sim: {mode: servo}                                  # -> sim_bridge parameters
    parameters: {controller: {}, dmp_generator: {}, sim_bridge: {}}   # any other parameters
    goals:                            # published on /goal (PointStamped) at time t
      - {t: 0.5, position: [x, y, z]}
    obstacles:                        # SPHERE markers on /obstacles, ns 'scenario', id = index
      - name: sphere
        appear: 0.0                   # s; published (ADD) from then on
        vanish: null                  # s or null; DELETE at that time
        center: [x, y, z]             # m at ``appear``
        radius: 0.3                   # or semi_axes: [a, b, c]
        orientation: [x, y, z, w]     # optional quaternion of the axes
        velocity: [vx, vy, vz]        # optional constant motion from ``appear``, m/s
        moves: [{t: 5.0, center: [x, y, z]}]   # or: piecewise-linear keyframes
    expect: {}                        # free-form expectations for experiments and tests

Every key is checked on load; an error names the file and the key.
"""

from dataclasses import dataclass, field
import math
import os
from typing import Any, NamedTuple

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import DEFAULT_ROBOT, load
from hqp_controller.yaml_files import safe_load
from hqp_dmp_ros.package_files import package_path
import numpy as np
import yaml

OBSTACLE_NS = 'scenario'
NODE_NAMES = ('controller', 'dmp_generator', 'sim_bridge')
_TOP_KEYS = {'name', 'description', 'frame', 'duration', 'robot', 'initial_q', 'stack', 'mode',
             'dmp', 'sim', 'parameters', 'goals', 'obstacles', 'expect'}
_OBSTACLE_KEYS = {'name', 'appear', 'vanish', 'center', 'radius', 'semi_axes', 'orientation',
                  'velocity', 'moves'}
MODES = ('tracking', 'attractor')


class ScenarioError(ValueError):
    """A scenario file that cannot be run, with the place of the problem."""


def _vector(value: object, length: int, where: str) -> np.ndarray:
    try:
        array = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ScenarioError(f'{where}: expected {length} numbers, got {value!r}') from None
    if array.shape != (length,) or not np.all(np.isfinite(array)):
        raise ScenarioError(f'{where}: expected {length} finite numbers, got {value!r}')
    return array


def _number(value: object, where: str, low: float = -math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f'{where}: expected a number, got {value!r}{_text_number(value)}')
    number = float(value)
    if not math.isfinite(number) or number < low:
        raise ScenarioError(f'{where}: expected a finite number >= {low}, got {value!r}')
    return number


def _text_number(value: object) -> str:
    """Say why a number reads as text: YAML 1.1 (PyYAML) needs a dot and a sign in ``1.0e+3``."""
    try:
        float(value)
    except (TypeError, ValueError):
        return ''
    return ' (YAML reads it as text: write the exponent with a dot and a sign, e.g. 1.0e+3)'


def _mapping(value: object, where: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ScenarioError(f'{where}: expected a mapping, got {value!r}')
    return dict(value)


def _rotation(quaternion: np.ndarray, where: str) -> np.ndarray:
    norm = np.linalg.norm(quaternion)
    if norm < 1e-9:
        raise ScenarioError(f'{where}: quaternion must not be zero')
    x, y, z, w = quaternion / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@dataclass(frozen=True)
class GoalEvent:
    """A goal published on /goal at ``t`` (s), ``position`` (3,) m in base_link."""

    t: float
    position: np.ndarray


class Motion(NamedTuple):
    """Where a scenario obstacle is at one time: ``center`` (3,) m, ``velocity`` (3,) m/s."""

    center: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class ScenarioObstacle:
    """An ellipsoid that appears, may move, and may vanish.

    Attributes:
        name: label for logs and reports.
        marker_id: id of its marker (ns ``scenario``).
        appear: time it is first published, s.
        vanish: time it is deleted, s, or ``None``.
        keyframes: ((t, centre (3,) m), ...) sorted by t, the first at ``appear``; the centre is
            interpolated linearly between them and held after the last, unless ``velocity``.
        velocity: (3,) m/s constant motion from ``appear`` (only without further keyframes).
        semi_axes: (3,) m.
        rotation: (3, 3) orientation of the axes in base_link.
    """

    name: str
    marker_id: int
    appear: float
    vanish: float | None
    keyframes: tuple[tuple[float, np.ndarray], ...]
    velocity: np.ndarray
    semi_axes: np.ndarray
    rotation: np.ndarray

    def present(self, t: float) -> bool:
        """Whether the obstacle exists at ``t`` (s)."""
        return t >= self.appear and (self.vanish is None or t < self.vanish)

    @property
    def moving(self) -> bool:
        """Whether its centre changes over time."""
        return len(self.keyframes) > 1 or bool(np.any(self.velocity))

    def at(self, t: float) -> Ellipsoid:
        """Return the obstacle at time ``t`` (s): centre (3,) m and velocity (3,) m/s then."""
        motion = self.motion(t)
        return Ellipsoid(center=motion.center, semi_axes=self.semi_axes, rotation=self.rotation,
                         velocity=motion.velocity, name=f'{OBSTACLE_NS}/{self.marker_id}')

    def motion(self, t: float) -> 'Motion':
        """Return the centre (3,) m and velocity (3,) m/s at time ``t`` (s), as ``at`` has them.

        Without the ``Ellipsoid`` (whose checks cost more than the motion): for the scenario
        user, which needs only the centre of every moving obstacle on every tick.
        """
        times = [k[0] for k in self.keyframes]
        if len(times) == 1:
            dt = max(t - self.appear, 0.0)
            center = self.keyframes[0][1] + self.velocity * dt
            velocity = self.velocity if t >= self.appear else np.zeros(3)
        else:
            i = int(np.searchsorted(times, t, side='right'))
            if i == 0:
                center, velocity = self.keyframes[0][1], np.zeros(3)
            elif i == len(times):
                center, velocity = self.keyframes[-1][1], np.zeros(3)
            else:
                (t0, c0), (t1, c1) = self.keyframes[i - 1], self.keyframes[i]
                velocity = (c1 - c0) / (t1 - t0)
                center = c0 + velocity * (t - t0)
        return Motion(center, velocity)


def _node_parameters(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Return the parameters per node of a scenario's plain data, its shorthands folded in.

    ``dmp``, ``sim``, ``robot``, ``initial_q``, ``stack`` and ``mode`` go to the node they are
    for; a relative ``demo_path`` that is not a file here is one shipped with the package.

    Raises:
        ScenarioError: naming the offending key.
    """
    raw_parameters = _mapping(data.get('parameters'), 'parameters')
    bad_nodes = sorted(set(raw_parameters) - set(NODE_NAMES))
    if bad_nodes:
        raise ScenarioError(f'parameters: unknown nodes {bad_nodes}; allowed: {NODE_NAMES}')
    parameters = {node: _mapping(raw_parameters.get(node), f'parameters.{node}')
                  for node in NODE_NAMES}
    parameters['dmp_generator'].update(_mapping(data.get('dmp'), 'dmp'))
    demo_path = parameters['dmp_generator'].get('demo_path')
    if isinstance(demo_path, str) and demo_path and not os.path.isabs(demo_path) \
            and not os.path.exists(demo_path):
        # A demonstration shipped with the package (config/demos/...), from any directory.
        parameters['dmp_generator']['demo_path'] = package_path(demo_path)
    parameters['sim_bridge'].update(_mapping(data.get('sim'), 'sim'))
    robot = data.get('robot', DEFAULT_ROBOT)
    try:
        tool_frame = parameters['controller'].get('tool_frame') or None
        dof = load(robot, tool_frame).dof if isinstance(robot, str) else None
    except ValueError as error:
        raise ScenarioError(f'robot: {error}') from None
    if dof is None:
        raise ScenarioError(f'robot: expected a robot name or URDF path, got {robot!r}')
    if 'robot' in data:
        for node in NODE_NAMES:
            parameters[node]['robot'] = robot
    if 'initial_q' in data:
        parameters['sim_bridge']['initial_q'] = [
            float(v) for v in _vector(data['initial_q'], dof, 'initial_q')]
    if 'stack' in data:
        if not isinstance(data['stack'], str) or not data['stack']:
            raise ScenarioError(f'stack: expected a preset name, got {data["stack"]!r}')
        parameters['controller']['stack'] = data['stack']
    if 'mode' in data:
        if data['mode'] not in MODES:
            raise ScenarioError(f'mode: expected one of {MODES}, got {data["mode"]!r}')
        parameters['controller']['mode'] = data['mode']
    return parameters


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; build it with :meth:`load` or :meth:`from_dict`.

    Attributes:
        name: scenario name.
        duration: sim time the run lasts, s.
        goals: goal events sorted by time.
        obstacles: obstacles in file order (their index is their marker id).
        parameters: parameter overrides per node name (``controller``, ``dmp_generator``,
            ``sim_bridge``), on top of ``config/<node>.yaml``.
        description: free text.
        frame: how the scenario's coordinates relate to base_link.
        expect: free-form expectations.
        source: file it came from, if any.
    """

    name: str
    duration: float
    goals: tuple[GoalEvent, ...]
    obstacles: tuple[ScenarioObstacle, ...]
    parameters: dict[str, dict[str, Any]]
    description: str = ''
    frame: str = ''
    expect: dict[str, Any] = field(default_factory=dict)
    source: str = ''

    @classmethod
    def load(cls, path: str) -> 'Scenario':
        """Read and validate a scenario file.

        Raises:
            ScenarioError: naming the file and the offending key.
        """
        with open(path, encoding='utf-8') as stream:
            try:
                data = yaml.safe_load(stream)
            except (yaml.YAMLError, UnicodeDecodeError) as error:
                raise ScenarioError(f'{path}: not valid YAML: {error}') from None
        name = os.path.splitext(os.path.basename(path))[0]
        try:
            return cls.from_dict(data, default_name=name, source=path)
        except ScenarioError as error:
            raise ScenarioError(f'{path}: {error}') from None

    @classmethod
    def from_dict(cls, data: object, default_name: str = 'scenario',
                  source: str = '') -> 'Scenario':
        """Validate a scenario given as plain data (what ``yaml.safe_load`` returns).

        Raises:
            ScenarioError: naming the offending key.
        """
        data = _mapping(data, 'scenario')
        unknown = sorted(set(data) - _TOP_KEYS)
        if unknown:
            raise ScenarioError(f'unknown keys {unknown}; allowed: {sorted(_TOP_KEYS)}')
        if 'duration' not in data:
            raise ScenarioError('duration: missing')
        duration = _number(data['duration'], 'duration', low=0.0)
        if duration <= 0.0:
            raise ScenarioError('duration: must be > 0')

        parameters = _node_parameters(data)
        goals = []
        for i, goal in enumerate(data.get('goals') or []):
            where = f'goals[{i}]'
            goal = _mapping(goal, where)
            if set(goal) != {'t', 'position'}:
                raise ScenarioError(f'{where}: needs exactly t and position, got {sorted(goal)}')
            goals.append(GoalEvent(t=_number(goal['t'], f'{where}.t', low=0.0),
                                   position=_vector(goal['position'], 3, f'{where}.position')))
        goals.sort(key=lambda g: g.t)

        obstacles = tuple(_obstacle(o, i) for i, o in enumerate(data.get('obstacles') or []))
        text = {}
        for key in ('name', 'description', 'frame'):
            value = data.get(key, '')
            if not isinstance(value, str):
                raise ScenarioError(f'{key}: expected text, got {value!r}')
            text[key] = value.strip()
        return cls(name=text['name'] or default_name, duration=duration, goals=tuple(goals),
                   obstacles=obstacles, parameters=parameters, description=text['description'],
                   frame=text['frame'], expect=_mapping(data.get('expect'), 'expect'),
                   source=source)

    @property
    def robot(self) -> str:
        """The arm the scenario runs (a robot name or URDF path)."""
        return str(self.parameters.get('controller', {}).get('robot', DEFAULT_ROBOT))

    def obstacles_at(self, t: float) -> list[Ellipsoid]:
        """Return the obstacles present at ``t`` (s), as the sim and controller should see them."""
        return [o.at(t) for o in self.obstacles if o.present(t)]


def _obstacle(data: object, index: int) -> ScenarioObstacle:
    where = f'obstacles[{index}]'
    data = _mapping(data, where)
    unknown = sorted(set(data) - _OBSTACLE_KEYS)
    if unknown:
        raise ScenarioError(f'{where}: unknown keys {unknown}; allowed: {sorted(_OBSTACLE_KEYS)}')
    if 'center' not in data:
        raise ScenarioError(f'{where}.center: missing')
    if ('radius' in data) == ('semi_axes' in data):
        raise ScenarioError(f'{where}: give exactly one of radius and semi_axes')
    if 'radius' in data:
        radius = _number(data['radius'], f'{where}.radius')
        semi_axes = np.full(3, radius)
    else:
        semi_axes = _vector(data['semi_axes'], 3, f'{where}.semi_axes')
    if np.any(semi_axes <= 0.0):
        raise ScenarioError(f'{where}: sizes must be > 0, got {semi_axes}')
    appear = _number(data.get('appear', 0.0), f'{where}.appear', low=0.0)
    vanish = data.get('vanish')
    if vanish is not None:
        vanish = _number(vanish, f'{where}.vanish')
        if vanish <= appear:
            raise ScenarioError(f'{where}.vanish: must be after appear ({appear})')
    rotation = np.eye(3)
    if 'orientation' in data:
        rotation = _rotation(_vector(data['orientation'], 4, f'{where}.orientation'),
                             f'{where}.orientation')
    velocity = np.zeros(3)
    if 'velocity' in data:
        velocity = _vector(data['velocity'], 3, f'{where}.velocity')
    keyframes = [(appear, _vector(data['center'], 3, f'{where}.center'))]
    for j, move in enumerate(data.get('moves') or []):
        move_where = f'{where}.moves[{j}]'
        move = _mapping(move, move_where)
        if set(move) != {'t', 'center'}:
            raise ScenarioError(f'{move_where}: needs exactly t and center, got {sorted(move)}')
        t = _number(move['t'], f'{move_where}.t')
        if t <= keyframes[-1][0]:
            raise ScenarioError(f'{move_where}.t: times must increase after appear ({appear})')
        keyframes.append((t, _vector(move['center'], 3, f'{move_where}.center')))
    if len(keyframes) > 1 and np.any(velocity):
        raise ScenarioError(f'{where}: give velocity or moves, not both')
    name = data.get('name', f'obstacle_{index}')
    if not isinstance(name, str):
        raise ScenarioError(f'{where}.name: expected text, got {name!r}')
    return ScenarioObstacle(name=name, marker_id=index, appear=appear, vanish=vanish,
                            keyframes=tuple(keyframes), velocity=velocity, semi_axes=semi_axes,
                            rotation=rotation)


def resolve(name_or_path: str) -> str:
    """Path of a scenario given as a path or as a name under ``config/scenarios``."""
    if os.path.exists(name_or_path):
        return name_or_path
    return package_path('config', 'scenarios', os.path.splitext(name_or_path)[0] + '.yaml')


def config_parameters(node_name: str, path: str | None = None) -> dict[str, Any]:
    """Read the ``ros__parameters`` of ``node_name`` from its parameter file.

    Args:
        node_name: ``controller``, ``dmp_generator`` or ``sim_bridge``.
        path: the file; ``config/<node_name>.yaml`` of the package by default.

    Returns:
        Parameter name → value (empty when the file does not exist).

    Raises:
        ScenarioError: a file without ``<node_name>: ros__parameters:``.
    """
    path = path or package_path('config', node_name + '.yaml')
    if not os.path.exists(path):
        return {}
    with open(path, encoding='utf-8') as stream:
        # libyaml's parser: the same data as yaml.safe_load (hqp_controller.yaml_files), read
        # three times by every run's start.
        data = safe_load(stream) or {}
    for key in (node_name, '/' + node_name, '/**'):
        section = data.get(key) if isinstance(data, dict) else None
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            return dict(section['ros__parameters'])
    raise ScenarioError(f'{path}: no {node_name}: ros__parameters: section')


def node_parameters(scenario: Scenario, node_name: str) -> dict[str, Any]:
    """Parameters of ``node_name`` for a run of ``scenario``: config file, then scenario."""
    merged = config_parameters(node_name)
    merged.update(scenario.parameters.get(node_name, {}))
    return merged
