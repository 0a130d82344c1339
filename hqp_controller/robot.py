"""Pinocchio model of an arm: forward kinematics, point and segment Jacobians (thesis ch. 3).

The arm is a ``RobotDescription`` (``hqp_controller.robot_description``: the UR10 by default).
All positions are in its base frame (the URDF's root: ``base_link`` for the URs, after the
identity ``world_joint``), the frame the obstacles and targets are given in. Joint order is the
description's (the UR driver's for the URs).
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Union

from hqp_controller.capsules import LinkSegment
from hqp_controller.chain import chain
from hqp_controller.jit import entry_point
from hqp_controller.robot_description import DEFAULT_ROBOT, load, RobotDescription
import numpy as np
import pinocchio as pin

__all__ = ['ClosestPoint', 'Kinematics', 'LinkSegment', 'RobotModel', 'segment_closest_point',
           'UR10Model']


@dataclass
class Kinematics:
    """Everything the tasks need about one configuration, computed once per tick.

    The control capsules are the tool frame ("tool0", index 0: a segment of length zero)
    followed by the link segments; ``segment_*`` are views of the latter. n is the number of
    joints (6 for the URs, 7 for the Panda).

    Attributes:
        q: (n,) joint positions, rad.
        tool_position: (3,) tool frame position in the base frame, m.
        tool_rotation: (3, 3) tool frame orientation in the base frame.
        tool_jacobian: (3, n) linear Jacobian of the tool frame, m/rad (J_v of Eq. 3.4).
        capsule_starts: (S + 1, 3) end points p1 of the tool and the segments, m.
        capsule_ends: (S + 1, 3) end points p2, m.
        capsule_start_jacobians: (S + 1, 3, n) linear Jacobians of the p1, m/rad.
        capsule_end_jacobians: (S + 1, 3, n) linear Jacobians of the p2, m/rad.
        segment_radii: (S,) link girths, m.
        tool_quaternion: (4,) tool orientation as a unit quaternion ordered x, y, z, w.
    """

    q: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    tool_jacobian: np.ndarray
    capsule_starts: np.ndarray
    capsule_ends: np.ndarray
    capsule_start_jacobians: np.ndarray
    capsule_end_jacobians: np.ndarray
    segment_radii: np.ndarray
    tool_quaternion: np.ndarray

    @property
    def segment_starts(self) -> np.ndarray:
        """Return the (S, 3) segment end points p1 in base_link, m."""
        return self.capsule_starts[1:]

    @property
    def segment_ends(self) -> np.ndarray:
        """Return the (S, 3) segment end points p2 in base_link, m."""
        return self.capsule_ends[1:]

    @property
    def start_jacobians(self) -> np.ndarray:
        """Return the (S, 3, n) linear Jacobians of the p1, m/rad."""
        return self.capsule_start_jacobians[1:]

    @property
    def end_jacobians(self) -> np.ndarray:
        """Return the (S, 3, n) linear Jacobians of the p2, m/rad."""
        return self.capsule_end_jacobians[1:]


# Pinocchio's revolute joint types about a frame axis, by the index of that axis.
_REVOLUTE_AXES = {'JointModelRX': 0, 'JointModelRY': 1, 'JointModelRZ': 2}


_CHAIN = entry_point(chain)


def _reduced_model(description: RobotDescription) -> pin.Model:
    """Pinocchio's model of the URDF with every joint but the described ones locked at 0."""
    model = pin.buildModelFromUrdf(description.urdf_path)
    locked = [model.getJointId(name) for name in model.names[1:]
              if name not in description.joint_names]
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    names = tuple(model.names[1:])
    if names != description.joint_names:
        raise ValueError(f'unexpected joint order in the URDF: {names}')
    return model


