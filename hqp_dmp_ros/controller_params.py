"""The controller node's parameters (declared with descriptions and ranges) and its core.

``PARAMETERS`` are the node's own; ``LIVE_PARAMETERS`` may change at run time, and the node reads
them once per change rather than through rclpy every tick.
"""

from typing import Any

from hqp_controller.controller import Controller, ControllerConfig
from hqp_controller.robot_description import DEFAULT_ACCELERATION_LIMIT, load, RobotDescription
from hqp_controller.twist_jog import JogConfig
from hqp_dmp_ros.package_files import environment_parameters, stack_file
from hqp_dmp_ros.params import Param, with_defaults

PARAMETERS = (
    Param('rate', 100.0, 'Control rate, Hz: on the steady clock, or on sim time with '
          'use_sim_time.',
          low=1.0, high=1000.0, read_only=True),
    Param('mode', 'tracking', 'Reference: tracking follows /dmp/target (Eq. 3.4); attractor '
          'goes to /goal with the attractive field (Eqs. 4.2-4.5).',
          choices=('tracking', 'attractor')),
    Param('stack', 'table_4_4_smooth', 'Stack preset (config/stacks/<name>.yaml) or YAML path; '
          'the default protects tool0 and every link (docs/latency_budget.md).',
          read_only=True),
    Param('safe_exit', 'predict', 'Command when the active search hits its iteration cap '
          '(Alg. 3): zero, predict or hold.', choices=('zero', 'predict', 'hold'),
          read_only=True),
    Param('max_iterations', 100, 'Active-search iteration cap of the HQP solver.', low=1,
          high=10000, read_only=True),
    Param('kappa', 0.2, 'Default gain of the inequality tasks (Eqs. 3.5, 3.9, 3.11).',
          low=0.001, high=1.0, read_only=True),
    Param('acceleration_limit', DEFAULT_ACCELERATION_LIMIT, 'Cap of every joint acceleration '
          "bound (Eq. 3.7), rad/s^2; default the largest of the robot description's, so no cap.",
          low=0.1, high=100.0, read_only=True),
    Param('acceleration_limits', list(load().qdd_max), 'Joint acceleration bounds (Eq. 3.7), '
          'rad/s^2, in the joint order of the robot description, each capped at '
          "acceleration_limit; also the watchdog's deceleration; default the description's own "
          "(5 rad/s^2 at every joint of a UR, MoveIt's value; Franka's published limits on the "
          'Panda).', low=0.1, high=100.0, length=load().dof, read_only=True),
    Param('velocity_limits', list(load().qd_max), 'Joint speed limits, rad/s, in the joint '
          "order of the robot description; default its own (the UR10's: the CB3's of "
          "ur_description, as example-robot-data's URDF allows 2.16-3.2 rad/s, more than the "
          'real arm).', low=0.01, high=10.0, length=load().dof,
          read_only=True),
    Param('velocity_scale', 1.0, 'Fraction of velocity_limits used as the bounds (Eq. 3.6).',
          low=0.01, high=1.0, read_only=True),
    Param('state_timeout', 0.05, 'Joint states older than this (s, node clock) stop the arm.',
          low=0.001, high=10.0),
    Param('target_timeout', 0.1, 'Tracking: with no /dmp/target for this long (s) the '
          'end-effector holds its position.', low=0.001, high=60.0),
    Param('frame_id', 'base_link', 'Frame of targets, goals, obstacles and the end-effector.',
          read_only=True),
    Param('joint_prefix', '', "Prefix of the joint names (the UR driver's tf_prefix).",
          read_only=True),
    Param('status_rate', 10.0, 'Rate of /hqp/status on the node clock, Hz, with p50/p99 of the '
          'tick times since the last one; 0 publishes it every tick.', low=0.0, high=1000.0),
    Param('max_catch_up', 5, 'Wall time: after a late wake-up, at most this many missed cycles '
          'run at once (so the rate and the acceleration ramps keep wall time); more are '
          'skipped and counted. 0 drops them all, like a plain timer. Unused with use_sim_time.',
          low=0, high=100, read_only=True),
    Param('loop_priority', 0, 'Wall time: SCHED_FIFO priority of the control loop thread '
          '(1-99, as ros2_control_node gives its update loop; needs CAP_SYS_NICE, else a '
          'warning and normal scheduling); 0 keeps normal scheduling. Unused with use_sim_time.',
          low=0, high=99, read_only=True),
    Param('loop_slice', 0.0, 'Wall time: EEVDF time slice asked for the control loop thread, s '
          '(Linux >= 6.12, unprivileged, normal scheduling kept): a slice shorter than those '
          'of the other threads lets a woken tick preempt them at once. 0: the kernel default.',
          low=0.0, high=0.1, read_only=True),
    Param('own_session', False, 'Wall time, the controller executable: start a session of its '
          'own, so that the autogroup scheduler of the kernel shares the CPU with the session '
          'that started it as one group (hqp_dmp_ros.scheduling_group; unprivileged). SIGTERM '
          'then comes when the parent exits; Ctrl-C in a terminal only through the launcher.',
          read_only=True),
    Param('max_obstacle_speed', 1.0, 'Fastest obstacle believed, m/s: a faster velocity '
          'estimate from /obstacles stamps is untrusted, and the obstacle is held static with a '
          'larger margin (hqp_dmp_ros.obstacle_tracker.ObstacleTracker).', low=0.01, high=10.0,
          read_only=True),
    Param('max_target_offset', 0.5, 'Targets farther than this from the measured end-effector '
          '(m) are refused as jumps.', low=0.01, high=10.0),
    Param('twist_timeout', JogConfig.timeout, 'A /hqp/twist_cmd older than this by its stamp '
          '(s) is stale and ramps to zero.', low=0.001, high=10.0, read_only=True),
    Param('twist_ramp', JogConfig.ramp, 'Time over which a stale twist ramps to zero, s.',
          low=0.001, high=10.0, read_only=True),
)
LIVE_PARAMETERS = ('mode', 'state_timeout', 'target_timeout', 'max_target_offset')


def parameters(description: RobotDescription) -> tuple[Param, ...]:
    """Return ``PARAMETERS`` with the defaults of ``description``'s arm (limits, joint count)."""
    return with_defaults(PARAMETERS, {'acceleration_limit': description.acceleration_limit,
                                      'acceleration_limits': list(description.qdd_max),
                                      'velocity_limits': list(description.qd_max)})


def make_controller(params: dict[str, Any], description: RobotDescription) -> Controller:
    """Build the controller core from the node's parameters."""
    limits = [float(v) * float(params['velocity_scale']) for v in params['velocity_limits']]
    cap = float(params['acceleration_limit'])
    accelerations = [min(float(v), cap) for v in params['acceleration_limits']]
    config = ControllerConfig(
        stack=stack_file(str(params['stack'])), rate=float(params['rate']),
        kappa=float(params['kappa']),
        safe_exit=str(params['safe_exit']), max_iterations=int(params['max_iterations']),
        robot=description,
        qd_max=limits, qdd_max=accelerations,
        task_parameters=environment_parameters())
    return Controller(config)
