"""The self_avoidance task: hull distances, Jacobians, rows and a closed loop in MuJoCo."""

from hqp_controller.arm_spec import robot_bodies
from hqp_controller.controller import Controller
from hqp_controller.robot_description import load
from hqp_controller.stack_presets import load_stack
from hqp_controller.tasks.collision_avoidance import Braking
from hqp_controller.tasks.self_avoidance import (protected_pairs, self_avoidance,
                                                 SelfAvoidanceTask, SelfCollisionModel)
from hqp_dmp import scenes
import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull
from self_contacts import sim_self_contacts
from ur10_sim_bridge.model import build_detector_model
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim

ROBOT_BODIES = robot_bodies(load())

DT = 0.01
REST = np.array([0.0, -1.5708, 0.0, -1.5708, 0.0, 0.0])
# Wrist 1 turned +pi/2 from the rest posture's -pi/2 folds the wrist 2 housing into the forearm.
FOLDED = np.array([0.0, -1.5708, 1.0, 1.5708, 0.3, 0.0])


@pytest.fixture(scope='module')
def model() -> SelfCollisionModel:
    return SelfCollisionModel()


def test_pairs_are_the_sims_self_contact_pairs(model):
    # Every non-adjacent pair except base/upper arm (excluded in the sim too), and the forearm
    # and wrist pairs that touch most in the sweep among them.
    pairs = protected_pairs()
    assert ('forearm_link', 'wrist_2_link') in pairs
    assert ('forearm_link', 'wrist_3_link') in pairs
    assert ('base_link', 'upper_arm_link') not in pairs
    assert all(abs(ROBOT_BODIES.index(a) - ROBOT_BODIES.index(b)) >= 2 for a, b in pairs)
    assert ('wrist_1_link', 'wrist_3_link') not in pairs
    assert len(pairs) == 13
    assert set(model.pair_names) == {f'{a}-{b}' for a, b in pairs}


def test_never_touching_pairs_cannot_touch():
    """Wrist 1 and wrist 3 (mesh and ee_link box) stay > 15 mm apart.

    They depend on q4 and q5 only: on a 2 deg x 20 deg grid, more than a grid step can hide
    (< 2 mm: 0.2 m of lever times 0.6 deg).
    """
    detector = build_detector_model()
    data = mujoco.MjData(detector)
    first = detector.geom('wrist_1_link_collision_0').id
    second = detector.geom('wrist_3_link_collision_0').id
    box = detector.geom('ee_link_collision_0').id
    least = np.inf
    for q4 in np.linspace(-np.pi, np.pi, 181):
        for q5 in np.linspace(-np.pi, np.pi, 19):
            data.qpos[:] = [0.0, 0.0, 0.0, 0.0, q4, q5]
            mujoco.mj_kinematics(detector, data)
            least = min(least, mujoco.mj_geomDistance(detector, data, first, second, 1.0, None),
                        mujoco.mj_geomDistance(detector, data, first, box, 1.0, None))
    assert least > 0.015


def test_ee_box_is_inside_the_wrist_3_hull():
    """The ee_link box has no rows: it lies inside wrist 3's mesh hull."""
    detector = build_detector_model()
    data = mujoco.MjData(detector)
    mujoco.mj_kinematics(detector, data)
    box = detector.geom('ee_link_collision_0').id
    mesh = detector.geom('wrist_3_link_collision_0').id
    vertices = _hull_vertices(detector, data, mesh)
    hull = ConvexHull(vertices)
    half = detector.geom_size[box]
    rotation = data.geom_xmat[box].reshape(3, 3)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    corners = data.geom_xpos[box] + corners @ rotation.T
    # Inside: below every facet plane (normal . x + offset <= 0).
    assert np.all(corners @ hull.equations[:, :3].T + hull.equations[:, 3] < 0.0)


def _hull_vertices(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    """(V, 3) world positions of the vertices of a mesh geom, m."""
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    local = model.mesh_vert[start:start + count]
    return data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T


def test_distance_sign_matches_the_sims_contacts(model):
    """A pair is a sim self contact exactly when its hull distance is <= 0 (seeded).

    On random configurations, against the sim's own detector model.
    """
    detector = build_detector_model()
    data = mujoco.MjData(detector)
    rng = np.random.default_rng(0)
    contacts = 0
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 6)
        distances, _ = model.rows(q, 10.0)
        touching = {tuple(name.split('-')) for name, d in zip(model.pair_names, distances)
                    if d <= 0.0}
        reported = sim_self_contacts(detector, data, ROBOT_BODIES, q)
        assert reported == touching, q
        contacts += bool(reported)
    # The check could fail: random postures do fold the arm into itself.
    assert contacts > 30


