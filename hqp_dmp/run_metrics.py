"""Metrics of a recorded run (``hqp_dmp.report`` lists what each one means)."""

import math
import os
from typing import Any

from hqp_controller.robot_description import DEFAULT_ACCELERATION_LIMIT, load
from hqp_dmp import metrics as shared
from hqp_dmp.recorded_run import joint_velocities, load_run, Run
import numpy as np

#: The default arm's limits (hqp_controller.robot_description).
VELOCITY_LIMITS = load().qd_max
ACCELERATION_LIMIT = DEFAULT_ACCELERATION_LIMIT
SOLVE_TIME_KEYS = {'solve_time_us': 1.0, 'solve_time_ms': 1e3, 'solve_time_s': 1e6}
TOTAL_KEYS = ('safe_exits_total', 'safe_exit_count')
_FALSE = {'', 'false', '0', 'no', 'none', 'off', '0.0'}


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
    result: dict[str, Any] = {'joint_names': list(run.joint_names), 'joint_samples': len(run.q)}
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


def tracking_errors(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """Return (times (N,) s, |end effector - DMP target| (N,) m) as ``tracking_rms_m`` uses."""
    if len(run.target_t) < 1 or len(run.ee_t) < 1:
        return np.zeros(0), np.zeros(0)
    inside = (run.ee_t >= run.target_t[0]) & (run.ee_t <= run.target_t[-1])
    t = run.ee_t[inside]
    reference = np.column_stack([np.interp(t, run.target_t, run.target[:, i])
                                 for i in range(3)])
    return t, np.linalg.norm(run.ee[inside] - reference, axis=1)


def _tracking(run: Run) -> tuple[float | None, int]:
    t, errors = tracking_errors(run)
    if not len(t):
        return None, 0
    return float(np.sqrt(np.mean(errors ** 2))), int(len(t))


def compute_metrics(path: str | Run, accel_limit: float = ACCELERATION_LIMIT,
                    velocity_limits: tuple[float, ...] | None = None) -> dict[str, Any]:
    """Compute the run's metrics (see the module docstring); JSON-serializable.

    Args:
        path: An MCAP recording (of the UR10), or a :class:`Run` already loaded.
        accel_limit: Joint acceleration limit, rad/s².
        velocity_limits: Joint velocity limits, rad/s, in the robot's joint order; None: the
            robot description's.

    Returns:
        Metric name to value; ``None`` where the recording lacks the data.
    """
    run = path if isinstance(path, Run) else load_run(path)
    if velocity_limits is None:
        velocity_limits = load(run.robot).qd_max
    if (not accel_limit > 0.0 or len(velocity_limits) != len(run.joint_names)
            or min(velocity_limits) <= 0.0):
        raise ValueError(f'limits must be positive ({len(run.joint_names)} velocity limits)')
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
        'goal_error_m': shared.goal_error(run.q[-1] if len(run.q) else None, run.goal,
                                          run.robot),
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
