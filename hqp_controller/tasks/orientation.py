"""Orientation of the tool in the stack: an orientation task, a 6-D pose task and a cone limit.

Beyond the thesis, which controls tool0's position only (Eq. 3.4). With the tool's orientation
R (3, 3) in base_link and its angular velocity omega = J_w qd (J_w (3, n), the angular rows of
the frame Jacobian in base_link axes):

* orientation task (an equality, at its own level or beside the position task): the error is
  the rotation vector e_R = log(R_t R^T) (``rotations.rotation_error``), and the task asks
  J_w qd = omega_t + K / 2 e_R, the analogue of Eq. 3.4 (a first-order decay of the error).
* pose task: the three rows of Eq. 3.4 and the three orientation rows in one 6-D equality.
* cone limit (an inequality, Eq. 3.11's form): keep a tool axis a (tool frame) within
  ``half_angle`` of a base_link direction d. With u = R a and theta = acos(d . u), the angle
  moves as d theta / dt = -n^T J_w qd, n = (u x d) / |u x d|; the row
  n^T J_w qd >= -kappa / dt (theta_max - theta) lets theta approach its bound by at most the
  fraction kappa of the remaining margin per tick, as Eq. 3.11 does for a distance. The row is
  unbounded (-inf) while theta is farther than ``activation`` from the limit. With ``braking``
  (the default) the closing rate is also bounded by what the acceleration bounds can stop
  within the margin after the latency, and the row turns on early enough for that: the braking
  bound of the avoidance rows (``collision_avoidance.Braking``) with the angle margin for the
  clearance.

The reference orientation is the tracked target's (``Target.orientation``, from
``/dmp/target``), or a fixed quaternion of the task's parameters. Without either (a position
target, or the controller holding position), the task holds the orientation the tool had when
it lost its reference.
"""

import math
from typing import Any, Optional

from hqp_controller import rotations
from hqp_controller.tasks.base import LATENCY, Rows, Task, TickState
from hqp_controller.tasks.collision_avoidance import (avoidance_lower, Braking, braking_of,
                                                      check_latency)
from hqp_controller.tasks.reference import ReferenceTask
import numpy as np
import pinocchio as pin


