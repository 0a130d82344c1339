"""Contacts no controller can avoid: an obstacle that swallows all a point of the arm can reach.

A sweep scene starts with the arm at rest. Whatever any controller commands within the joint
bounds (speed qd_max_i, acceleration qdd_max_i), joint i has turned by at most

    theta_i(t) = qdd_max_i t^2 / 2                          for t <= qd_max_i / qdd_max_i,
                 qd_max_i t - qd_max_i^2 / (2 qdd_max_i)      after,

by time t. A point v of link k then lies within R_v(t) = sum_{i <= k} rho_i theta_i(t) of where
it started, where rho_i bounds v's distance from joint i's axis in every configuration: the
exact one for the link's own joint (v and that axis are in one rigid body), and for the joints
further in the chain of anchors, |a_{i+1} - a_i| + ... + |v - a_k| (the triangle inequality on
rigid links), since |dv/dt| <= sum_i rho_i |dtheta_i/dt|. So if an obstacle at time t contains
the whole ball of radius R_v(t) about v's start position, v is inside it at t: a contact that
**no** controller within the bounds avoids.

The test (:func:`certain_contacts`) applies this to vertices of the links' collision meshes
(each inside the convex hull the sim checks) at the start configuration, at times up to the
scene's duration in steps of ``ESCAPE_STEP``, with a lower bound of a point's depth inside an
ellipsoid (``_depth_lower_bound``). Every approximation is on the side of "avoidable": the time
and vertex samples can only miss a certain contact, the depth bound is below the true depth and
rho_i above the true lever, so a scene it calls unavoidable is unavoidable. It says nothing of
scenes it does not flag, which may still be unavoidable (a slow pincer, an obstacle filling the
only way out); the column check (``hqp_dmp.scene_checks.column_distance``) covers the base.
"""

from typing import Sequence

import mujoco
import numpy as np

#: Time step of the escape test, s.
ESCAPE_STEP = 0.01
#: Vertices per collision mesh used at most (evenly subsampled: a subset can only miss).
VERTICES_PER_MESH = 200


def joint_travel(t: np.ndarray, qd_max: np.ndarray, qdd_max: np.ndarray) -> np.ndarray:
    """Largest angles (T, n) rad the joints can turn in times ``t`` (T,) s from rest.

    Args:
        t: times, s (>= 0).
        qd_max: (n,) joint speed bounds, rad/s.
        qdd_max: (n,) joint acceleration bounds, rad/s^2.
    """
    t = np.asarray(t, dtype=float)[:, None]
    speed, acceleration = np.asarray(qd_max, float), np.asarray(qdd_max, float)
    ramp = speed / acceleration
    return np.where(t <= ramp, 0.5 * acceleration * t * t,
                    speed * t - 0.5 * speed * ramp)


def _depth_lower_bound(points: np.ndarray, center: np.ndarray, rotation: np.ndarray,
                       semi_axes: np.ndarray) -> np.ndarray:
    """Lower bounds (P,) m of the points' (P, 3) depths inside an ellipsoid (<= 0 outside).

    ``center`` is (3,) or one per point (P, 3), m.

    A point on the scaled surface s E (s < 1, centre fixed) has the ball of radius
    (1 - s) a_min about it inside E, since E = s E + (1 - s) E and (1 - s) E contains that
    ball: its depth is at least (1 - s) a_min.
    """
    local = (points - center) @ rotation
    scale = np.sqrt(np.sum((local / semi_axes) ** 2, axis=1))
    return (1.0 - scale) * float(np.min(semi_axes))


def arm_points(model: mujoco.MjModel, data: mujoco.MjData, robot_geoms: Sequence[int],
               joint_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Points of the arm's collision meshes and their levers, at the current kinematics.

    Args:
        model: the sim's model (hinge joints, mesh geoms).
        data: its data after ``mj_kinematics``.
        robot_geoms: the robot's collision geom ids.
        joint_count: the controlled joints (the first ``joint_count`` of the model).

    Returns:
        (points (P, 3) m in the world frame, levers (P, n) m: rho_i of each point, 0 for the
        joints that do not move it).
    """
    points, levers = [], []
    for geom in robot_geoms:
        mesh = int(model.geom_dataid[geom])
        if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_MESH or mesh < 0:
            continue
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        local = model.mesh_vert[start:start + count]
        local = local[::max(1, count // VERTICES_PER_MESH)]
        world = data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T
        chain = []
        body = int(model.geom_bodyid[geom])
        while body != 0:
            for joint in range(int(model.body_jntadr[body]),
                               int(model.body_jntadr[body]) + int(model.body_jntnum[body])):
                chain.append(joint)
            body = int(model.body_parentid[body])
        chain.reverse()
        lever = np.zeros((len(world), joint_count))
        if chain:
            last = chain[-1]
            anchor, axis = data.xanchor[last], data.xaxis[last]
            offset = world - anchor
            # The link's own joint: the exact distance from its axis, the same at every angle.
            lever[:, last] = np.linalg.norm(offset - np.outer(offset @ axis, axis), axis=1)
            outward = np.linalg.norm(offset, axis=1)
            for inner, outer in zip(reversed(chain[:-1]), reversed(chain[1:])):
                outward = outward + float(np.linalg.norm(data.xanchor[outer]
                                                         - data.xanchor[inner]))
                lever[:, inner] = outward
        points.append(world)
        levers.append(lever)
    return np.concatenate(points), np.concatenate(levers)


def certain_contacts(points: np.ndarray, levers: np.ndarray, obstacles: Sequence,
                     duration: float, qd_max: np.ndarray, qdd_max: np.ndarray,
                     offset: np.ndarray) -> list[int]:
    """Return the obstacles (indices) some arm point cannot escape from rest (module docstring).

    Args:
        points: (P, 3) points of the arm at the start, m, world frame.
        levers: (P, n) their levers rho_i, m.
        obstacles: scene obstacles (``center``, ``semi_axes``, ``velocity`` in base_link,
            ``at(0).rotation``), each moving at its constant velocity.
        duration: the scene's duration, s.
        qd_max: (n,) joint speed bounds, rad/s.
        qdd_max: (n,) joint acceleration bounds, rad/s^2.
        offset: (3,) base_link's origin in the world frame, m.
    """
    times = np.arange(0.0, duration + 1e-9, ESCAPE_STEP)
    reach = levers @ joint_travel(times, qd_max, qdd_max).T
    squared = np.sum(points * points, axis=1)[:, None]
    found = []
    for index, obstacle in enumerate(obstacles):
        semi_axes = np.asarray(obstacle.semi_axes, dtype=float)
        rotation = np.asarray(obstacle.at(0.0).rotation)
        centers = (np.asarray(obstacle.center, dtype=float) + offset
                   + np.outer(times, np.asarray(obstacle.velocity, dtype=float)))
        # A point deeper than its reach is nearer the centre than the largest semi-axis less
        # that reach: only those pairs (point, time) are measured.
        distance = np.sqrt(np.maximum(squared + np.sum(centers * centers, axis=1)[None]
                                      - 2.0 * points @ centers.T, 0.0))
        near, at = np.nonzero(distance < semi_axes.max() - reach)
        if len(near):
            depth = _depth_lower_bound(points[near], centers[at], rotation, semi_axes)
            if np.any(depth > reach[near, at]):
                found.append(index)
    return found