def test_no_pair_touches_at_the_rest_posture(model):
    distances, _ = model.rows(REST, 10.0)
    # Across the wrist 1 joint the hulls are close in every posture, but not touching.
    assert distances.min() > 0.015
    distances, _ = model.rows(FOLDED, 10.0)
    assert distances.min() < 0.0


def test_rows_are_the_distance_derivative(model):
    """Check n^T (J_b - J_a) qd against central differences of the hull distance (seeded)."""
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 6)
        direction = rng.normal(size=6)
        direction /= np.linalg.norm(direction)
        distances, rows = model.rows(q, 10.0)
        step = 1e-6
        ahead, _ = model.rows(q + step * direction, 10.0)
        behind, _ = model.rows(q - step * direction, 10.0)
        numeric = (ahead - behind) / (2.0 * step)
        near = np.abs(distances) < 0.3
        np.testing.assert_allclose(rows[near] @ direction, numeric[near], atol=1e-4)
        checked += int(near.sum())
    assert checked > 300


def test_satisfied_rows_keep_pairs_apart(model):
    """A step that satisfies every row never brings a pair into contact (seeded).

    From random clear configurations, random commands scaled down until the rows hold.
    """
    rng = np.random.default_rng(2)
    kappa, checked = 0.5, 0
    for _ in range(300):
        q = rng.uniform(-np.pi, np.pi, 6)
        distances, _ = model.rows(q, 10.0)
        if distances.min() <= 0.012:
            continue
        rows = self_avoidance(model, q, kappa, DT, safety_distance=0.01, activation=0.1)
        qd = rng.normal(scale=1.0, size=6)
        # Project qd onto the rows' feasible set by scaling it down until every row holds.
        for _ in range(60):
            if np.all(rows.A @ qd >= rows.lower - 1e-12):
                break
            qd *= 0.8
        else:
            continue
        after, _ = model.rows(q + qd * DT, 10.0)
        assert after.min() > 0.0
        checked += 1
    assert checked > 100


def test_far_pairs_are_unbounded_and_near_ones_bind(model):
    rows = self_avoidance(model, REST, 0.5, DT, safety_distance=0.01, activation=0.05)
    assert rows.size == len(model.pairs)
    assert np.all(np.isinf(rows.upper))
    finite = np.isfinite(rows.lower)
    # The wrist pairs are within activation, the base and the far wrist pairs are not.
    names = np.array(model.pair_names)
    assert 'forearm_link-wrist_2_link' in set(names[finite])
    assert 'base_link-wrist_3_link' not in set(names[finite])


def test_lookahead_sees_the_wrist_fold_coming(model):
    """Wrist 1 turning towards the fold: only the look-ahead row can brake in time.

    The forearm and wrist 2 housings stay 19 mm apart (flat faces, d' ~ 0) until the fold
    closes them.
    """
    q = REST.copy()
    q[3] = -0.6
    pair = model.pair_names.index('forearm_link-wrist_2_link')
    distances, rows = model.rows(q, 10.0)
    assert distances[pair] > 0.015
    assert abs(rows[pair, 3]) < 0.01
    bounds = np.full(6, 5.0)
    folding = np.zeros(6)
    folding[3] = 2.0
    count = len(model.pairs)
    still = self_avoidance(model, q, 0.5, DT, 0.01, 0.0, Braking(np.zeros(6), bounds, DT, 0.06,
                                                                 0.01))
    moving = self_avoidance(model, q, 0.5, DT, 0.01, 0.0, Braking(folding, bounds, DT, 0.06,
                                                                  0.01))
    assert still.size == moving.size == 2 * count
    # At rest nothing asks for motion: no look-ahead row, and no present row beyond 0 m/s
    # (the braking rows of pairs near d_0 are on, but still is within them).
    assert np.all(np.isinf(still.lower[count:]))
    assert np.all(still.lower[:count] <= 0.0)
    # The present row does not see the fold coming: the folding command meets it.
    assert moving.A[pair] @ folding >= moving.lower[pair]
    assert np.isfinite(moving.lower[count + pair])
    # It asks wrist 1 to slow down: the folding command itself violates it.
    assert moving.A[count + pair] @ folding < moving.lower[count + pair]
    unfolding = self_avoidance(model, q, 0.5, DT, 0.01, 0.0, Braking(-folding, bounds, DT, 0.06,
                                                                     0.01))
    assert np.isinf(unfolding.lower[count + pair])


