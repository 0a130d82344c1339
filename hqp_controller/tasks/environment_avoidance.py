"""The ``environment_avoidance`` task: every link kept clear of the static environment.

The pedestal, the floor and any table of ``config/environment.yaml`` (``hqp_controller.
environment``) are obstacles known in advance. Each control capsule of the arm (tool0 and the
link segments of ``hqp_controller.robot``, the ones ``collision_avoidance`` uses) gets one row
per shape, Eqs. 3.11-3.13 with a static obstacle: with d the signed distance from the capsule's
axis to the shape, n its gradient at the closest point p1 + t (p2 - p1) and
J = J1 + t (J2 - J1) that point's Jacobian,

    n^T J qd >= kappa / dt (d_0 - d),    d_0 = link girth + safety distance,

i.e. d' >= -kappa / dt (d - d_0): the gap may close at most geometrically, never below d_0. As
for moving obstacles, a row beyond ``activation`` is kept with a -inf bound so that the level
keeps its size (and the solver its warm start).

With ``braking`` (the default, as for ``collision_avoidance``) the closing speed is also bounded
by ``collision_avoidance.Braking``'s curve and a row turns on early enough for the acceleration
bounds to stop the link in time. Without it, kappa / dt = 20 /s lets a link close on the
pedestal at 3 m/s from 0.15 m, faster than Eq. 3.7 can stop it: the forearm then hit the pedestal
in the random-scene sweep.
"""

import functools
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

from hqp_controller import environment as shapes
from hqp_controller.controller_kernels import near_pairs
from hqp_controller.jit import compiled, entry_point, FLAGS, FLOAT, INDICES, INT, MATRIX, VECTOR
from hqp_controller.robot import Kinematics
from hqp_controller.shape_distance import closest_row
from hqp_controller.shipped_robots import UR10_SEGMENTS
from hqp_controller.tasks.base import filled, LATENCY, Rows, Task, TickState
from hqp_controller.tasks.braking import avoidance_lower, Braking, braking_of
from hqp_controller.tasks.braking import check_latency
from hqp_controller.tasks.collision_avoidance import capsule_margins
from hqp_controller.tasks.obstacle_reach import arm_speed, largest_reach
import numpy as np

#: Prefix of the row sources (``environment/pedestal``) in the controller's diagnostics.
SOURCE_PREFIX = 'environment/'
#: ``exclude``'s value that takes the excluded pairs from the robot description.
ROBOT_EXCLUSIONS = 'robot'
#: tool0, then the UR10's link segments: the control capsules in the order of ``Kinematics``
#: (the stack task passes its robot's).
CAPSULE_NAMES = ('tool0',) + tuple(segment.name for segment in UR10_SEGMENTS)
#: ``near_pairs``' argument for no excluded pairs.
_NO_SKIP = np.zeros(0, dtype=bool)


def environment_avoidance(kinematics: Kinematics, environment: shapes.Environment,
                          kappa: float, dt: float, safety_distance: float = 0.02,
                          activation: float = 0.1, segments: bool = True, tool: bool = True,
                          tool_radius: float = 0.0,
                          exclude: Optional[Mapping[str, Sequence[str]]] = None,
                          capsule_names: Sequence[str] = CAPSULE_NAMES,
                          braking: Optional[Braking] = None) -> Tuple[Rows, List[str]]:
    """All rows keeping the arm's capsules ``safety_distance`` clear of the environment.

    Args:
        kinematics: the robot's kinematics this tick.
        environment: the static shapes, in base_link.
        kappa: gain in (0, 1].
        dt: control period, s.
        safety_distance: clearance kept between the capsule surfaces and the shapes, m.
        activation: a row binds only when the clearance beyond d_0 is below this, m.
        segments: include the link segments.
        tool: include tool0 (a capsule of length zero, girth ``tool_radius``).
        tool_radius: girth around tool0, m.
        exclude: per shape name, capsule names (``tool0``, ``upper_arm``, ...) without a row
            for it: their rows are kept unbounded.
        capsule_names: names of tool0 and the segments, in the order of ``kinematics``.
        braking: also bound the closing speed so that the acceleration bounds can meet the
            rows, and turn them on early enough (``collision_avoidance.Braking``, the shapes
            being static);
            None: the rows above alone.

    Returns:
        The rows, shape by shape: capsule by capsule (tool0 first), then the start and then
        the end of each link segment (``_control_segments``); and per row its source,
        ``environment/<shape>``.
    """
    _check_gain(kappa, dt)
    plan = _plan(kinematics, environment, safety_distance, segments, tool, tool_radius, exclude,
                 capsule_names)
    if plan is None:
        return Rows.empty(kinematics.tool_jacobian.shape[1], 'environment_avoidance'), []
    return (_shape_rows(environment, kinematics, plan, kappa / dt, activation, braking),
            list(plan.sources))


