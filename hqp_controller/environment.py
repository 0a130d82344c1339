"""The static environment of the UR10 (pedestal, floor, table) as plain-data shapes in base_link.

One description, ``config/environment.yaml``, is read by the controller (the
``environment_avoidance`` task) and by the simulation (``ur10_sim_bridge.model`` builds its
floor and pedestal from it), so the controller avoids exactly what the simulated arm can hit::

    frame: base_link
    shapes:
      - {name: pedestal, type: cylinder, center: [0.0, 0.0], radius: 0.08,
         z_min: -1.2, z_max: 0.0}
      - {name: floor, type: half_space, normal: [0.0, 0.0, 1.0], offset: -1.2}
      - {name: table, type: box, lower: [0.3, -0.5, -0.8], upper: [1.1, 0.5, -0.75]}

Shapes: ``cylinder`` (vertical, solid, flat ends), ``box`` (axis-aligned, solid) and
``half_space`` (the solid side is n . p < offset: a floor keeps n = +z). All are convex; their
distance kernels are in ``hqp_controller.shape_distance``.

Files are read only when ``load`` is called, from the path its caller gives; without one, from
the source tree's ``config/environment.yaml`` (editable installs, tests). An installed package's
copy is the ROS layer's to find (``hqp_dmp_ros.package_files.environment_file``), so the core
knows no install layout.
"""

from dataclasses import dataclass
import os
from typing import Any, Mapping, Optional, Tuple, Union

from hqp_controller import shape_distance
from hqp_controller.yaml_files import safe_load
import numpy as np

#: The source tree's environment file.
SOURCE_FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                           'environment.yaml')
SHAPE_TYPES = ('cylinder', 'box', 'half_space')


@dataclass(frozen=True)
class Cylinder:
    """A solid vertical cylinder (a pedestal, a column).

    Attributes:
        name: identifier, e.g. ``pedestal``.
        center: (2,) x, y of the axis in base_link, m.
        radius: m, > 0.
        z_min: bottom, m in base_link.
        z_max: top, m in base_link, > z_min.
    """

    name: str
    center: Tuple[float, float]
    radius: float
    z_min: float
    z_max: float

    def parameters(self) -> np.ndarray:
        """Return (5,) [x, y, radius, z_min, z_max] for the distance kernel."""
        return np.array([*self.center, self.radius, self.z_min, self.z_max])


@dataclass(frozen=True)
class Box:
    """A solid axis-aligned box (a table, a wall).

    Attributes:
        name: identifier.
        lower: (3,) lower corner in base_link, m.
        upper: (3,) upper corner in base_link, m, > lower on every axis.
    """

    name: str
    lower: Tuple[float, float, float]
    upper: Tuple[float, float, float]

    def parameters(self) -> np.ndarray:
        """Return (6,) [centre (3), half extents (3)] for the distance kernel."""
        lower, upper = np.array(self.lower), np.array(self.upper)
        return np.concatenate((0.5 * (lower + upper), 0.5 * (upper - lower)))


@dataclass(frozen=True)
class HalfSpace:
    """The solid half-space n . p < offset (a floor: n = +z, offset = its height).

    Attributes:
        name: identifier.
        normal: (3,) unit normal pointing into free space.
        offset: m; the boundary plane is n . p = offset.
    """

    name: str
    normal: Tuple[float, float, float]
    offset: float

    def parameters(self) -> np.ndarray:
        """Return (4,) [normal (3), offset] for the distance kernel."""
        return np.array([*self.normal, self.offset])


Shape = Union[Cylinder, Box, HalfSpace]
_KINDS = {Cylinder: shape_distance.CYLINDER, Box: shape_distance.BOX,
          HalfSpace: shape_distance.HALF_SPACE}


