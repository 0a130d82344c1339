"""What every task shares: its rows, its view of a tick, its base class, the braking bound.

A task turns a ``TickState`` into ``Rows`` lower <= A qd <= upper every tick; the stack
concatenates the rows of the tasks of one level into one solver level. The decision variable is
the joint velocity qd (n,) rad/s; rows with lower == upper are equalities (J qd = e', Eq. 3.1).
The braking bound of the avoidance rows (``Braking``) is with them, in
:mod:`hqp_controller.tasks.collision_avoidance`.
"""

from dataclasses import dataclass
from typing import Any, Dict, Iterable, Optional, Sequence, Union

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import Kinematics, UR10Model
from hqp_controller.targets import Goal, Target
import numpy as np


@dataclass
class Rows:
    """Rows lower <= A qd <= upper of one task.

    Attributes:
        A: (m, n) task Jacobian.
        lower: (m,) lower bounds (-inf for none), in the units of A qd (m/s or rad/s).
        upper: (m,) upper bounds (+inf for none).
        name: task name, used in diagnostics.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    name: str = ''

    @property
    def size(self) -> int:
        """Number of rows."""
        return int(self.A.shape[0])

    @classmethod
    def equality(cls, A: np.ndarray, b: np.ndarray, name: str = '') -> 'Rows':
        """Rows A qd = b."""
        b = np.asarray(b, dtype=float)
        return cls(np.asarray(A, dtype=float), b.copy(), b.copy(), name)

    @classmethod
    def empty(cls, n: int = 6, name: str = '') -> 'Rows':
        """No rows (a task that is not active this tick)."""
        return cls(np.zeros((0, n)), np.zeros(0), np.zeros(0), name)

    @classmethod
    def concatenate(cls, parts: Iterable['Rows'], name: str = '', n: int = 6) -> 'Rows':
        """Stack the rows of ``parts`` into one block."""
        parts = [p for p in parts if p is not None and p.size > 0]
        if not parts:
            return cls.empty(n, name)
        if len(parts) == 1:
            return cls(parts[0].A, parts[0].lower, parts[0].upper, name)
        return cls(np.vstack([p.A for p in parts]), np.concatenate([p.lower for p in parts]),
                   np.concatenate([p.upper for p in parts]), name)


def identity(n: int) -> np.ndarray:
    """Return a fresh (n, n) identity matrix: a copy of a kept one (a fraction of np.eye)."""
    eye = _IDENTITIES.get(n)
    if eye is None:
        eye = _IDENTITIES[n] = np.eye(n)
    return eye.copy()


_IDENTITIES: Dict[int, np.ndarray] = {}


def filled(value: float, *shape: int) -> np.ndarray:
    """Return a fresh C-contiguous float64 array of ``shape`` with every entry ``value``.

    A copy of a kept one: a fraction of ``np.full`` (or ``np.empty`` and ``fill``) per call.
    """
    key = (value, shape)
    template = _FILLED.get(key)
    if template is None:
        if len(_FILLED) >= 64:
            _FILLED.clear()
        template = _FILLED[key] = np.full(shape, value, dtype=float)
    return template.copy()


_FILLED: Dict[tuple, np.ndarray] = {}


#: Default latency of the avoidance rows, s: the oldest joint state the controller node acts on
#: (``state_timeout``, 50 ms) plus one control period until the command reaches the joints
#: (docs/latency_budget.md).
LATENCY = 0.06


@dataclass
class TickState:
    """What the tasks see of one tick.

    Attributes:
        robot: the model (limits).
        kinematics: positions and Jacobians at the measured q.
        qd_previous: (n,) previous command, rad/s.
        target: the reference (tracking target or goal), or None.
        obstacles: ellipsoids in base_link.
        t: time, s.
        dt: control period, s.
        kappa: default gain of the inequality tasks (Eqs. 3.5, 3.9, 3.11), in (0, 1].
        goal: (3,) the movement's goal (``/goal``) while tracking a trajectory towards it, m,
            or None; fields with ``goal: movement`` steer around obstacles towards it.
    """

    robot: UR10Model
    kinematics: Kinematics
    qd_previous: np.ndarray
    target: Optional[Union[Target, Goal]]
    obstacles: Sequence[Ellipsoid]
    t: float
    dt: float
    kappa: float
    goal: Optional[np.ndarray] = None


class Task:
    """Base of the task builders: validated parameters in, ``Rows`` per tick out.

    A family module (``hqp_controller.tasks.<family>``) subclasses it with its ``type_name``
    (the ``type`` of a stack's YAML), its ``defaults`` (every parameter it accepts) and
    ``rows``; ``hqp_controller.tasks.TASK_TYPES`` registers it.

    Attributes:
        name: the task's name in diagnostics (the ``name`` parameter, else ``type_name``).
        params: the parameters, defaults filled in.
        sources: per row of the last ``rows`` call, what an avoidance row keeps the arm from
            (``ns/id`` of an obstacle, ``environment/<shape>``); empty for tasks that avoid
            nothing.
    """

    type_name = ''
    defaults: Dict[str, Any] = {}
    sources: Sequence[str] = ()

    def __init__(self, **params: Any) -> None:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f'task {self.type_name!r}: unknown parameter(s) {unknown}; '
                             f'known: {sorted(self.defaults)}')
        self.params = {**self.defaults, **params}
        self.name = str(self.params.get('name') or self.type_name)

    def rows(self, state: TickState) -> Rows:
        """Return this tick's rows."""
        raise NotImplementedError

    def reset(self) -> None:
        """Forget any state kept between ticks."""

    def _kappa(self, state: TickState) -> float:
        kappa = self.params.get('kappa')
        return state.kappa if kappa is None else float(kappa)
