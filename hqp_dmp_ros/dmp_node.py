"""ROS 2 shell of the DMP trajectory generator (Fig. 6.1's trajectory node).

Learns its demonstration at start (parameters choose the demonstration, the formulation, tau,
the basis count and the obstacle coupling). On ``/goal`` (geometry_msgs/PointStamped) it plans
from the current end-effector position (``/hqp/end_effector``) and streams
``/dmp/target`` (trajectory_msgs/MultiDOFJointTrajectory, one point: position, velocity,
acceleration) at ``rate`` on the node clock, closed on the measured end-effector as §6.3.3 does.
A new goal mid-motion re-targets the running movement; a goal beyond the arm's reach or inside
the static environment (the pedestal, below the floor) is refused and counted (``rejected``).
``/obstacles`` markers feed the coupling terms; with ``coupling: none`` (read-only, the default)
nothing reads them, so the node does not subscribe to ``/obstacles`` nor track them (in a
campaign scene that tracking was a tenth of the run's CPU). All behaviour is in
``dmp_generator.generator.Generator``.

With ``orientation`` the tool orientation is planned too (a quaternion DMP on the same phase):
``/dmp/target`` then carries the rotation, angular velocity and acceleration, and
``/goal_pose`` (geometry_msgs/PoseStamped, transient local like ``/goal``) gives a goal
position and orientation; ``/goal`` keeps the running goal orientation (or, for a new movement,
the demonstration's last one).

``/goal`` is transient local, keep last 1 (``hqp_dmp_ros.qos``): a DMP node started or restarted
after the goal was given plans to it as soon as it has feedback. An exception in a callback is
logged once per kind and counted in ``rejected['faults']``; the node keeps running (the
controller holds its position when targets stop). Parameter requests rclpy cannot parse are
refused (``hqp_dmp_ros.params.GuardedParameterService``).

``/dmp/status`` (diagnostic_msgs/DiagnosticArray, every tick of a movement) is WARN while the
scaled path leaves the arm's reach and its targets are clipped to the reach sphere
(``reach_clip``); the first clipped target of a movement is logged once.
"""

from dataclasses import replace
import functools
import math
import time
import traceback
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from dmp_generator.avoidance import COUPLINGS
from dmp_generator.dmp import FORMULATIONS
from dmp_generator.generator import ARC_TABLES, DEMOS, Generator, GeneratorConfig
from dmp_generator.learning import FITS
from geometry_msgs.msg import PointStamped, PoseStamped
from hqp_controller import environment
from hqp_controller.reach import check_reachable
from hqp_controller.robot_description import RobotDescription
from hqp_dmp_ros import conversions
from hqp_dmp_ros.obstacle_input import CappedTracker
from hqp_dmp_ros.package_files import environment_file
from hqp_dmp_ros.params import declare, declare_robot, GuardedParameterService, Param
from hqp_dmp_ros.qos import GOAL_QOS
from hqp_dmp_ros.spin import spin_node
import numpy as np
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

_CORE = GeneratorConfig()

