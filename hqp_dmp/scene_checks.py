"""Checks of sweep scenes against the simulation's collision geometry, and their class (no ROS).

:class:`Workspace` measures configurations with MuJoCo (what ``/sim/clearance`` and the contacts
measure); :func:`goal_free`, :func:`column_distance` and :func:`classify` decide a scene's class
(see :mod:`hqp_dmp.scenes`).
"""

import math
from typing import Sequence

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import DEFAULT_ROBOT
from hqp_controller.segment_distance import segment_distance
from hqp_controller.tasks.self_avoidance import NEVER_TOUCHING
from hqp_dmp.escape_bound import arm_points, certain_contacts
from hqp_dmp.scene_model import (arm_geometry, ARRIVAL_FRACTION, CHECK_STEP, Classification,
                                 CLEARANCE, COLUMN_BOTTOM, COLUMN_RADIUS, COLUMN_TOP,
                                 GOAL_TOOL_RADIUS, Scene, SceneObstacle)
import mujoco
import numpy as np
from ur10_sim_bridge.model import ModelIndex, PEDESTAL_HEIGHT
from ur10_sim_bridge.sim import UR10Sim


class Workspace:
    """The simulation's collision geometry, for checking configurations (kinematic, no ROS).

    Distances are MuJoCo's ``mj_geomDistance`` between the robot's collision meshes and the
    obstacles, the pedestal and the floor: what ``/sim/clearance`` and the contacts measure.
    """

    def __init__(self, robot: str = DEFAULT_ROBOT) -> None:
        self.geometry = arm_geometry(robot)
        self.sim = UR10Sim(mode='kinematic', robot=robot)
        model = self.sim.model
        self._model, self._data = model, self.sim.data
        robot = [int(g) for g in ModelIndex.of(model, self.sim.description).robot_geoms]
        self._robot = np.array(robot)
        depth = {g: self._depth(int(model.geom_bodyid[g])) for g in robot}
        environment = [model.geom('floor').id, model.geom('pedestal').id]
        # The base and the shoulder sit on the pedestal whatever the joints do.
        self._environment_pairs = [(g, e) for g in robot if depth[g] >= 2 for e in environment]
        # Non-adjacent links but the pairs no posture brings together (the UR's wrist 1 and
        # wrist 3); the Panda's link 5 and link 7, three joints from the tip, do touch.
        never = {frozenset(pair) for pair in NEVER_TOUCHING}
        body = {g: model.body(int(model.geom_bodyid[g])).name for g in robot}
        self._self_pairs = [(a, b) for a in robot for b in robot
                            if a < b and abs(depth[a] - depth[b]) >= 2
                            and frozenset((body[a], body[b])) not in never]
        self.q_min, self.q_max = self.sim.q_min, self.sim.q_max

    def _depth(self, body: int) -> int:
        """Count the joints between ``body`` and the world (base_link: 0)."""
        depth = 0
        while body != 0:
            depth += int(self._model.body_jntnum[body] > 0)
            body = int(self._model.body_parentid[body])
        return depth

    def _min_distance(self, pairs: list[tuple[int, int]]) -> float:
        best = 1.0
        for a, b in pairs:
            best = min(best, mujoco.mj_geomDistance(self._model, self._data, a, b, best, None))
        return best

    def set_q(self, q: Sequence[float]) -> np.ndarray:
        """Put the arm at ``q`` (n,) rad; returns the tool's position (3,) m in base_link."""
        self.sim.reset(q)
        return self.sim.tool0_pose()[0]

    def inescapable(self, obstacles: Sequence[SceneObstacle], duration: float) -> list[int]:
        """Obstacles no controller keeps off the arm at rest at the current q (``escape_bound``).

        Within the description's joint speed and acceleration bounds (the controller's
        defaults); returns their indices in ``obstacles``.
        """
        description = self.sim.description
        points, levers = arm_points(self._model, self._data, self._robot,
                                    len(description.joint_names))
        return certain_contacts(points, levers, obstacles, duration,
                                np.array(description.qd_max), np.array(description.qdd_max),
                                np.array([0.0, 0.0, PEDESTAL_HEIGHT]))

    def environment_distance(self) -> float:
        """Distance of the moving links from the pedestal and the floor at the current q, m."""
        return self._min_distance(self._environment_pairs)

    def self_distance(self) -> float:
        """Least distance between links that are not neighbours at the current q, m."""
        return self._min_distance(self._self_pairs)

    def clearance_over(self, obstacle: SceneObstacle, times: np.ndarray,
                       enough: float = CLEARANCE) -> float:
        """Least clearance of the arm at the current q from ``obstacle`` at ``times`` (T,) s.

        Exact (``obstacle_distance``) at the times when bounding spheres say it may be below
        ``enough`` (m); a lower bound above ``enough`` when it never is.
        """
        model, data = self._model, self._data
        geoms = self._robot
        # geom_xpos is in the world frame, base_link is PEDESTAL_HEIGHT above it.
        centers = _centers(obstacle, times) + np.array([0.0, 0.0, PEDESTAL_HEIGHT])
        gaps = (np.linalg.norm(centers[:, None, :] - data.geom_xpos[geoms][None], axis=2)
                - model.geom_rbound[geoms][None] - max(obstacle.semi_axes)).min(axis=1)
        near = times[gaps < enough]
        if not len(near):
            return float(gaps.min())
        return min(self.obstacle_distance([obstacle.at(t)]) for t in near)

    def obstacle_distance(self, obstacles: Sequence[Ellipsoid]) -> float:
        """Ground-truth clearance of the arm at the current q from ``obstacles``, m."""
        self.sim.set_obstacles([Ellipsoid(center=o.center, semi_axes=o.semi_axes,
                                          rotation=o.rotation) for o in obstacles])
        return self.sim.clearance()