@dataclass(frozen=True)
class Environment:
    """The static shapes around the robot, in base_link.

    Attributes:
        shapes: the shapes, names unique.
    """

    shapes: Tuple[Shape, ...] = ()

    def __post_init__(self) -> None:
        names = [shape.name for shape in self.shapes]
        if len(set(names)) != len(names):
            raise ValueError(f'environment shape names must be unique, got {names}')
        kinds = np.array([_KINDS[type(shape)] for shape in self.shapes], dtype=np.int64)
        params = np.array([_padded(shape) for shape in self.shapes]).reshape(-1, 6)
        object.__setattr__(self, '_kernel', (kinds, np.ascontiguousarray(params)))

    def kernel_arrays(self) -> Tuple[np.ndarray, np.ndarray]:
        """Return the shapes for the distance kernel: kinds (K,) int64, parameters (K, 6)."""
        return self._kernel

    def shape(self, name: str) -> Shape:
        """Return the shape called ``name``.

        Raises:
            ValueError: no such shape.
        """
        for shape in self.shapes:
            if shape.name == name:
                return shape
        raise ValueError(f'no environment shape {name!r}; shapes: '
                         f'{[s.name for s in self.shapes]}')

    def floor_height(self) -> float:
        """Return the height of the floor in base_link, m (the ``half_space`` with n = +z).

        Raises:
            ValueError: no horizontal half-space.
        """
        for shape in self.shapes:
            if isinstance(shape, HalfSpace) and shape.normal == (0.0, 0.0, 1.0):
                return shape.offset
        raise ValueError('the environment has no floor (a half_space with normal [0, 0, 1])')


def _numbers(value: Any, count: int, what: str) -> Tuple[float, ...]:
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ValueError(f'{what} must be {count} numbers, got {value!r}') from error
    if array.shape != (count,) or not np.all(np.isfinite(array)):
        raise ValueError(f'{what} must be {count} finite numbers, got {value!r}')
    return tuple(float(v) for v in array)


def shape_from_config(spec: Mapping[str, Any]) -> Shape:
    """Build one shape from ``{name, type, ...}`` (see the module docstring).

    Raises:
        ValueError: unknown type, missing or unknown keys, or degenerate geometry.
    """
    if not isinstance(spec, Mapping):
        raise ValueError(f'an environment shape must be a mapping, got {spec!r}')
    spec = dict(spec)
    kind = spec.pop('type', None)
    name = str(spec.pop('name', '') or '')
    if not name:
        raise ValueError(f'an environment shape needs a name: {spec!r}')
    keys = {'cylinder': {'center', 'radius', 'z_min', 'z_max'}, 'box': {'lower', 'upper'},
            'half_space': {'normal', 'offset'}}
    if kind not in keys:
        raise ValueError(f'shape {name!r}: type must be one of {SHAPE_TYPES}, got {kind!r}')
    if set(spec) != keys[kind]:
        raise ValueError(f'shape {name!r} ({kind}) needs exactly the keys {sorted(keys[kind])}, '
                         f'got {sorted(spec)}')
    what = f'shape {name!r}'
    if kind == 'cylinder':
        radius, = _numbers(spec['radius'], 1, f'{what} radius')
        z_min, = _numbers(spec['z_min'], 1, f'{what} z_min')
        z_max, = _numbers(spec['z_max'], 1, f'{what} z_max')
        if not radius > 0.0 or not z_max > z_min:
            raise ValueError(f'{what} needs radius > 0 and z_max > z_min')
        return Cylinder(name, _numbers(spec['center'], 2, f'{what} center'), radius, z_min,
                        z_max)
    if kind == 'box':
        lower = _numbers(spec['lower'], 3, f'{what} lower')
        upper = _numbers(spec['upper'], 3, f'{what} upper')
        if not all(u > v for u, v in zip(upper, lower)):
            raise ValueError(f'{what} needs upper > lower on every axis')
        return Box(name, lower, upper)
    normal = np.array(_numbers(spec['normal'], 3, f'{what} normal'))
    length = float(np.linalg.norm(normal))
    if length < 1e-9:
        raise ValueError(f'{what} normal must not be zero')
    offset, = _numbers(spec['offset'], 1, f'{what} offset')
    return HalfSpace(name, tuple(float(v) for v in normal / length), offset / length)