PARAMETERS = (
    Param('rate', 100.0, 'Target rate on the node clock, Hz (the controller rate).', low=1.0,
          high=1000.0, read_only=True),
    Param('demo', _CORE.demo, 'Demonstration learned at start: ellipsoid_arc (Eq. 5.17), '
          'minimum_jerk (Eq. 5.16), csv (t,x,y,z file) or mcap (a PointStamped/PoseStamped '
          'topic of a recording).', choices=DEMOS, read_only=True),
    Param('arc_table', _CORE.arc_table, 'Parameters of the ellipsoid arc: Table 6.1 (the UR10 '
          'of chapter 6) or Table 5.2.', choices=tuple(ARC_TABLES), read_only=True),
    Param('demo_path', _CORE.demo_path, 'CSV or MCAP file of the demonstration (demo csv, mcap).',
          read_only=True),
    Param('demo_topic', _CORE.demo_topic, 'Topic of the demonstration in the MCAP file.',
          read_only=True),
    Param('demo_start', list(_CORE.demo_start), 'Minimum-jerk demonstration start, m.',
          low=-10.0, high=10.0, length=3, read_only=True),
    Param('demo_goal', list(_CORE.demo_goal), 'Minimum-jerk demonstration goal, m.', low=-10.0,
          high=10.0, length=3, read_only=True),
    Param('demo_duration', _CORE.demo_duration, 'Duration of the synthetic demonstrations, s.',
          low=0.1, high=1000.0, read_only=True),
    Param('fit', _CORE.fit, 'Learning target: trajectory or forcing (dmp_generator.learning).',
          choices=FITS, read_only=True),
    Param('formulation', _CORE.formulation, 'Transformation system: schaal (Eq. 5.1), '
          'goal_separated (5.5), modified (5.7, Pastor/Hoffmann) or prada (5.9).',
          choices=FORMULATIONS, read_only=True),
    Param('tau', _CORE.tau, 'Time scale = duration of a movement, s.', low=0.1, high=1000.0,
          read_only=True),
    Param('n_basis', _CORE.n_basis, 'Gaussian basis functions per degree of freedom.', low=2,
          high=1000, read_only=True),
    Param('alpha_c', _CORE.alpha_c, 'Phase stopping gain (Eq. 5.8), 1/m^2; 0 disables it.',
          low=0.0, high=1e6, read_only=True),
    Param('coupling', _CORE.coupling, 'Obstacle coupling term: none, steering (Eq. 5.19) or '
          'dynamic_potential (Eq. 4.14).', choices=COUPLINGS, read_only=True),
    Param('steering_gamma', _CORE.steering_gamma, 'gamma of Eq. 5.19.', low=0.0, high=1e7,
          read_only=True),
    Param('steering_beta', _CORE.steering_beta, 'beta of Eq. 5.19, 1/rad.', low=0.0, high=1e4,
          read_only=True),
    Param('steering_decay', _CORE.steering_decay, 'Reach of the steering term, 1/m.', low=0.0,
          high=1e4, read_only=True),
    Param('potential_strength', _CORE.potential_strength, 'lambda of Eq. 4.13, m^2.', low=0.0,
          high=1e4, read_only=True),
    Param('potential_beta', _CORE.potential_beta, 'beta of Eq. 4.13.', low=1.0, high=100.0,
          read_only=True),
    Param('closed_loop', True, 'Restart the DMP every step from the measured end-effector, '
          'as §6.3.3 does; open loop uses the feedback only for phase stopping.',
          read_only=True),
    Param('goal_velocity_limit', _CORE.goal_velocity_limit, 'Speed at which the goal moves to '
          'a new goal given mid-motion, m/s.', low=1e-3, high=100.0, read_only=True),
    Param('goal_tolerance', _CORE.goal_tolerance, 'Distance to the goal under which a movement '
          'past tau is finished, m.', low=1e-5, high=1.0, read_only=True),
    Param('substeps', _CORE.substeps, 'Integration sub-steps per tick.', low=1, high=1000,
          read_only=True),
    Param('reach_clip', True, "Project targets beyond the arm's reach onto its "
          'reach sphere (less reach_margin), with a WARN in /dmp/status.', read_only=True),
    Param('reach_margin', _CORE.reach_margin, 'How far inside the farthest reachable point '
          'the clipping sphere is, m.', low=0.0, high=0.5, read_only=True),
    Param('feedback_timeout', 0.2, 'End-effector feedback older than this (s) is not used.',
          low=0.001, high=60.0),
    Param('frame_id', 'base_link', 'Frame of goals, targets, feedback and obstacles.',
          read_only=True),
    Param('orientation', _CORE.orientation, 'Also plan the tool orientation (quaternion DMP '
          'on the same phase): /dmp/target carries rotations and /goal_pose is accepted.',
          read_only=True),
    Param('demo_start_orientation', list(_CORE.demo_start_orientation), 'Synthetic '
          'demonstrations: start orientation, quaternion x, y, z, w.', low=-1.0, high=1.0,
          length=4, read_only=True),
    Param('demo_goal_orientation', list(_CORE.demo_goal_orientation), 'Synthetic '
          'demonstrations: final orientation, quaternion x, y, z, w.', low=-1.0, high=1.0,
          length=4, read_only=True),
    Param('goal_angular_velocity_limit', _CORE.goal_angular_velocity_limit, 'Rate at which '
          'the goal orientation moves to a new one given mid-motion, rad/s.', low=1e-3,
          high=100.0, read_only=True),
    Param('goal_orientation_tolerance', _CORE.goal_orientation_tolerance, 'Angle to the goal '
          'orientation under which a movement past tau is finished, rad.', low=1e-6, high=1.0,
          read_only=True),
)
_NODE_ONLY = ('rate', 'feedback_timeout', 'frame_id')
#: What one refused input of each counter of ``DmpNode.rejected`` is called in the log.
_SINGULAR = {'goals': 'goal', 'feedback': 'feedback', 'obstacles': 'obstacle marker'}


