"""The sim's contact distance bounds are conservative and cover every pair MuJoCo can report."""

import math

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import load, SHIPPED
import mujoco
import numpy as np
import pytest
from ur10_sim_bridge.contacts import compiled_detector
from ur10_sim_bridge.kernels import (BOUND, CURRENT_START, DISTANCE, pair_bounds, PAIR_STATE,
                                     REFERENCE_START)
from ur10_sim_bridge.model import environment_of, ModelIndex, OBSTACLE_SLOTS, PEDESTAL_HEIGHT
from ur10_sim_bridge.pair_bounds import candidate_pairs, FAR
from ur10_sim_bridge.sim import UR10Sim


@pytest.mark.parametrize('robot', sorted(SHIPPED))
def test_bounding_radii_hold_every_vertex_of_the_robot_meshes(robot: str) -> None:
    """The kernel's rotation term assumes |p| <= geom_rbound over a geom's points."""
    sim = UR10Sim(robot=robot)
    model = sim.model
    meshes = 0
    for geom in ModelIndex.of(model, sim.description).robot_geoms:
        if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = model.geom_dataid[geom]
            start = model.mesh_vertadr[mesh]
            vertices = model.mesh_vert[start:start + model.mesh_vertnum[mesh]]
            assert np.linalg.norm(vertices, axis=1).max() <= model.geom_rbound[geom]
            meshes += 1
    assert meshes >= 6


def test_pair_bounds_never_exceed_the_distance_after_any_motion() -> None:
    """Measured at one posture, bounded at another: the bound is at most the distance there."""
    rng = np.random.default_rng(5)
    sim = UR10Sim(mode='kinematic')
    sim.set_obstacles([Ellipsoid(center=(0.5, 0.3, 0.1), semi_axes=(0.3, 0.1, 0.2)),
                       Ellipsoid.sphere((-0.2, 0.7, -0.3), 0.15)])
    model, data = sim.model, sim.data
    index = ModelIndex.of(model, sim.description)
    pairs = np.array([(int(o), int(r)) for o in index.obstacle_geoms[:2]
                      for r in index.robot_geoms]
                     + [(int(a), int(b)) for a in index.robot_geoms for b in index.robot_geoms
                        if a < b], dtype=np.int64)
    count = len(pairs)
    state, doubtful = np.zeros((count, PAIR_STATE)), np.empty(count, dtype=np.int64)
    tight = 0
    for _ in range(60):
        sim.reset(rng.uniform(-math.pi, math.pi, 6))
        state[:, DISTANCE] = [mujoco.mj_geomDistance(model, data, a, b, FAR, None)
                              for a, b in pairs]
        pair_bounds(data.geom_xpos, data.geom_xmat, model.geom_rbound, pairs, state, 0.0,
                    doubtful)
        state[:, REFERENCE_START:REFERENCE_START + 12] = state[:, CURRENT_START:CURRENT_START + 12]
        # Small and large motions alike.
        q = sim.state()[1] + rng.normal(0.0, rng.choice([0.002, 0.05, 1.0]), 6)
        sim.reset(np.clip(q, sim.q_min, sim.q_max))
        pair_bounds(data.geom_xpos, data.geom_xmat, model.geom_rbound, pairs, state, 0.0,
                    doubtful)
        bounds = state[:, BOUND]
        after = np.array([mujoco.mj_geomDistance(model, data, a, b, FAR, None)
                          for a, b in pairs])
        assert np.all(bounds <= after + 1e-9)
        tight += np.sum((bounds > 0.0) & (bounds > after - 0.01))
    # Not vacuous: many bounds are positive and within a centimetre of the distance.
    assert tight > 100


@pytest.mark.parametrize('robot', sorted(SHIPPED))
def test_every_contact_the_detector_reports_is_a_candidate_pair(robot: str) -> None:
    """Random postures with obstacles on the arm: each reported pair is one the bounds watch."""
    rng = np.random.default_rng(7)
    description = load(robot)
    detector = compiled_detector(description, environment_of())
    index = ModelIndex.of(detector, description)
    self_pairs, per_slot = candidate_pairs(detector, index.robot_geoms, index.obstacle_geoms)
    watched = set(self_pairs) | {tuple(sorted(pair)) for pairs in per_slot.values()
                                 for pair in pairs}
    assert all(len(per_slot[slot]) >= len(index.robot_geoms) for slot in range(OBSTACLE_SLOTS))
    data = mujoco.MjData(detector)
    reported = set()
    for _ in range(300):
        data.qpos[:] = rng.uniform(detector.jnt_range[:, 0], detector.jnt_range[:, 1])
        data.mocap_pos[:] = rng.uniform([-1.0, -1.0, PEDESTAL_HEIGHT - 0.5],
                                        [1.0, 1.0, PEDESTAL_HEIGHT + 1.0], (OBSTACLE_SLOTS, 3))
        mujoco.mj_kinematics(detector, data)
        mujoco.mj_collision(detector, data)
        reported |= {tuple(sorted(int(g) for g in pair)) for pair in data.contact.geom[:data.ncon]}
    assert reported
    assert reported <= watched
