"""Orientation metrics of a recorded run: tool orientation error and cone angle (beyond ch. 6).

From the MCAP recording alone: each ``/joint_states`` sample gives tool0's orientation by the
forward kinematics of the controller's model, and the last ``/dmp/target`` logged before it
the orientation asked for; the error is the angle between the two. The cone angle is that of
tool0's z axis to a direction (straight down by default), checked against a cone limit.

    python -m hqp_dmp.pose_metrics runs/pick_approach --plot docs/pick_approach_orientation.png
"""

from dataclasses import dataclass
import math
import os
import sys

from dmp_generator import mcap_reader
from hqp_controller import rotations
from hqp_controller.robot import UR10Model
import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory


@dataclass(frozen=True)
class PoseSeries:
    """Per joint state sample once a target was received (times s from the first sample).

    Attributes:
        t: (S,) log times, s.
        position: (S, 3) tool0 position, m.
        target_position: (S, 3) the position of the last target, m.
        orientation: (S, 4) tool0's orientation, x, y, z, w.
        orientation_error: (S,) angle between tool0 and the last target's orientation, rad.
        cone_angle: (S,) angle between tool0's z axis and ``direction``, rad.
    """

    t: np.ndarray
    position: np.ndarray
    target_position: np.ndarray
    orientation: np.ndarray
    orientation_error: np.ndarray
    cone_angle: np.ndarray


def pose_series(path: str, direction: tuple = (0.0, 0.0, -1.0),
                axis: tuple = (0.0, 0.0, 1.0)) -> PoseSeries:
    """Read a recording's tool orientation against its targets.

    Args:
        path: the MCAP file or bag folder.
        direction: (3,) the cone's axis in base_link.
        axis: (3,) the tool axis in the tool frame.

    Raises:
        ValueError: no joint state after the first target.
    """
    robot = UR10Model()
    direction_v = np.asarray(direction, dtype=float)
    axis_v = np.asarray(axis, dtype=float)
    target = None
    rows = []
    start = None
    for message in mcap_reader.iter_messages(mcap_reader.resolve(path),
                                             ['/joint_states', '/dmp/target']):
        start = message.log_time if start is None else start
        if message.topic == '/dmp/target':
            msg = deserialize_message(message.data, MultiDOFJointTrajectory)
            transform = msg.points[0].transforms[0]
            r, p = transform.rotation, transform.translation
            target = (np.array([p.x, p.y, p.z]), rotations.as_quaternion([r.x, r.y, r.z, r.w]))
            continue
        if target is None:
            continue
        msg = deserialize_message(message.data, JointState)
        by_name = dict(zip(msg.name, msg.position))
        kinematics = robot.forward([by_name[name] for name in robot.joint_names])
        u = kinematics.tool_rotation @ axis_v
        cone = math.atan2(float(np.linalg.norm(np.cross(u, direction_v))), float(u @ direction_v))
        error = rotations.angle_between(kinematics.tool_quaternion, target[1])
        rows.append(((message.log_time - start) * 1e-9, kinematics.tool_position, target[0],
                     kinematics.tool_quaternion, error, cone))
    if not rows:
        raise ValueError(f'{path}: no /joint_states after a /dmp/target')
    columns = [np.array([row[i] for row in rows]) for i in range(6)]
    return PoseSeries(*columns)


def plot(series: PoseSeries, path: str, title: str = '', cone: float | None = None) -> None:
    """Draw the orientation error and the cone angle over time into ``path`` (PNG).

    Args:
        series: the run's series.
        path: the image file.
        title: the figure's title.
        cone: the cone's half angle, deg, drawn as a line; None for none.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7.0, 3.2))
    axis.plot(series.t, np.degrees(series.orientation_error), label='orientation error')
    axis.plot(series.t, np.degrees(series.cone_angle), label='tool z to down')
    if cone is not None:
        axis.axhline(cone, color='k', linestyle='--', linewidth=1.0, label='cone limit')
    axis.set_xlabel('t (s)')
    axis.set_ylabel('deg')
    axis.set_title(title)
    axis.legend(loc='upper right')
    axis.grid(True, alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    """Print the orientation metrics of a recording and optionally plot them."""
    import argparse

    parser = argparse.ArgumentParser(description='orientation error and cone angle of a run')
    parser.add_argument('run', help='MCAP file or bag folder')
    parser.add_argument('--plot', default='', help='PNG to draw')
    parser.add_argument('--cone', type=float, default=10.0, help='cone half angle, deg')
    args = parser.parse_args(argv)
    series = pose_series(args.run)
    print(f'orientation error max {math.degrees(series.orientation_error.max()):.3f} deg, '
          f'cone angle max {math.degrees(series.cone_angle.max()):.3f} deg '
          f'(limit {args.cone:g} deg), {len(series.t)} joint states')
    if args.plot:
        plot(series, args.plot, os.path.basename(args.run.rstrip('/')), args.cone)
    return 0


if __name__ == '__main__':
    sys.exit(main())
