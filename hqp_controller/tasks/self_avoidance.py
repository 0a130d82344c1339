"""The ``self_avoidance`` task: non-adjacent links of the arm kept apart (Eqs. 3.11-3.12).

Geometry: the convex hulls of the URDF's collision meshes (``collision/*.stl`` of
example-robot-data), compiled by MuJoCo with the builder the simulation's contact check is
compiled with (``hqp_controller.arm_spec``), and their signed distance from ``mj_geomDistance``. So
a pair this task keeps apart is a pair the sim reports no self contact for, and nothing is
avoided that does not touch.

Capsules were tried first and do not work for the pairs that touch most: across the wrist 1
joint, the forearm's wrist housing and the wrist 2 housing face each other with flat faces
9-19 mm apart in every posture, and any capsule covering the forearm hull's wrist end (0.077 m
girth about its axis, 0.098 m across it) already overlaps the wrist 2 hull at the rest posture.

Rows: for each pair of collision geoms (a, b) on non-adjacent bodies, d the signed hull distance,
p_a and p_b the closest points and n = (p_b - p_a) / |p_b - p_a| (reversed when they
penetrate), the distance changes at d' = n^T (J_b(p_b) - J_a(p_a)) qd (the closest points'
own motion along the surfaces does not change d to first order), so the row

    n^T (J_b - J_a) qd >= -kappa / dt (d - d_0),    d_0 = ``safety_distance``,

is Eq. 3.12 with the relative Jacobian in place of J_cl and no obstacle velocity. With braking
(the default) a look-ahead row per pair makes sure the motion can stop before the pair comes
within d_0 (``self_avoidance``). Pairs whose bounding spheres are beyond the rows' reach get a
-inf row, so the level keeps its size.

Excluded pairs: MuJoCo's parent-child filter (adjacent links, whose hulls overlap at their
joint) and the description's ``self_contact_excluded`` (the UR10's base and upper arm), as in
the sim; and ``NEVER_TOUCHING``, pairs that no configuration brings together.
"""

import math
from typing import Any, Dict, List, Optional, Tuple, TYPE_CHECKING

from hqp_controller import environment
from hqp_controller.hull_cover import covered_geoms
from hqp_controller.jit import compiled
from hqp_controller.robot_description import load, RobotDescription
from hqp_controller.tasks.base import LATENCY, Rows, Task, TickState
from hqp_controller.tasks.braking import avoidance_lower, Braking
import numpy as np

if TYPE_CHECKING:
    import mujoco

#: Prefix of the row sources (``self/forearm_link-wrist_2_link``) in the diagnostics.
SOURCE_PREFIX = 'self/'
_MODELS: Dict[Tuple[str, str], 'mujoco.MjModel'] = {}


def _robot_model(description: RobotDescription, environment_file: str = '') -> 'mujoco.MjModel':
    """Compile the arm's collision geometry alone (no environment, no obstacle slots), once.

    The base sits on the pedestal of ``environment_file`` (the source tree's
    ``config/environment.yaml`` when empty), as in the sim.
    """
    # MuJoCo (and the MjSpec builder) is imported by the first hull model, not by importing
    # the tasks: a stack without hull rows never pays its import at start-up.
    from hqp_controller.arm_spec import arm_spec
    key = (description.name, description.urdf_path, environment_file)
    if key not in _MODELS:
        height = -environment.load(environment_file or None).floor_height()
        _MODELS[key] = arm_spec(description, (0.0, 0.0, height)).compile()
    return _MODELS[key]


#: Non-adjacent body pairs that cannot touch, so have no rows: their relative pose depends on
#: wrist 2 and wrist 3 only, and over every angle of those the hulls stay 18 mm apart
#: (test_self_avoidance.py checks it on a grid).
NEVER_TOUCHING = (('wrist_1_link', 'wrist_3_link'),)


