"""The self-contact pairs each shipped arm's sim counts and its self_avoidance keeps apart.

The sim and the ``self_avoidance`` task collide the convex hulls of the collision meshes
(``hqp_controller.arm_spec``), and skip MuJoCo's adjacent bodies and the description's
``self_contact_excluded``. The rule for that list (MoveIt's "adjacent / always" pairs of its
collision matrix, checked on the real meshes): a pair is excluded when its meshes touch in
every posture (they meet at a joint, as the UR3's base and shoulder) or when its hulls overlap
but the meshes themselves never collide in a posture the arm can take (the hull fills a
concave housing, as the UR10's base and upper arm). The oracle here is not MuJoCo: Pinocchio
places the triangle meshes of the URDF and coal intersects them (no convex hull), and a posture
the arm can take is one where no link but the base meets the pedestal or the floor of
``config/environment.yaml``.
"""

import os
from typing import Dict, FrozenSet, List, Sequence, Tuple

import coal
from hqp_controller import environment
from hqp_controller.arm_spec import arm_spec, robot_bodies
from hqp_controller.controller import Controller
from hqp_controller.robot_description import load, RobotDescription, SHIPPED
from hqp_controller.tasks.self_avoidance import protected_pairs, SelfAvoidanceTask
from hqp_controller.urdf import erd_robots_dir
import mujoco
import numpy as np
import pinocchio as pin
import pytest
from ur10_sim_bridge.sim import UR10Sim

ROBOTS = sorted(SHIPPED)
SAMPLES = 300
ENVIRONMENT = 'environment'


class MeshOracle:
    """Real (triangle mesh, not hull) contacts of an arm's links at a posture.

    Args:
        description: the arm.
    """

    def __init__(self, description: RobotDescription) -> None:
        self.description = description
        self.model = pin.buildModelFromUrdf(description.urdf_path)
        packages = os.path.dirname(os.path.dirname(erd_robots_dir()))
        self.geometry = pin.buildGeomFromUrdf(self.model, description.urdf_path,
                                              pin.GeometryType.COLLISION, package_dirs=[packages])
        bodies = robot_bodies(description)
        by_joint = {0: bodies[0]}
        by_joint.update({self.model.getJointId(name): body
                         for name, body in zip(description.joint_names, bodies[1:])})
        self.bodies: List[str] = []
        for item in self.geometry.geometryObjects:
            joint = item.parentJoint
            while joint not in by_joint:
                joint = self.model.parents[joint]
            self.bodies.append(by_joint[joint])
        self._add_environment()
        # The base stands on the pedestal: that contact is the mounting.
        mounting = frozenset((bodies[0], ENVIRONMENT))
        #: Per body pair, the indices of its geometry pairs in ``collisionPairs``.
        self.pairs: Dict[FrozenSet[str], List[int]] = {}
        for first in range(len(self.bodies)):
            for second in range(first + 1, len(self.bodies)):
                key = frozenset((self.bodies[first], self.bodies[second]))
                if len(key) == 2 and key != mounting:
                    self.pairs.setdefault(key, []).append(len(self.geometry.collisionPairs))
                    self.geometry.addCollisionPair(pin.CollisionPair(first, second))
        self.data = self.model.createData()
        self.geometry_data = pin.GeometryData(self.geometry)
        self._index = [self.model.joints[self.model.getJointId(name)].idx_q
                       for name in description.joint_names]

    def _add_environment(self) -> None:
        """Add the pedestal and a slab under the floor, fixed in the base frame."""
        env = environment.load()
        pedestal = env.shape('pedestal')
        floor = env.floor_height()
        shapes = [(coal.Cylinder(pedestal.radius, pedestal.z_max - pedestal.z_min),
                   [pedestal.center[0], pedestal.center[1],
                    0.5 * (pedestal.z_min + pedestal.z_max)]),
                  (coal.Box(10.0, 10.0, 1.0), [0.0, 0.0, floor - 0.5])]
        for index, (shape, center) in enumerate(shapes):
            placement = pin.SE3(np.eye(3), np.array(center, dtype=float))
            self.geometry.addGeometryObject(pin.GeometryObject(f'env_{index}', 0, placement,
                                                               shape))
            self.bodies.append(ENVIRONMENT)

    def contacts(self, q: np.ndarray, keys: Sequence[FrozenSet[str]] = ()) -> set:
        """Return the body pairs in contact at ``q`` (n,) rad, among ``keys`` (default all).

        A pair is a frozenset of two body names, ``environment`` standing for the pedestal and
        the floor.
        """
        full = pin.neutral(self.model)
        full[self._index] = q
        pin.framesForwardKinematics(self.model, self.data, full)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
        found = set()
        for key in keys or self.pairs:
            for index in self.pairs.get(key, ()):
                if pin.computeCollision(self.geometry, self.geometry_data, index):
                    found.add(key)
                    break
        return found