class RobotModel:
    """An arm's kinematics from its description; the limits of the description, overridable.

    Args:
        description: the arm, or the name (or URDF path) ``robot_description.load`` takes;
            default the UR10.
        q_min: (n,) lower joint position limits, rad; default the description's (the URDF's).
        q_max: (n,) upper joint position limits, rad; likewise.
        qd_max: (n,) joint speed limits, rad/s (symmetric); default the description's (the
            real UR10's for the UR10, the URDF's otherwise).
        qdd_max: (n,) joint acceleration limits, rad/s^2 (symmetric); default the
            description's (``DEFAULT_ACCELERATION_LIMIT``).
        segments: capsules covering the arm; default the description's.

    Raises:
        ValueError: a limit of the wrong length or inconsistent, or a segment on no frame.
    """

    def __init__(self, description: Union[RobotDescription, str, None] = None,
                 q_min: Optional[Sequence[float]] = None,
                 q_max: Optional[Sequence[float]] = None,
                 qd_max: Optional[Sequence[float]] = None,
                 qdd_max: Optional[Sequence[float]] = None,
                 segments: Optional[Sequence[LinkSegment]] = None) -> None:
        if not isinstance(description, RobotDescription):
            description = load(description or DEFAULT_ROBOT)
        description = description.with_overrides(q_min=q_min, q_max=q_max, qd_max=qd_max,
                                                 qdd_max=qdd_max)
        self.description = description
        self.model = _reduced_model(description)
        self.data = self.model.createData()
        self.dof = description.dof
        self.joint_names = description.joint_names
        self.q_min = np.array(description.q_min)
        self.q_max = np.array(description.q_max)
        self.qd_max = np.array(description.qd_max)
        self.qdd_max = np.array(description.qdd_max)
        if segments is None:
            segments = description.segments
        self.segments = tuple(segments)
        self.segment_names = tuple(s.name for s in self.segments)
        self.segment_radii = np.array([s.radius for s in self.segments])
        self.tool_frame_id = self.model.getFrameId(description.tool_frame)
        rotations, translations, axes = [], [], []
        for joint in range(1, self.model.njoints):
            kind = self.model.joints[joint].shortname()
            if kind not in _REVOLUTE_AXES or self.model.parents[joint] != joint - 1:
                raise ValueError(f'joint {joint} ({kind}) is not a revolute joint of a chain')
            placement = self.model.jointPlacements[joint]
            rotations.append(np.array(placement.rotation))
            translations.append(np.array(placement.translation))
            axes.append(_REVOLUTE_AXES[kind])
        self._joints = np.ascontiguousarray(
            [np.concatenate((r.reshape(-1), t, [axis]))
             for r, t, axis in zip(rotations, translations, axes)], dtype=float)
        # Each point is fixed in the frame of one joint: its joint and its coordinates there.
        joints, starts, ends = [], [], []
        for segment in self.segments:
            frame_id = self.model.getFrameId(segment.frame)
            if frame_id >= self.model.nframes:
                raise ValueError(f'no frame {segment.frame!r} in the {description.name} model')
            frame = self.model.frames[frame_id]
            joints.append(frame.parentJoint)
            starts.append(frame.placement.act(np.array(segment.start, dtype=float)))
            ends.append(frame.placement.act(np.array(segment.end, dtype=float)))
        tool = self.model.frames[self.tool_frame_id]
        self._tool_rotation = np.ascontiguousarray(tool.placement.rotation, dtype=float)
        tool_point = np.array(tool.placement.translation)
        # The capsules' p1 (tool0, then the segments' p1) and then their p2 (tool0 again, then
        # the segments' p2): both halves of the kernel's output are views, no gather needed.
        local = [tool_point] + starts + [tool_point] + ends
        point_joints = [tool.parentJoint] + joints + [tool.parentJoint] + joints
        self._points = np.ascontiguousarray(
            [[j - 1.0, *p] for j, p in zip(point_joints, local)], dtype=float)
        self._capsules = len(self.segments) + 1
        total = len(local)
        self._sizes = (3 * total, 3 * total * self.dof, 9, 4)

    def _check_q(self, q: Sequence[float]) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f'q must be {self.dof} finite joint positions (rad), got {q}')
        return q

    def forward(self, q: Sequence[float]) -> Kinematics:
        """Compute tool and segment positions and Jacobians at ``q`` (n,) rad."""
        if type(q) is np.ndarray and q.dtype == np.float64 and q.ndim == 1:
            q = q.copy()  # the common case, without asarray's conversion overhead
        else:
            q = np.array(q, dtype=float).reshape(-1)
        positions, jacobians, rotation, quaternion = self._sizes
        out = np.empty(positions + jacobians + rotation + quaternion)
        # q is a C-contiguous float64 copy: the kernel's machine code is called directly.
        if q.shape != (self.dof,) or not _CHAIN(q, self._joints, self._points,
                                                self._tool_rotation, out):
            raise ValueError(f'q must be {self.dof} finite joint positions (rad), got {q}')
        points = out[:positions].reshape(-1, 3)
        jacobian = out[positions:positions + jacobians].reshape(-1, 3, self.dof)
        rotation_start = positions + jacobians
        capsules = self._capsules
        return Kinematics(
            q, points[0], out[rotation_start:rotation_start + rotation].reshape(3, 3),
            jacobian[0], points[:capsules], points[capsules:], jacobian[:capsules],
            jacobian[capsules:], self.segment_radii.copy(), out[rotation_start + rotation:])

    def tool_position(self, q: Sequence[float]) -> np.ndarray:
        """Return the tool frame position (3,) m in the base frame at ``q`` (n,) rad."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tool_frame_id].translation.copy()

    def tool_jacobian(self, q: Sequence[float]) -> np.ndarray:
        """Return the (3, n) linear Jacobian of the tool frame, m/rad, at ``q`` (n,) rad."""
        q = self._check_q(q)
        jacobian = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id,
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return jacobian[:3].copy()

    def inverse_position(self, position: Sequence[float], q0: Sequence[float],
                         iterations: int = 200, tolerance: float = 1e-6) -> np.ndarray:
        """Find joint positions placing the tool at ``position`` (3,) m, starting from ``q0`` (n,).

        Damped least squares; used to pick start configurations for scenarios and tests.

        Returns:
            (n,) joint positions, rad.

        Raises:
            ValueError: when the point is not reached within ``tolerance`` m.
        """
        target = np.asarray(position, dtype=float).reshape(3)
        q = self._check_q(q0).copy()
        for _ in range(iterations):
            error = target - self.tool_position(q)
            if np.linalg.norm(error) < tolerance:
                return q
            jacobian = self.tool_jacobian(q)
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-4 * np.eye(3), error)
            q = np.clip(q + step, self.q_min, self.q_max)
        raise ValueError(f'the tool cannot reach {target} from {q0}')


#: The default arm's model: ``UR10Model()`` is ``RobotModel('ur10')``.
UR10Model = RobotModel


@dataclass(frozen=True)
class ClosestPoint:
    """The point of a segment closest to a point p_0, with its velocity map.

    Attributes:
        t: position along the segment in [0, 1] (t_line of Algorithm 2, clamped).
        case: ``'inside'`` (t_line in [0, 1]), ``'before'`` (< 0) or ``'after'`` (> 1).
        point: (3,) p_cl in base_link, m.
        jacobian: (3, 6) dp_cl/dq, m/rad.
        point_jacobian: (3, 3) dp_cl/dp_0, how p_cl moves with the point p_0 (unitless).
    """

    t: float
    case: str
    point: np.ndarray
    jacobian: np.ndarray
    point_jacobian: np.ndarray


def segment_closest_point(p1: np.ndarray, p2: np.ndarray, j1: np.ndarray, j2: np.ndarray,
                          p0: np.ndarray) -> ClosestPoint:
    """Closest point of the segment p1-p2 to p0 and its Jacobian (Algorithm 2, Eq. 3.13).

    p_cl = p1 + t d12 with t = d12^T d10 / |d12|^2 (d12 = p2 - p1, d10 = p0 - p1). Inside the
    segment, differentiating gives

        dp_cl = J1 dq + t (J2 - J1) dq + d12 dt,
        dt = [d10^T (J2 - J1) dq - d12^T J1 dq + d12^T dp0 - 2 t d12^T (J2 - J1) dq] / |d12|^2,

    which is Eq. 3.13 with its printed typos corrected (the printed version repeats the
    d12 d10^T term and drops t (J2 - J1)); test_robot.py checks it by finite differences. Beyond
    the ends the closest point is p1 (t < 0) or p2 (t > 1) and moves with J1 or J2.

    Args:
        p1: (3,) segment start, m.
        p2: (3,) segment end, m.
        j1: (3, 6) linear Jacobian of p1, m/rad.
        j2: (3, 6) linear Jacobian of p2, m/rad.
        p0: (3,) the point, m (an obstacle centre or closest surface point).

    Returns:
        The closest point, its case and its Jacobians.
    """
    d12 = p2 - p1
    length2 = float(d12 @ d12)
    if length2 <= 1e-18:
        return ClosestPoint(0.0, 'before', p1.copy(), j1.copy(), np.zeros((3, 3)))
    t_line = float(d12 @ (p0 - p1)) / length2
    if t_line < 0.0:
        return ClosestPoint(0.0, 'before', p1.copy(), j1.copy(), np.zeros((3, 3)))
    if t_line > 1.0:
        return ClosestPoint(1.0, 'after', p2.copy(), j2.copy(), np.zeros((3, 3)))
    dj = j2 - j1
    dt_dq = ((p0 - p1) @ dj - d12 @ j1 - 2.0 * t_line * (d12 @ dj)) / length2
    jacobian = j1 + t_line * dj + np.outer(d12, dt_dq)
    point_jacobian = np.outer(d12, d12) / length2
    return ClosestPoint(t_line, 'inside', p1 + t_line * d12, jacobian, point_jacobian)
