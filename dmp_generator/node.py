"""ROS 2 shell of the DMP trajectory generator (Fig. 6.1's trajectory node).

Learns its demonstration at start (parameters choose the demonstration, the formulation, tau,
the basis count and the obstacle coupling). On ``/goal`` (geometry_msgs/PointStamped) it plans
from the current end-effector position (``/hqp/end_effector``) and streams
``/dmp/target`` (trajectory_msgs/MultiDOFJointTrajectory, one point: position, velocity,
acceleration) at ``rate`` on the node clock, closed on the measured end-effector as §6.3.3 does.
A new goal mid-motion re-targets the running movement. ``/obstacles`` markers feed the coupling
terms. All behaviour is in ``dmp_generator.generator.Generator``.
"""

from typing import Any

from dmp_generator.generator import Generator
from geometry_msgs.msg import PointStamped, PoseStamped
from hqp_dmp import conversions as cv
from hqp_dmp.params import declare, Param
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

PARAMETERS = (
    Param('rate', 100.0, 'Target rate on the node clock, Hz (the controller rate).', low=1.0,
          high=1000.0, read_only=True),
    Param('demo', 'ellipsoid_arc', 'Demonstration learned at start: ellipsoid_arc (Eq. 5.17), '
          'minimum_jerk (Eq. 5.16), csv (t,x,y,z file) or mcap (a PointStamped/PoseStamped '
          'topic of a recording).', choices=('ellipsoid_arc', 'minimum_jerk', 'csv', 'mcap'),
          read_only=True),
    Param('arc_table', 'table_6_1', 'Parameters of the ellipsoid arc: Table 6.1 (UR10) or 5.2.',
          choices=('table_6_1', 'table_5_2'), read_only=True),
    Param('demo_file', '', 'CSV or MCAP file of the demonstration (demo csv or mcap).',
          read_only=True),
    Param('demo_topic', '/hqp/end_effector', 'Topic of the demonstration in the MCAP file.',
          read_only=True),
    Param('demo_start', [0.0, 0.0, 0.0], 'Minimum-jerk demonstration start, m.', low=-10.0,
          high=10.0, length=3, read_only=True),
    Param('demo_goal', [0.3, 0.3, 0.3], 'Minimum-jerk demonstration goal, m.', low=-10.0,
          high=10.0, length=3, read_only=True),
    Param('formulation', 'modified', 'Transformation system: schaal (Eq. 5.1), goal_separated '
          '(5.5), modified (5.7, Pastor/Hoffmann) or prada (5.9).',
          choices=('schaal', 'goal_separated', 'modified', 'prada'), read_only=True),
    Param('tau', 10.0, 'Time scale = duration of a movement, s.', low=0.1, high=1000.0,
          read_only=True),
    Param('n_basis', 50, 'Gaussian basis functions per degree of freedom.', low=2, high=1000,
          read_only=True),
    Param('alpha_phase_stop', 0.0, 'Phase stopping gain alpha_c (Eq. 5.8); 0 disables it.',
          low=0.0, high=1000.0, read_only=True),
    Param('coupling', 'none', 'Obstacle coupling term: none, steering (Eq. 5.19) or '
          'potential (Eq. 4.14).', choices=('none', 'steering', 'potential'), read_only=True),
    Param('closed_loop', True, 'Feed the measured end-effector back (§6.3.3).'),
    Param('feedback_timeout', 0.2, 'End-effector feedback older than this (s) is not used.',
          low=0.001, high=60.0),
    Param('frame_id', 'base_link', 'Frame of goals, targets, feedback and obstacles.',
          read_only=True),
)


