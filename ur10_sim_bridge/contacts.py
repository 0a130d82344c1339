"""What the simulated robot touches: its contact report, and its contacts with the obstacles.

* :class:`ContactDetector` names every robot contact of a physics state: with the environment
  (the physics model's own contacts), with an obstacle or between two of its links (a second,
  detect-only model, ``ur10_sim_bridge.model.build_detector_model``, that follows the physics).
* :class:`ObstacleGaps` counts the (robot geom, obstacle) pairs in contact with
  ``mj_geomDistance`` behind a bounding-sphere broad phase.

Both are the full checks; ``ur10_sim_bridge.contact_monitor`` runs them only at the states
where ``ur10_sim_bridge.pair_bounds`` cannot prove every pair apart.
"""

import copy
import functools
from typing import List, NamedTuple, Optional, Sequence, Set, Tuple

from hqp_controller.environment import Environment
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import RobotDescription
import mujoco
import numpy as np
from ur10_sim_bridge.kernels import sphere_gaps
from ur10_sim_bridge.model import build_detector_model, ModelIndex

#: The kinds of ``Contact``.
CONTACT_KINDS = ('environment', 'obstacle', 'self')
# Below this distance (m) every pair is evaluated exactly, so that no contact is missed.
CONTACT_DISTANCE = 1e-6


class Contact(NamedTuple):
    """A robot body touching something.

    Attributes:
        robot: the robot body, e.g. ``forearm_link`` (for a self contact, the one nearer the
            base).
        other: an environment shape (``pedestal``, ``floor``), an obstacle's name (``ns/id``,
            or ``obstacle_<slot>`` when unnamed), or the other robot body.
        kind: one of ``CONTACT_KINDS``.
    """

    robot: str
    other: str
    kind: str


@functools.lru_cache(maxsize=None)
def compiled_detector(description: RobotDescription,
                      environment: Environment) -> mujoco.MjModel:
    """Compile the detect-only model once per process, arm and world; each simulation copies it."""
    return build_detector_model(description, environment)


class ContactDetector:
    """The robot's contacts of a physics state, on a detect-only copy of the world.

    Args:
        description: the arm.
        environment: the static shapes of the world.
        index: the ids of the physics model (the detector has the same geoms, in that order).
        bodies: the robot's bodies from the base outwards (a self contact names the inner first).
        physics: the physics model's data, which the detector follows.
    """

    def __init__(self, description: RobotDescription, environment: Environment,
                 index: ModelIndex, bodies: Sequence[str], physics: mujoco.MjData) -> None:
        self._environment = environment
        self.model = copy.deepcopy(compiled_detector(description, environment))
        self.data = mujoco.MjData(self.model)
        self._physics = physics
        # Views of the buffers (valid as long as the MjData): the detector's obstacles follow
        # the physics' when these move.
        self._qpos, self._physics_qpos = self.data.qpos, physics.qpos
        self._mocap, self._physics_mocap = self.data.mocap_pos, physics.mocap_pos
        self._stale = True
        self._bodies = list(bodies)
        self._labels = self._label_geoms(index)

    def mark_stale(self) -> None:
        """Copy the obstacles' positions at the next check (after a reset or new obstacles)."""
        self._stale = True

    def environment(self, found: Set[Contact]) -> None:
        """Add the robot's contacts with the environment at the current state to ``found``.

        Expects the physics model's collisions to be current (``mj_step1`` or ``mj_collision``):
        its contacts are the environment's.
        """
        labels, physics = self._labels, self._physics
        if physics.ncon:
            for first, second in physics.contact.geom[:physics.ncon].tolist():
                one, other = labels[first], labels[second]
                if one is not None and other is not None:
                    if one[0] != 'robot':
                        one, other = other, one
                    found.add(Contact(one[1], other[1], 'environment'))

    def check(self, moving: bool, obstacles: Sequence[Ellipsoid], found: Set[Contact]) -> None:
        """Add the robot's obstacle and self contacts at the current physics state to ``found``.

        Args:
            moving: whether an obstacle moves (its position is copied at every check).
            obstacles: the obstacles by slot (for their names).
            found: the contacts so far, added to.
        """
        detector, data, labels = self.model, self.data, self._labels
        self._qpos[:] = self._physics_qpos
        if moving or self._stale:
            self._mocap[:] = self._physics_mocap
            self._stale = False
        mujoco.mj_kinematics(detector, data)
        mujoco.mj_collision(detector, data)
        if not data.ncon:
            return
        for first, second in data.contact.geom[:data.ncon].tolist():
            one, other = labels[first], labels[second]
            if one[0] != 'robot':
                one, other = other, one
            if other[0] == 'robot':
                bodies = sorted((one[1], other[1]), key=self._bodies.index)
                found.add(Contact(bodies[0], bodies[1], 'self'))
            else:
                obstacle = obstacles[int(other[1])]
                found.add(Contact(one[1], obstacle.name or f'obstacle_{other[1]}', 'obstacle'))

    def _label_geoms(self, index: ModelIndex) -> List[Optional[Tuple[str, str]]]:
        """Return, per geom, (kind, name): robot body, environment or obstacle slot."""
        model = self.model
        robot = set(index.robot_geoms.tolist())
        slots = {int(g): slot for slot, g in enumerate(index.obstacle_geoms)}
        environment = {shape.name for shape in self._environment.shapes}
        labels: List[Optional[Tuple[str, str]]] = []
        for geom in range(model.ngeom):
            if geom in robot:
                labels.append(('robot', model.body(model.geom_bodyid[geom]).name))
            elif geom in slots:
                labels.append(('obstacle', str(slots[geom])))
            elif model.geom(geom).name in environment:
                labels.append(('environment', model.geom(geom).name))
            else:
                labels.append(None)
        return labels


class ObstacleGaps:
    """The (robot geom, obstacle) pairs in contact, by signed distance.

    Args:
        model: the physics model.
        data: its data (geom positions current after ``mj_step1`` or ``mj_kinematics``).
        robot_geoms: (R,) the robot's collision geom ids.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData,
                 robot_geoms: np.ndarray) -> None:
        self._model, self._data = model, data
        # Bounding spheres of the geoms (views of MjModel / MjData, valid as long as they are).
        self._geom_xpos, self._geom_rbound = data.geom_xpos, model.geom_rbound
        self._robot_geoms = np.ascontiguousarray(robot_geoms, dtype=np.int64)
        self.set_obstacles(np.zeros(0, dtype=np.int64))

    def set_obstacles(self, obstacle_geoms: np.ndarray) -> None:
        """Measure against ``obstacle_geoms`` (O,) from now on."""
        self._active_geoms = np.ascontiguousarray(obstacle_geoms, dtype=np.int64)
        count = len(self._robot_geoms) * len(obstacle_geoms)
        self._candidates = np.empty((count, 2), dtype=np.int64)
        self._gaps = np.empty(count)

    def contacts(self) -> int:
        """Return the number of (robot geom, obstacle) pairs in contact at the current state.

        Broad phase: only pairs whose bounding spheres touch are asked ``mj_geomDistance``
        (whether they are closer than ``CONTACT_DISTANCE``, which returns early otherwise).
        """
        count = sphere_gaps(self._geom_xpos, self._geom_rbound, self._robot_geoms,
                            self._active_geoms, CONTACT_DISTANCE, self._candidates, self._gaps)
        contacts = 0
        if count:
            model, data = self._model, self._data
            for robot, obstacle in self._candidates[:count].tolist():
                if mujoco.mj_geomDistance(model, data, robot, obstacle, CONTACT_DISTANCE,
                                          None) <= 0.0:
                    contacts += 1
        return contacts