class DmpNode(Node):
    """The DMP trajectory generator node (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        """Create the node; ``kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""
        kwargs.setdefault('start_parameter_services', False)
        super().__init__('dmp_generator', **kwargs)
        self._robot = declare_robot(self)
        params = declare(self, PARAMETERS)
        self._environment = environment.load(environment_file())
        self._parameter_service = GuardedParameterService(self)
        self._frame_id = str(params['frame_id'])
        # Read on every tick: kept up to date by a callback rather than asked of rclpy.
        self._feedback_timeout = float(params['feedback_timeout'])
        self.add_post_set_parameters_callback(self._parameters_set)
        self._generator = _make_generator(params, self._robot)
        # Capped: thousands of markers in one message would stall this node's timers. None when
        # the coupling term uses no obstacles (its kind is read-only).
        self._tracker = (CappedTracker(frame_id=self._frame_id)
                         if params['coupling'] != 'none' else None)
        self._feedback: np.ndarray | None = None
        self._feedback_orientation: np.ndarray | None = None
        self._pending_orientation: np.ndarray | None = None
        self._feedback_time: float | None = None
        self._pending_goal: np.ndarray | None = None
        self._active = False
        self._finished_logged = False
        self._clip_logged = False
        self.rejected = {'goals': 0, 'feedback': 0, 'obstacles': 0, 'faults': 0}
        self._logged: dict[str, float] = {}
        self._faults_logged: set[tuple[str, str]] = set()

        self._target_pub = self.create_publisher(MultiDOFJointTrajectory, '/dmp/target', 10)
        self._target_msg: MultiDOFJointTrajectory | None = None
        self._status_pub = self.create_publisher(DiagnosticArray, '/dmp/status', 10)
        self._status_msg = DiagnosticArray(status=[DiagnosticStatus(
            name='dmp_generator', hardware_id='ur10', values=[
                KeyValue(key=key) for key in ('clipped_m', 'clip_steps', 'finished')])])
        self.create_subscription(PointStamped, '/goal', self._guarded(self._on_goal), GOAL_QOS)
        if self._generator.orientation is not None:
            self.create_subscription(PoseStamped, '/goal_pose', self._guarded(self._on_goal_pose),
                                     GOAL_QOS)
        self.create_subscription(PoseStamped, '/hqp/end_effector',
                                 self._guarded(self._on_feedback), 10)
        if self._tracker is not None:
            self.create_subscription(MarkerArray, '/obstacles', self._guarded(self._on_obstacles),
                                     10)
        self.create_timer(1.0 / float(params['rate']), self._guarded(self._on_tick))
        self.get_logger().info(
            f'DMP generator: demonstration {params["demo"]!r}, '
            f'formulation {params["formulation"]!r}, tau {params["tau"]:g} s, '
            f'{params["n_basis"]} basis functions, coupling {params["coupling"]!r}, '
            f'{"closed" if params["closed_loop"] else "open"} loop; waiting for /goal')

    @property
    def generator(self) -> Generator:
        """The generator core."""
        return self._generator

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _parameters_set(self, parameters: list) -> None:
        for parameter in parameters:
            if parameter.name == 'feedback_timeout':
                self._feedback_timeout = float(parameter.value)

    def _reject(self, what: str, error: Exception) -> None:
        self.rejected[what] += 1
        # Throttled per kind (rclpy throttles per call site): bad feedback at 100 Hz must not
        # hide the one bad goal.
        now = time.monotonic()
        if now - self._logged.get(what, -math.inf) >= 1.0:
            self._logged[what] = now
            self.get_logger().warning(f'ignored {_SINGULAR[what]}: {error} '
                                      f'({self.rejected[what]} so far)')

    def _guarded(self, callback: Callable[..., None]) -> Callable[..., None]:
        """Wrap a callback so that an exception is counted and logged, never a crash."""
        @functools.wraps(callback)
        def guarded(*args: Any) -> None:
            try:
                callback(*args)
            except Exception as error:  # noqa: B902 - the node keeps running whatever it is
                self.rejected['faults'] += 1
                kind = (callback.__name__, type(error).__name__)
                if kind not in self._faults_logged:
                    self._faults_logged.add(kind)
                    self.get_logger().error(f'{kind[0]} raised {kind[1]}: {error}\n'
                                            + ''.join(traceback.format_exception(error)))
        return guarded

    def _on_goal(self, msg: PointStamped) -> None:
        try:
            goal = conversions.point_to_array(msg, self._frame_id)
            self._check_goal(goal)
        except ValueError as error:
            self._reject('goals', error)
            return
        self._pending_goal = goal
        self._pending_orientation = None
        self._start_pending()

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        try:
            goal, rotation = conversions.pose_to_arrays(msg, self._frame_id)
            self._check_goal(goal)
        except ValueError as error:
            self._reject('goals', error)
            return
        self._pending_goal = goal
        self._pending_orientation = _quaternion(rotation)
        self._start_pending()

    def _check_goal(self, goal: np.ndarray) -> None:
        """Refuse a goal (3,) m beyond the arm's reach or inside the environment (ValueError)."""
        check_reachable(goal, 'goal', self._robot, self._environment)

    def _on_feedback(self, msg: PoseStamped) -> None:
        try:
            self._feedback, rotation = conversions.pose_to_arrays(msg, self._frame_id)
            self._feedback_orientation = _quaternion(rotation)
        except ValueError as error:
            self._reject('feedback', error)
            return
        self._feedback_time = self._now()
        self._start_pending()

    def _on_obstacles(self, msg: MarkerArray | list) -> None:
        # In direct mode (``hqp_dmp.direct``) the bus hands over the message's records, converted
        # once for this reader and the controller's: what ``apply`` reads of the message.
        records = msg if isinstance(msg, list) else conversions.marker_records(msg)
        for problem in self._tracker.apply_records(records, self._now()):
            self._reject('obstacles', ValueError(problem))

    _on_obstacles.direct_convert = conversions.marker_records

    def _start_pending(self) -> None:
        if self._pending_goal is None:
            return
        if self._feedback is None:
            self.get_logger().info('goal received; waiting for /hqp/end_effector to plan from',
                                   once=True)
            return
        goal, self._pending_goal = self._pending_goal, None
        orientation, self._pending_orientation = self._pending_orientation, None
        if self._active and not self._generator.finished:
            self.get_logger().info(f're-targeting the running movement to '
                                   f'{np.round(goal, 3).tolist()}')
        else:
            self.get_logger().info(f'planning from {np.round(self._feedback, 3).tolist()} to '
                                   f'{np.round(goal, 3).tolist()}')
        self._generator.set_goal(goal, self._feedback, orientation, self._feedback_orientation)
        self._active = True
        self._finished_logged = False
        self._clip_logged = False

    def _on_tick(self) -> None:
        if not self._active:
            return
        now = self._now()
        fresh = (self._feedback_time is not None
                 and now - self._feedback_time <= self._feedback_timeout)
        feedback = self._feedback if fresh else None
        feedback_orientation = self._feedback_orientation if fresh else None
        if self._tracker is not None:
            self._generator.set_obstacles(self._tracker.obstacles(now))
        position, velocity, acceleration = self._generator.step(feedback, now,
                                                                feedback_orientation)
        stamp = self.get_clock().now().to_msg()
        rotation = self._generator.orientation_target or (None, None, None)
        if self._target_msg is None:
            self._target_msg = conversions.target_to_msg(position, velocity, acceleration, stamp,
                                                         self._frame_id, *rotation)
        else:
            # One message for the run (conversions.fill_target_msg): seven fewer to build a tick.
            conversions.fill_target_msg(self._target_msg, position, velocity, acceleration,
                                        stamp, self._frame_id, *rotation)
        self._target_pub.publish(self._target_msg)
        self._publish_status(stamp, position)
        if self._generator.finished and not self._finished_logged:
            self._finished_logged = True
            self.get_logger().info(f'movement finished at {np.round(position, 3).tolist()}; '
                                   f'holding the goal')

    def _publish_status(self, stamp: Any, position: np.ndarray) -> None:
        generator = self._generator
        clipped = generator.clipped
        if clipped > 0.0 and not self._clip_logged:
            self._clip_logged = True
            _, radius = generator.reach
            self.get_logger().warning(
                f'the DMP path leaves the {self._robot.name.upper()} reach by {clipped:.3f} m: '
                f'targets are clipped to the reach sphere ({radius:.3f} m from the shoulder) from '
                f'{np.round(position, 3).tolist()} on')
        # Built once, updated in place (as the controller's status).
        array = self._status_msg
        status = array.status[0]
        if clipped > 0.0:
            status.level = DiagnosticStatus.WARN
            status.message = (f'target clipped to the reach: the DMP path leaves it by '
                              f'{clipped:.3f} m')
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'finished' if generator.finished else 'moving'
        clipped_m, clip_steps, finished = status.values
        clipped_m.value = repr(float(clipped))
        clip_steps.value = str(generator.clip_steps)
        finished.value = str(generator.finished)
        array.header.stamp = stamp
        self._status_pub.publish(array)


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """(4,) x, y, z, w of a (3, 3) rotation."""
    q = conversions.matrix_to_quaternion(rotation)
    return np.array([q.x, q.y, q.z, q.w])


def _make_generator(params: dict[str, Any], robot: RobotDescription) -> Generator:
    """Build the generator core from the node's parameters; it learns its demonstration."""
    return Generator(replace(GeneratorConfig.from_dict(
        {name: value for name, value in params.items() if name not in _NODE_ONLY}), robot=robot))


def main(args: list[str] | None = None) -> None:
    """Run the DMP generator until SIGINT (``ros2 run hqp_dmp dmp_generator``)."""
    spin_node(DmpNode, args)
