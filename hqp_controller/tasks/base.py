"""What every task shares: its rows, its view of a tick, its base class, the braking bound.

A task turns a ``TickState`` into ``Rows`` lower <= A qd <= upper every tick; the stack
concatenates the rows of the tasks of one level into one solver level. The decision variable is
the joint velocity qd (n,) rad/s; rows with lower == upper are equalities (J qd = e', Eq. 3.1).
The braking bound (``Braking``, ``avoidance_lower``) and the capsule margins serve every
avoidance family: the obstacles, the environment, the orientation cone.
"""

from dataclasses import dataclass
import math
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


#: Share of a row's best-case deceleration (all joints at their acceleration bound, Eq. 3.7)
#: that the braking bound plans with: half of it is the peak the linear part of the bound may
#: ask, and half of that is left to the other rows binding at the same time.
BRAKING_SHARE = 0.25
#: Floor of the planned deceleration, m/s^2, for rows that barely move their point.
MIN_DECELERATION = 0.5


@dataclass(frozen=True)
class Braking:
    """What keeps avoidance rows meetable under the acceleration bounds of the top level.

    The thesis's row (Eqs. 3.11-3.12) lets the clearance x = d - d_0 close at kappa / dt x, a
    speed that can need more deceleration than Eq. 3.7 allows, and it acts on a state that is
    ``latency`` old. With braking, the closing speed allowed is also at most the speed v from
    which a deceleration a stops within x after a reaction time L: v L + v^2 / (2 a) <= x, i.e.
    v = sqrt((a L)^2 + 2 a x) - a L, with a = ``BRAKING_SHARE`` times the row's best-case
    deceleration sum_i |(n^T J)_i| qdd_max_i and L = ``reaction_time``. A row turns on (finite
    bound) once x <= max(activation, v_r L + v_r^2 / (2 a)) + safety_distance, v_r being the
    fastest closing speed reachable next tick, so that braking never starts too late.

    Attributes:
        qd_previous: (n,) previous command, rad/s (this tick's closing speeds).
        qdd_max: (n,) joint acceleration bounds, rad/s^2.
        dt: control period, s.
        latency: worst age of the joint state the command is computed from plus the command's
            delay to the joints, s.
        safety_distance: clearance kept between surfaces, m.
    """

    qd_previous: np.ndarray
    qdd_max: np.ndarray
    dt: float
    latency: float
    safety_distance: float

    @property
    def reaction_time(self) -> float:
        """The L of the braking curve, s: e (latency + dt).

        The curve's slope at contact is 1 / L; a loop delayed by latency + dt (the state's age
        and the tick the command is held) settles onto the margin without overshoot only when
        that gain times the delay is at most 1 / e.
        """
        return math.e * (self.latency + self.dt)

    def reach(self, activation: float, speed: float) -> float:
        """Largest clearance, m, at which a row closing at most at ``speed`` m/s can turn on."""
        stopping = speed * self.reaction_time + speed * speed / (2.0 * MIN_DECELERATION)
        return max(activation, stopping) + self.safety_distance


def avoidance_lower(x: np.ndarray, rows: np.ndarray, normal_velocity: np.ndarray,
                    gain: float, activation: float, braking: Optional[Braking]) -> np.ndarray:
    """Lower bounds (m,) of avoidance rows n^T J qd >= ... (Eqs. 3.11-3.12, ``Braking``).

    Args:
        x: (m,) clearances beyond the margins, d - d_0, m.
        rows: (m, n) the rows n^T J, m/rad.
        normal_velocity: (m,) n^T v_o, m/s.
        gain: kappa / dt, 1/s.
        activation: clearance, m, beyond which a row of the thesis is unbounded.
        braking: the braking bound, or None for the thesis's row alone.
    """
    if braking is None:
        lower = normal_velocity - gain * x
        lower[x > activation] = -np.inf
        return lower
    capability = np.abs(rows) @ braking.qdd_max
    deceleration = np.maximum(BRAKING_SHARE * capability, MIN_DECELERATION)
    closing = np.maximum(normal_velocity - rows @ braking.qd_previous, 0.0)
    closing += capability * braking.dt
    reaction = braking.reaction_time
    # Turn-on clearance v_r (L + v_r / (2 a)), then the braking curve's speed at x.
    on = closing * (reaction + closing / (2.0 * deceleration))
    lag = deceleration * reaction
    stopping = np.sqrt(lag * lag + 2.0 * deceleration * np.maximum(x, 0.0)) - lag
    lower = normal_velocity - np.minimum(gain * x, stopping)
    lower[x > np.maximum(on, activation) + braking.safety_distance] = -np.inf
    return lower


def capsule_margins(tool_radius: float, segment_radii: np.ndarray, safety_distance: float,
                    first: int, last: int) -> np.ndarray:
    """Margins (last - first,) m of the capsules tool0 and the segments ``first:last``.

    Each is the capsule's girth (``tool_radius`` for tool0, ``segment_radii`` (S,) m for the
    segments) plus ``safety_distance``. The same every tick of a stack: kept per inputs, a fresh
    (writeable) copy returned.
    """
    key = (tool_radius, safety_distance, first, last, segment_radii.tobytes())
    margins = _MARGINS.get(key)
    if margins is None:
        if len(_MARGINS) >= 64:
            _MARGINS.clear()
        margins = _MARGINS[key] = (np.concatenate(([tool_radius], segment_radii))[first:last]
                                   + safety_distance)
    return margins.copy()


_MARGINS: Dict[tuple, np.ndarray] = {}


def closing_speed_bound(obstacle_velocities: np.ndarray, start_j: np.ndarray,
                        end_j: np.ndarray, braking: Braking) -> float:
    """Upper bound, m/s, of any capsule point's closing speed on any obstacle next tick.

    Args:
        obstacle_velocities: (O, 3) obstacle velocities, m/s, O >= 1.
        start_j: (S, 3, n) linear Jacobians of the capsule starts, m/rad.
        end_j: (S, 3, n) linear Jacobians of the capsule ends, m/rad.
        braking: the braking bound (previous command and acceleration bounds).
    """
    jacobians = np.concatenate((start_j, end_j))
    velocities = jacobians @ braking.qd_previous
    speed = math.sqrt(float(np.max(np.einsum('sk,sk->s', velocities, velocities))))
    columns = np.sqrt(np.einsum('skj,skj->sj', jacobians, jacobians))
    step = float(np.max(columns @ braking.qdd_max)) * braking.dt
    obstacle = obstacle_velocities
    return speed + step + math.sqrt(float(np.max(np.einsum('ok,ok->o', obstacle, obstacle))))
