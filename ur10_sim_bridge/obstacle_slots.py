"""The simulated obstacles: the mocap ellipsoids of the world, in the physics and detector models.

The model has a fixed pool of ``OBSTACLE_SLOTS`` mocap bodies (``ur10_sim_bridge.model``); the
obstacles in use take the first slots, the rest are parked far below the floor. Each obstacle
moves at its own constant velocity from the time it was set.
"""

from typing import List, Sequence

from hqp_controller.jit import entry_point
from hqp_controller.obstacles import Ellipsoid
import mujoco
import numpy as np
from ur10_sim_bridge.kernels import place_obstacles
from ur10_sim_bridge.model import ModelIndex, OBSTACLE_SLOTS, PARKED_POSITION, PEDESTAL_HEIGHT

_BASE_IN_WORLD = np.array([0.0, 0.0, PEDESTAL_HEIGHT])
# The kernel's machine code, without numba's type dispatch: its arguments are the C-contiguous
# float64 and int64 arrays of the slots and a float.
_PLACE_OBSTACLES = entry_point(place_obstacles)


def checked_obstacles(obstacles: Sequence[Ellipsoid]) -> List[Ellipsoid]:
    """Return ``obstacles`` as a list, or raise ValueError (too many, or not Ellipsoids)."""
    try:
        obstacles = list(obstacles)
    except TypeError as error:
        raise ValueError(f'obstacles must be a list of Ellipsoid, got {obstacles!r}') from error
    if len(obstacles) > OBSTACLE_SLOTS:
        raise ValueError(f'at most {OBSTACLE_SLOTS} obstacles are supported, '
                         f'got {len(obstacles)}')
    for obstacle in obstacles:
        if not isinstance(obstacle, Ellipsoid):
            raise ValueError(f'obstacles must be Ellipsoid, got {type(obstacle).__name__}')
    return obstacles


class ObstacleSlots:
    """The obstacles in the slots of a physics model and of its detector model.

    Args:
        index: the ids of the models' slots.
        physics: the physics model and data.
        detector: the detector model and data (its positions are copied by the detector).
    """

    def __init__(self, index: ModelIndex, physics: tuple, detector: tuple) -> None:
        self._index = index
        self._models = (physics[0], detector[0])
        self._datas = (physics[1], detector[1])
        self._mocap_pos = physics[1].mocap_pos
        self.obstacles: List[Ellipsoid] = []
        self.moving = False
        self._time = 0.0
        self._active_mocap = np.zeros(0, dtype=np.int64)
        self._centers = np.zeros((0, 3))
        self._velocities = np.zeros((0, 3))

    def restart(self, time: float) -> None:
        """Count the obstacles' motion from ``time`` (s) on (after a reset of the clock)."""
        self._time = time

    def fill(self, obstacles: List[Ellipsoid], time: float) -> None:
        """Put ``obstacles`` (checked, base_link) in the first slots at ``time`` s; park the rest.

        Their shapes and orientations go to both models; their positions to the physics' (call
        ``place``).
        """
        index = self._index
        self.obstacles = obstacles
        self._time = time
        count = len(obstacles)
        self._centers = np.ascontiguousarray(
            np.array([o.center for o in obstacles]).reshape(count, 3) + _BASE_IN_WORLD)
        self._velocities = np.ascontiguousarray(
            np.array([o.velocity for o in obstacles], dtype=float).reshape(count, 3))
        self._active_mocap = np.ascontiguousarray(index.obstacle_mocap[:count], dtype=np.int64)
        self.moving = bool(np.any(self._velocities != 0.0))
        quaternion = np.zeros(4)
        for slot, geom in enumerate(index.obstacle_geoms):
            mocap = index.obstacle_mocap[slot]
            if slot < count:
                for model in self._models:
                    model.geom_size[geom] = obstacles[slot].semi_axes
                    model.geom_rbound[geom] = obstacles[slot].bounding_radius
                    # The collision's broad phase bounds a geom by its compiled box (in its
                    # own frame): left at the slot's compiled size, mj_collision would miss
                    # the contacts of a larger obstacle that mj_geomDistance measures.
                    model.geom_aabb[geom, 3:] = obstacles[slot].semi_axes
                mujoco.mju_mat2Quat(quaternion, obstacles[slot].rotation.reshape(-1))
                for data in self._datas:
                    data.mocap_quat[mocap] = quaternion
            else:
                self._datas[0].mocap_pos[mocap] = PARKED_POSITION

    def place(self, time: float) -> None:
        """Put the physics' mocap bodies of the obstacles where they are at ``time`` s."""
        if self.obstacles:
            # One compiled call: numpy's fancy indexing cost more than a physics step's share.
            _PLACE_OBSTACLES(self._mocap_pos, self._active_mocap, self._centers,
                             self._velocities, time - self._time)

    def at(self, time: float) -> List[Ellipsoid]:
        """Return the obstacles with their centres at ``time`` s, in base_link."""
        elapsed = time - self._time
        return [Ellipsoid(center=o.center + o.velocity * elapsed, semi_axes=o.semi_axes,
                          rotation=o.rotation, velocity=o.velocity, name=o.name)
                for o in self.obstacles]
