"""Demonstrations to learn from: minimum jerk (Eq. 5.16), the ellipsoid arc (Eq. 5.17), CSV, MCAP.

A demonstration is a sampled path: times (P,) in s from 0 and positions (P, D) in m, and
optionally the tool's orientations (P, 4) (unit quaternions x, y, z, w, beyond the thesis: the
quaternion DMP of ``dmp_generator.quaternion_dmp`` learns them). Velocities
and accelerations for learning (Eq. 5.10, 5.15) are derived from them by second-order finite
differences, as the thesis does ("derived from the given times and positions", §5.2).
"""

import csv
from dataclasses import dataclass, replace
import math
import os
from typing import Optional

from hqp_controller import rotations
import numpy as np

POINT_STAMPED = 'geometry_msgs/msg/PointStamped'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'

# Table 5.2: the arc learned and planned in space (chapter 5).
TABLE_5_2 = {'semi_x': 1.0, 'semi_y': 0.5, 'pitch': 0.4, 'start': (0.5, 0.5, -0.5),
             'proportion': 0.5}
# Table 6.1: the arc tracked by the UR10 (chapter 6), scaled into its workspace.
TABLE_6_1 = {'semi_x': 0.6, 'semi_y': 0.5, 'pitch': 0.3, 'start': (0.53, 0.57, -0.47),
             'proportion': 0.5}


@dataclass(frozen=True)
class Demonstration:
    """A demonstrated path.

    Attributes:
        times: (P,) strictly increasing sample times, s, the first one 0.
        positions: (P, D) positions, m.
        orientations: (P, 4) unit quaternions x, y, z, w of the tool, their signs made
            continuous, or None.
    """

    times: np.ndarray
    positions: np.ndarray
    orientations: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float).reshape(-1)
        positions = np.asarray(self.positions, dtype=float)
        if positions.ndim == 1:
            positions = positions.reshape(-1, 1)
        if positions.ndim != 2 or positions.shape[0] != times.size:
            raise ValueError(f'positions must be (P, D) with P = {times.size} samples, '
                             f'got shape {positions.shape}')
        if times.size < 3:
            raise ValueError(f'a demonstration needs at least 3 samples, got {times.size}')
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError('demonstration times and positions must be finite')
        if np.any(np.diff(times) <= 0.0):
            raise ValueError('demonstration times must be strictly increasing')
        object.__setattr__(self, 'times', times - times[0])
        object.__setattr__(self, 'positions', positions)
        if self.orientations is not None:
            q = np.asarray(self.orientations, dtype=float)
            if q.shape != (times.size, 4) or not np.all(np.isfinite(q)):
                raise ValueError(f'orientations must be finite (P, 4) with P = {times.size}, '
                                 f'got shape {q.shape}')
            norms = np.linalg.norm(q, axis=1)
            if np.any(norms < 1e-9):
                raise ValueError('orientations must be non-zero quaternions')
            object.__setattr__(self, 'orientations', rotations.continuous(q / norms[:, None]))

    @property
    def duration(self) -> float:
        """Length of the demonstration t_P - t_1, s (the learned timescale tau)."""
        return float(self.times[-1])

    @property
    def n_dims(self) -> int:
        """Number of degrees of freedom D."""
        return int(self.positions.shape[1])

    @property
    def start(self) -> np.ndarray:
        """(D,) first position y_0, m."""
        return self.positions[0].copy()

    @property
    def end(self) -> np.ndarray:
        """(D,) last position, the demonstrated goal g = y_P (Eq. 5.10), m."""
        return self.positions[-1].copy()

    def derivatives(self) -> tuple:
        """Velocities and accelerations by second-order finite differences.

        Returns:
            (P, D) velocities in m/s and (P, D) accelerations in m/s^2.
        """
        velocities = np.gradient(self.positions, self.times, axis=0, edge_order=2)
        accelerations = np.gradient(velocities, self.times, axis=0, edge_order=2)
        return velocities, accelerations

    def velocity_at_start(self) -> np.ndarray:
        """(D,) the demonstrated initial velocity, m/s."""
        return self.derivatives()[0][0]


