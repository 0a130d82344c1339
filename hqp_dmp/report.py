"""Metrics and plots of a recorded run, offline: ``hqp-dmp report FILE [--out DIR] [--json]``.

Every series is timed by log time (the recorder's clock: sim time when the graph runs on
``/clock``), in seconds from the first message, except joint derivatives, which use the joint
states' header stamps when those increase strictly (the sample times the simulation reports).
What is read, and how:

- ``/sim/clearance`` (std_msgs/Float64, m): ``min_clearance_m`` and when it happened.
- ``/sim/contacts`` (std_msgs/UInt32, contacts at that instant): ``contacts_max`` and
  ``contact_samples`` (samples with at least one contact).
- ``/joint_states`` and ``/goal`` (PointStamped): ``goal_error_m`` as
  :mod:`hqp_dmp.metrics` defines it for ``run`` too: tool0 by forward kinematics of the last
  joint state, to the last goal.
- ``/dmp/target`` (MultiDOFJointTrajectory, ``points[0].transforms[0].translation``):
  ``tracking_rms_m``, the RMS distance of each end-effector sample to the target linearly
  interpolated at its time (samples outside the target's time span are left out).
- ``/joint_states`` (by joint name, UR driver order): velocity from the ``velocity`` field, or
  differentiated positions if it is missing; acceleration and jerk by finite differences.
  ``max_velocity_ratio`` is max |q̇| / limit per joint (UR10: 2.094 rad/s shoulders, 3.1416 rad/s
  elbow and wrists), ``max_acceleration_ratio`` max |q̈| / ``accel_limit`` (5 rad/s² unless
  given), ``jerk_rms`` the RMS jerk per joint (rad/s³) and ``jerk_rms_overall`` over all joints.
- ``/hqp/status`` (DiagnosticArray; every status, its key/values, tolerant of missing or
  non-numeric values): ``solve_time_us`` (or ``solve_time_ms``, ``solve_time_s``) gives
  ``solve_time_us_p50`` / ``_p99`` / ``_max``; ``iterations`` gives ``iterations_max``;
  ``safe_exits_total`` or ``safe_exit_count`` (a running count: last minus first, plus the
  first sample's own exit) or else the number of samples whose ``safe_exit`` is set (``true``,
  ``1``, or a policy name, not ``''``/``false``/``none``/``0``) gives ``safe_exits``.
- ``real_time_factor``: span of log times over span of publish times (the publishers' wall
  clock) of the graph's topics (``/robot_description`` and ``/tf`` left out): the sim seconds
  run per wall second; 1 when recorded without sim time.
- ``/obstacles`` (MarkerArray, kept with
  :class:`hqp_dmp_ros.obstacle_tracker.ObstacleTracker`): the obstacles in effect at the end,
  drawn in the path plot.

A metric without its data is ``None``. Plots (matplotlib, Agg), titled with the scenario and
the file: ``joint_velocities.png`` (axes scaled to the motion, ±limits drawn),
``end_effector_path.png`` (3-D, with the DMP's path, the goal and the obstacles),
``clearance.png`` (minimum annotated, safety distance shaded) and ``tracking_error.png``.
"""

import argparse
from dataclasses import dataclass
from dataclasses import field
import json
import math
import os
import sys
from typing import Any

from dmp_generator import mcap_reader
from hqp_controller.robot import CB3_VELOCITY_LIMITS
from hqp_dmp import metrics as shared
from hqp_dmp_ros.obstacle_tracker import ObstacleTracker
from hqp_dmp_ros.recorder import import_message
import numpy as np
from rclpy.serialization import deserialize_message

UR10_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint')
VELOCITY_LIMITS = CB3_VELOCITY_LIMITS
ACCELERATION_LIMIT = 5.0
#: The stacks' collision-avoidance safety distance (config/stacks/*.yaml), m.
SAFETY_DISTANCE = 0.02
SOLVE_TIME_KEYS = {'solve_time_us': 1.0, 'solve_time_ms': 1e3, 'solve_time_s': 1e6}
TOTAL_KEYS = ('safe_exits_total', 'safe_exit_count')
_FALSE = {'', 'false', '0', 'no', 'none', 'off', '0.0'}
_NOT_GRAPH = {'/robot_description', '/tf', '/tf_static'}
READ_TOPICS = {
    '/joint_states', '/hqp/end_effector', '/dmp/target', '/goal', '/obstacles', '/hqp/status',
    '/sim/clearance', '/sim/contacts',
}


