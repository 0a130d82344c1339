"""One definition of each end-of-run metric, shared by ``hqp-dmp run`` and ``hqp-dmp report``.

The two used to disagree on the goal error (0.000458 m against 0.000424 m for avoid_vortex):
``run`` measured MuJoCo's tool0 at the last sim step (14.00 s), whose joint state is never
published, and ``report`` the controller's last ``/hqp/end_effector`` feedback, computed from the
joint state before the last one (13.98 s); the arm still creeps at 1.7 mm/s there. Both now
measure tool0 at the *last published joint state*, which the run's monitor and the recording
both hold, with the same forward kinematics: the numbers are equal, and each output prints the
definition next to the number (:data:`DEFINITIONS`).
"""

from typing import Sequence

from hqp_controller.robot import UR10Model
import numpy as np

DEFINITIONS = {
    'goal_error_m': 'tool0 (forward kinematics of the last /joint_states) to the last /goal',
    'min_clearance_m': 'least /sim/clearance (MuJoCo ground truth, robot to obstacles)',
}

_MODEL: list[UR10Model] = []


def _model() -> UR10Model:
    # Loading the URDF is slow next to a metric (docs/measurements.md): once per process.
    if not _MODEL:
        _MODEL.append(UR10Model())
    return _MODEL[0]


def tool0_position(q: Sequence[float]) -> np.ndarray:
    """Return tool0's position (3,) m in base_link at joint positions ``q`` (6,) rad."""
    return _model().tool_position(np.asarray(q, float))


def goal_error(last_q: Sequence[float] | None, goal: Sequence[float] | None) -> float | None:
    """Return the goal error (see :data:`DEFINITIONS`), m; ``None`` without a state or a goal.

    Args:
        last_q: (6,) rad, the last published joint positions, UR driver order.
        goal: (3,) m in base_link, the last goal.
    """
    if last_q is None or goal is None:
        return None
    return float(np.linalg.norm(tool0_position(last_q) - np.asarray(goal, float)))


def min_clearance(clearance: Sequence[float]) -> float | None:
    """Return the least clearance (see :data:`DEFINITIONS`), m; ``None`` without samples."""
    values = np.asarray(clearance, float)
    return float(np.min(values)) if values.size else None
