"""Which obstacles can touch the arm first: a cheap, conservative order by distance to the arm.

The controller's stack holds at most so many obstacles (``MAX_CONTROLLER_OBSTACLES`` of the
input checks); these functions pick the nearest ones to the arm's points.
"""

from typing import Sequence

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import UR10Model
import numpy as np


def arm_points(robot: UR10Model, q: np.ndarray) -> np.ndarray:
    """Return the segment end points and tool0 of the arm at ``q`` (6,) rad, (11, 3) m."""
    kinematics = robot.forward(q)
    return np.vstack([kinematics.segment_starts, kinematics.segment_ends,
                      kinematics.tool_position[None, :]])


def nearest_obstacles(obstacles: Sequence[Ellipsoid], points: np.ndarray, count: int,
                      arrays: tuple[np.ndarray, np.ndarray] | None = None) -> list[Ellipsoid]:
    """Return the ``count`` obstacles nearest to the robot, in their given order.

    Args:
        obstacles: the candidates.
        points: (n, 3) points of the arm (joint origins, tool0), m; the distance of an obstacle
            is that of its centre to the nearest point less its largest semi-axis, a cheap and
            conservative order of which obstacles can touch the arm first.
        count: how many to keep.
        arrays: ``obstacle_arrays(obstacles)``, when already known.
    """
    if len(obstacles) <= count:
        return list(obstacles)
    centers, sizes = arrays if arrays is not None else obstacle_arrays(obstacles)
    gaps = np.min(np.linalg.norm(centers[:, None, :] - points[None, :, :], axis=2), axis=1)
    keep = np.sort(np.argsort(gaps - sizes, kind='stable')[:count])
    return [obstacles[i] for i in keep]


def obstacle_arrays(obstacles: Sequence[Ellipsoid]) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 3) m and largest semi-axes (n,) m of ``obstacles``."""
    return (np.array([o.center for o in obstacles]).reshape(-1, 3),
            np.array([o.bounding_radius for o in obstacles], dtype=float))
