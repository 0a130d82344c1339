"""One definition of each end-of-run metric, shared by ``hqp-dmp run`` and ``hqp-dmp report``.

The two used to disagree on the goal error (0.000458 m against 0.000424 m for avoid_vortex):
``run`` measured MuJoCo's tool0 at the last sim step (14.00 s), whose joint state is never
published, and ``report`` the controller's last ``/hqp/end_effector`` feedback, computed from the
joint state before the last one (13.98 s); the arm still creeps at 1.7 mm/s there. Both now
measure tool0 at the *last published joint state*, which the run's monitor and the recording
both hold, with the same forward kinematics: the numbers are equal, and each output prints the
definition next to the number (:data:`DEFINITIONS`).
"""

from functools import lru_cache
from typing import Sequence

from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import DEFAULT_ROBOT, RobotDescription
import numpy as np

DEFINITIONS = {
    'goal_error_m': 'tool0 (forward kinematics of the last /joint_states) to the last /goal',
    'min_clearance_m': 'least /sim/clearance (MuJoCo ground truth, robot to obstacles)',
}


@lru_cache(maxsize=None)
def _model(robot: str | RobotDescription) -> RobotModel:
    # Loading the URDF is slow next to a metric (docs/measurements.md): once per process and
    # robot.
    return RobotModel(robot)


def tool0_position(q: Sequence[float],
                   robot: str | RobotDescription = DEFAULT_ROBOT) -> np.ndarray:
    """Return the tool's position (3,) m in base_link at joint positions ``q`` (n,) rad."""
    return _model(robot).tool_position(np.asarray(q, float))


def goal_error(last_q: Sequence[float] | None, goal: Sequence[float] | None,
               robot: str | RobotDescription = DEFAULT_ROBOT) -> float | None:
    """Return the goal error (see :data:`DEFINITIONS`), m; ``None`` without a state or a goal.

    Args:
        last_q: (n,) rad, the last published joint positions, in the robot's joint order.
        goal: (3,) m in base_link, the last goal.
        robot: the arm (a name or description).
    """
    if last_q is None or goal is None:
        return None
    return float(np.linalg.norm(tool0_position(last_q, robot) - np.asarray(goal, float)))


def min_clearance(clearance: Sequence[float]) -> float | None:
    """Return the least clearance (see :data:`DEFINITIONS`), m; ``None`` without samples."""
    values = np.asarray(clearance, float)
    return float(np.min(values)) if values.size else None
