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
import json
import math
import os
import sys
from typing import Any

from dmp_generator import mcap_reader
from hqp_controller.robot_description import DEFAULT_ROBOT, load, SHIPPED
from hqp_dmp import metrics as shared
from hqp_dmp.recorded_run import load_run
from hqp_dmp.run_metrics import ACCELERATION_LIMIT, compute_metrics
from hqp_dmp.run_plots import make_plots, SAFETY_DISTANCE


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
    parser.add_argument('--robot', default=DEFAULT_ROBOT, choices=sorted(SHIPPED),
                        help=f'the arm recorded (default {DEFAULT_ROBOT})')
    parser.add_argument('--safety-distance', type=float, default=SAFETY_DISTANCE, metavar='M',
                        help='shaded on the clearance plot (default 0.02 m, as in the stacks)')
    options = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    for name, value, zero_allowed in (('--accel-limit', options.accel_limit, False),
                                      ('--safety-distance', options.safety_distance, True)):
        if not (math.isfinite(value) and (value >= 0.0 if zero_allowed else value > 0.0)):
            print(f'hqp-dmp report: {name} must be a finite number '
                  f'{">= 0" if zero_allowed else "> 0"}, got {value}', file=sys.stderr)
            return 2
    try:
        run = load_run(options.file, options.robot)
        metrics = compute_metrics(run, accel_limit=options.accel_limit)
    except (FileNotFoundError, ValueError) as error:
        print(f'hqp-dmp report: {error}', file=sys.stderr)
        return 2
    if run.coverage is not None and not run.coverage.complete:
        print(f'hqp-dmp report: WARN: {mcap_reader.incomplete_warning(run.coverage)}',
              file=sys.stderr)
    if not options.no_plots:
        out = options.out or os.path.splitext(options.file.rstrip(os.sep))[0] + '_report'
        metrics['plots'] = make_plots(run, out, load(run.robot).qd_max,
                                      safety_distance=options.safety_distance)
    print(json.dumps(metrics, indent=2) if options.json else _format(metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())