@pytest.fixture(scope='module', params=ROBOTS)
def oracle(request: pytest.FixtureRequest) -> MeshOracle:
    return MeshOracle(load(request.param))


def _pair_grid(description: RobotDescription, pair: Tuple[str, str]) -> np.ndarray:
    """Return postures (K, n) rad covering every relative pose of ``pair``.

    A grid over the joints between its bodies (two at most), 5 deg by 10 deg, the other joints
    at the rest posture.
    """
    bodies = robot_bodies(description)
    first, second = sorted(bodies.index(name) for name in pair)
    joints = list(range(first, second))
    assert len(joints) <= 2, f'{pair}: moved by {len(joints)} joints, no exhaustive grid'
    axes = [np.linspace(max(description.q_min[j], -np.pi), min(description.q_max[j], np.pi),
                        count) for j, count in zip(joints, (73, 37))]
    postures = []
    for values in np.array(np.meshgrid(*axes)).reshape(len(joints), -1).T:
        q = np.array(description.rest)
        q[joints] = values
        postures.append(q)
    return np.array(postures)


class Hulls:
    """The sim's geometry of an arm (``arm_spec``): convex hull distances of body pairs."""

    def __init__(self, description: RobotDescription) -> None:
        self.model = arm_spec(description).compile()
        self.data = mujoco.MjData(self.model)
        self.geoms: Dict[str, List[int]] = {}
        for geom in range(self.model.ngeom):
            if self.model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
                body = self.model.body(self.model.geom_bodyid[geom]).name
                self.geoms.setdefault(body, []).append(geom)

    def distance(self, q: np.ndarray, pair: Tuple[str, str]) -> float:
        """Return the signed hull distance of ``pair`` at ``q`` (n,) rad, m (<= 1 m)."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        return min(mujoco.mj_geomDistance(self.model, self.data, first, second, 1.0, None)
                   for first in self.geoms[pair[0]] for second in self.geoms[pair[1]])


def _random_postures(description: RobotDescription, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low = np.maximum(description.q_min, -np.pi)
    high = np.minimum(description.q_max, np.pi)
    return rng.uniform(low, high, size=(count, description.dof))


def test_excluded_pairs_are_always_touching_or_never_really_collide(oracle: MeshOracle) -> None:
    """Every excluded pair: over all its relative poses, its meshes touch always or never.

    Never: at no posture where neither body meets the pedestal or floor. The exclusion must
    also be needed: the hulls (what the sim collides) overlap at some posture of the grid.
    """
    description = oracle.description
    hulls = Hulls(description)
    for pair in description.self_contact_excluded:
        key = frozenset(pair)
        environment_keys = [frozenset((name, ENVIRONMENT)) for name in pair]
        grid = _pair_grid(description, pair)
        touching, free = [], []
        for q in grid:
            contacts = oracle.contacts(q, [key] + environment_keys)
            touching.append(key in contacts)
            free.append(not contacts.intersection(environment_keys))
        touching, free = np.array(touching), np.array(free)
        assert touching.all() or not np.any(touching & free), (
            f'{description.name} {pair}: the meshes collide at '
            f'{int(np.sum(touching & free))} of {len(free)} free postures')
        assert min(hulls.distance(q, pair) for q in grid[::5]) < 0.0, (
            f'{description.name} {pair}: the hulls never overlap, no need to exclude it')


def test_no_excluded_pair_collides_in_random_free_postures(oracle: MeshOracle) -> None:
    """At random postures free of the pedestal and floor, no excluded pair's meshes collide.

    Pairs whose meshes touch in every posture (as at a joint) are the exception.
    """
    description = oracle.description
    always = {frozenset(pair) for pair in description.self_contact_excluded
              if all(frozenset(pair) in oracle.contacts(q, [frozenset(pair)])
                     for q in _random_postures(description, 20, 1))}
    excluded = {frozenset(pair) for pair in description.self_contact_excluded} - always
    free = 0
    for q in _random_postures(description, SAMPLES, 0):
        contacts = oracle.contacts(q)
        if any(ENVIRONMENT in key for key in contacts):
            continue
        free += 1
        assert not contacts & excluded, f'{description.name} at {q}: {contacts & excluded}'
    assert free > SAMPLES // 2


@pytest.mark.parametrize('robot', ROBOTS)
def test_no_checked_pair_touches_in_every_posture(robot: str) -> None:
    """Always-touching pairs are excluded: every pair the sim checks is apart somewhere.

    The checked pairs: non-adjacent bodies, and the base with its child (MuJoCo filters no
    parent-child pair whose parent is welded to the world).
    """
    description = load(robot)
    hulls = Hulls(description)
    bodies = robot_bodies(description)
    excluded = {frozenset(pair) for pair in description.self_contact_excluded}
    checked = [(bodies[0], bodies[1])] + [(a, b) for i, a in enumerate(bodies)
                                          for b in bodies[i + 2:]]
    postures = _random_postures(description, 30, 2)
    for pair in checked:
        if frozenset(pair) not in excluded:
            assert max(hulls.distance(q, pair) for q in postures) > 0.0, f'{robot} {pair}'


@pytest.mark.parametrize('robot', ROBOTS)
def test_no_self_contact_at_rest(robot: str) -> None:
    """The sim's detector counts no self contact at the rest posture (nor at the start)."""
    description = load(robot)
    for q in (description.rest, description.initial):
        sim = UR10Sim(mode='kinematic', q0=q, robot=description)
        sim.step(sim.timestep)
        assert sim.contact_pairs() == []


