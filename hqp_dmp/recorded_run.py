"""A recorded run read back: the series the metrics and plots use (``hqp_dmp.report``)."""

from dataclasses import dataclass
from dataclasses import field
import math
from typing import Any

from dmp_generator import mcap_reader
from hqp_controller.robot_description import DEFAULT_ROBOT, load
from hqp_dmp_ros.obstacle_tracker import ObstacleTracker
from hqp_dmp_ros.recorder import import_message
import numpy as np
from rclpy.serialization import deserialize_message

#: The default arm's joints (hqp_controller.robot_description).
UR10_JOINTS = load().joint_names
_NOT_GRAPH = {'/robot_description', '/tf', '/tf_static'}
READ_TOPICS = {
    '/joint_states', '/hqp/end_effector', '/dmp/target', '/goal', '/obstacles', '/hqp/status',
    '/sim/clearance', '/sim/contacts',
}


@dataclass
class Run:
    """The series of a recording that the metrics and plots use (times in s from the start)."""

    path: str
    robot: str = DEFAULT_ROBOT
    joint_names: tuple[str, ...] = UR10_JOINTS
    counts: dict[str, int] = field(default_factory=dict)
    start: int = 0
    joint_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    qd: np.ndarray | None = None
    ee_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ee: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    target_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    goal: np.ndarray | None = None
    clearance_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clearance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contacts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    status: list[dict[str, str]] = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    log_span: tuple[int, int] | None = None
    publish_span: tuple[int, int] | None = None
    coverage: mcap_reader.Coverage | None = None


def _xyz(point: Any) -> list[float]:
    return [point.x, point.y, point.z]


def _stamp_seconds(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class _Series:
    """What ``load_run`` gathers message by message before it becomes a ``Run``'s arrays."""

    names: tuple[str, ...]
    joints: list[tuple[list[float], list[float], float]] = field(default_factory=list)
    stamps: list[float] = field(default_factory=list)
    ee: list[list[float]] = field(default_factory=list)
    ee_t: list[float] = field(default_factory=list)
    target: list[list[float]] = field(default_factory=list)
    target_t: list[float] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)
    clearance_t: list[float] = field(default_factory=list)
    contacts: list[int] = field(default_factory=list)
    tracker: ObstacleTracker = field(default_factory=ObstacleTracker)

    def add(self, run: Run, topic: str, msg: Any, t: float) -> None:
        """Take one message of ``topic`` at ``t`` s; goals and statuses go to ``run``."""
        if topic == '/joint_states':
            by_name = dict(zip(msg.name, msg.position))
            if not all(name in by_name for name in self.names):
                return
            velocity = dict(zip(msg.name, msg.velocity))
            self.joints.append(([by_name[n] for n in self.names],
                                [velocity.get(n, math.nan) for n in self.names], t))
            self.stamps.append(_stamp_seconds(msg.header.stamp))
        elif topic == '/hqp/end_effector':
            self.ee.append(_xyz(msg.pose.position))
            self.ee_t.append(t)
        elif topic == '/dmp/target':
            if msg.points and msg.points[0].transforms:
                self.target.append(_xyz(msg.points[0].transforms[0].translation))
                self.target_t.append(t)
        elif topic == '/goal':
            run.goal = np.array(_xyz(msg.point))
        elif topic == '/obstacles':
            self.tracker.apply(msg, t)
        elif topic == '/hqp/status':
            for status in msg.status:
                run.status.append({kv.key: kv.value for kv in status.values})
        elif topic == '/sim/clearance':
            self.clearance.append(msg.data)
            self.clearance_t.append(t)
        elif topic == '/sim/contacts':
            self.contacts.append(msg.data)

    def fill(self, run: Run, end: float) -> None:
        """Put the series into ``run``; ``end``: s of the last message, for the obstacles."""
        if self.joints:
            stamps = self.stamps
            run.q = np.array([j[0] for j in self.joints])
            qd = np.array([j[1] for j in self.joints])
            log_t = np.array([j[2] for j in self.joints])
            stamp_t = np.array(stamps) - stamps[0]
            run.joint_t = stamp_t if np.all(np.diff(stamp_t) > 0) and stamps[0] > 0 else log_t
            run.qd = None if np.isnan(qd).any() else qd
            drop_repeated_joint_samples(run)
        run.ee, run.ee_t = np.array(self.ee).reshape(-1, 3), np.array(self.ee_t)
        run.target = np.array(self.target).reshape(-1, 3)
        run.target_t = np.array(self.target_t)
        run.clearance, run.clearance_t = np.array(self.clearance), np.array(self.clearance_t)
        run.contacts = np.array(self.contacts)
        run.obstacles = self.tracker.obstacles(end)


def load_run(path: str, robot: str = DEFAULT_ROBOT) -> Run:
    """Read the series of a recording (also a cut-off one); a file or a bag folder.

    Args:
        path: the recording.
        robot: the arm recorded (a shipped robot's name): its joints are read.

    Raises:
        FileNotFoundError: No such file.
    """
    path = mcap_reader.resolve(path)
    names = load(robot).joint_names
    run = Run(path=path, robot=robot, joint_names=names, coverage=mcap_reader.coverage(path))
    types = {c.topic: c.type_name for c in mcap_reader.channels(path)}
    classes = {}
    for topic in READ_TOPICS & set(types):
        try:
            classes[topic] = import_message(types[topic])
        except (ImportError, ValueError):
            continue
    series = _Series(names)
    log_times, publish_times = [], []
    for message in mcap_reader.iter_messages(path):
        run.counts[message.topic] = run.counts.get(message.topic, 0) + 1
        if message.topic not in _NOT_GRAPH:
            run.start = run.start or message.log_time
            log_times.append(message.log_time)
            publish_times.append(message.publish_time)
        if message.topic in classes:
            series.add(run, message.topic,
                       deserialize_message(message.data, classes[message.topic]),
                       (message.log_time - run.start) * 1e-9)
    series.fill(run, (log_times[-1] - run.start) * 1e-9 if log_times else 0.0)
    if log_times:
        run.log_span = (min(log_times), max(log_times))
        run.publish_span = (min(publish_times), max(publish_times))
    return run


def drop_repeated_joint_samples(run: Run) -> int:
    """Keep only joint states later than the previous kept one, in place; return how many went.

    A lockstep start can publish the first state twice at one time stamp; a zero time step
    would make the finite-difference accelerations and jerks of ``report`` NaN.
    """
    if len(run.joint_t) < 2:
        return 0
    keep = np.ones(len(run.joint_t), dtype=bool)
    latest = run.joint_t[0]
    for i in range(1, len(run.joint_t)):
        keep[i] = run.joint_t[i] > latest
        latest = max(latest, run.joint_t[i])
    run.joint_t, run.q = run.joint_t[keep], run.q[keep]
    if run.qd is not None:
        run.qd = run.qd[keep]
    return int(np.count_nonzero(~keep))


def joint_velocities(run: Run) -> np.ndarray:
    """Return joint velocities (N, 6): recorded, or differentiated positions."""
    if run.qd is not None:
        return run.qd
    if len(run.joint_t) < 2:
        return np.zeros((0, 6))
    return np.gradient(run.q, run.joint_t, axis=0)