def _check_gain(kappa: float, dt: float) -> None:
    if not 0.0 < kappa <= 1.0 or not dt > 0.0:
        raise ValueError(f'environment_avoidance needs kappa in (0, 1] and dt > 0, got {kappa}, '
                         f'{dt}')


class _Plan(NamedTuple):
    """What ``environment_avoidance`` finds the same at every tick of one stack and robot.

    Attributes:
        span: (first, last), the capsules with rows (``_control_segments``).
        margins: (C,) girth plus safety distance of the segments of ``_control_segments``, m
            (shared between ticks: not to be changed).
        sources: per row, its source ``environment/<shape>``.
        skipped: (K, C) read-only mask of the pairs without a row, or None.
        skipped_flat: the same flattened (K C,), empty for None (``_sources_and_skipped``).
    """

    span: Tuple[int, int]
    margins: np.ndarray
    sources: Tuple[str, ...]
    skipped: Optional[np.ndarray]
    skipped_flat: np.ndarray


def _plan(kin: Kinematics, environment: shapes.Environment, safety_distance: float,
          segments: bool, tool: bool, tool_radius: float,
          exclude: Optional[Mapping[str, Sequence[str]]],
          capsule_names: Sequence[str]) -> Optional[_Plan]:
    """Return the rows' layout for ``environment_avoidance``'s arguments, None for no rows."""
    first, last = (0 if tool else 1), (len(kin.capsule_starts) if segments else 1)
    if first >= last or not environment.shapes:
        return None
    names, margins = _control_segments(
        tuple(capsule_names), first, last,
        capsule_margins(tool_radius, kin.segment_radii, safety_distance, first, last))
    shape_names = tuple([shape.name for shape in environment.shapes])
    excluded = tuple([(shape, tuple(exclude[shape])) for shape in shape_names
                      if exclude and exclude.get(shape)])
    sources, skipped, skipped_flat = _sources_and_skipped(shape_names, names, excluded)
    return _Plan((first, last), margins, sources, skipped, skipped_flat)


