"""The controller's configuration and per-tick results (``hqp_controller.controller``)."""

from dataclasses import dataclass, field, fields as dataclass_fields
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from hqp_controller.robot_description import DEFAULT_ROBOT, RobotDescription
import numpy as np

SAFE_EXITS = ('zero', 'predict', 'hold')


@dataclass
class ControllerConfig:
    """Parameters of the controller.

    Attributes:
        stack: a preset name of ``config/stacks`` (``table_4_3``, ``table_4_4``,
            ``collision_avoidance``, ``goal_attractor``), a YAML path or a stack mapping.
        rate: control rate, Hz (dt = 1 / rate).
        kappa: default gain of the inequality tasks (Eqs. 3.5, 3.9, 3.11), in (0, 1].
        safe_exit: policy when the solver does not converge: ``zero`` (Alg. 3's first variant;
            the guard turns the jump to zero into the fastest deceleration Eq. 3.7 allows),
            ``predict`` (qd_{t-1} + (qd_{t-1} - qd_{t-2}) bounded by Eq. 3.7) or ``hold``
            (qd_{t-1}).
        max_iterations: active-search iterations before the safe exit.
        safe_exit_ticks: consecutive safe exits after which the ``zero`` exit is used whatever
            ``safe_exit`` says, until the solver converges again. Alg. 3's ``predict`` and
            ``hold`` bridge a tick or two; repeated for seconds they would keep the arm moving
            blind, with the bounds of the stack (joint limits, obstacles) no longer enforced.
        robot: the arm: a shipped robot's name (``ur10``, ``ur5``, ``ur3``, ``panda``), a
            URDF path (with ``tool_frame``) or a description; see
            ``hqp_controller.robot_description``.
        tool_frame: the controlled frame; None: the robot's default (``tool0`` on the URs).
        q_min: (n,) joint position limits override, rad (None: the URDF's).
        q_max: (n,) joint position limits override, rad.
        qd_max: (n,) joint speed limits override, rad/s (None: the description's).
        qdd_max: (n,) joint acceleration limits override, rad/s^2 (None: the description's,
            ``DEFAULT_ACCELERATION_LIMIT``).
        task_parameters: per task type or field kind, parameters replacing the preset's, e.g.
            ``{'stream': {'danger_distance': 0.2}, 'reference': {'tracking_gain': 5.0}}``.
    """

    stack: Union[str, Mapping[str, Any]] = 'table_4_4'
    rate: float = 100.0
    kappa: float = 0.2
    safe_exit: str = 'predict'
    max_iterations: int = 100
    safe_exit_ticks: int = 10
    robot: Union[str, RobotDescription] = DEFAULT_ROBOT
    tool_frame: Optional[str] = None
    q_min: Optional[Sequence[float]] = None
    q_max: Optional[Sequence[float]] = None
    qd_max: Optional[Sequence[float]] = None
    qdd_max: Optional[Sequence[float]] = None
    task_parameters: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f'rate must be > 0 Hz, got {self.rate}')
        if not 0.0 < self.kappa <= 1.0:
            raise ValueError(f'kappa must be in (0, 1], got {self.kappa}')
        if self.safe_exit not in SAFE_EXITS:
            raise ValueError(f'safe_exit must be one of {SAFE_EXITS}, got {self.safe_exit!r}')
        if int(self.max_iterations) < 1:
            raise ValueError(f'max_iterations must be >= 1, got {self.max_iterations}')
        if int(self.safe_exit_ticks) < 1:
            raise ValueError(f'safe_exit_ticks must be >= 1, got {self.safe_exit_ticks}')

    @property
    def dt(self) -> float:
        """Control period, s."""
        return 1.0 / self.rate

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'ControllerConfig':
        """Build from a plain mapping (e.g. node parameters), rejecting unknown keys."""
        known = {f.name for f in dataclass_fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f'unknown controller parameter(s) {unknown}; known: {sorted(known)}')
        return cls(**dict(values))


@dataclass(frozen=True)
class EndEffector:
    """tool0 pose at the measured q.

    Attributes:
        position: (3,) in base_link, m.
        orientation: (4,) unit quaternion x, y, z, w.
    """

    position: np.ndarray
    orientation: np.ndarray


@dataclass
class ControlOutput:
    """One tick's result.

    Attributes:
        command: (n,) joint velocities, rad/s, UR driver order.
        diagnostics: plain dict of numbers and strings (see ``Controller.step``).
        end_effector: tool0 pose at the measured q.
    """

    command: np.ndarray
    diagnostics: Dict[str, Any]
    end_effector: EndEffector


@dataclass
class Solve:
    """What one tick's solve gave: the solution (None without one) and what bound it.

    Attributes:
        solution: (n,) joint velocities, rad/s, or None (the rows or the solver failed).
        converged: whether the active search converged.
        iterations: active-search iterations.
        time: solver wall time, s.
        binding: sources (obstacle ``ns/id``, ``environment/<shape>``) of the active avoidance
            rows, one per row.
        limits: other limits acting (``joint_limits``, ``field/<name>``).
    """

    solution: Optional[np.ndarray] = None
    converged: bool = False
    iterations: int = 0
    time: float = 0.0
    binding: List[str] = field(default_factory=list)
    limits: List[str] = field(default_factory=list)