def with_orientation(demo: Demonstration, start: object, goal: object) -> Demonstration:
    """Add a minimum-jerk slerp from ``start`` to ``goal`` (quaternions x, y, z, w) to ``demo``.

    The rotation angle follows the profile of Eq. 5.16 about the fixed axis of the shortest
    rotation, so the orientation starts and ends at rest with the positions.
    """
    q0 = rotations.as_quaternion(start, 'start orientation')
    q1 = rotations.as_quaternion(goal, 'goal orientation')
    r = rotations.log(rotations.multiply(q1, rotations.conjugate(q0)))
    s = demo.times / demo.duration
    profile = 10.0 * s ** 3 - 15.0 * s ** 4 + 6.0 * s ** 5
    q = np.array([rotations.multiply(rotations.exp(p * r), q0) for p in profile])
    return replace(demo, orientations=q)


def _sample_times(duration: float, n_samples: int) -> np.ndarray:
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be finite and > 0 s, got {duration}')
    if int(n_samples) != n_samples or n_samples < 3:
        raise ValueError(f'n_samples must be an integer >= 3, got {n_samples}')
    return np.linspace(0.0, duration, int(n_samples))


def minimum_jerk(start: object, goal: object, duration: float,
                 n_samples: int = 1001) -> Demonstration:
    """Sample the minimum-jerk path of Eq. 5.16.

    y(t) = y0 + (g - y0) (10 s^3 - 15 s^4 + 6 s^5), s = t / tau.

    Args:
        start: y0, a float or (D,) m.
        goal: g, same shape as ``start``, m.
        duration: tau, s.
        n_samples: number of samples P, including both ends.

    Returns:
        The demonstration, (P, D) positions.

    Raises:
        ValueError: on mismatched shapes or a bad duration or sample count.
    """
    y0 = np.atleast_1d(np.asarray(start, dtype=float))
    g = np.atleast_1d(np.asarray(goal, dtype=float))
    if y0.shape != g.shape or y0.ndim != 1:
        raise ValueError(f'start and goal must have the same (D,) shape, got {y0.shape} '
                         f'and {g.shape}')
    times = _sample_times(duration, n_samples)
    s = (times / duration)[:, None]
    return Demonstration(times, y0 + (g - y0) * (10.0 * s ** 3 - 15.0 * s ** 4 + 6.0 * s ** 5))


def ellipsoid_arc(semi_x: float = TABLE_5_2['semi_x'], semi_y: float = TABLE_5_2['semi_y'],
                  pitch: float = TABLE_5_2['pitch'], start: object = TABLE_5_2['start'],
                  proportion: float = TABLE_5_2['proportion'], duration: float = 10.0,
                  n_samples: int = 1001) -> Demonstration:
    """Sample the helical ellipsoid arc of Eq. 5.17 (defaults: Table 5.2; see ``TABLE_6_1``).

    With a = p 2 pi t / t_f:
    x = u_x cos(a) - u_x + x0, y = u_y sin(a) + y0, z = c_z a + z0.

    Args:
        semi_x: u_x, x radius of the ellipse, m.
        semi_y: u_y, y radius of the ellipse, m.
        pitch: c_z, rise per radian, m/rad.
        start: (3,) starting point (x0, y0, z0), m.
        proportion: p, fraction of a full turn travelled.
        duration: t_f = tau, s.
        n_samples: number of samples P, including both ends.

    Returns:
        The demonstration, (P, 3) positions.

    Raises:
        ValueError: on a bad start, duration or sample count.
    """
    origin = np.asarray(start, dtype=float).reshape(-1)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise ValueError(f'start must be a finite 3-vector, got {start}')
    times = _sample_times(duration, n_samples)
    angle = proportion * 2.0 * math.pi * times / duration
    positions = np.column_stack((semi_x * np.cos(angle) - semi_x + origin[0],
                                 semi_y * np.sin(angle) + origin[1],
                                 pitch * angle + origin[2]))
    return Demonstration(times, positions)


