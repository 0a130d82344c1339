"""An arm's reach: a sphere about the shoulder holding every reachable tool (pure kinematics).

Used to refuse unreachable goals and targets (``hqp_dmp_ros.input_checks``) and to keep the DMP's
scaled path inside the arm's workspace (``dmp_generator.generator``); given the static
environment, ``check_reachable`` also refuses a goal inside it (the pedestal, below the floor),
where no tool can be.
"""

from functools import lru_cache
from typing import Optional, Sequence, Tuple, Union

from hqp_controller.environment import Environment, signed_distance
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import DEFAULT_ROBOT, RobotDescription
import numpy as np

#: Added to the farthest tool0 distance found, m, so that only points no configuration reaches
#: are refused.
REACH_TOLERANCE = 0.01


@lru_cache(maxsize=None)
def ur10_farthest(robot: Union[str, RobotDescription] = DEFAULT_ROBOT
                  ) -> Tuple[np.ndarray, float]:
    """Centre (3,) m and the largest distance of the tool from it, m, of ``robot``.

    The centre is the first joint's origin (on the base axis, whatever its angle). The
    distance is found by gradient ascent from a few fixed starts: 1.343 m for the UR10 (its
    data sheet says 1.3 m from the shoulder).
    """
    model = RobotModel(robot)
    center = np.array(model.model.jointPlacements[1].translation, dtype=float)
    rng = np.random.default_rng(0)
    farthest = 0.0
    for q in rng.uniform(model.q_min, model.q_max, size=(6, model.dof)):
        for _ in range(100):
            offset = model.tool_position(q) - center
            direction = offset / np.linalg.norm(offset)
            q = np.clip(q + model.tool_jacobian(q).T @ direction, model.q_min, model.q_max)
        farthest = max(farthest, float(np.linalg.norm(model.tool_position(q) - center)))
    return center, farthest


def ur10_reach(robot: Union[str, RobotDescription] = DEFAULT_ROBOT) -> Tuple[np.ndarray, float]:
    """Centre (3,) m and radius, m, of a sphere in the base frame holding every reachable tool.

    The radius is ``ur10_farthest`` plus ``REACH_TOLERANCE``; ``robot`` is a robot name or
    description (the UR10 by default).
    """
    center, farthest = ur10_farthest(robot)
    return center.copy(), farthest + REACH_TOLERANCE


def check_reachable(position: Sequence[float], what: str,
                    robot: Union[str, RobotDescription] = DEFAULT_ROBOT,
                    environment: Optional[Environment] = None) -> None:
    """Refuse a point (3,) m in base_link that no configuration of ``robot`` reaches.

    Beyond the reach sphere no tool gets; inside a shape of ``environment`` (if given) neither.

    Raises:
        ValueError: naming ``what``, and the distance and the reach, or the shape and how deep
            inside the point is.
    """
    center, radius = ur10_reach(robot)
    name = robot.name if isinstance(robot, RobotDescription) else robot
    with np.errstate(over='ignore'):  # a point at 1e300 m is merely far: no warning
        distance = float(np.linalg.norm(np.asarray(position, dtype=float) - center))
    if distance > radius:
        raise ValueError(f'{what} {np.round(position, 3).tolist()} is {distance:.3f} m from the '
                         f'shoulder, beyond the {name.upper()} reach of {radius:.3f} m')
    if environment is None:
        return
    point = np.asarray(position, dtype=float)
    for shape in environment.shapes:
        distance, _ = signed_distance(shape, point)
        if distance < 0.0:
            raise ValueError(f'{what} {np.round(point, 3).tolist()} is inside the environment '
                             f'shape {shape.name!r} ({-distance:.3f} m deep): no tool gets there')
