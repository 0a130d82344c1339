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
    joints, stamps, ee, ee_t, target, target_t = [], [], [], [], [], []
    clearance, clearance_t, contacts = [], [], []
    tracker = ObstacleTracker()
    log_times, publish_times = [], []
    for message in mcap_reader.iter_messages(path):
        run.counts[message.topic] = run.counts.get(message.topic, 0) + 1
        if message.topic not in _NOT_GRAPH:
            run.start = run.start or message.log_time
            log_times.append(message.log_time)
            publish_times.append(message.publish_time)
        if message.topic not in classes:
            continue
        t = (message.log_time - run.start) * 1e-9
        msg = deserialize_message(message.data, classes[message.topic])
        if message.topic == '/joint_states':
            by_name = dict(zip(msg.name, msg.position))
            if not all(name in by_name for name in names):
                continue
            velocity = dict(zip(msg.name, msg.velocity))
            joints.append(([by_name[n] for n in names],
                           [velocity.get(n, math.nan) for n in names], t))
            stamps.append(_stamp_seconds(msg.header.stamp))
        elif message.topic == '/hqp/end_effector':
            ee.append(_xyz(msg.pose.position))
            ee_t.append(t)
        elif message.topic == '/dmp/target':
            if msg.points and msg.points[0].transforms:
                target.append(_xyz(msg.points[0].transforms[0].translation))
                target_t.append(t)
        elif message.topic == '/goal':
            run.goal = np.array(_xyz(msg.point))
        elif message.topic == '/obstacles':
            tracker.apply(msg, t)
        elif message.topic == '/hqp/status':
            for status in msg.status:
                run.status.append({kv.key: kv.value for kv in status.values})
        elif message.topic == '/sim/clearance':
            clearance.append(msg.data)
            clearance_t.append(t)
        elif message.topic == '/sim/contacts':
            contacts.append(msg.data)
    if joints:
        run.q = np.array([j[0] for j in joints])
        qd = np.array([j[1] for j in joints])
        log_t = np.array([j[2] for j in joints])
        stamp_t = np.array(stamps) - stamps[0]
        run.joint_t = stamp_t if np.all(np.diff(stamp_t) > 0) and stamps[0] > 0 else log_t
        run.qd = None if np.isnan(qd).any() else qd
        drop_repeated_joint_samples(run)
    run.ee, run.ee_t = np.array(ee).reshape(-1, 3), np.array(ee_t)
    run.target, run.target_t = np.array(target).reshape(-1, 3), np.array(target_t)
    run.clearance, run.clearance_t = np.array(clearance), np.array(clearance_t)
    run.contacts = np.array(contacts)
    end = (log_times[-1] - run.start) * 1e-9 if log_times else 0.0
    run.obstacles = tracker.obstacles(end)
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