@dataclass
class Run:
    """The series of a recording that the metrics and plots use (times in s from the start)."""

    path: str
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


def load_run(path: str) -> Run:
    """Read the series of a recording (also a cut-off one); a file or a bag folder.

    Raises:
        FileNotFoundError: No such file.
    """
    path = mcap_reader.resolve(path)
    run = Run(path=path, coverage=mcap_reader.coverage(path))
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
            if not all(name in by_name for name in UR10_JOINTS):
                continue
            velocity = dict(zip(msg.name, msg.velocity))
            joints.append(([by_name[n] for n in UR10_JOINTS],
                           [velocity.get(n, math.nan) for n in UR10_JOINTS], t))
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


def _differences(values: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward differences, dated at the midpoints."""
    return np.diff(values, axis=0) / np.diff(t)[:, None], (t[1:] + t[:-1]) / 2


def _number(value: str) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _is_set(value: str) -> bool:
    number = _number(value)
    if number is not None:
        return number != 0.0
    return str(value).strip().lower() not in _FALSE


def _status_metrics(status: list[dict[str, str]]) -> dict[str, Any]:
    solve = []
    for values in status:
        for key, scale in SOLVE_TIME_KEYS.items():
            number = _number(values.get(key))
            if number is not None:
                solve.append(number * scale)
                break
    iterations = [n for n in (_number(v.get('iterations')) for v in status) if n is not None]
    totals = []
    for key in TOTAL_KEYS:
        totals = [(n, v) for v in status if (n := _number(v.get(key))) is not None]
        if totals:
            break
    if totals:
        first_total, first_values = totals[0]
        own = 1 if _is_set(first_values.get('safe_exit', '')) and first_total > 0 else 0
        safe_exits = int(totals[-1][0] - first_total) + own
    elif any('safe_exit' in v for v in status):
        safe_exits = sum(_is_set(v['safe_exit']) for v in status if 'safe_exit' in v)
    else:
        safe_exits = None
    keys = sorted({key for values in status for key in values})
    return {
        'solve_time_us_p50': float(np.percentile(solve, 50)) if solve else None,
        'solve_time_us_p99': float(np.percentile(solve, 99)) if solve else None,
        'solve_time_us_max': float(max(solve)) if solve else None,
        'iterations_max': float(max(iterations)) if iterations else None,
        'safe_exits': safe_exits,
        'status_samples': len(status),
        'status_keys': keys,
    }


def _joint_metrics(run: Run, accel_limit: float,
                   velocity_limits: tuple[float, ...]) -> dict[str, Any]:
    qd = joint_velocities(run)
    result: dict[str, Any] = {'joint_names': list(UR10_JOINTS), 'joint_samples': len(run.q)}
    limits = np.asarray(velocity_limits, float)
    if len(qd) == 0:
        return result | {'max_velocity_ratio': None, 'max_acceleration_ratio': None,
                         'jerk_rms': None, 'jerk_rms_overall': None}
    result['max_velocity_ratio'] = (np.max(np.abs(qd), axis=0) / limits).tolist()
    qdd, t_mid = _differences(qd, run.joint_t) if len(qd) > 1 else (np.zeros((0, 6)), None)
    result['max_acceleration_ratio'] = (
        (np.max(np.abs(qdd), axis=0) / accel_limit).tolist() if len(qdd) else None)
    jerk = _differences(qdd, t_mid)[0] if len(qdd) > 1 else np.zeros((0, 6))
    result['jerk_rms'] = np.sqrt(np.mean(jerk ** 2, axis=0)).tolist() if len(jerk) else None
    result['jerk_rms_overall'] = float(np.sqrt(np.mean(jerk ** 2))) if len(jerk) else None
    return result


def _tracking(run: Run) -> tuple[float | None, int]:
    t, errors = tracking_errors(run)
    if not len(t):
        return None, 0
    return float(np.sqrt(np.mean(errors ** 2))), int(len(t))


def compute_metrics(path: str | Run, accel_limit: float = ACCELERATION_LIMIT,
                    velocity_limits: tuple[float, ...] = VELOCITY_LIMITS) -> dict[str, Any]:
    """Compute the run's metrics (see the module docstring); JSON-serializable.

    Args:
        path: An MCAP recording, or a :class:`Run` already loaded.
        accel_limit: Joint acceleration limit, rad/s².
        velocity_limits: Joint velocity limits, rad/s, UR driver order.

    Returns:
        Metric name to value; ``None`` where the recording lacks the data.
    """
    if not accel_limit > 0.0 or len(velocity_limits) != 6 or min(velocity_limits) <= 0.0:
        raise ValueError('limits must be positive (six velocity limits)')
    run = path if isinstance(path, Run) else load_run(path)
    tracking, tracking_samples = _tracking(run)
    metrics: dict[str, Any] = {
        'file': os.path.abspath(run.path),
        'complete': run.coverage.complete if run.coverage else None,
        'covered_log_time_ns': ([run.coverage.start_ns, run.coverage.end_ns]
                                if run.coverage and run.coverage.messages else None),
        'covered_s': run.coverage.duration_s if run.coverage else None,
        'messages': dict(sorted(run.counts.items())),
        'duration_s': (run.log_span[1] - run.log_span[0]) * 1e-9 if run.log_span else None,
        'min_clearance_m': shared.min_clearance(run.clearance),
        'min_clearance_time_s': (float(run.clearance_t[np.argmin(run.clearance)])
                                 if len(run.clearance) else None),
        'contacts_max': int(np.max(run.contacts)) if len(run.contacts) else None,
        'contact_samples': int(np.sum(run.contacts > 0)) if len(run.contacts) else None,
        'goal_error_m': shared.goal_error(run.q[-1] if len(run.q) else None, run.goal),
        'tracking_rms_m': tracking,
        'tracking_samples': tracking_samples,
        'obstacles': len(run.obstacles),
    }
    metrics |= _joint_metrics(run, accel_limit, velocity_limits)
    metrics |= _status_metrics(run.status)
    rtf = None
    if run.log_span and run.publish_span and run.publish_span[1] > run.publish_span[0]:
        rtf = (run.log_span[1] - run.log_span[0]) / (run.publish_span[1] - run.publish_span[0])
    metrics['real_time_factor'] = rtf
    return metrics


def _ellipsoid_mesh(obstacle: Any, n: int = 16) -> tuple[np.ndarray, ...]:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    points = (unit * obstacle.semi_axes) @ np.asarray(obstacle.rotation).T + obstacle.center
    return points[..., 0], points[..., 1], points[..., 2]


def _equal_axes(axis: Any, points: np.ndarray) -> None:
    # Metres look like metres: obstacles keep their shape and distances compare by eye.
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, max(float(np.max(high - low)) / 2, 1e-3)
    axis.set_xlim(centre[0] - half, centre[0] + half)
    axis.set_ylim(centre[1] - half, centre[1] + half)
    axis.set_zlim(centre[2] - half, centre[2] + half)
    axis.set_box_aspect((1, 1, 1))


def _scenario_name(run: Run) -> str:
    """Return the scenario of a recording: its run metadata, else the file's (or bag's) name."""
    named = mcap_reader.metadata(run.path).get('hqp_dmp', {}).get('scenario')
    if named:
        return named
    stem = os.path.splitext(os.path.basename(run.path))[0]
    return stem[:-2] if stem.endswith('_0') else stem


def plot_title(run: Run) -> str:
    """Return ``<scenario> — <file>`` (and a warning for an incomplete file)."""
    title = f'{_scenario_name(run)} — {os.path.basename(run.path)}'
    if run.coverage is not None and not run.coverage.complete:
        title += f' (INCOMPLETE: ends at t = {run.coverage.duration_s:.2f} s)'
    return title


def tracking_errors(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """Return (times (N,) s, |end effector - DMP target| (N,) m) as ``tracking_rms_m`` uses."""
    if len(run.target_t) < 1 or len(run.ee_t) < 1:
        return np.zeros(0), np.zeros(0)
    inside = (run.ee_t >= run.target_t[0]) & (run.ee_t <= run.target_t[-1])
    t = run.ee_t[inside]
    reference = np.column_stack([np.interp(t, run.target_t, run.target[:, i])
                                 for i in range(3)])
    return t, np.linalg.norm(run.ee[inside] - reference, axis=1)


def _velocity_figure(plt: Any, run: Run, qd: np.ndarray, limits: tuple[float, ...],
                     title: str) -> Any:
    figure, axes = plt.subplots(6, 1, sharex=True, figsize=(12, 11))
    for i, axis in enumerate(axes):
        axis.plot(run.joint_t, qd[:, i], lw=1.0, color='tab:blue', label='q̇ (/joint_states)')
        peak = float(np.max(np.abs(qd[:, i]))) if len(qd) else 0.0
        # Scaled to the motion: a limit far outside it would flatten the curve to a line.
        span = max(1.15 * peak, 1e-3)
        axis.set_ylim(-span, span)
        limit = limits[i]
        label = f'±limit {limit:.3g} rad/s'
        if limit <= span:
            axis.axhline(limit, color='r', ls='--', lw=0.8, label=label)
            axis.axhline(-limit, color='r', ls='--', lw=0.8)
        else:
            # Off scale: drawn at the edge, with its value, so that it is still visible.
            axis.axhline(span, color='r', ls=':', lw=1.2,
                         label=f'{label} (off scale: peak {peak / limit:.0%} of it)')
            axis.axhline(-span, color='r', ls=':', lw=1.2)
        axis.set_ylabel(f'q̇{i + 1} [rad/s]')
        axis.set_title(UR10_JOINTS[i], fontsize=8, loc='left')
        axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
        axis.grid(alpha=0.3)
    axes[-1].set_xlabel('t [s]')
    figure.suptitle(f'Joint velocities: {title}', fontsize=10)
    figure.tight_layout()
    return figure


def _path_figure(plt: Any, run: Run, title: str) -> Any:
    from matplotlib.lines import Line2D
    figure = plt.figure(figsize=(9, 6.5))
    axis = figure.add_subplot(projection='3d')
    if len(run.ee):
        axis.plot(*run.ee.T, color='tab:blue', label='end effector (/hqp/end_effector)')
    if len(run.target):
        axis.plot(*run.target.T, color='tab:orange', ls='--', label='DMP target (/dmp/target)')
    if run.goal is not None:
        axis.scatter(*run.goal, marker='*', s=80, color='k', label='goal (last /goal)')
    extent = [run.ee, run.target] + ([run.goal[None]] if run.goal is not None else [])
    for obstacle in run.obstacles:
        mesh = _ellipsoid_mesh(obstacle)
        axis.plot_wireframe(*mesh, color='r', lw=0.4, alpha=0.6)
        extent.append(np.stack([m.ravel() for m in mesh], axis=1))
    handles, labels = axis.get_legend_handles_labels()
    if run.obstacles:
        handles.append(Line2D([], [], color='r', lw=0.8))
        labels.append(f'obstacle{"s" if len(run.obstacles) > 1 else ""} at the end (/obstacles)')
    _equal_axes(axis, np.concatenate([e.reshape(-1, 3) for e in extent]))
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_zlabel('z [m]')
    axis.set_title(f'End-effector path: {title}', fontsize=10)
    # Outside the axes: inside, the legend hides part of the path.
    figure.legend(handles, labels, loc='center left', bbox_to_anchor=(0.68, 0.5), fontsize=8)
    figure.subplots_adjust(left=0.0, right=0.7)
    return figure


def _clearance_figure(plt: Any, run: Run, safety_distance: float, title: str) -> Any:
    figure, axis = plt.subplots(figsize=(12, 3.8))
    axis.plot(run.clearance_t, run.clearance, lw=1.0, color='tab:blue',
              label='clearance, robot to obstacles (/sim/clearance, MuJoCo ground truth)')
    axis.axhspan(0.0, safety_distance, color='orange', alpha=0.25,
                 label=f'safety distance {safety_distance:g} m (collision-avoidance task)')
    axis.axhline(0.0, color='r', lw=0.8, label='contact')
    k = int(np.argmin(run.clearance))
    axis.plot(run.clearance_t[k], run.clearance[k], 'v', color='k', label='minimum')
    axis.annotate(f'min {run.clearance[k]:.3f} m at t = {run.clearance_t[k]:.2f} s',
                  (run.clearance_t[k], run.clearance[k]), textcoords='offset points',
                  xytext=(10, 12), fontsize=8)
    top = float(np.max(run.clearance[np.isfinite(run.clearance)], initial=safety_distance))
    axis.set_ylim(min(0.0, float(run.clearance[k])) - 0.02, max(top, safety_distance) * 1.1)
    axis.set_xlabel('t [s]')
    axis.set_ylabel('clearance [m]')
    axis.set_title(f'Clearance: {title}', fontsize=10)
    # Outside the axes, so that it hides no data.
    axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def _tracking_figure(plt: Any, t: np.ndarray, errors: np.ndarray, title: str) -> Any:
    figure, axis = plt.subplots(figsize=(12, 3.5))
    axis.plot(t, errors * 1000.0, lw=1.0, color='tab:blue',
              label='|end effector − DMP target| (interpolated at each feedback)')
    rms = float(np.sqrt(np.mean(errors ** 2)))
    axis.axhline(rms * 1000.0, color='tab:green', ls='--', lw=0.8,
                 label=f'RMS {rms * 1000.0:.2f} mm (tracking_rms_m)')
    axis.set_xlabel('t [s]')
    axis.set_ylabel('tracking error [mm]')
    axis.set_ylim(0.0, max(float(np.max(errors)) * 1000.0 * 1.15, 1e-3))
    axis.set_title(f'Tracking error: {title}', fontsize=10)
    # Outside the axes, so that it hides no data.
    axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def make_plots(path: str | Run, out_dir: str,
               velocity_limits: tuple[float, ...] = VELOCITY_LIMITS,
               safety_distance: float = SAFETY_DISTANCE) -> list[str]:
    """Write the PNG plots of a run; plots without data are not written.

    ``joint_velocities.png``, ``end_effector_path.png``, ``clearance.png`` and
    ``tracking_error.png``, each titled with the scenario and the file.

    Args:
        path: A recording (file or bag folder), or a :class:`Run` already loaded.
        out_dir: Where the PNGs go (created).
        velocity_limits: (6,) rad/s, drawn as the ±limit lines.
        safety_distance: m, shaded on the clearance plot.

    Returns:
        The paths written.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    run = path if isinstance(path, Run) else load_run(path)
    os.makedirs(out_dir, exist_ok=True)
    title = plot_title(run)
    figures = []
    qd = joint_velocities(run)
    if len(qd):
        figures.append(('joint_velocities.png',
                        _velocity_figure(plt, run, qd, velocity_limits, title)))
    if len(run.ee) or len(run.target):
        figures.append(('end_effector_path.png', _path_figure(plt, run, title)))
    if len(run.clearance):
        figures.append(('clearance.png', _clearance_figure(plt, run, safety_distance, title)))
    t, errors = tracking_errors(run)
    if len(t):
        figures.append(('tracking_error.png', _tracking_figure(plt, t, errors, title)))
    written = []
    for name, figure in figures:
        written.append(os.path.join(out_dir, name))
        figure.savefig(written[-1], dpi=100)
        plt.close(figure)
    return written


