"""Checks of the controller's inputs beyond their message format: order, rate, reach, load.

``hqp_dmp.conversions`` refuses what cannot be read (NaN, wrong lengths, missing joints, another
frame). What is readable but still wrong is caught here, each kind with a counter of its own
(shown in ``/hqp/status``) and a log line throttled per kind, so that a flood of one kind of bad
input neither floods the log nor hides another kind:

* joint states stamped earlier than the last accepted one (a replayed or restarted driver);
  unstamped states (stamp 0) are not ordered;
* joint states carrying joints the controller does not know (logged, the known ones are used);
* joint states faster than ``JOINT_STATE_RATE_LIMIT`` (the newest is used, the count of states
  never used is kept);
* targets and goals beyond the UR10's reach, and targets farther than the controller's
  ``max_target_offset`` from the measured end-effector (a jump: tracking it would send the arm
  off at full speed);
* goals that jump more than ``GOAL_JUMP`` at once (accepted: the attractive field saturates its
  speed, but it is worth saying);
* obstacle markers beyond ``MAX_MARKERS_PER_MESSAGE`` in one message or ``MAX_TRACKED`` in all:
  reading a marker costs about 80 us, so 5000 of them would stall the 100 Hz timer for 0.4 s;
* more obstacles than ``MAX_CONTROLLER_OBSTACLES``: the controller gets the nearest ones;
* another publisher on the command topic (two controllers driving one arm);
* parameter changes refused by ``hqp_dmp.params``.
"""

import math
import time
from typing import Any, Callable, Sequence

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.reach import ur10_reach
from hqp_controller.robot import UR10Model
from hqp_dmp import conversions as cv
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

# The UR e-series publishes joint states at 500 Hz; anything much faster is a fault upstream.
JOINT_STATE_RATE_LIMIT = 600.0
GOAL_JUMP = 0.5
MAX_MARKERS_PER_MESSAGE = 100
MAX_TRACKED = 100
MAX_CONTROLLER_OBSTACLES = 20
LOG_PERIOD = 1.0

COUNTERS = ('backwards_joint_states', 'unknown_joint_names', 'joint_state_bursts',
            'superseded_joint_states', 'unreachable_targets', 'far_targets', 'unreachable_goals',
            'goal_jumps', 'obstacle_markers_capped', 'obstacles_not_controlled',
            'other_command_publishers', 'other_publisher_detections', 'refused_parameters')


def check_reachable(position: Sequence[float], what: str) -> None:
    """Refuse a point (3,) m in base_link that no configuration of the UR10 reaches.

    Raises:
        ValueError: naming ``what``, the distance and the reach.
    """
    center, radius = ur10_reach()
    distance = float(np.linalg.norm(np.asarray(position, dtype=float) - center))
    if distance > radius:
        raise ValueError(f'{what} {np.round(position, 3).tolist()} is {distance:.3f} m from the '
                         f'shoulder, beyond the UR10 reach of {radius:.3f} m')