def from_config(config: Mapping[str, Any]) -> Environment:
    """Build an environment from ``{frame: base_link, shapes: [...]}``.

    Raises:
        ValueError: another frame than base_link, or a malformed shape.
    """
    if not isinstance(config, Mapping):
        raise ValueError(f'an environment must be a mapping with "shapes", got {config!r}')
    frame = config.get('frame', 'base_link')
    if frame != 'base_link':
        raise ValueError(f'environment shapes must be given in base_link, got frame {frame!r}')
    unknown = sorted(set(config) - {'frame', 'shapes'})
    if unknown:
        raise ValueError(f'unknown environment key(s) {unknown}; known: frame, shapes')
    return Environment(tuple(shape_from_config(s) for s in config.get('shapes') or ()))


def default_path() -> str:
    """Return the source tree's ``config/environment.yaml``.

    Raises:
        ValueError: there is none (an installed package: its callers pass the path).
    """
    if not os.path.isfile(SOURCE_FILE):
        raise ValueError(f'no environment file {SOURCE_FILE!r} in the source tree; an '
                         f'installed package passes the one of its share directory to load()')
    return SOURCE_FILE


def load(path: Optional[str] = None) -> Environment:
    """Load an environment file (the source tree's ``config/environment.yaml`` when None)."""
    path = default_path() if path is None else path
    if not os.path.isfile(path):
        raise ValueError(f'no environment file {path!r}')
    with open(path, encoding='utf-8') as stream:
        return from_config(safe_load(stream) or {})


def _padded(shape: Shape) -> np.ndarray:
    """Return the shape's kernel parameters padded to (6,)."""
    padded = np.zeros(6)
    values = shape.parameters()
    padded[:len(values)] = values
    return padded


def closest_points(environment: 'Environment', starts: np.ndarray, ends: np.ndarray,
                   cutoffs: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of S segments to each of the K shapes of an environment.

    Args:
        environment: the shapes.
        starts: (S, 3) segment starts p1, m.
        ends: (S, 3) segment ends p2, m.
        cutoffs: (S,) m: where a segment is certainly farther than this from a shape, the
            search is skipped and the distance returned is a lower bound above the cutoff.

    Returns:
        t (K, S) in [0, 1] of the closest point p1 + t (p2 - p1), its signed distance (K, S)
        m and the outward unit normal there (K, S, 3).
    """
    kinds, params = environment.kernel_arrays()
    out = shape_distance.closest_rows(np.ascontiguousarray(starts, dtype=float),
                                      np.ascontiguousarray(ends, dtype=float), kinds, params,
                                      np.ascontiguousarray(cutoffs, dtype=float))
    count = len(starts)
    out = out.reshape(len(kinds), count, 5)
    return out[:, :, 0], out[:, :, 1], out[:, :, 2:]


def signed_distance(shape: Shape, point: np.ndarray) -> Tuple[float, np.ndarray]:
    """Signed distance of a point (3,) m to a shape, m, and the outward unit normal (3,).

    Negative inside the shape; the normal is the distance's gradient wherever it exists.
    """
    point = np.ascontiguousarray(point, dtype=float).reshape(3)
    distance, nx, ny, nz = shape_distance.point_distance(point, shape.parameters(),
                                                         _KINDS[type(shape)])
    return float(distance), np.array([nx, ny, nz])


def segment_distances(shape: Shape, starts: np.ndarray,
                      ends: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of S segments to a shape.

    Args:
        shape: the shape.
        starts: (S, 3) segment starts p1, m.
        ends: (S, 3) segment ends p2, m.

    Returns:
        t (S,) in [0, 1] of the closest point p1 + t (p2 - p1), its signed distance (S,) m and
        the outward unit normal there (S, 3).
    """
    starts = np.ascontiguousarray(starts, dtype=float).reshape(-1, 3)
    ends = np.ascontiguousarray(ends, dtype=float).reshape(-1, 3)
    t, distance, normal = closest_points(Environment((shape,)), starts, ends,
                                         np.full(len(starts), np.inf))
    return t[0], distance[0], normal[0]
