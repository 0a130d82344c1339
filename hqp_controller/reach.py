"""The UR10's reach: a sphere about the shoulder holding every reachable tool0 (pure kinematics).

Used to refuse unreachable goals and targets (``hqp_dmp_ros.input_checks``) and to keep the DMP's
scaled path inside the arm's workspace (``dmp_generator.generator``).
"""

from functools import lru_cache
from typing import Sequence, Tuple

from hqp_controller.robot import UR10Model
import numpy as np

#: Added to the farthest tool0 distance found, m, so that only points no configuration reaches
#: are refused.
REACH_TOLERANCE = 0.01


@lru_cache(maxsize=1)
def ur10_farthest() -> Tuple[np.ndarray, float]:
    """Centre (3,) m and the largest distance of tool0 from it, m.

    The centre is the shoulder-pan joint origin (on the base axis, whatever the pan angle). The
    distance is found by gradient ascent from a few fixed starts: 1.343 m (the UR10 data sheet
    says 1.3 m from the shoulder).
    """
    robot = UR10Model()
    center = np.array(robot.model.jointPlacements[1].translation, dtype=float)
    rng = np.random.default_rng(0)
    farthest = 0.0
    for q in rng.uniform(robot.q_min, robot.q_max, size=(6, 6)):
        for _ in range(100):
            offset = robot.tool_position(q) - center
            direction = offset / np.linalg.norm(offset)
            q = np.clip(q + robot.tool_jacobian(q).T @ direction, robot.q_min,
                        robot.q_max)
        farthest = max(farthest, float(np.linalg.norm(robot.tool_position(q) - center)))
    return center, farthest


def ur10_reach() -> Tuple[np.ndarray, float]:
    """Centre (3,) m and radius, m, of a sphere in base_link holding every reachable tool0.

    The radius is ``ur10_farthest`` plus ``REACH_TOLERANCE``.
    """
    center, farthest = ur10_farthest()
    return center.copy(), farthest + REACH_TOLERANCE


def check_reachable(position: Sequence[float], what: str) -> None:
    """Refuse a point (3,) m in base_link that no configuration of the UR10 reaches.

    Raises:
        ValueError: naming ``what``, the distance and the reach.
    """
    center, radius = ur10_reach()
    distance = float(np.linalg.norm(np.asarray(position, dtype=float) - center))
    if distance > radius:
        raise ValueError(f'{what} {np.round(position, 3).tolist()} is {distance:.3f} m from the '
                         f'shoulder, beyond the UR10 reach of {radius:.3f} m')