class CappedTracker(cv.ObstacleTracker):
    """An ``ObstacleTracker`` that reads at most so many markers per message and holds so many.

    Deletions are always applied; additions beyond either cap are dropped and counted in
    ``capped`` (markers already held may still be updated when the set is full).

    Args:
        per_message: most ADD markers read from one message.
        total: most obstacles held.
        **kwargs: ``ObstacleTracker`` fields.
    """

    def __init__(self, per_message: int = MAX_MARKERS_PER_MESSAGE, total: int = MAX_TRACKED,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.per_message = int(per_message)
        self.total = int(total)
        self.capped = 0

    def apply(self, msg: MarkerArray, now: float) -> list[str]:
        """Apply ``msg`` like ``ObstacleTracker.apply``, within the caps; see the class."""
        if len(msg.markers) <= self.per_message and len(self) + len(msg.markers) <= self.total:
            return super().apply(msg, now)
        held = set(self._tracked)
        kept: list[Marker] = []
        added = dropped = 0
        for marker in msg.markers:
            key = f'{marker.ns}/{marker.id}'
            if marker.action == Marker.DELETEALL:
                held = {k for k in held if marker.ns and not k.startswith(marker.ns + '/')}
            elif marker.action == Marker.DELETE:
                held.discard(key)
            elif added >= self.per_message or (key not in held and len(held) >= self.total):
                dropped += 1
                continue
            else:
                added += 1
                held.add(key)
            kept.append(marker)
        problems = super().apply(MarkerArray(markers=kept), now)
        if dropped:
            self.capped += dropped
            problems.append(f'{dropped} of {len(msg.markers)} markers dropped: at most '
                            f'{self.per_message} read per message and {self.total} obstacles '
                            f'held')
        return problems


def arm_points(robot: UR10Model, q: np.ndarray) -> np.ndarray:
    """Return the segment end points and tool0 of the arm at ``q`` (6,) rad, (11, 3) m."""
    kinematics = robot.forward(q)
    return np.vstack([kinematics.segment_starts, kinematics.segment_ends,
                      kinematics.tool_position[None, :]])


def nearest_obstacles(obstacles: Sequence[Ellipsoid], points: np.ndarray, count: int
                      ) -> list[Ellipsoid]:
    """Return the ``count`` obstacles nearest to the robot, in their given order.

    Args:
        obstacles: the candidates.
        points: (n, 3) points of the arm (joint origins, tool0), m; the distance of an obstacle
            is that of its centre to the nearest point less its largest semi-axis, a cheap and
            conservative order of which obstacles can touch the arm first.
        count: how many to keep.
    """
    if len(obstacles) <= count:
        return list(obstacles)
    centers = np.array([o.center for o in obstacles])
    sizes = np.array([float(np.max(o.semi_axes)) for o in obstacles])
    gaps = np.min(np.linalg.norm(centers[:, None, :] - points[None, :, :], axis=2), axis=1)
    keep = np.sort(np.argsort(gaps - sizes, kind='stable')[:count])
    return [obstacles[i] for i in keep]


class InputGuard:
    """Counters and throttled log lines for the controller node's inputs (see the module).

    Args:
        joint_names: the joints the controller reads.
        logger: an rclpy logger (``warning``, ``error``, ``info``).
        clock: monotonic seconds for the log throttle (wall time whatever the node clock).
    """

    def __init__(self, joint_names: Sequence[str], logger: Any,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.joint_names = frozenset(joint_names)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._logger = logger
        self._clock = clock
        self._logged: dict[str, float] = {}
        self._last_stamp: float | None = None
        self._unused = 0
        self._window_start: float | None = None
        self._window_count = 0
        self._goal: np.ndarray | None = None

    def log(self, counter: str, text: str, level: str = 'warning', count: int | None = None
            ) -> None:
        """Log ``text`` with the running count of ``counter``, at most once per second per kind.

        Args:
            counter: the kind; one of ``COUNTERS`` unless ``count`` is given.
            text: what happened.
            level: ``warning``, ``error`` or ``info``.
            count: the running count, for counters kept elsewhere (the node's own).
        """
        now = self._clock()
        if now - self._logged.get(counter, -math.inf) < LOG_PERIOD:
            return
        self._logged[counter] = now
        count = self.counters[counter] if count is None else count
        line = f'{text} ({counter.replace("_", " ")}: {count})'
        # rclpy fixes a call site's severity at its first call: one call per severity.
        if level == 'error':
            self._logger.error(line)
        elif level == 'info':
            self._logger.info(line)
        else:
            self._logger.warning(line)

    def _count(self, counter: str, text: str, level: str = 'warning', by: int = 1) -> None:
        self.counters[counter] += by
        self.log(counter, text, level)

    def joint_state(self, msg: JointState, now: float) -> None:
        """Check a joint state already read by ``conversions.joint_state_to_arrays``.

        Args:
            msg: the message.
            now: receive time, s, node clock.

        Raises:
            ValueError: its stamp is earlier than the last accepted one.
        """
        stamp = cv.stamp_to_seconds(msg.header.stamp)
        if stamp > 0.0:
            if self._last_stamp is not None and stamp < self._last_stamp:
                self._count('backwards_joint_states', f'refused a joint state stamped '
                            f'{stamp:.6f} s, before the last one at {self._last_stamp:.6f} s')
                raise ValueError('timestamp went backwards')
            self._last_stamp = stamp
        unknown = [name for name in msg.name if name not in self.joint_names]
        if unknown:
            self._count('unknown_joint_names', f'joint state carries joints {unknown} the '
                        f'controller does not know: ignored, the known ones are used', 'info')
        self._unused += 1
        if self._window_start is None or now < self._window_start:
            self._window_start, self._window_count = now, 0
        self._window_count += 1
        elapsed = now - self._window_start
        if elapsed >= 1.0:
            rate = self._window_count / elapsed
            if rate > JOINT_STATE_RATE_LIMIT:
                self._count('joint_state_bursts', f'joint states arrive at {rate:.0f} Hz (> '
                            f'{JOINT_STATE_RATE_LIMIT:g} Hz): only the newest is used per tick')
            self._window_start, self._window_count = now, 0

    def tick(self) -> None:
        """Note that a control tick used the newest joint state."""
        if self._unused > 1:
            self.counters['superseded_joint_states'] += self._unused - 1
        self._unused = 0

    def states_lost(self) -> None:
        """Forget the last stamp (the watchdog stopped the arm): a restarted driver is accepted."""
        self._last_stamp = None

    def target(self, position: np.ndarray, end_effector: np.ndarray | None,
               max_offset: float) -> None:
        """Check a tracking target, m, against the reach and the measured end-effector, m.

        Raises:
            ValueError: unreachable, or farther than ``max_offset`` m from the end-effector.
        """
        try:
            check_reachable(position, 'target')
        except ValueError:
            self.counters['unreachable_targets'] += 1
            raise
        if end_effector is not None:
            offset = float(np.linalg.norm(position - end_effector))
            if offset > max_offset:
                self.counters['far_targets'] += 1
                raise ValueError(f'target {np.round(position, 3).tolist()} is {offset:.3f} m from '
                                 f'the end-effector (> {max_offset:g} m): a jump')

    def goal(self, position: np.ndarray) -> None:
        """Check a goal, m: refused beyond the reach, counted when it jumps far.

        Raises:
            ValueError: unreachable.
        """
        try:
            check_reachable(position, 'goal')
        except ValueError:
            self.counters['unreachable_goals'] += 1
            raise
        if self._goal is not None:
            jump = float(np.linalg.norm(position - self._goal))
            if jump > GOAL_JUMP:
                self._count('goal_jumps', f'goal jumped {jump:.3f} m at once; the attractive '
                            f'field moves the arm there at its saturated speed', 'info')
        self._goal = np.array(position, dtype=float)

    def obstacles(self, obstacles: Sequence[Ellipsoid], points: Callable[[], np.ndarray]
                  ) -> list[Ellipsoid]:
        """Return at most ``MAX_CONTROLLER_OBSTACLES`` obstacles, the nearest to ``points()``."""
        if len(obstacles) <= MAX_CONTROLLER_OBSTACLES:
            return list(obstacles)
        left_out = len(obstacles) - MAX_CONTROLLER_OBSTACLES
        self._count('obstacles_not_controlled', f'{len(obstacles)} obstacles: the '
                    f'{MAX_CONTROLLER_OBSTACLES} nearest to the arm are avoided, {left_out} '
                    f'are not', by=left_out)
        return nearest_obstacles(obstacles, points(), MAX_CONTROLLER_OBSTACLES)

    def markers_capped(self, tracker: CappedTracker) -> None:
        """Copy the tracker's count of dropped markers (it logs through the rejections)."""
        self.counters['obstacle_markers_capped'] = tracker.capped

    def command_publishers(self, node: Node, topic: str) -> int:
        """Count the publishers on ``topic`` other than ``node``'s own one, and report them.

        Returns:
            How many others there are now (0 when the node is the only one).
        """
        others = max(0, node.count_publishers(topic) - 1)
        if others and not self.counters['other_command_publishers']:
            self.counters['other_publisher_detections'] += 1
        self.counters['other_command_publishers'] = others
        if others:
            names = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                           for i in node.get_publishers_info_by_topic(topic))
            self.log('other_command_publishers', f'{others} other publisher(s) on {topic}: '
                     f'{names}; two controllers must not drive one arm', 'error')
        return others

    def parameter_refused(self, reason: str) -> None:
        """Count a refused parameter change (``params.declare`` logs the reason)."""
        self.counters['refused_parameters'] += 1