def angular_jacobian(robot: Any, q: np.ndarray) -> np.ndarray:
    """Return the (3, n) angular Jacobian of the tool frame in base_link axes, rad/s per rad/s.

    From the robot's Pinocchio model (``robot.model``, ``robot.data``); the tool frame is
    ``robot.tool_frame`` where the model has one, else tool0.

    Args:
        robot: the model (``UR10Model``).
        q: (n,) joint positions, rad.
    """
    frame = robot.tool_frame_id
    jacobian = pin.computeFrameJacobian(robot.model, robot.data, np.asarray(q, dtype=float),
                                        frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return jacobian[3:].copy()


def orientation_tracking(rotation: np.ndarray, jacobian: np.ndarray, target: np.ndarray,
                         angular_velocity: np.ndarray, gain: float) -> Rows:
    """Orientation rows J_w qd = omega_t + K / 2 log(R_t R^T) (module docstring).

    Args:
        rotation: (3, 3) tool orientation R in base_link.
        jacobian: (3, n) angular Jacobian J_w.
        target: (3, 3) target orientation R_t.
        angular_velocity: (3,) omega_t, rad/s in base_link.
        gain: K, 1/s (the tracking gain of Eq. 3.4).
    """
    if not (math.isfinite(gain) and gain > 0.0):
        raise ValueError(f'orientation gain must be a finite number > 0, got {gain}')
    desired = np.asarray(angular_velocity, dtype=float) + 0.5 * gain * \
        rotations.rotation_error(target, rotation)
    return Rows.equality(jacobian, desired, 'orientation')


def cone_limit(rotation: np.ndarray, jacobian: np.ndarray, axis: np.ndarray,
               direction: np.ndarray, half_angle: float, kappa: float, dt: float,
               activation: float, braking: Optional[Braking] = None) -> Rows:
    """One row keeping the tool axis within a cone about ``direction`` (module docstring).

    Args:
        rotation: (3, 3) tool orientation R in base_link.
        jacobian: (3, n) angular Jacobian J_w.
        axis: (3,) unit tool axis a in the tool frame.
        direction: (3,) unit cone axis d in base_link.
        half_angle: theta_max, rad.
        kappa: gain in (0, 1] (Eq. 3.11's).
        dt: control period, s.
        activation: the row binds within this angle of the limit, rad.
        braking: the braking bound (its ``safety_distance`` in rad), or None for the damped
            row alone.

    Returns:
        One row ``lower <= n^T J_w qd`` (upper +inf); lower -inf while inactive.
    """
    u = rotation @ axis
    cross = np.cross(u, direction)
    sine = float(np.linalg.norm(cross))
    theta = math.atan2(sine, float(u @ direction))
    row = np.zeros((1, jacobian.shape[1]))
    lower = np.array([-np.inf])
    if sine > 1e-9:
        row[0] = (cross / sine) @ jacobian
        lower = avoidance_lower(np.array([half_angle - theta]), row, np.zeros(1), kappa / dt,
                                activation, braking)
    return Rows(row, lower, np.array([np.inf]), 'orientation_cone')


def cone_angle(rotation: np.ndarray, axis: np.ndarray, direction: np.ndarray) -> float:
    """Return the angle (rad) between the tool axis ``axis`` (tool frame) and ``direction``."""
    u = rotation @ axis
    return math.atan2(float(np.linalg.norm(np.cross(u, direction))), float(u @ direction))


def _unit(value: Any, what: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(array)) if array.shape == (3,) else 0.0
    if not (math.isfinite(norm) and norm > 1e-9):
        raise ValueError(f'{what} must be a non-zero 3-vector, got {value!r}')
    return array / norm


class OrientationTask(Task):
    """Track the tool's orientation: the target's, a fixed one, or the one held (module doc).

    Parameters: ``gain`` (K, 1/s), ``orientation`` (a fixed quaternion x, y, z, w overriding the
    target's, or None).
    """

    type_name = 'orientation'
    defaults = {'name': None, 'gain': 10.0, 'orientation': None}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        gain = self.params['gain']
        if not (isinstance(gain, (int, float)) and math.isfinite(gain) and gain > 0.0):
            raise ValueError(f'orientation: gain must be a number of 1/s > 0, got {gain!r}')
        fixed = self.params['orientation']
        self.fixed = None if fixed is None else rotations.to_matrix(
            rotations.as_quaternion(fixed, 'orientation: orientation'))
        self._held: Optional[np.ndarray] = None
        #: The orientation error of the last tick, rad (NaN before the first).
        self.error = math.nan

    def reset(self) -> None:
        """Forget the orientation held."""
        self._held = None

    def reference(self, state: TickState) -> tuple:
        """Return this tick's (R_t (3, 3), omega_t (3,) rad/s)."""
        target = state.target
        if self.fixed is not None:
            self._held = None
            return self.fixed, np.zeros(3)
        orientation = getattr(target, 'orientation', None)
        if orientation is not None:
            self._held = None
            return rotations.to_matrix(orientation), target.angular_velocity
        if self._held is None:
            self._held = state.kinematics.tool_rotation.copy()
        return self._held, np.zeros(3)

    def rows(self, state: TickState) -> Rows:
        """Return the three orientation rows."""
        kin = state.kinematics
        target, omega = self.reference(state)
        jacobian = angular_jacobian(state.robot, kin.q)
        rows = orientation_tracking(kin.tool_rotation, jacobian, target, omega,
                                    float(self.params['gain']))
        self.error = float(np.linalg.norm(rotations.rotation_error(target, kin.tool_rotation)))
        rows.name = self.name
        return rows


class PoseTask(Task):
    """The 6-D pose task: tool0's position (Eq. 3.4, as ``reference``) and orientation rows.

    Parameters: those of ``reference`` (``tracking_gain`` ...) and ``orientation_gain``,
    ``orientation`` of the orientation task. Without a reference it holds still (no rows).
    """

    type_name = 'pose'
    defaults = {'name': None, 'mode': 'auto', 'tracking_gain': 10.0, 'attractor_gain': 1.0,
                'attractor_shape': 'combined', 'attractor_radius': 0.3,
                'attractor_frame': 'cartesian', 'joint_gain': 2.0, 'orientation_gain': 10.0,
                'orientation': None}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        params = self.params
        self.position = ReferenceTask(**{k: params[k] for k in ReferenceTask.defaults})
        self.orientation = OrientationTask(gain=params['orientation_gain'],
                                           orientation=params['orientation'])

    def reset(self) -> None:
        """Forget the orientation held (and the position task's way round)."""
        self.position.reset()
        self.orientation.reset()

    def rows(self, state: TickState) -> Rows:
        """Return the position rows, then the orientation rows."""
        position = self.position.rows(state)
        if position.size == 0:
            return Rows.empty(position.A.shape[1], self.name)
        rows = Rows.concatenate([position, self.orientation.rows(state)], self.name)
        return rows


class OrientationConeTask(Task):
    """Keep a tool axis within a cone: e.g. the gripper pointing down within 10 deg.

    Parameters: ``axis`` (tool frame, default z, the UR tool flange's normal), ``direction``
    (base_link, default down), ``half_angle`` and ``activation`` in degrees, ``kappa``,
    ``braking`` and its ``latency`` (s) as for ``collision_avoidance``.
    """

    type_name = 'orientation_cone'
    defaults = {'name': None, 'axis': (0.0, 0.0, 1.0), 'direction': (0.0, 0.0, -1.0),
                'half_angle': 10.0, 'activation': 5.0, 'kappa': None, 'braking': True,
                'latency': LATENCY}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        params = self.params
        self.axis = _unit(params['axis'], 'orientation_cone: axis')
        self.direction = _unit(params['direction'], 'orientation_cone: direction')
        for key, high in (('half_angle', 180.0), ('activation', 180.0)):
            value = params[key]
            if not (isinstance(value, (int, float)) and 0.0 < value < high):
                raise ValueError(f'orientation_cone: {key} must be a number of degrees in '
                                 f'(0, {high:g}), got {value!r}')
        check_latency(self.type_name, params['latency'])
        self.half_angle = math.radians(float(params['half_angle']))
        self.activation = math.radians(float(params['activation']))
        #: The tool axis's angle to the cone axis at the last tick, rad.
        self.angle = math.nan

    def rows(self, state: TickState) -> Rows:
        """Return the cone row (unbounded while the axis is far inside the cone)."""
        kin = state.kinematics
        self.angle = cone_angle(kin.tool_rotation, self.axis, self.direction)
        braking = braking_of(state, self.params, 0.0)
        if braking is None and self.angle <= self.half_angle - self.activation:
            return Rows(np.zeros((1, kin.q.size)), np.array([-np.inf]), np.array([np.inf]),
                        self.name)
        rows = cone_limit(kin.tool_rotation, angular_jacobian(state.robot, kin.q), self.axis,
                          self.direction, self.half_angle, self._kappa(state), state.dt,
                          self.activation, braking)
        rows.name = self.name
        return rows


def uses_orientation(stack: Any) -> bool:
    """Whether a ``Stack`` has a task that follows the target's orientation."""
    return any(isinstance(task, (OrientationTask, PoseTask))
               for level in stack.levels for task in level.tasks)