class DmpNode(Node):
    """The DMP trajectory generator node (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        """Create the node; ``kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""
        super().__init__('dmp_generator', **kwargs)
        p = declare(self, PARAMETERS)
        self._frame_id = str(p['frame_id'])
        self._generator = _make_generator(p)
        self._tracker = cv.ObstacleTracker(frame_id=self._frame_id)
        self._feedback: np.ndarray | None = None
        self._feedback_time: float | None = None
        self._pending_goal: np.ndarray | None = None
        self._active = False
        self._finished_logged = False
        self.rejected = {'goals': 0, 'feedback': 0, 'obstacles': 0}

        self._target_pub = self.create_publisher(MultiDOFJointTrajectory, '/dmp/target', 10)
        self.create_subscription(PointStamped, '/goal', self._on_goal, 10)
        self.create_subscription(PoseStamped, '/hqp/end_effector', self._on_feedback, 10)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles, 10)
        self.create_timer(1.0 / float(p['rate']), self._on_tick)
        self.get_logger().info(
            f'DMP generator: demonstration {p["demo"]!r}, formulation {p["formulation"]!r}, '
            f'tau {p["tau"]:g} s, {p["n_basis"]} basis functions, coupling {p["coupling"]!r}; '
            f'waiting for /goal')

    @property
    def generator(self) -> Generator:
        """The generator core."""
        return self._generator

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reject(self, what: str, error: Exception) -> None:
        self.rejected[what] += 1
        self.get_logger().warning(f'ignored {what[:-1]}: {error} ({self.rejected[what]} so far)',
                                  throttle_duration_sec=1.0)

    def _on_goal(self, msg: PointStamped) -> None:
        try:
            goal = cv.point_to_array(msg, self._frame_id)
        except ValueError as error:
            self._reject('goals', error)
            return
        self._pending_goal = goal
        self._start_pending()

    def _on_feedback(self, msg: PoseStamped) -> None:
        try:
            self._feedback, _ = cv.pose_to_arrays(msg, self._frame_id)
        except ValueError as error:
            self._reject('feedback', error)
            return
        self._feedback_time = self._now()
        self._start_pending()

    def _on_obstacles(self, msg: MarkerArray) -> None:
        for problem in self._tracker.apply(msg, self._now()):
            self._reject('obstacles', ValueError(problem))

    def _start_pending(self) -> None:
        if self._pending_goal is None:
            return
        if self._feedback is None:
            self.get_logger().info('goal received; waiting for /hqp/end_effector to plan from',
                                   once=True)
            return
        goal, self._pending_goal = self._pending_goal, None
        if self._active and not self._generator.finished:
            self._generator.set_goal(goal)
            self.get_logger().info(f're-targeting the running movement to '
                                   f'{np.round(goal, 3).tolist()}')
        else:
            self._generator.set_goal(goal, self._feedback)
            self.get_logger().info(f'planning from {np.round(self._feedback, 3).tolist()} to '
                                   f'{np.round(goal, 3).tolist()}')
        self._active = True
        self._finished_logged = False

    def _on_tick(self) -> None:
        if not self._active:
            return
        now = self._now()
        feedback = None
        fresh = (self._feedback_time is not None
                 and now - self._feedback_time <= self.get_parameter('feedback_timeout').value)
        if self.get_parameter('closed_loop').value and fresh:
            feedback = self._feedback
        self._generator.set_obstacles(self._tracker.obstacles(now))
        position, velocity, acceleration = self._generator.step(feedback, now)
        self._target_pub.publish(cv.target_to_msg(position, velocity, acceleration,
                                                  self.get_clock().now().to_msg(),
                                                  self._frame_id))
        if self._generator.finished and not self._finished_logged:
            self._finished_logged = True
            self.get_logger().info(f'movement finished at {np.round(position, 3).tolist()}; '
                                   f'holding the goal')


def _make_generator(p: dict[str, Any]) -> Generator:
    """Build and train the generator core from the node's parameters."""
    raise NotImplementedError


def main(args: list[str] | None = None) -> None:
    """Run the DMP generator until SIGINT (``ros2 run hqp_dmp dmp_generator``)."""
    rclpy.init(args=args)
    node = DmpNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