def _shape_rows(environment: shapes.Environment, kin: Kinematics, plan: _Plan, gain: float,
                activation: float, braking: Optional[Braking]) -> Rows:
    """Return the rows of ``environment_avoidance``, shape by shape, segment by segment.

    Args:
        environment: the static shapes, in base_link.
        kin: the tick's kinematics (the Jacobians are taken only when some row can bind).
        plan: the rows' layout (``_plan``).
        gain: kappa / dt, 1/s.
        activation: a row binds only when the clearance beyond d_0 is below this, m.
        braking: the braking bound, or None.
    """
    first, last = plan.span
    margins = plan.margins
    n = kin.tool_jacobian.shape[1]
    kinds, params = environment.kernel_arrays()
    size = len(kinds) * len(margins)
    # Beyond this clearance no row can be on this tick (``Braking.reach``, a static shape).
    reach = activation if braking is None else _static_reach(braking, activation, kin,
                                                             plan.span)
    out, near = _CLOSEST_CONTROL_ROWS(
        np.ascontiguousarray(kin.capsule_starts, dtype=float),
        np.ascontiguousarray(kin.capsule_ends, dtype=float), first, last, kinds, params,
        margins, float(reach), plan.skipped_flat)
    if not near:
        # No row can bind: their directions do not matter, only their -inf bounds.
        return Rows(filled(0.0, size, n), filled(-np.inf, size), filled(np.inf, size),
                    'environment_avoidance')
    out = out.reshape(len(kinds), len(margins), 5)
    t, distance, normal = out[:, :, 0], out[:, :, 1], out[:, :, 2:]
    far = distance - margins > reach
    if plan.skipped is not None:
        far |= plan.skipped
    start_j, end_j = _control_jacobians(kin, first, last)
    jacobians = start_j + t[..., None, None] * (end_j - start_j)
    rows = np.einsum('ksi,ksij->ksj', normal, jacobians).reshape(size, n)
    x = (distance - margins).reshape(size)
    lower = avoidance_lower(x, rows, np.zeros(size), gain, activation, braking)
    lower[far.reshape(size)] = -np.inf
    return Rows(rows, lower, np.full(size, np.inf), 'environment_avoidance')


def _static_reach(braking: Braking, activation: float, kin: Kinematics,
                  span: Tuple[int, int]) -> float:
    """``Braking.reach`` of the capsules ``span`` against a static shape, m, in one call.

    The closing speed bound is ``obstacle_reach.arm_speed``: the largest over the capsules'
    ends, which are also the ends of ``_control_segments``' zero-length segments. With no
    obstacle speed the horizon is half the arm's braking time (``Braking.reach``).
    """
    first, last = span
    speed = arm_speed(kin.capsule_start_jacobians[first:last],
                      kin.capsule_end_jacobians[first:last], braking)
    return largest_reach(0.0, speed, activation, braking)


def _control_segments(capsule_names: Tuple[str, ...], first: int, last: int,
                      margins: np.ndarray) -> Tuple[Tuple[str, ...], np.ndarray]:
    """Return the names (C,) and margins (C,) m of the segments with rows.

    They are the capsules ``first:last``, then each link segment's start and then its end
    (``_closest_control_rows`` builds them, ``_control_jacobians`` gives their Jacobians).
    A segment's distance to a shape is convex along it, and its closest point jumps from one
    end to the other when the segment turns through parallel to a face (the forearm beside the
    pedestal): the end that becomes closest may already be closing fast, which the row of the
    closest point could not see. Each end is a segment of length zero with a row of its own, so
    its approach is braked for all along.
    """
    links = slice(max(first, 1), last)
    link_names = capsule_names[links]
    names = capsule_names[first:last] + link_names + link_names
    link_margins = margins[max(first, 1) - first:]
    return names, np.concatenate((margins, link_margins, link_margins))