def test_task_parameters_are_checked():
    with pytest.raises(ValueError, match='unknown'):
        SelfAvoidanceTask(margin=0.1)
    with pytest.raises(ValueError, match='safety_distance'):
        SelfAvoidanceTask(safety_distance=-0.01)
    with pytest.raises(ValueError, match='kappa'):
        self_avoidance(SelfCollisionModel(), REST, 0.0, DT)


def test_default_stack_ranks_self_avoidance_above_the_obstacles():
    # A level of its own right below the joint bounds: a moving obstacle's rows that the
    # acceleration bounds cannot meet are violated in their own level, never traded against
    # a self contact (a shared level's least squares did: seed 47's self contacts).
    names = [level.name for level in load_stack('table_4_4_smooth').levels]
    levels = {level.name: level for level in load_stack('table_4_4_smooth').levels}
    assert names.index('self_avoidance') == names.index('safety_bounds') + 1
    assert names.index('self_avoidance') < names.index('collision_avoidance')
    assert [type(task) for task in levels['self_avoidance'].tasks] == [SelfAvoidanceTask]
    assert not any(isinstance(task, SelfAvoidanceTask)
                   for name, level in levels.items() if name != 'self_avoidance'
                   for task in level.tasks)


def _fold(stack_levels: list) -> tuple:
    """Drive a posture task towards FOLDED from the rest posture in servo MuJoCo for 3 s.

    Returns:
        (self-contact steps, final q (6,) rad).
    """
    stack = {'name': 'fold', 'levels': stack_levels + [
        {'name': 'posture', 'tasks': [{'type': 'posture', 'gain': 2.0,
                                       'q_rest': FOLDED.tolist()}]}]}
    controller = Controller({'stack': stack, 'rate': 1.0 / DT})
    sim = UR10Sim(mode='servo', q0=REST)
    controller.reset(REST)
    steps = 0
    substeps = int(round(DT / TIMESTEP))
    for tick in range(300):
        _, q, _ = sim.state()
        output = controller.step(q, None, [], tick * DT)
        sim.set_command(output.command)
        for _ in range(substeps):
            sim.step(TIMESTEP)
            steps += any(contact.kind == 'self' for contact in sim.contact_pairs())
    return steps, sim.state()[1]


def test_closed_loop_fold_is_stopped_without_self_contact():
    """A motion folding wrist 2 into the forearm is stopped short of contact.

    Without the task it touches (real MuJoCo, servo mode, contacts at every physics step).
    """
    bounds = {'name': 'safety_bounds', 'tasks': [{'type': 'safety_bounds'}]}
    unprotected, q = _fold([bounds])
    assert unprotected > 0
    assert abs(q[3] - FOLDED[3]) < 0.05
    protected, q = _fold([bounds, {'name': 'self', 'tasks': [
        {'type': 'self_avoidance', 'safety_distance': 0.01, 'activation': 0.1}]}])
    assert protected == 0
    # It stopped on the way, not by leaving wrist 1 where it was.
    assert REST[3] + 0.5 < q[3] < FOLDED[3] - 0.3


def test_sweep_scene_starting_in_self_contact_is_unavoidable():
    workspace = scenes.Workspace()

    def classified(q: np.ndarray) -> scenes.Classification:
        scene = scenes.Scene(name='hand_made', seed=0, index=0, mode='attractor', duration=5.0,
                             initial_q=tuple(q), goal_q=tuple(REST), goal=(0.5, 0.5, 0.5),
                             obstacles=())
        return scenes.classify(scene, workspace)
    folded = classified(FOLDED)
    assert not folded.avoidable and folded.reasons == ('start_in_self_contact',)
    assert classified(REST).avoidable
    # Drawn scenes never start in self contact (nor end: the goal configuration is drawn so).
    for index in range(3):
        scene = scenes.generate_scene(0, index, workspace=workspace)
        for q in (scene.initial_q, scene.goal_q):
            workspace.set_q(q)
            assert workspace.self_distance() >= scenes.SELF_CLEARANCE
            assert not any(c.kind == 'self' for c in workspace.sim.contact_pairs())