def protected_pairs(description: Optional[RobotDescription] = None) -> List[Tuple[str, str]]:
    """Return the body pairs of ``description``'s arm (the UR10's) kept apart, in chain order.

    All pairs but neighbours, the pairs the sim does not check either (the description's
    ``self_contact_excluded``) and ``NEVER_TOUCHING``.
    """
    from hqp_controller.arm_spec import robot_bodies
    description = description or load()
    bodies = robot_bodies(description)
    excluded = {frozenset(pair)
                for pair in tuple(description.self_contact_excluded) + NEVER_TOUCHING}
    return [(a, b) for i, a in enumerate(bodies) for b in bodies[i + 2:]
            if frozenset((a, b)) not in excluded]


class SelfCollisionModel:
    """The arm's collision hulls at a configuration: pair distances, closest points, Jacobians.

    One instance per task (it owns its ``MjData``); not thread-safe.
    """

    def __init__(self, description: Optional[RobotDescription] = None,
                 environment_file: str = '') -> None:
        import mujoco
        from hqp_controller.arm_spec import robot_bodies
        self.description = description = description or load()
        self.model = _robot_model(description, environment_file)
        self.data = mujoco.MjData(self.model)
        self._kinematics = mujoco.mj_kinematics
        self._geom_distance = mujoco.mj_geomDistance
        model = self.model
        if model.njnt != description.dof:
            raise ValueError(f'the collision model has {model.njnt} joints, expected '
                             f'{description.dof}')
        bodies = robot_bodies(description)
        geoms: Dict[str, List[int]] = {name: [] for name in bodies}
        self._kinematics(model, self.data)
        # Every geom the sim collides, but those inside a mesh hull of their own link (the UR
        # arms' 5 mm ee_link box): whatever touches them touches the hull first. The Panda's
        # finger boxes stick out of the hand's hull (hqp_controller.hull_cover).
        covered = covered_geoms(model, self.data)
        for geom in range(model.ngeom):
            name = model.body(model.geom_bodyid[geom]).name
            if name in geoms and geom not in covered:
                geoms[name].append(geom)
        pairs, names = [], []
        for a, b in protected_pairs(description):
            for ga in geoms[a]:
                for gb in geoms[b]:
                    pairs.append((ga, gb, bodies.index(a), bodies.index(b)))
                    names.append(f'{a}-{b}')
        #: (P, 4) per geom pair: geom a, geom b, and the number of joints moving each.
        self.pairs = np.array(pairs, dtype=np.int64)
        #: Per geom pair, ``<body a>-<body b>``.
        self.pair_names = tuple(names)
        self._pair_list = [(int(a), int(b)) for a, b in self.pairs[:, :2]]
        self._geoms = np.ascontiguousarray(self.pairs[:, :2])
        self._joints = np.ascontiguousarray(self.pairs[:, 2:].reshape(-1))
        self._fromto_all = np.zeros((len(self.pairs), 6))
        # Views of the MjModel / MjData buffers (each attribute access builds a new one).
        data = self.data
        self._qpos, self._xaxis, self._xanchor = data.qpos, data.xaxis, data.xanchor
        self._geom_xpos, self._rbound = data.geom_xpos, model.geom_rbound

    def update(self, q: np.ndarray) -> None:
        """Place the hulls at ``q`` (n,) rad."""
        self._qpos[:] = q
        self._kinematics(self.model, self.data)

    def pair_distance(self, pair: int, distmax: float, fromto: np.ndarray) -> float:
        """Return the signed hull distance of geom pair ``pair`` at the last ``update``, m.

        ``mj_geomDistance``: distances beyond ``distmax`` (m) come back as ``distmax``; the
        closest points are written to ``fromto`` (6,), world frame, m.
        """
        ga, gb = self._pair_list[pair]
        return self._geom_distance(self.model, self.data, ga, gb, distmax, fromto)

    def sphere_gaps(self) -> np.ndarray:
        """Return (P,) lower bounds of the pair distances (bounding-sphere gaps), m."""
        gaps = np.empty(len(self._pair_list))
        _sphere_gaps(self._geom_xpos, self._rbound, self._geoms, gaps)
        return gaps

    def rows(self, q: np.ndarray, reach: float) -> Tuple[np.ndarray, np.ndarray]:
        """Distances and relative Jacobian rows of every pair at ``q`` (n,) rad.

        Pairs whose bounding spheres are farther apart than ``reach`` (m) are not evaluated:
        their distance is that (lower) bound, their row zeros; so are the rows of pairs found
        beyond ``reach``.

        Returns:
            (d (P,) m, rows (P, n) m/rad): rows n^T (J_b - J_a) with d' = row qd.
        """
        self.update(q)
        gaps = self.sphere_gaps()
        distances = gaps
        fromto = self._fromto_all
        model, data, pairs = self.model, self.data, self._pair_list
        geom_distance = self._geom_distance
        distmax = max(reach, 1e-6) + 1e-3
        for pair, gap in enumerate(gaps.tolist()):
            if gap <= reach:
                ga, gb = pairs[pair]
                distances[pair] = geom_distance(model, data, ga, gb, distmax, fromto[pair])
        rows = np.empty((len(gaps), self.model.nv))
        _relative_rows(fromto, distances, float(reach), self._geoms, self._joints, self._xaxis,
                       self._xanchor, self._geom_xpos, rows)
        return distances, rows