@compiled(MATRIX, MATRIX, INT, INT, INDICES, MATRIX, VECTOR, FLOAT, FLAGS)
def _closest_control_rows(capsule_starts: np.ndarray, capsule_ends: np.ndarray, first: int,
                          last: int, kinds: np.ndarray, params: np.ndarray,
                          margins: np.ndarray, reach: float,
                          skipped: np.ndarray) -> Tuple[np.ndarray, int]:
    """``closest_rows`` of the segments of ``_control_segments`` and ``near_pairs`` of them.

    Args:
        capsule_starts: (S + 1, 3) the capsules' p1, m (``Kinematics``).
        capsule_ends: (S + 1, 3) their p2, m.
        first: the first capsule with rows.
        last: one past the last.
        kinds: (K,) the shapes' kinds (``Environment.kernel_arrays``).
        params: (K, 6) their parameters.
        margins: (C,) the segments' margins, m.
        reach: the clearance beyond the margin within which a row may be on, m.
        skipped: (K C,) the pairs without a row, or empty for none.

    Returns:
        The rows [t, distance, normal] (K C, 5) of ``closest_rows`` and how many pairs may have
        a row on. The excluded pairs (``skipped``), which ``near_pairs`` does not count, are
        searched only when some pair is near (their rows are left unset otherwise: the rows of
        a level with no pair near are not read).
    """
    links = max(first, 1)
    count = (last - first) + 2 * (last - links)
    starts = np.empty((count, 3))
    ends = np.empty((count, 3))
    for c in range(first, last):
        starts[c - first], ends[c - first] = capsule_starts[c], capsule_ends[c]
    offset = last - first
    for c in range(links, last):
        starts[offset], ends[offset] = capsule_starts[c], capsule_starts[c]
        offset += 1
    for c in range(links, last):
        starts[offset], ends[offset] = capsule_ends[c], capsule_ends[c]
        offset += 1
    cutoffs = margins + reach
    out = np.empty((kinds.shape[0] * count, 5))
    point = np.empty(3)
    excluded = False
    for k in range(kinds.shape[0]):
        kind, shape = kinds[k], params[k]
        for s in range(count):
            if skipped.size and skipped[k * count + s]:
                excluded = True
                continue
            closest_row(starts, ends, s, kind, shape, cutoffs[s], out, k * count + s, point)
    near = near_pairs(out, margins, reach, skipped)
    if near and excluded:
        for k in range(kinds.shape[0]):
            kind, shape = kinds[k], params[k]
            for s in range(count):
                if skipped[k * count + s]:
                    closest_row(starts, ends, s, kind, shape, cutoffs[s], out, k * count + s,
                                point)
    return out, near


_CLOSEST_CONTROL_ROWS = entry_point(_closest_control_rows)


def _control_jacobians(kin: Kinematics, first: int, last: int) -> Tuple[np.ndarray, np.ndarray]:
    """Return the (C, 3, n) Jacobians, m/rad, of the starts and ends of ``_control_segments``."""
    links = slice(max(first, 1), last)
    start_j = np.concatenate((kin.capsule_start_jacobians[first:last],
                              kin.capsule_start_jacobians[links],
                              kin.capsule_end_jacobians[links]))
    end_j = np.concatenate((kin.capsule_end_jacobians[first:last],
                            kin.capsule_start_jacobians[links], kin.capsule_end_jacobians[links]))
    return start_j, end_j


@functools.lru_cache(maxsize=64)
def _sources_and_skipped(shape_names: Tuple[str, ...], names: Tuple[str, ...],
                         excluded: Tuple[Tuple[str, Tuple[str, ...]], ...]
                         ) -> Tuple[Tuple[str, ...], Optional[np.ndarray], np.ndarray]:
    """Return the rows' sources, the (K, S) mask of excluded (shape, capsule) pairs or None.

    And that mask flattened (K S,), empty for None, for ``near_pairs`` (which takes no
    read-only array). The same for every tick of a stack: computed once per shape names,
    capsule names and exclusions. The mask is read-only and the flat copy is not to be
    changed either (both are shared between calls).
    """
    sources = tuple(SOURCE_PREFIX + shape for shape in shape_names for _ in names)
    skip = dict(excluded)
    if not any(skip.get(shape) for shape in shape_names):
        return sources, None, _NO_SKIP
    mask = np.array([[name in set(skip.get(shape, ())) for name in names]
                     for shape in shape_names], dtype=bool).reshape(len(shape_names), len(names))
    flat = mask.reshape(-1).copy()
    mask.flags.writeable = False
    return sources, mask, flat


