"""The ``posture`` task: last-level regularisation towards a rest posture (gain 0: damping)."""

import math
from typing import Any

from hqp_controller.tasks.base import identity, Rows, Task, TickState
import numpy as np


def posture(q: np.ndarray, q_reference: np.ndarray, gain: float) -> Rows:
    """Last-level regularisation: qd = gain (q_ref - q) (gain 0: damping, qd = 0).

    A full-rank identity level makes the solution unique and well conditioned whatever the
    rank of the levels above.

    Args:
        q: (n,) joint positions, rad.
        q_reference: (n,) preferred posture, rad.
        gain: 1/s, >= 0.
    """
    gain = float(gain)
    if not gain >= 0.0 or not math.isfinite(gain):
        raise ValueError(f'posture gain must be >= 0, got {gain}')
    return Rows.equality(identity(len(q)), gain * (np.asarray(q_reference) - q), 'posture')


class PostureTask(Task):
    """Last-level regularisation towards a rest posture (gain 0: plain damping).

    qd = gain (q_rest - q) over all joints, ``q_rest`` one value per joint or ``default``, the
    robot description's rest posture; with a ``tolerance`` (rad, a number or one per joint)
    a joint within it of ``q_rest`` is only damped (qd = 0, the least-norm solution the level
    would give anyway) and one beyond it is pulled back to its edge: the arm is left alone in
    mid-range and kept from winding up towards its +-2 pi limits, where a pinned joint blocks
    tracking.
    """

    type_name = 'posture'
    defaults = {'name': None, 'gain': 0.0, 'q_rest': None, 'tolerance': 0.0}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        tolerance = np.asarray(self.params['tolerance'], dtype=float)
        if tolerance.ndim > 1 or not np.all(tolerance >= 0.0) or \
                not np.all(np.isfinite(tolerance)):
            raise ValueError(f'posture: tolerance must be a number of rad >= 0 or one per joint, '
                             f'got {self.params["tolerance"]!r}')
        self.tolerance = tolerance

    def rows(self, state: TickState) -> Rows:
        """Return qd = gain (q_rest - q) over all joints, beyond the tolerance only."""
        q = state.kinematics.q
        rest = self.params['q_rest']
        if rest is None:
            return posture(q, q, float(self.params['gain']))
        if isinstance(rest, str):
            if rest != 'default':
                raise ValueError(f"posture: q_rest must be joint positions or 'default', got "
                                 f'{rest!r}')
            rest = state.robot.description.rest
        rest = np.asarray(rest, dtype=float)
        if rest.shape != q.shape or self.tolerance.size not in (1, q.size):
            raise ValueError(f'posture: q_rest and tolerance need one value per joint '
                             f'({q.size}), got {self.params["q_rest"]!r} and '
                             f'{self.params["tolerance"]!r}')
        error = rest - q
        excess = np.sign(error) * np.maximum(np.abs(error) - self.tolerance, 0.0)
        return posture(q, q + excess, float(self.params['gain']))
