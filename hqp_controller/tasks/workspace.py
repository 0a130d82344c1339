"""The ``workspace`` task: keep tool0 in a box (Eq. 3.9)."""

from typing import Any

from hqp_controller.tasks.base import Rows, Task, TickState
from hqp_controller.validation import positive
import numpy as np


def workspace_box(position: np.ndarray, jacobian: np.ndarray, p_min: np.ndarray,
                  p_max: np.ndarray, kappa: float, dt: float) -> Rows:
    """Keep the controlled point in a box (Eq. 3.9).

    kappa / dt (p_min - p_e) <= J_v qd <= kappa / dt (p_max - p_e).

    Args:
        position: (3,) controlled point p_e, m.
        jacobian: (3, n) its linear Jacobian J_v, m/rad.
        p_min: (3,) lower corner of the box, m.
        p_max: (3,) upper corner of the box, m.
        kappa: gain in (0, 1].
        dt: control period, s.
    """
    p_min, p_max = np.asarray(p_min, dtype=float), np.asarray(p_max, dtype=float)
    if p_min.shape != (3,) or p_max.shape != (3,) or np.any(p_min >= p_max):
        raise ValueError(f'workspace box needs p_min < p_max (3,), got {p_min}, {p_max}')
    gain = positive(kappa, 'kappa') / positive(dt, 'dt')
    return Rows(jacobian.copy(), gain * (p_min - position), gain * (p_max - position), 'workspace')


class WorkspaceTask(Task):
    """Keep tool0 in a box (Eq. 3.9)."""

    type_name = 'workspace'
    defaults = {'name': None, 'p_min': None, 'p_max': None, 'kappa': None}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        if self.params['p_min'] is None or self.params['p_max'] is None:
            raise ValueError('workspace: p_min and p_max (3 numbers each, m) are required')
        self.p_min = np.asarray(self.params['p_min'], dtype=float)
        self.p_max = np.asarray(self.params['p_max'], dtype=float)

    def rows(self, state: TickState) -> Rows:
        """Return the box rows of tool0."""
        kin = state.kinematics
        return workspace_box(kin.tool_position, kin.tool_jacobian, self.p_min, self.p_max,
                             self._kappa(state), state.dt)