class EnvironmentAvoidanceTask(Task):
    """Stack task ``environment_avoidance``.

    Parameters: ``environment`` (a YAML path; the source tree's ``config/environment.yaml``
    when empty), ``safety_distance``, ``activation``, ``segments``, ``tool``, ``tool_radius``,
    ``exclude`` (a mapping as for ``environment_avoidance``, or ``robot``: the tick's robot
    description's ``environment_excluded`` pairs) and ``kappa`` (the controller's when None), as
    for ``environment_avoidance``;
    ``braking`` (default true) and ``latency`` (s, ``tasks.base.LATENCY``) as for
    ``collision_avoidance``.
    """

    type_name = 'environment_avoidance'
    defaults: Dict[str, Any] = {'name': None, 'environment': '', 'safety_distance': 0.02,
                                'activation': 0.1, 'segments': True, 'tool': True,
                                'tool_radius': 0.0, 'exclude': None, 'kappa': None,
                                'braking': True, 'latency': LATENCY}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        path = str(self.params['environment'] or '')
        self.environment = shapes.load(path or None)
        exclude = self.params['exclude'] or {}
        #: ``exclude: robot``: the robot description's ``environment_excluded`` pairs.
        self.from_robot = exclude == ROBOT_EXCLUSIONS
        if self.from_robot:
            exclude = {}
        if not isinstance(exclude, Mapping):
            raise ValueError(f'environment_avoidance exclude must map shape names to capsule '
                             f'names or be {ROBOT_EXCLUSIONS!r}, got {exclude!r}')
        for shape in exclude:
            self.environment.shape(shape)
        for what in ('safety_distance', 'activation', 'tool_radius'):
            value = float(self.params[what])
            if not value >= 0.0:
                raise ValueError(f'environment_avoidance {what} must be >= 0 m, got {value}')
        check_latency(self.type_name, self.params['latency'])
        self.exclude = {str(k): tuple(str(v) for v in values) for k, values in exclude.items()}
        #: Per row of the last ``rows`` call, the shape it keeps the arm from.
        self.sources: List[str] = []
        self._plan: Optional[_Plan] = None
        self._plan_key: Optional[tuple] = None

    def rows(self, state: TickState) -> Rows:
        """Return one row per (shape, capsule) pair for this tick.

        The rows are ``environment_avoidance``'s; their layout (``_plan``) is kept from the
        last tick while the robot and its capsules stay the same.
        """
        params = self.params
        safety = float(params['safety_distance'])
        braking = braking_of(state, params, safety)
        kappa = self._kappa(state)
        _check_gain(kappa, state.dt)
        kin = state.kinematics
        plan = self._plan_of(state, kin, safety)
        if plan is None:
            self.sources = []
            return Rows.empty(kin.tool_jacobian.shape[1], 'environment_avoidance')
        self.sources = list(plan.sources)
        return _shape_rows(self.environment, kin, plan, kappa / state.dt,
                           float(params['activation']), braking)

    def _plan_of(self, state: TickState, kin: Kinematics, safety: float) -> Optional[_Plan]:
        """Return ``_plan`` for this tick: the last one if robot, capsules and shapes are."""
        key = (state.robot, self.environment, safety, len(kin.capsule_starts),
               kin.segment_radii.tobytes())
        if self._plan_key != key:
            params = self.params
            self._plan = _plan(kin, self.environment, safety, bool(params['segments']),
                               bool(params['tool']), float(params['tool_radius']),
                               self._exclusions(state),
                               ('tool0',) + tuple(state.robot.segment_names))
            self._plan_key = key
        return self._plan

    def _exclusions(self, state: TickState) -> Mapping[str, Tuple[str, ...]]:
        """Return the excluded capsules per shape: the stack's, or the tick's robot's."""
        if not self.from_robot:
            return self.exclude
        return _robot_exclusions(tuple(shape.name for shape in self.environment.shapes),
                                 state.robot.description.environment_excluded)


@functools.lru_cache(maxsize=16)
def _robot_exclusions(shape_names: Tuple[str, ...], pairs: Tuple[Tuple[str, str], ...]
                      ) -> Mapping[str, Tuple[str, ...]]:
    """Return a description's excluded (shape, capsule) pairs per shape, for the shapes present.

    The same every tick of a stack: computed once per environment and robot (read-only use).
    """
    exclude: Dict[str, Tuple[str, ...]] = {}
    for shape, capsule in pairs:
        if shape in shape_names:
            exclude[shape] = exclude.get(shape, ()) + (capsule,)
    return exclude
