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
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from hqp_controller import environment as shapes
from hqp_controller.controller_kernels import near_pairs
from hqp_controller.robot import Kinematics
from hqp_controller.shape_distance import closest_rows
from hqp_controller.shipped_robots import UR10_SEGMENTS
from hqp_controller.tasks.base import LATENCY, Rows, Task, TickState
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
    if not 0.0 < kappa <= 1.0 or not dt > 0.0:
        raise ValueError(f'environment_avoidance needs kappa in (0, 1] and dt > 0, got {kappa}, '
                         f'{dt}')
    kin = kinematics
    n = kin.tool_jacobian.shape[1]
    first, last = (0 if tool else 1), (len(kin.capsule_starts) if segments else 1)
    if first >= last or not environment.shapes:
        return Rows.empty(n, 'environment_avoidance'), []
    span = (first, last)
    starts, ends, names, margins = _control_segments(
        kin, tuple(capsule_names), first, last,
        capsule_margins(tool_radius, kin.segment_radii, safety_distance, first, last))
    shape_names = tuple([shape.name for shape in environment.shapes])
    excluded = tuple([(shape, tuple(exclude[shape])) for shape in shape_names
                      if exclude and exclude.get(shape)])
    sources, skipped, skipped_flat = _sources_and_skipped(shape_names, names, excluded)
    return (_shape_rows(environment, kin, span, (starts, ends), margins,
                        (skipped, skipped_flat), kappa / dt, activation, braking),
            list(sources))


def _shape_rows(environment: shapes.Environment, kin: Kinematics, span: Tuple[int, int],
                segments: Tuple[np.ndarray, np.ndarray], margins: np.ndarray,
                excluded: Tuple[Optional[np.ndarray], np.ndarray], gain: float,
                activation: float, braking: Optional[Braking]) -> Rows:
    """Return the rows of ``environment_avoidance``, shape by shape, segment by segment.

    Args:
        environment: the static shapes, in base_link.
        kin: the tick's kinematics (the Jacobians are taken only when some row can bind).
        span: (first, last), the capsules with rows (``_control_segments``).
        segments: starts (S, 3) m and ends (S, 3) m of ``_control_segments``.
        margins: (S,) girth plus safety distance, m.
        excluded: (K, S) bool, pairs without a row (kept unbounded), or None; and the same
            flattened (K S,), empty for None (``_sources_and_skipped``).
        gain: kappa / dt, 1/s.
        activation: a row binds only when the clearance beyond d_0 is below this, m.
        braking: the braking bound, or None.
    """
    starts, ends = segments
    skipped, skipped_flat = excluded
    first, last = span
    n = kin.tool_jacobian.shape[1]
    size = len(environment.shapes) * len(starts)
    # Beyond this clearance no row can be on this tick (``Braking.reach``, a static shape).
    reach = activation if braking is None else _static_reach(braking, activation, kin, span)
    kinds, params = environment.kernel_arrays()
    out = closest_rows(starts, ends, kinds, params, margins + reach)
    if not near_pairs(out, margins, float(reach), skipped_flat):
        # No row can bind: their directions do not matter, only their -inf bounds.
        return Rows(np.zeros((size, n)), np.full(size, -np.inf), np.full(size, np.inf),
                    'environment_avoidance')
    out = out.reshape(len(kinds), len(starts), 5)
    t, distance, normal = out[:, :, 0], out[:, :, 1], out[:, :, 2:]
    far = distance - margins > reach
    if skipped is not None:
        far |= skipped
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


def _control_segments(kin: Kinematics, capsule_names: Tuple[str, ...], first: int, last: int,
                      margins: np.ndarray) -> Tuple[Any, ...]:
    """Return the segments with rows: the capsules ``first:last``, then each segment's ends.

    A segment's distance to a shape is convex along it, and its closest point jumps from one
    end to the other when the segment turns through parallel to a face (the forearm beside the
    pedestal): the end that becomes closest may already be closing fast, which the row of the
    closest point could not see. Each end is a segment of length zero with a row of its own, so
    its approach is braked for all along.

    Returns:
        starts, ends (C, 3) m, names (C,) and margins (C,) m; ``_control_jacobians`` gives
        their Jacobians.
    """
    links = slice(max(first, 1), last)
    starts = np.concatenate((kin.capsule_starts[first:last], kin.capsule_starts[links],
                             kin.capsule_ends[links]))
    ends = np.concatenate((kin.capsule_ends[first:last], kin.capsule_starts[links],
                           kin.capsule_ends[links]))
    link_names = capsule_names[links]
    names = capsule_names[first:last] + link_names + link_names
    link_margins = margins[max(first, 1) - first:]
    return starts, ends, names, np.concatenate((margins, link_margins, link_margins))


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

    def rows(self, state: TickState) -> Rows:
        """Return one row per (shape, capsule) pair for this tick."""
        params = self.params
        safety = float(params['safety_distance'])
        braking = braking_of(state, params, safety)
        rows, self.sources = environment_avoidance(
            state.kinematics, self.environment, self._kappa(state), state.dt,
            safety_distance=safety, activation=float(params['activation']),
            segments=bool(params['segments']), tool=bool(params['tool']),
            tool_radius=float(params['tool_radius']), exclude=self._exclusions(state),
            capsule_names=('tool0',) + tuple(state.robot.segment_names), braking=braking)
        return rows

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
