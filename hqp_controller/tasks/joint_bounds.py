"""The ``safety_bounds`` task: joint acceleration, velocity and position bounds (Eqs. 3.5-3.7).

Intersected in one level, the acceleration bounds hardest: where a softer bound does not meet
the interval the harder ones leave (q outside its limits asks for a return faster than Eq. 3.7
allows), it is clipped into it, so the level is never empty.
"""

from hqp_controller.jit import compiled, entry_point
from hqp_controller.tasks.base import identity, Rows, Task, TickState
from hqp_controller.validation import positive
import numpy as np


def joint_bounds(q: np.ndarray, qd_previous: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                 qd_max: np.ndarray, qdd_max: np.ndarray, kappa: float, dt: float,
                 position: bool = True, velocity: bool = True,
                 acceleration: bool = True) -> Rows:
    """Build the safety bounds level of Eqs. 3.5-3.7 in one pass (as ``safety_bounds`` does).

    Acceleration bounds are the hardest, then velocity, then position, as in
    ``safety_bounds([acceleration, velocity, position])``; this is its per-tick fast path.

    Args:
        q: (n,) joint positions, rad.
        qd_previous: (n,) previous command, rad/s.
        q_min: (n,) lower position limits, rad.
        q_max: (n,) upper position limits, rad.
        qd_max: (n,) speed limits, rad/s.
        qdd_max: (n,) acceleration limits, rad/s^2.
        kappa: gain of Eq. 3.5 in (0, 1].
        dt: control period, s.
        position: include Eq. 3.5.
        velocity: include Eq. 3.6.
        acceleration: include Eq. 3.7.
    """
    if not (position or velocity or acceleration):
        raise ValueError('joint_bounds: enable position, velocity or acceleration')
    dt = positive(dt, 'dt')
    gain = positive(kappa, 'kappa') / dt if position else 0.0
    n = len(q)
    bounds = np.empty((2, n))
    vectors = (_vector(q), _vector(qd_previous)) + _limits(q_min, q_max, qd_max, qdd_max)
    shape = (n,)
    for vector in vectors:
        if vector.shape != shape:
            raise ValueError(f'joint_bounds: every vector must have {n} entries, got '
                             f'{[v.shape for v in vectors]}')
    # The vectors are C-contiguous float64 of n entries: the kernel's machine code directly.
    _JOINT_BOUNDS(*vectors, gain, dt,
                  int(position) + 2 * int(velocity) + 4 * int(acceleration), bounds)
    return Rows(identity(n), bounds[0], bounds[1], 'safety_bounds')


def _limits(q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray,
            qdd_max: np.ndarray) -> tuple:
    """Return the four limit vectors as :func:`_vector` gives them, kept for the same objects.

    A robot's limits are the same arrays tick after tick: their conversion is looked up by
    identity (the inputs are held, so their ids are not reused).
    """
    last = _LAST_LIMITS
    if (last and last[0] is q_min and last[1] is q_max and last[2] is qd_max
            and last[3] is qdd_max):
        return last[4]
    given = (q_min, q_max, qd_max, qdd_max)
    converted = tuple([_vector(v) for v in given])
    if all(c is v for c, v in zip(converted, given)):
        # Only vectors used as they are: a copy would miss later changes in place.
        _LAST_LIMITS[:] = [*given, converted]
    return converted


def _vector(value: np.ndarray) -> np.ndarray:
    """``value`` as a C-contiguous float64 1-D array (itself when it is one already)."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.ndim == 1 \
            and value.flags.c_contiguous:
        return value
    return np.ascontiguousarray(value, dtype=float).reshape(-1)


@compiled('VVVVVVffiM')
def _joint_bounds(q: np.ndarray, qd_previous: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                  qd_max: np.ndarray, qdd_max: np.ndarray, gain: float, dt: float, parts: int,
                  bounds: np.ndarray) -> None:
    """Fill ``bounds`` (2, n) with the lower and upper rows of :func:`joint_bounds`.

    ``parts``: 1 position (Eq. 3.5, ``gain`` = kappa / dt), 2 velocity (3.6), 4 acceleration
    (3.7), summed; each enabled part is clipped into the interval left by the harder ones.
    """
    for i in range(q.size):
        if parts & 4:
            step = qdd_max[i] * dt
            lower = qd_previous[i] - step
            upper = qd_previous[i] + step
        else:
            lower = -np.inf
            upper = np.inf
        if parts & 2:
            lower, upper = min(max(-qd_max[i], lower), upper), min(max(qd_max[i], lower), upper)
        if parts & 1:
            lower, upper = (min(max(gain * (q_min[i] - q[i]), lower), upper),
                            min(max(gain * (q_max[i] - q[i]), lower), upper))
        bounds[0, i] = lower
        bounds[1, i] = upper


class SafetyBoundsTask(Task):
    """Joint acceleration, velocity and position bounds intersected (Eqs. 3.5-3.7)."""

    type_name = 'safety_bounds'
    defaults = {'name': None, 'position': True, 'velocity': True, 'acceleration': True,
                'kappa': None}

    def rows(self, state: TickState) -> Rows:
        """Intersect the enabled bounds, the acceleration ones hardest."""
        robot, params = state.robot, self.params
        rows = joint_bounds(state.kinematics.q, state.qd_previous, robot.q_min,
                            robot.q_max, robot.qd_max, robot.qdd_max, self._kappa(state),
                            state.dt, bool(params['position']), bool(params['velocity']),
                            bool(params['acceleration']))
        rows.name = self.name
        return rows


_JOINT_BOUNDS = entry_point(_joint_bounds)
#: The last limit vectors given to :func:`_limits` and their conversion.
_LAST_LIMITS: list = []
_FLOAT64 = np.dtype(np.float64)
