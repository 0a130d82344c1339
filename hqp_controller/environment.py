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
``half_space`` (the solid side is n . p < offset: a floor keeps n = +z). All are convex, so the
signed distance of a point of a segment p1 + t (p2 - p1) is a convex function of t and its
minimum over [0, 1] is found by golden-section search; its gradient at the minimiser is the
normal of the avoidance row (Eqs. 3.11-3.13 with a static obstacle).
"""

from dataclasses import dataclass
import math
import os
import sys
from typing import Any, Mapping, Optional, Tuple, Union

from hqp_controller.jit import compiled
import numpy as np
import yaml

# An install prefix of its own (colcon's install/hqp_dmp): <prefix>/lib/pythonX.Y/site-packages.
_INSTALL_PREFIX = os.path.abspath(os.path.join(os.path.dirname(__file__), *[os.pardir] * 4))
#: The source tree's file (editable installs, tests), then the installed share directory's (the
#: package's own prefix, then the interpreter's).
ENVIRONMENT_FILES = (
    os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                 'environment.yaml'),
    os.path.join(_INSTALL_PREFIX, 'share', 'hqp_dmp', 'config', 'environment.yaml'),
    os.path.join(sys.prefix, 'share', 'hqp_dmp', 'config', 'environment.yaml'),
)
SHAPE_TYPES = ('cylinder', 'box', 'half_space')

_CYLINDER, _BOX, _HALF_SPACE = 0, 1, 2
# Golden-section iterations: the bracket shrinks by 0.618 each, 45 leave < 1e-9 of [0, 1].
_GOLDEN_ITERATIONS = 45
_INVERSE_PHI = (math.sqrt(5.0) - 1.0) / 2.0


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
_KINDS = {Cylinder: _CYLINDER, Box: _BOX, HalfSpace: _HALF_SPACE}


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
    """Return the path of the package's ``config/environment.yaml``.

    Raises:
        ValueError: the file is in neither the source tree nor the install.
    """
    for path in ENVIRONMENT_FILES:
        if os.path.isfile(path):
            return path
    raise ValueError(f'no environment file in {list(ENVIRONMENT_FILES)}')


def load(path: Optional[str] = None) -> Environment:
    """Load an environment file (the package's ``config/environment.yaml`` when None)."""
    path = default_path() if path is None else path
    if not os.path.isfile(path):
        raise ValueError(f'no environment file {path!r}')
    with open(path, encoding='utf-8') as stream:
        return from_config(yaml.safe_load(stream) or {})


@compiled('VVi')
def _signed_distance(point: np.ndarray, params: np.ndarray,
                     kind: int) -> Tuple[float, float, float, float]:
    """Signed distance (m) of ``point`` (3,) to a shape and its gradient (the outward normal)."""
    if kind == _HALF_SPACE:
        return (point[0] * params[0] + point[1] * params[1] + point[2] * params[2] - params[3],
                params[0], params[1], params[2])
    if kind == _CYLINDER:
        dx, dy = point[0] - params[0], point[1] - params[1]
        rho = math.sqrt(dx * dx + dy * dy)
        radial = rho - params[2]
        below, above = params[3] - point[2], point[2] - params[4]
        axial = max(below, above)
        sign = -1.0 if below > above else 1.0
        if rho > 1e-12:
            ux, uy = dx / rho, dy / rho
        else:
            ux, uy = 1.0, 0.0
        if radial > 0.0 and axial > 0.0:
            distance = math.sqrt(radial * radial + axial * axial)
            return distance, ux * radial / distance, uy * radial / distance, \
                sign * axial / distance
        if radial > axial:
            return radial, ux, uy, 0.0
        return axial, 0.0, 0.0, sign
    q = np.empty(3)
    for i in range(3):
        q[i] = abs(point[i] - params[i]) - params[3 + i]
    outside = 0.0
    for i in range(3):
        if q[i] > 0.0:
            outside += q[i] * q[i]
    if outside > 0.0:
        distance = math.sqrt(outside)
        normal = np.zeros(3)
        for i in range(3):
            if q[i] > 0.0:
                normal[i] = math.copysign(q[i] / distance, point[i] - params[i])
        return distance, normal[0], normal[1], normal[2]
    axis = 0
    for i in range(1, 3):
        if q[i] > q[axis]:
            axis = i
    normal = np.zeros(3)
    normal[axis] = math.copysign(1.0, point[axis] - params[axis])
    return q[axis], normal[0], normal[1], normal[2]


@compiled('VVViV')
def _closest_along(p1: np.ndarray, p2: np.ndarray, shape: np.ndarray, kind: int,
                   point: np.ndarray) -> float:
    """Return the t in [0, 1] minimising the signed distance of p1 + t (p2 - p1).

    ``point`` (3,) is scratch space.

    The distance is convex in t: linear for a half-space (an end is closest), else found by
    golden-section search, the ends compared too (the search never evaluates them exactly).
    """
    if kind == _HALF_SPACE:
        first = p1[0] * shape[0] + p1[1] * shape[1] + p1[2] * shape[2]
        last = p2[0] * shape[0] + p2[1] * shape[1] + p2[2] * shape[2]
        return 0.0 if first <= last else 1.0
    low, high = 0.0, 1.0
    a = high - _INVERSE_PHI * (high - low)
    b = low + _INVERSE_PHI * (high - low)
    for i in range(3):
        point[i] = p1[i] + a * (p2[i] - p1[i])
    fa = _signed_distance(point, shape, kind)[0]
    for i in range(3):
        point[i] = p1[i] + b * (p2[i] - p1[i])
    fb = _signed_distance(point, shape, kind)[0]
    for _ in range(_GOLDEN_ITERATIONS):
        if fa <= fb:
            high, b, fb = b, a, fa
            a = high - _INVERSE_PHI * (high - low)
            for i in range(3):
                point[i] = p1[i] + a * (p2[i] - p1[i])
            fa = _signed_distance(point, shape, kind)[0]
        else:
            low, a, fa = a, b, fb
            b = low + _INVERSE_PHI * (high - low)
            for i in range(3):
                point[i] = p1[i] + b * (p2[i] - p1[i])
            fb = _signed_distance(point, shape, kind)[0]
    best = 0.5 * (low + high)
    for i in range(3):
        point[i] = p1[i] + best * (p2[i] - p1[i])
    value = _signed_distance(point, shape, kind)[0]
    for end in (0.0, 1.0):
        for i in range(3):
            point[i] = p1[i] + end * (p2[i] - p1[i])
        candidate = _signed_distance(point, shape, kind)[0]
        if candidate < value:
            best, value = end, candidate
    return best


@compiled('MMIMV')
def _closest_kernel(starts: np.ndarray, ends: np.ndarray, kinds: np.ndarray,
                    params: np.ndarray, cutoffs: np.ndarray) -> np.ndarray:
    """Rows [t, distance, nx, ny, nz] (K S, 5) of each segment's closest point to each shape.

    A segment whose midpoint is farther from the shape than ``cutoff`` plus half its length
    (the signed distance is 1-Lipschitz) is not searched: its row holds t = 0.5 and that lower
    bound of the distance, above its cutoff.
    """
    count = starts.shape[0]
    out = np.empty((kinds.shape[0] * count, 5))
    point = np.empty(3)
    for k in range(kinds.shape[0]):
        kind, shape = kinds[k], params[k]
        for s in range(count):
            row = k * count + s
            length = 0.0
            for i in range(3):
                point[i] = 0.5 * (starts[s, i] + ends[s, i])
                length += (ends[s, i] - starts[s, i]) ** 2
            bound = _signed_distance(point, shape, kind)[0] - 0.5 * math.sqrt(length)
            if bound > cutoffs[s]:
                out[row, 0], out[row, 1] = 0.5, bound
                out[row, 2], out[row, 3], out[row, 4] = 0.0, 0.0, 1.0
                continue
            t = _closest_along(starts[s], ends[s], shape, kind, point)
            for i in range(3):
                point[i] = starts[s, i] + t * (ends[s, i] - starts[s, i])
            distance, nx, ny, nz = _signed_distance(point, shape, kind)
            out[row, 0], out[row, 1], out[row, 2], out[row, 3], out[row, 4] = \
                t, distance, nx, ny, nz
    return out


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
    out = _closest_kernel(np.ascontiguousarray(starts, dtype=float),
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
    distance, nx, ny, nz = _signed_distance(point, shape.parameters(), _KINDS[type(shape)])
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