@compiled('MVJV')
def _sphere_gaps(centres: np.ndarray, radii: np.ndarray, geoms: np.ndarray,
                 gaps: np.ndarray) -> None:
    """Fill ``gaps`` (P,) m with the bounding-sphere gaps of the geom pairs ``geoms`` (P, 2)."""
    for p in range(geoms.shape[0]):
        a, b = geoms[p, 0], geoms[p, 1]
        dx = centres[a, 0] - centres[b, 0]
        dy = centres[a, 1] - centres[b, 1]
        dz = centres[a, 2] - centres[b, 2]
        gaps[p] = np.sqrt(dx * dx + dy * dy + dz * dz) - radii[a] - radii[b]


@compiled('MVfJIMMMM')
def _relative_rows(fromto: np.ndarray, distances: np.ndarray, reach: float, geoms: np.ndarray,
                   joints: np.ndarray, axes: np.ndarray, anchors: np.ndarray,
                   centres: np.ndarray, rows: np.ndarray) -> None:
    """Fill ``rows`` (P, n) with n^T (J_b(p_b) - J_a(p_a)), zeros for pairs beyond ``reach``.

    Args:
        fromto: (P, 6) closest points p_a, p_b of each pair (world, m).
        distances: (P,) signed distances, m.
        reach: m.
        geoms: (P, 2) geom ids a, b.
        joints: (2 P,) per pair the number of joints moving a, then b (body k: 0 .. k - 1).
        axes: (n, 3) joint axes in the world.
        anchors: (n, 3) joint anchors in the world, m.
        centres: (ngeom, 3) geom centres in the world, m.
        rows: (P, n) filled, m/rad.
    """
    normal = np.empty(3)
    for p in range(distances.size):
        for j in range(rows.shape[1]):
            rows[p, j] = 0.0
        if distances[p] > reach:
            continue
        norm = 0.0
        for k in range(3):
            normal[k] = fromto[p, 3 + k] - fromto[p, k]
            norm += normal[k] * normal[k]
        if norm < 1e-18:
            # Touching: the closest points coincide; the centres give the separating side.
            norm = 0.0
            for k in range(3):
                normal[k] = centres[geoms[p, 1], k] - centres[geoms[p, 0], k]
                norm += normal[k] * normal[k]
        # Penetrating, p_b lies inside a: the way out is from p_b to p_a.
        scale = (1.0 if distances[p] >= 0.0 else -1.0) / max(np.sqrt(norm), 1e-12)
        for k in range(3):
            normal[k] *= scale
        for side in range(2):
            sign = 1.0 if side == 1 else -1.0
            for j in range(joints[2 * p + side]):
                dx = fromto[p, 3 * side] - anchors[j, 0]
                dy = fromto[p, 3 * side + 1] - anchors[j, 1]
                dz = fromto[p, 3 * side + 2] - anchors[j, 2]
                # n . (a_j x (p - o_j)), column j of the point's Jacobian (Eq. 3.4's J_v).
                rows[p, j] += sign * (normal[0] * (axes[j, 1] * dz - axes[j, 2] * dy)
                                      + normal[1] * (axes[j, 2] * dx - axes[j, 0] * dz)
                                      + normal[2] * (axes[j, 0] * dy - axes[j, 1] * dx))