@pytest.mark.parametrize('robot', ['panda', 'ur5'])
def test_the_stacks_self_avoidance_keeps_that_arms_bodies_apart(robot: str) -> None:
    """A controller of another arm builds its self_avoidance hulls for that arm, not the UR10's."""
    controller = Controller('table_4_4_smooth', robot=robot)
    tasks = [task for level in controller.stack.levels for task in level.tasks
             if isinstance(task, SelfAvoidanceTask)]
    assert tasks
    description = load(robot)
    bodies = set(robot_bodies(description))
    for task in tasks:
        assert task.model.description.name == robot
        assert task.model.model.njnt == description.dof
        pairs = {tuple(name.split('-')) for name in task.model.pair_names}
        assert pairs == set(protected_pairs(description))
        assert all(a in bodies and b in bodies for a, b in pairs)


def test_sweep_starts_of_the_panda_are_clear_of_themselves() -> None:
    """Drawn starts keep every pair the sim checks apart: the Panda's link 5 / link 7 too.

    Scenes 11, 15 and 16 of seed 0 started in that self contact when the drawing skipped the
    pairs three joints from the tip (right for the UR's wrist 1 / wrist 3 only).
    """
    from hqp_dmp import scenes
    workspace = scenes.Workspace('panda')
    for index in (11, 15, 16):
        scene = scenes.generate_scene(0, index, workspace=workspace)
        assert 'start_in_self_contact' not in scenes.classify(scene, workspace).reasons
