"""The ``/tf`` of the UR10, computed from joint states, as serialized ``tf2_msgs/msg/TFMessage``.

Foxglove's 3D panel draws ``/robot_description`` only when every link has a transform; a run
records joint states, not transforms, so the recorder derives them here. The kinematic tree is
that of example-robot-data's ``ur10_robot.urdf`` (the one the simulation uses), evaluated with
Pinocchio. One transform per URDF joint, parent link to child link, stamped with the joint
state's header stamp: the movable joints' on ``/tf`` for every joint state, the fixed joints'
(``world_joint``, ``ee_fixed_joint``...) once on ``/tf_static``, as robot_state_publisher does.

tf2_msgs has no Python package here, so the CDR bytes are written in this module (little endian,
XCDR1 plain alignment relative to the end of the 4-byte encapsulation header).
"""

import struct
from typing import Sequence

from hqp_controller.robot_description import load
import numpy as np
import pinocchio as pin
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

# (parent frame, child frame, translation (3,) m, quaternion x, y, z, w (4,)).
Transform = tuple[str, str, np.ndarray, np.ndarray]


def ur10_urdf_path() -> str:
    """Return the path of the default arm's (the UR10's) URDF."""
    return load().urdf_path


def _pad(buffer: bytearray, alignment: int) -> None:
    buffer.extend(b'\0' * ((-(len(buffer) - 4)) % alignment))


def _string(buffer: bytearray, text: str) -> None:
    _pad(buffer, 4)
    encoded = text.encode('utf-8') + b'\0'
    buffer.extend(struct.pack('<I', len(encoded)))
    buffer.extend(encoded)


def serialize_tf_message(stamp: tuple[int, int],
                         transforms: Sequence[tuple[str, str, np.ndarray, np.ndarray]]) -> bytes:
    """Serialize a ``tf2_msgs/msg/TFMessage`` to CDR.

    Args:
        stamp: ``(sec, nanosec)`` for every transform's header.
        transforms: ``(parent frame, child frame, translation (3,), quaternion x, y, z, w (4,))``.

    Returns:
        The CDR bytes, encapsulation header included.
    """
    sec, nanosec = stamp
    buffer = bytearray(b'\x00\x01\x00\x00')
    buffer.extend(struct.pack('<I', len(transforms)))
    for parent, child, translation, quaternion in transforms:
        _pad(buffer, 4)
        buffer.extend(struct.pack('<iI', int(sec), int(nanosec)))
        _string(buffer, parent)
        _string(buffer, child)
        _pad(buffer, 8)
        buffer.extend(struct.pack('<7d', *np.asarray(translation, float),
                                  *np.asarray(quaternion, float)))
    return bytes(buffer)


class TfFromJoints:
    """Link transforms of a URDF robot from its joint positions.

    Joint positions persist between updates, so joint states split over several messages (or
    missing a joint) still give a complete tree; unknown joints stay at zero.

    Args:
        urdf_path: The robot's URDF; default the UR10 of example-robot-data.
    """

    def __init__(self, urdf_path: str | None = None) -> None:
        self.model = pin.buildModelFromUrdf(urdf_path or ur10_urdf_path())
        self._data = self.model.createData()
        self._q = pin.neutral(self.model)
        self._index = {}
        for joint_id in range(1, self.model.njoints):
            if self.model.nqs[joint_id] == 1:
                self._index[self.model.names[joint_id]] = self.model.idx_qs[joint_id]
        frames = self.model.frames
        joint_types = (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)
        self.edges: list[tuple[int, int]] = []
        self.fixed: list[bool] = []
        for joint_frame, frame in enumerate(frames):
            if joint_frame == 0 or frame.type not in joint_types:
                continue
            for child, candidate in enumerate(frames):
                if candidate.type == pin.FrameType.BODY and candidate.parentFrame == joint_frame:
                    self.edges.append((frame.parentFrame, child))
                    self.fixed.append(frame.type == pin.FrameType.FIXED_JOINT)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in configuration order."""
        return list(self._index)

    def set_positions(self, names: Sequence[str], positions: Sequence[float]) -> None:
        """Update the named joints; names the model does not have are ignored."""
        for name, value in zip(names, positions):
            if name in self._index:
                self._q[self._index[name]] = float(value)

    def transforms(self, fixed: bool | None = None) -> list[Transform]:
        """Return ``(parent, child, translation, quaternion xyzw)`` per URDF joint.

        Args:
            fixed: Only the fixed joints (``True``), only the movable ones (``False``), or all.
        """
        pin.forwardKinematics(self.model, self._data, self._q)
        pin.updateFramePlacements(self.model, self._data)
        result = []
        for (parent, child), is_fixed in zip(self.edges, self.fixed):
            if fixed is not None and is_fixed != fixed:
                continue
            relative = self._data.oMf[parent].actInv(self._data.oMf[child])
            quaternion = pin.Quaternion(relative.rotation).coeffs()
            result.append((self.model.frames[parent].name, self.model.frames[child].name,
                           np.array(relative.translation), np.array(quaternion)))
        return result

    def tf_from_joint_state(self, data: bytes) -> tuple[bytes, tuple[int, int]] | None:
        """Return the serialized ``/tf`` TFMessage (movable joints) for a serialized JointState.

        Returns:
            ``(CDR bytes, stamp (sec, nanosec))``, or ``None`` if the state names none of the
            robot's joints.
        """
        state = deserialize_message(data, JointState)
        if len(state.position) != len(state.name):
            return None
        if not any(name in self._index for name in state.name):
            return None
        self.set_positions(state.name, state.position)
        stamp = (state.header.stamp.sec, state.header.stamp.nanosec)
        return serialize_tf_message(stamp, self.transforms(fixed=False)), stamp

    def static_tf(self, stamp: tuple[int, int]) -> bytes:
        """Return the serialized ``/tf_static`` TFMessage (fixed joints), stamped ``stamp``."""
        return serialize_tf_message(stamp, self.transforms(fixed=True))
