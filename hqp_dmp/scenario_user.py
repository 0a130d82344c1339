"""The scenario's user in a run: a node publishing its goals and obstacles at their sim times."""

from typing import Any, Callable

from geometry_msgs.msg import PointStamped
from hqp_dmp.scenario import Motion, Scenario, ScenarioObstacle
from hqp_dmp_ros import conversions
from hqp_dmp_ros.qos import GOAL_QOS
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import Marker, MarkerArray

#: A static obstacle is published again this often (s of sim time), as a perception system
#: would, so that a node started late still learns of it.
STATIC_REPUBLISH = 1.0


class ScenarioUser(Node):
    """Publishes a scenario's goals and obstacles at their sim times, on the user's topics.

    Moving obstacles are published every control period (their velocity is what the receivers
    estimate from successive stamped poses); static ones when they appear and every
    ``STATIC_REPUBLISH`` s; a vanishing one gets a DELETE. ``ground_truth``, when given, is
    called with the obstacles present whenever that set or one of their velocities changes, so
    that the simulation moves them exactly instead of following the markers.
    """

    def __init__(self, scenario: Scenario, period: float,
                 ground_truth: Callable[[list[ScenarioObstacle]], None] | None = None,
                 **kwargs: Any) -> None:
        """Create the node; ``period`` is the publishing period (s of sim time)."""
        super().__init__('scenario_user',
                         parameter_overrides=[Parameter('use_sim_time', value=True)], **kwargs)
        self._scenario = scenario
        self._ground_truth = ground_truth
        self._truth: tuple | None = None
        self._goal_pub = self.create_publisher(PointStamped, '/goal', GOAL_QOS)
        self._obstacle_pub = self.create_publisher(MarkerArray, '/obstacles', 10)
        self._goals_sent = 0
        self._published: dict[int, float] = {}
        self._deleted: set[int] = set()
        self._markers: dict[int, Marker] = {}
        self._moving = [o.moving for o in scenario.obstacles]
        self.create_timer(period, self.on_tick)

    def on_tick(self) -> None:
        """Publish the goals and obstacles due at the clock's time now (the timer's callback)."""
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        stamp = now.to_msg()
        goals = self._scenario.goals
        while self._goals_sent < len(goals) and goals[self._goals_sent].t <= t + 1e-9:
            goal = goals[self._goals_sent]
            self._goal_pub.publish(conversions.array_to_point(goal.position, stamp))
            self.get_logger().info(f'{t:.2f} s: goal {goal.position.tolist()}')
            self._goals_sent += 1
        markers = MarkerArray()
        # Each obstacle's motion is evaluated at most once per tick, without an Ellipsoid (which
        # validates itself).
        evaluated: dict[int, Any] = {}
        present = []
        for obstacle, moving in zip(self._scenario.obstacles, self._moving):
            i = obstacle.marker_id
            if obstacle.present(t + 1e-9):
                present.append(obstacle)
                last = self._published.get(i)
                if last is None or moving or t - last >= STATIC_REPUBLISH - 1e-9:
                    if last is None:
                        self.get_logger().info(f'{t:.2f} s: obstacle {obstacle.name!r} appears')
                    evaluated[i] = obstacle.motion(t)
                    markers.markers.append(self._marker(obstacle, evaluated[i], t, stamp))
                    self._published[i] = t
            elif i in self._published and i not in self._deleted:
                self.get_logger().info(f'{t:.2f} s: obstacle {obstacle.name!r} vanishes')
                markers.markers.append(conversions.delete_marker('scenario', i, stamp))
                self._deleted.add(i)
        if markers.markers:
            self._obstacle_pub.publish(markers)
        if self._ground_truth is not None:
            truth = tuple((o.marker_id, self.obstacle_velocity(o, t, evaluated)) for o in present)
            if truth != self._truth:
                self._ground_truth(present)
                self._truth = truth

    def _marker(self, obstacle: ScenarioObstacle, motion: Motion, t: float,
                stamp: Any) -> Marker:
        """Return the marker of ``obstacle`` with ``motion`` (at ``t`` s), stamped ``stamp``.

        Building a ``Marker`` costs more than the rest of a tick here: each obstacle's is built
        once (from ``obstacle.at(t)``) and its stamp and position (all that changes: its shape
        and orientation are the scenario's) are updated in place. That is safe because every
        message of the lockstep graph is taken within its control cycle (``hqp_dmp.direct``),
        before the next tick.
        """
        marker_id = obstacle.marker_id
        marker = self._markers.get(marker_id)
        if marker is None:
            marker = conversions.ellipsoid_to_marker(obstacle.at(t), marker_id, stamp,
                                                     ns='scenario')
            self._markers[marker_id] = marker
            return marker
        marker.header.stamp = stamp
        position = marker.pose.position
        position.x, position.y, position.z = motion.center.tolist()
        return marker

    @staticmethod
    def obstacle_velocity(obstacle: ScenarioObstacle, t: float, evaluated: dict[int, Any]
                          ) -> tuple[float, ...]:
        """Return the velocity (m/s) of a present obstacle at ``t`` (``obstacle.at(t)``'s).

        ``evaluated`` holds the ``obstacle.motion(t)`` already computed at ``t``, by marker id.
        """
        done = evaluated.get(obstacle.marker_id)
        return tuple((obstacle.motion(t) if done is None else done).velocity.tolist())
