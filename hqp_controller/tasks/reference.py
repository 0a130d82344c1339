"""The ``reference`` task: tracking of a target (Eq. 3.4) or attraction to a goal (Eqs. 4.2-4.5).

The last task of a stack: tool0's three position rows as an equality.
"""

from typing import Any

from hqp_controller.fields import attractive_field, ATTRACTOR_SHAPES
from hqp_controller.targets import Goal
from hqp_controller.tasks.base import Rows, Task, TickState
from hqp_controller.validation import positive
import numpy as np


def trajectory_tracking(position: np.ndarray, jacobian: np.ndarray, target: np.ndarray,
                        target_velocity: np.ndarray, gain: float) -> Rows:
    """Track a moving target (Eq. 3.4): J_v qd = p_t' + K_t / 2 (p_t - p_e).

    The 1/2 comes from differentiating the squared error of Eq. 3.3 as the thesis does.

    Args:
        position: (3,) controlled point p_e, m.
        jacobian: (3, n) its linear Jacobian J_v, m/rad.
        target: (3,) target position p_t, m.
        target_velocity: (3,) target velocity p_t', m/s.
        gain: K_t, 1/s.
    """
    gain = positive(gain, 'tracking gain')
    desired = np.asarray(target_velocity, dtype=float) + 0.5 * gain * (target - position)
    return Rows.equality(jacobian, desired, 'tracking')


def goal_attractor(position: np.ndarray, jacobian: np.ndarray, goal: np.ndarray, gain: float,
                   shape: str = 'combined', radius: float = 1.0) -> Rows:
    """Goal attraction as an equality task J_v qd = f_a (Eqs. 4.1, 4.4, 4.5)."""
    force = attractive_field(np.asarray(goal, dtype=float) - position, gain, shape, radius)
    return Rows.equality(jacobian, force, 'attractor')


class ReferenceTask(Task):
    """The last task: tracking of a ``Target`` (Eq. 3.4) or attraction to a ``Goal`` (4.2-4.5).

    ``mode`` ``auto`` follows the reference's type; ``tracking`` or ``attractor`` force one law
    (a ``Goal`` is tracked as a still target; a ``Target`` attracts to its position).
    """

    type_name = 'reference'
    defaults = {'name': None, 'mode': 'auto', 'tracking_gain': 10.0, 'attractor_gain': 1.0,
                'attractor_shape': 'combined', 'attractor_radius': 0.3}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        if self.params['mode'] not in ('auto', 'tracking', 'attractor'):
            mode = self.params['mode']
            raise ValueError(f'reference mode must be auto, tracking or attractor, got {mode!r}')
        if self.params['attractor_shape'] not in ATTRACTOR_SHAPES:
            raise ValueError(f'attractor_shape must be one of {ATTRACTOR_SHAPES}')

    def rows(self, state: TickState) -> Rows:
        """Return the three tool0 rows, or none without a reference."""
        kin, params, target = state.kinematics, self.params, state.target
        if target is None:
            return Rows.empty(kin.q.size, self.name)
        mode = params['mode']
        attract = mode == 'attractor' or (mode == 'auto' and isinstance(target, Goal))
        if attract:
            rows = goal_attractor(kin.tool_position, kin.tool_jacobian, target.position,
                                  float(params['attractor_gain']), params['attractor_shape'],
                                  float(params['attractor_radius']))
        else:
            velocity = getattr(target, 'velocity', np.zeros(3))
            rows = trajectory_tracking(kin.tool_position, kin.tool_jacobian,
                                       target.position, velocity,
                                       float(params['tracking_gain']))
        rows.name = self.name
        return rows