def self_avoidance(model: SelfCollisionModel, q: np.ndarray, kappa: float, dt: float,
                   safety_distance: float = 0.01, activation: float = 0.1,
                   braking: Optional[Braking] = None) -> Rows:
    """Rows keeping every protected pair ``safety_distance`` apart (see the module docstring).

    With ``braking``, the rows of Eq. 3.12 are bounded by the braking curve as the obstacle
    rows are (``braking.Braking``, the relative Jacobian's capability), so a pair closing fast
    is slowed before d_0, not at it; and each pair also gets a look-ahead row (the second half
    of the rows): the
    hull distance of polytopes is only piecewise smooth, and a pair whose closest features are
    flat faces parallel to the motion (the forearm and wrist 2 housings while wrist 1 turns)
    shows d' = 0 until another pair of features takes over and closes fast. So the distance is
    also evaluated where the current motion leads within its stopping time, q_h = q + qd_prev h,
    h = ``Braking.reaction_time`` + T / 2, T = max_j |qd_prev_j| / (``LOOKAHEAD_SHARE``
    qdd_max_j) (a proportional stop), and linearised there:

        d(q + qd h) ~ d(q_h) + g_h (qd - qd_prev) h >= d_0
        <=> g_h qd >= g_h qd_prev + (d_0 - d(q_h)) / h,

    g_h the row of the pair at q_h, the change asked capped at what the acceleration bounds
    allow in one tick, |g_h| qdd_max dt. It binds only for pairs the motion brings within d_0.

    Args:
        model: the collision model (its pairs fix the row order).
        q: (n,) joint positions, rad.
        kappa: gain in (0, 1].
        dt: control period, s.
        safety_distance: clearance kept between the hulls, m.
        activation: a row binds only when the clearance beyond ``safety_distance`` is below
            this, m (with ``braking``, or the braking curve's turn-on clearance if larger).
        braking: the braking bound (``Braking``), or None for Eq. 3.12's rows alone.

    Returns:
        One row per geom pair of ``model.pairs``, then with ``braking`` one look-ahead row per
        pair.
    """
    if not 0.0 < kappa <= 1.0 or not dt > 0.0:
        raise ValueError(f'self_avoidance needs kappa in (0, 1] and dt > 0, got {kappa}, {dt}')
    q = np.asarray(q, dtype=float)
    # With braking every pair is evaluated (13 hull distances for the UR10, some 0.1 ms): its
    # turn-on clearance grows with its closing speed, which is known only from its row.
    reach = activation + safety_distance if braking is None else EVERY_PAIR
    distances, rows = model.rows(q, reach)
    x = distances - safety_distance
    lower = avoidance_lower(x, rows, np.zeros(len(x)), kappa / dt, activation, braking)
    lower[distances > reach] = -np.inf
    if braking is None:
        return Rows(rows, lower, np.full(len(x), np.inf), 'self_avoidance')
    ahead_rows, ahead_lower = _lookahead(model, q, safety_distance, braking)
    all_lower = np.concatenate((lower, ahead_lower))
    return Rows(np.vstack((rows, ahead_rows)), all_lower, np.full(len(all_lower), np.inf),
                'self_avoidance')


