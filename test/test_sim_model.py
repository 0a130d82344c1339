"""The MuJoCo UR10 model: built from the URDF, on its pedestal, FK equal to Pinocchio's."""

import itertools
import os
import xml.etree.ElementTree as ElementTree

from hqp_controller.robot_description import load
import mujoco
import numpy as np
import pinocchio as pin
import pytest
from ur10_sim_bridge.model import (build_model, ENVIRONMENT_CONAFFINITY, ModelIndex,
                                   OBSTACLE_SLOTS, PEDESTAL_HEIGHT, TIMESTEP, urdf_text)

JOINT_NAMES = load().joint_names

# The thesis's points in base_link (issue 8): start, goal, obstacle centre and radius.
THESIS_START = (0.5, 0.5, -0.5)
THESIS_GOAL = (-0.5, 0.5, 0.5)
THESIS_OBSTACLE = ((0.0, 1.0, -0.1), 0.3)


@pytest.fixture(scope='module')
def model() -> mujoco.MjModel:
    """Compile the model once for this module."""
    return build_model()


def _urdf_limits() -> dict:
    """Return {joint name: (lower, upper, effort)} read straight from the URDF."""
    root = ElementTree.fromstring(urdf_text())
    return {joint.get('name'): tuple(float(joint.find('limit').get(key))
                                     for key in ('lower', 'upper', 'effort'))
            for joint in root.findall('joint') if joint.get('type') == 'revolute'}


def test_joints_actuators_and_options_come_from_the_urdf(model: mujoco.MjModel) -> None:
    limits = _urdf_limits()
    assert tuple(model.joint(j).name for j in range(model.njnt)) == JOINT_NAMES
    assert tuple(model.actuator(a).name for a in range(model.nu)) == JOINT_NAMES
    for j, name in enumerate(JOINT_NAMES):
        lower, upper, effort = limits[name]
        np.testing.assert_allclose(model.jnt_range[j], [lower, upper])
        assert model.jnt_limited[j]
        np.testing.assert_allclose(model.actuator_ctrlrange[j], [-effort, effort])
        assert model.actuator_ctrllimited[j]
        assert model.actuator_trnid[j, 0] == j
    assert model.opt.timestep == TIMESTEP
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -9.81])


def test_collision_meshes_are_the_stl_files(model: mujoco.MjModel) -> None:
    index = ModelIndex.of(model)
    meshes = [g for g in index.robot_geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(meshes) == 7
    assert model.nmesh == 7
    text = urdf_text(resolve_packages=True)
    assert 'package://' not in text
    for element in ElementTree.fromstring(text).iter('mesh'):
        assert os.path.isfile(element.get('filename')[len('file://'):])


def test_tool0_and_link_frames_match_pinocchio(model: mujoco.MjModel) -> None:
    robot = pin.buildModelFromUrdf(load().urdf_path)
    frames = robot.createData()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    names = ('tool0', 'ee_link', 'wrist_3_link', 'wrist_2_link', 'wrist_1_link',
             'forearm_link', 'upper_arm_link', 'shoulder_link', 'base')
    for _ in range(20):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pin.framesForwardKinematics(robot, frames, q)
        for name in names:
            placement = frames.oMf[robot.getFrameId(name)]
            site = model.site(name).id
            np.testing.assert_allclose(data.site_xpos[site] - [0.0, 0.0, PEDESTAL_HEIGHT],
                                       placement.translation, atol=1e-9)
            np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), placement.rotation,
                                       atol=1e-9)


def test_pedestal_leaves_the_thesis_workspace_free(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    index = ModelIndex.of(model)
    base = [0.0, 0.0, PEDESTAL_HEIGHT]
    np.testing.assert_allclose(model.body('base_link').pos, base)
    spheres = [(THESIS_START, 0.05), (THESIS_GOAL, 0.05), THESIS_OBSTACLE,
               ((0.0, 0.0, -0.6), 0.05)]
    for slot, (center, radius) in enumerate(spheres):
        model.geom_size[index.obstacle_geoms[slot]] = radius
        model.geom_rbound[index.obstacle_geoms[slot]] = radius
        data.mocap_pos[index.obstacle_mocap[slot]] = np.add(center, base)
    mujoco.mj_kinematics(model, data)
    floor, pedestal = model.geom('floor').id, model.geom('pedestal').id
    distances = np.array([[mujoco.mj_geomDistance(model, data, environment,
                                                  int(index.obstacle_geoms[slot]), 10.0, None)
                           for environment in (floor, pedestal)]
                          for slot in range(len(spheres))])
    # z < 0 is free down to the floor at -PEDESTAL_HEIGHT: distance to the floor is exact.
    np.testing.assert_allclose(distances[:3, 0], [PEDESTAL_HEIGHT + c[2] - r
                                                  for c, r in spheres[:3]], atol=1e-9)
    assert np.all(distances[:3] > 0.1)
    # Directly under the base is the column: a point there is inside it.
    assert distances[3, 1] < 0.0


def test_obstacles_collide_with_nothing_and_the_robot_with_its_environment(
        model: mujoco.MjModel) -> None:
    index = ModelIndex.of(model)

    def collide(first: int, second: int) -> bool:
        return bool(model.geom_contype[first] & model.geom_conaffinity[second]
                    or model.geom_contype[second] & model.geom_conaffinity[first])

    for obstacle, other in itertools.product(index.obstacle_geoms, range(model.ngeom)):
        assert not collide(obstacle, other)
    for first, second in itertools.combinations(index.robot_geoms, 2):
        assert not collide(first, second)
    environment = [g for g in range(model.ngeom)
                   if model.geom_conaffinity[g] == ENVIRONMENT_CONAFFINITY
                   and g not in index.robot_geoms and g not in index.obstacle_geoms]
    assert {model.geom(g).name for g in environment} == {'floor', 'pedestal'}
    for robot, other in itertools.product(index.robot_geoms, environment):
        assert collide(robot, other)
    assert len(index.obstacle_geoms) == OBSTACLE_SLOTS
    assert all(model.body_mocapid[model.geom_bodyid[g]] >= 0 for g in index.obstacle_geoms)