def _format(metrics: dict[str, Any]) -> str:
    lines = []
    for key, value in metrics.items():
        if isinstance(value, float):
            value = f'{value:.6g}'
        elif isinstance(value, list) and value and isinstance(value[0], float):
            value = '[' + ', '.join(f'{v:.4g}' for v in value) + ']'
        definition = f'  ({shared.DEFINITIONS[key]})' if key in shared.DEFINITIONS else ''
        lines.append(f'{key:<24} {value}{definition}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print a run's metrics and write its plots; returns the exit code."""
    parser = argparse.ArgumentParser(prog='hqp-dmp report',
                                     description='Metrics and plots of a recorded run.')
    parser.add_argument('file', help='MCAP recording, or a rosbag2 bag folder')
    parser.add_argument('--out', help='directory for the plots (default FILE_report/)')
    parser.add_argument('--json', action='store_true', help='print the metrics as JSON')
    parser.add_argument('--accel-limit', type=float, default=ACCELERATION_LIMIT,
                        help='joint acceleration limit, rad/s² (default 5)')
    parser.add_argument('--no-plots', action='store_true', help='metrics only')
    parser.add_argument('--safety-distance', type=float, default=SAFETY_DISTANCE, metavar='M',
                        help='shaded on the clearance plot (default 0.02 m, as in the stacks)')
    options = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    try:
        run = load_run(options.file)
        metrics = compute_metrics(run, accel_limit=options.accel_limit)
    except (FileNotFoundError, ValueError) as error:
        print(f'hqp-dmp report: {error}', file=sys.stderr)
        return 2
    if run.coverage is not None and not run.coverage.complete:
        print(f'hqp-dmp report: WARN: {mcap_reader.incomplete_warning(run.coverage)}',
              file=sys.stderr)
    if not options.no_plots:
        out = options.out or os.path.splitext(options.file.rstrip(os.sep))[0] + '_report'
        metrics['plots'] = make_plots(run, out, safety_distance=options.safety_distance)
    print(json.dumps(metrics, indent=2) if options.json else _format(metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())