#: Reach, m, that evaluates every pair of hulls (farther apart than any two points of an arm).
EVERY_PAIR = 10.0
#: Share of the joint acceleration bounds the look-ahead's stop assumes (the rest is left to
#: the other rows binding at the same time).
LOOKAHEAD_SHARE = 0.5


def _lookahead(model: SelfCollisionModel, q: np.ndarray, safety_distance: float,
               braking: Braking) -> Tuple[np.ndarray, np.ndarray]:
    """Look-ahead rows (P, n) m/rad and their lower bounds (P,) m/s (see ``self_avoidance``)."""
    qd = np.asarray(braking.qd_previous, dtype=float)
    stop = float(np.max(np.abs(qd) / (LOOKAHEAD_SHARE * np.asarray(braking.qdd_max))))
    horizon = braking.reaction_time + 0.5 * stop
    count = len(model.pairs)
    if stop <= 0.0:
        # At rest the look-ahead is the present: the rows above cover it.
        return np.zeros((count, model.model.nv)), np.full(count, -np.inf)
    distances, rows = model.rows(q + qd * horizon, safety_distance)
    # No more change of g_h qd than the acceleration bounds allow in one tick: a row the level
    # above can meet, which does not outweigh the obstacle rows of its own level.
    step = np.abs(rows) @ np.asarray(braking.qdd_max) * braking.dt
    lower = rows @ qd + np.minimum((safety_distance - distances) / horizon, step)
    lower[distances >= safety_distance] = -np.inf
    return rows, lower


class SelfAvoidanceTask(Task):
    """Stack task ``self_avoidance``.

    Parameters: ``safety_distance`` (m, >= 0), ``activation`` (m, >= 0), ``braking`` (bool),
    ``latency`` (s, as for ``collision_avoidance``), ``kappa`` (the controller's when None) and
    ``environment`` (the YAML path whose floor the base stands on; the source tree's
    ``config/environment.yaml`` when empty).

    Args:
        robot: the stack's robot, whose hulls are compiled here (``Stack.from_config`` passes
            it); None: the UR10. A tick of another robot recompiles them for that one.
        **params: the parameters above.
    """

    type_name = 'self_avoidance'
    #: ``Stack.from_config`` passes the stack's robot description as ``robot``.
    takes_robot = True
    defaults: Dict[str, Any] = {'name': None, 'safety_distance': 0.01, 'activation': 0.1,
                                'braking': True, 'latency': None, 'kappa': None,
                                'environment': ''}

    def __init__(self, robot: Optional[RobotDescription] = None, **params: Any) -> None:
        super().__init__(**params)
        for what in ('safety_distance', 'activation'):
            value = float(self.params[what])
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f'self_avoidance {what} must be a finite number >= 0 m, '
                                 f'got {value}')
        latency = self.params['latency']
        if latency is not None and not (float(latency) >= 0.0 and math.isfinite(latency)):
            raise ValueError(f'self_avoidance latency must be >= 0 s, got {latency}')
        self._use(SelfCollisionModel(robot, str(self.params['environment'] or '')))

    def _use(self, model: SelfCollisionModel) -> None:
        self.model = model
        #: Per row, the pair it keeps apart (``self/<body a>-<body b>``).
        self.sources: List[str] = [SOURCE_PREFIX + name for name in model.pair_names]
        if self.params['braking']:
            self.sources = self.sources * 2

    def rows(self, state: TickState) -> Rows:
        """Return one row per protected geom pair for this tick."""
        params = self.params
        if state.robot.description.name != self.model.description.name:
            self._use(SelfCollisionModel(state.robot.description,
                                         str(params['environment'] or '')))
        safety = float(params['safety_distance'])
        braking = None
        if params['braking']:
            latency = LATENCY if params['latency'] is None else float(params['latency'])
            braking = Braking(state.qd_previous, state.robot.qdd_max, state.dt, latency,
                              safety, state.robot.qd_max)
        rows = self_avoidance(self.model, state.kinematics.q, self._kappa(state), state.dt,
                              safety, float(params['activation']), braking)
        rows.name = self.name
        return rows
