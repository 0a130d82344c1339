"""The ``reference`` task: tracking of a target (Eq. 3.4) or attraction to a goal (Eqs. 4.2-4.5).

The last task of a stack: tool0's three position rows as an equality; while the controller
follows a detour (a ``JointTarget``), one row per joint instead.
"""

from typing import Any, Optional

from hqp_controller.fields import attractive_field, ATTRACTOR_SHAPES, cylindrical_error
from hqp_controller.targets import Goal, JointTarget
from hqp_controller.tasks.base import Rows, Task, TickState
from hqp_controller.validation import positive
import numpy as np

#: The ``attractor_frame`` values of the reference task.
ATTRACTOR_FRAMES = ('cartesian', 'cylindrical')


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
    half = 0.5 * positive(gain, 'tracking gain')
    # On Python floats: the same operations in the same order as on the arrays, without the
    # cost of a numpy call per operation on three entries.
    desired = [v + half * (t - p) for v, t, p in zip(_point(target_velocity), _point(target),
                                                     _point(position))]
    return Rows(np.asarray(jacobian, dtype=float), np.array(desired), np.array(desired),
                'tracking')


def _point(value: np.ndarray) -> list:
    """``value`` (3,) as three Python floats (raises unless it has three entries)."""
    return np.asarray(value, dtype=float).reshape(3).tolist()


def goal_attractor(position: np.ndarray, jacobian: np.ndarray, goal: np.ndarray, gain: float,
                   shape: str = 'combined', radius: float = 1.0,
                   error: Optional[np.ndarray] = None) -> Rows:
    """Goal attraction as an equality task J_v qd = f_a (Eqs. 4.1, 4.4, 4.5).

    ``error`` (3,) m replaces e = p_goal - p_e (e.g. ``fields.cylindrical_error``).
    """
    if error is None:
        error = np.asarray(goal, dtype=float) - position
    force = attractive_field(error, gain, shape, radius)
    return Rows.equality(jacobian, force, 'attractor')


def joint_tracking(q: np.ndarray, target: JointTarget, gain: float) -> Rows:
    """Track a joint-space reference (beyond the thesis): qd = qd_t + K_q (q_t - q).

    Eq. 3.4's law in joint space, for the detour's path (``hqp_controller.detour``); the
    identity rows leave no freedom below them, so a detour is followed as planned wherever the
    levels above allow it.

    Args:
        q: (n,) measured joint positions, rad.
        target: the reference q_t (n,) rad and qd_t (n,) rad/s.
        gain: K_q, 1/s.
    """
    gain = positive(gain, 'joint tracking gain')
    if target.q.shape != q.shape:
        raise ValueError(f'a joint target of {target.q.size} joints for a {q.size}-joint arm')
    return Rows.equality(np.eye(q.size), target.qd + gain * (target.q - q), 'joint_tracking')


class ReferenceTask(Task):
    """The last task: tracking of a ``Target`` (Eq. 3.4) or attraction to a ``Goal`` (4.2-4.5).

    ``mode`` ``auto`` follows the reference's type; ``tracking`` or ``attractor`` force one law
    (a ``Goal`` is tracked as a still target; a ``Target`` attracts to its position).

    ``attractor_frame`` ``cylindrical`` (beyond the thesis; default ``cartesian``, Eq. 4.2)
    attracts along ``fields.cylindrical_error``: around the base column, not through it, to a
    goal on the other side of the arm; the way round, once chosen, is kept for that goal (``reset``
    forgets it).

    A ``JointTarget`` (a detour) is tracked in joint space at ``joint_gain`` (1/s).
    """

    type_name = 'reference'
    defaults = {'name': None, 'mode': 'auto', 'tracking_gain': 10.0, 'attractor_gain': 1.0,
                'attractor_shape': 'combined', 'attractor_radius': 0.3,
                'attractor_frame': 'cartesian', 'joint_gain': 2.0}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        if self.params['mode'] not in ('auto', 'tracking', 'attractor'):
            mode = self.params['mode']
            raise ValueError(f'reference mode must be auto, tracking or attractor, got {mode!r}')
        if self.params['attractor_shape'] not in ATTRACTOR_SHAPES:
            raise ValueError(f'attractor_shape must be one of {ATTRACTOR_SHAPES}')
        if self.params['attractor_frame'] not in ATTRACTOR_FRAMES:
            frame = self.params['attractor_frame']
            raise ValueError(f'attractor_frame must be one of {ATTRACTOR_FRAMES}, got {frame!r}')
        self._turn = 0.0
        self._goal: Optional[np.ndarray] = None

    @property
    def turn(self) -> float:
        """The way round the base axis kept for the goal: the sign of its last turn, 0 if none."""
        return self._turn

    def reset(self) -> None:
        """Forget the way round of the cylindrical attractor."""
        self._turn = 0.0
        self._goal = None

    def rows(self, state: TickState) -> Rows:
        """Return the three tool0 rows, or none without a reference."""
        kin, params, target = state.kinematics, self.params, state.target
        if target is None:
            return Rows.empty(kin.q.size, self.name)
        if isinstance(target, JointTarget):
            rows = joint_tracking(kin.q, target, float(params['joint_gain']))
            rows.name = self.name
            return rows
        mode = params['mode']
        attract = mode == 'attractor' or (mode == 'auto' and isinstance(target, Goal))
        if attract:
            error = None
            if params['attractor_frame'] == 'cylindrical':
                if self._goal is None or np.abs(target.position - self._goal).max() > 1e-3:
                    self._goal, self._turn = target.position.copy(), 0.0
                error, self._turn = cylindrical_error(kin.tool_position, target.position,
                                                      self._turn)
            rows = goal_attractor(kin.tool_position, kin.tool_jacobian, target.position,
                                  float(params['attractor_gain']), params['attractor_shape'],
                                  float(params['attractor_radius']), error)
        else:
            velocity = getattr(target, 'velocity', np.zeros(3))
            rows = trajectory_tracking(kin.tool_position, kin.tool_jacobian,
                                       target.position, velocity,
                                       float(params['tracking_gain']))
        rows.name = self.name
        return rows