def load_csv(path: str) -> Demonstration:
    """Read a demonstration from a CSV file with columns ``t,x,y,z`` (a header row is optional).

    With eight columns ``t,x,y,z,qx,qy,qz,qw`` the tool's orientation is read too.

    Args:
        path: file path; t in s, x y z in m, the quaternion x, y, z, w.

    Returns:
        The demonstration, times shifted to start at 0.

    Raises:
        ValueError: on a missing file, a row without 4 numeric columns or bad times.
    """
    if not os.path.isfile(path):
        raise ValueError(f'no such CSV file: {path}')
    rows = []
    with open(path, newline='') as stream:
        for number, row in enumerate(csv.reader(stream), start=1):
            if not row or all(not cell.strip() for cell in row):
                continue
            try:
                values = [float(cell) for cell in row]
            except ValueError:
                if number == 1 and not rows:
                    continue
                raise ValueError(f'{path}:{number}: not numeric: {row}') from None
            if len(values) not in (4, 8) or (rows and len(values) != len(rows[0])):
                raise ValueError(f'{path}:{number}: expected 4 columns t,x,y,z or 8 '
                                 f't,x,y,z,qx,qy,qz,qw in every row, got {len(row)}')
            rows.append(values)
    if not rows:
        raise ValueError(f'{path}: no samples')
    table = np.asarray(rows)
    if table.shape[1] == 8:
        return Demonstration(table[:, 0], table[:, 1:4], table[:, 4:])
    return Demonstration(table[:, 0], table[:, 1:])


def _message_point(schema_name: str, message: object) -> tuple:
    if schema_name == POSE_STAMPED:
        point = message.pose.position
    elif schema_name == POINT_STAMPED:
        point = message.point
    else:
        raise ValueError(f'expected {POSE_STAMPED} or {POINT_STAMPED}, got {schema_name}')
    return point.x, point.y, point.z


def _message_orientation(schema_name: str, message: object) -> Optional[tuple]:
    if schema_name != POSE_STAMPED:
        return None
    o = message.pose.orientation
    return o.x, o.y, o.z, o.w


def load_mcap(path: str, topic: str) -> Demonstration:
    """Read a demonstration from a PoseStamped or PointStamped topic of an MCAP recording.

    Messages are read and decoded by ``dmp_generator.mcap_reader`` (cut-off files too). Each
    sample is timed by its header stamp, or by the log time when the stamps are all zero
    (publishers that leave them unset). Samples are sorted by time and repeated timestamps keep
    their first sample. A PoseStamped topic gives the orientations too (unless every one is
    zero, an unset field).

    Args:
        path: the .mcap file.
        topic: topic name, e.g. ``/hqp/end_effector``.

    Returns:
        The (P, 3) demonstration, times shifted to start at 0.

    Raises:
        ValueError: on a missing file or topic, a topic of another type, or fewer than 3
            distinct samples.
    """
    from dmp_generator import mcap_reader

    if not os.path.isfile(path):
        raise ValueError(f'no such MCAP file: {path}')
    topics = {channel.topic for channel in mcap_reader.channels(path)}
    if topic not in topics:
        raise ValueError(f'{path}: no topic {topic}; topics are {sorted(topics)}')
    stamps, log_times, points, orientations = [], [], [], []
    for raw, message in mcap_reader.iter_decoded(path, [topic]):
        points.append(_message_point(raw.type_name, message))
        orientations.append(_message_orientation(raw.type_name, message))
        stamps.append(message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec)
        log_times.append(1e-9 * raw.log_time)
    if not points:
        raise ValueError(f'{path}: no messages on {topic}')
    times = np.asarray(stamps if any(stamps) else log_times)
    order = np.argsort(times, kind='stable')
    times, positions = times[order], np.asarray(points)[order]
    keep = np.concatenate(([True], np.diff(times) > 0.0))
    quaternions = None
    if all(o is not None for o in orientations):
        quaternions = np.asarray(orientations, dtype=float)[order][keep]
        if not np.all(np.linalg.norm(quaternions, axis=1) > 1e-9):
            quaternions = None
    return Demonstration(times[keep], positions[keep], quaternions)