def check_times(duration: float, start: float = 0.0) -> np.ndarray:
    """Return the times (T,) s from ``start`` to ``duration``, ``CHECK_STEP`` apart."""
    return np.arange(start, duration + 1e-9, CHECK_STEP)


def _near_times(obstacle: SceneObstacle, times: np.ndarray, distances: np.ndarray,
                reach: float) -> np.ndarray:
    """Return the ``times`` at which the obstacle's bounding sphere comes within ``reach`` (m).

    ``distances`` (T,) are its centre's distances (m) from the thing checked at those times:
    the exact distance needs computing only there.
    """
    return times[distances - max(obstacle.semi_axes) < reach]


def _centers(obstacle: SceneObstacle, times: np.ndarray) -> np.ndarray:
    """(T, 3) centres at ``times`` (T,) s, m."""
    return np.asarray(obstacle.center) + np.outer(times, obstacle.velocity)


def goal_free(goal: Sequence[float], obstacles: Sequence[SceneObstacle], duration: float,
              tool_radius: float = GOAL_TOOL_RADIUS) -> bool:
    """Whether the goal's tool sphere (``tool_radius``, m) is clear over the arrival window."""
    goal = np.asarray(goal, dtype=float)
    reach = tool_radius + CLEARANCE
    for obstacle in obstacles:
        times = (check_times(duration, ARRIVAL_FRACTION * duration) if obstacle.moving
                 else np.zeros(1))
        centers = np.linalg.norm(_centers(obstacle, times) - goal, axis=1)
        for t in _near_times(obstacle, times, centers, reach):
            if ellipsoid_distance(goal, obstacle.at(t)).distance < reach:
                return False
    return True


def column_distance(obstacle: SceneObstacle, duration: float, top: np.ndarray = COLUMN_TOP,
                    radius: float = COLUMN_RADIUS) -> float:
    """Least distance of ``obstacle`` from the base column's axis segment over the run, m.

    Returns ``inf`` when its bounding sphere never comes within ``radius`` (m) of the axis up to
    ``top`` (3,) m.
    """
    times = check_times(duration) if obstacle.moving else np.zeros(1)
    centers = _centers(obstacle, times)
    heights = np.clip(centers[:, 2], COLUMN_BOTTOM[2], top[2])
    axis = np.linalg.norm(centers - np.column_stack(
        [np.zeros_like(heights), np.zeros_like(heights), heights]), axis=1)
    near = _near_times(obstacle, times, axis, radius)
    return min((segment_distance(COLUMN_BOTTOM, top, obstacle.at(t)).distance
                for t in near), default=math.inf)


def classify(scene: Scene, workspace: Workspace | None = None) -> Classification:
    """Classify ``scene``: avoidable or not, goal free or not (see the module docstring)."""
    workspace = workspace or Workspace(scene.robot)
    geometry = workspace.geometry
    reasons = []
    workspace.set_q(scene.initial_q)
    clearance = (workspace.obstacle_distance([o.at(0.0) for o in scene.obstacles])
                 if scene.obstacles else math.inf)
    if clearance <= 0.0 or workspace.environment_distance() <= 0.0:
        reasons.append('start_in_contact')
    # Drawn starts are SELF_CLEARANCE clear of themselves; a scene file's may not be. The sim's
    # own report at the start decides, with its pairs (no neighbours, no base / upper arm).
    if any(contact.kind == 'self' for contact in workspace.sim.contact_pairs()):
        reasons.append('start_in_self_contact')
    for i, obstacle in enumerate(scene.obstacles):
        if column_distance(obstacle, scene.duration, geometry.column_top,
                           geometry.column_radius) < geometry.column_radius:
            reasons.append(f'sweeps_base_column:obstacle_{i}')
    moving = [o for o in scene.obstacles if o.moving]
    if moving and 'start_in_contact' not in reasons:
        workspace.set_q(scene.initial_q)
        indices = [i for i, o in enumerate(scene.obstacles) if o.moving]
        reasons += [f'outruns_the_arm:obstacle_{indices[k]}'
                    for k in workspace.inescapable(moving, scene.duration)]
    return Classification(avoidable=not reasons, reasons=tuple(reasons),
                          goal_free=goal_free(scene.goal, scene.obstacles, scene.duration,
                                              geometry.goal_tool_radius),
                          start_clearance=float(clearance))
