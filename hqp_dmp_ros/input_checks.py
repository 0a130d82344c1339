"""Checks of the controller's inputs beyond their message format: order, rate, reach, load.

``hqp_dmp_ros.conversions`` refuses what cannot be read (NaN, wrong lengths, missing joints,
another frame). What is readable but still wrong is caught here, each kind with a counter of its
own (shown in ``/hqp/status``) and a log line throttled per kind, so that a flood of one kind of
bad input neither floods the log nor hides another kind:

* joint states stamped earlier than the last accepted one (a replayed or restarted driver);
  unstamped states (stamp 0) are not ordered;
* joint states carrying joints the controller does not know (logged, the known ones are used);
* joint states sent faster than ``JOINT_STATE_RATE_LIMIT`` (measured on the sender's sequence
  numbers and source timestamps; the newest is used, the count of states never used is kept);
* targets and goals beyond the UR10's reach, goals inside the static environment (the
  pedestal, below the floor), and targets farther than the controller's
  ``max_target_offset`` from the measured end-effector (a jump: tracking it would send the arm
  off at full speed);
* goals that jump more than ``GOAL_JUMP`` at once (accepted: the attractive field saturates its
  speed, but it is worth saying);
* joint states stamped more than ``STAMP_TOLERANCE`` in the future (refused without becoming the
  "last stamp", so a single one cannot make the real driver's next states look backwards);
  positions beyond the joint limits plus ``POSITION_MARGIN``; velocities beyond
  ``VELOCITY_FACTOR`` times the velocity limits; an effort list whose length is neither 0 nor
  that of the names;
* obstacle markers beyond the workspace, or beyond the caps of one message or of the set
  (``hqp_dmp_ros.obstacle_input.CappedTracker``; the controller reads only the first markers,
  straight from the CDR: ``hqp_dmp_ros.marker_cdr``);
* more obstacles than ``MAX_CONTROLLER_OBSTACLES``: the controller gets the nearest ones
  (``hqp_dmp_ros.obstacle_input.NearestSelection``);
* another publisher on the command topic (two controllers driving one arm);
* parameter changes refused by ``hqp_dmp_ros.params``.
"""

import math
import time
from typing import Any, Callable, Sequence

from hqp_controller.environment import Environment
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.reach import check_reachable
from hqp_controller.robot_description import DEFAULT_ROBOT
from hqp_dmp_ros import conversions
from hqp_dmp_ros.marker_cdr import read_marker_array  # noqa: F401 - imported from here
from hqp_dmp_ros.obstacle_input import CappedTracker, MAX_CONTROLLER_OBSTACLES, NearestSelection
from hqp_dmp_ros.obstacle_input import MAX_MARKERS_PER_MESSAGE  # noqa: F401 - imported from here
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

# The UR e-series publishes joint states at 500 Hz; anything much faster is a fault upstream.
JOINT_STATE_RATE_LIMIT = 600.0
#: Joint states per rate measurement (or one second, whichever comes first).
RATE_WINDOW = 100
GOAL_JUMP = 0.5
LOG_PERIOD = 1.0
#: rad beyond the joint limits that a measured position may lie (encoder noise, a limit overrun).
POSITION_MARGIN = 0.2
#: Measured speeds above this multiple of the velocity limits are not a UR10's.
VELOCITY_FACTOR = 1.5
#: s a joint-state stamp may lie ahead of the node clock (one lockstep period, transport skew).
STAMP_TOLERANCE = 0.1
#: s a stamp may lie behind its arrival and still age the state; older ones are from another
#: clock (a sim's time on a wall-clock controller) and the arrival time ages the state instead.
STAMP_TRUST = 1.0
#: Reported and finite-difference velocities agree within this many rad/s plus this fraction.
VELOCITY_AGREEMENT = (0.1, 0.5)

COUNTERS = ('backwards_joint_states', 'unknown_joint_names', 'joint_state_bursts',
            'superseded_joint_states', 'unreachable_targets', 'far_targets', 'unreachable_goals',
            'goal_jumps', 'obstacle_markers_capped', 'obstacles_not_controlled',
            'other_command_publishers', 'other_publisher_detections', 'refused_parameters',
            'future_joint_states', 'implausible_joint_positions', 'implausible_joint_velocities',
            'joint_effort_mismatches', 'inconsistent_joint_velocities', 'implausible_obstacles',
            'oversize_marker_arrays', 'other_joint_state_publishers',
            'other_joint_state_publisher_detections', 'malformed_parameter_requests',
            'unknown_parameters', 'callback_exceptions', 'tick_exceptions')


class InputGuard:
    """Counters and throttled log lines for the controller node's inputs (see the module).

    Args:
        joint_names: the joints the controller reads.
        logger: an rclpy logger (``warning``, ``error``, ``info``).
        clock: monotonic seconds for the log throttle (wall time whatever the node clock).
        q_limits: (q_min (n,), q_max (n,)) joint limits, rad; None: positions not judged.
        qd_limit: (n,) velocity limits, rad/s; None: velocities not judged.
        robot: the arm whose reach targets and goals are judged by (a name or description).
    """

    def __init__(self, joint_names: Sequence[str], logger: Any,
                 clock: Callable[[], float] = time.monotonic,
                 q_limits: tuple[np.ndarray, np.ndarray] | None = None,
                 qd_limit: np.ndarray | None = None, robot: Any = DEFAULT_ROBOT,
                 environment: Environment | None = None) -> None:
        self.joint_names = frozenset(joint_names)
        self.robot = robot
        self.environment = environment
        self.q_min, self.q_max = (None, None) if q_limits is None else (
            np.asarray(q_limits[0], dtype=float), np.asarray(q_limits[1], dtype=float))
        self.qd_limit = None if qd_limit is None else np.asarray(qd_limit, dtype=float)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._logger = logger
        self._clock = clock
        self._logged: dict[str, float] = {}
        self._last_stamp: float | None = None
        self._unused = 0
        self._received = 0
        self._last_number: int | None = None
        self._window: tuple[int, float] | None = None
        self._goal: np.ndarray | None = None
        self._unread_markers = 0
        self._nearest = NearestSelection(MAX_CONTROLLER_OBSTACLES)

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

    def joint_state(self, msg: JointState, q: np.ndarray, qdot: np.ndarray | None, now: float,
                    arrival: float, sent: tuple[int, float] | None = None) -> float:
        """Check a joint state already read by ``conversions.joint_state_to_arrays``.

        Args:
            msg: the message.
            q: (n,) its positions, rad, in the controller's joint order.
            qdot: (n,) its velocities, rad/s, or None.
            now: node clock, s.
            arrival: when it arrived, s, node clock (the DDS reception time on wall time).
            sent: (publication sequence number, source time s) from the DDS sample info, which
                time the sender's rate whatever this process's load; None: counts and ``now``.

        Returns:
            The time the state ages from, s: its stamp when trusted (not zero, not more than
            ``STAMP_TRUST`` before its arrival), its arrival otherwise.

        Raises:
            ValueError: implausible (see the module), or stamped in the future or earlier than
                the last accepted one.
        """
        self._check_plausible(msg, q, qdot)
        stamp = self._check_stamp(msg, now)
        trusted = 0.0 < stamp and arrival - stamp <= STAMP_TRUST
        unknown = [name for name in msg.name if name not in self.joint_names]
        if unknown:
            self._count('unknown_joint_names', f'joint state carries joints {unknown} the '
                        f'controller does not know: ignored, the known ones are used', 'info')
        self._note_rate(sent if sent is not None else (self._received + 1, now))
        return stamp if trusted else arrival

    def _check_plausible(self, msg: JointState, q: np.ndarray, qdot: np.ndarray | None
                         ) -> None:
        """Refuse efforts of the wrong length, positions or velocities beyond the limits."""
        if len(msg.effort) not in (0, len(msg.name)):
            self._refuse('joint_effort_mismatches', f'joint state has {len(msg.name)} names '
                         f'but {len(msg.effort)} efforts')
        if self.q_min is not None:
            beyond = np.maximum(self.q_min - POSITION_MARGIN - q, q - self.q_max - POSITION_MARGIN)
            if np.any(beyond > 0.0):
                self._refuse('implausible_joint_positions', f'joint positions {q.tolist()} lie '
                             f'up to {beyond.max():.3g} rad beyond the limits plus '
                             f'{POSITION_MARGIN:g} rad')
        if qdot is not None and self.qd_limit is not None:
            if np.any(np.abs(qdot) > VELOCITY_FACTOR * self.qd_limit):
                self._refuse('implausible_joint_velocities', f'joint velocities {qdot.tolist()} '
                             f'exceed {VELOCITY_FACTOR:g} x the velocity limits')

    def _check_stamp(self, msg: JointState, now: float) -> float:
        """Refuse a stamp in the future or before the last one; return it, s (0: none)."""
        stamp = conversions.stamp_to_seconds(msg.header.stamp)
        if stamp > now + STAMP_TOLERANCE:
            self._refuse('future_joint_states', f'refused a joint state stamped {stamp:.6f} s, '
                         f'{stamp - now:.3g} s ahead of the node clock (> {STAMP_TOLERANCE:g} s)')
        if stamp > 0.0:
            if self._last_stamp is not None and stamp < self._last_stamp:
                self._refuse('backwards_joint_states', f'refused a joint state stamped '
                             f'{stamp:.6f} s, before the last one at {self._last_stamp:.6f} s')
            self._last_stamp = stamp
        return stamp

    def _note_rate(self, sent: tuple[int, float]) -> None:
        """Count states superseded in the queue, and the windows sent faster than the limit."""
        number, sent_at = sent
        self._received += 1
        last = self._last_number
        # Keep-last-1: states overwritten in the queue are seen as gaps in the sequence numbers.
        self._unused += 1 + (number - last - 1 if last is not None and number > last else 0)
        self._last_number = number
        if self._window is None or number <= self._window[0] or sent_at < self._window[1]:
            self._window = (number, sent_at)
        states, elapsed = number - self._window[0], sent_at - self._window[1]
        if states >= RATE_WINDOW or elapsed >= 1.0:
            rate = states / elapsed if elapsed > 0.0 else math.inf
            if rate > JOINT_STATE_RATE_LIMIT:
                self._count('joint_state_bursts', f'joint states sent at {rate:.0f} Hz (> '
                            f'{JOINT_STATE_RATE_LIMIT:g} Hz): only the newest is used per tick')
            self._window = (number, sent_at)

    def _refuse(self, counter: str, text: str) -> None:
        self._count(counter, text)
        raise ValueError(text)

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
            check_reachable(position, 'target', self.robot)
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
        """Check a goal, m: refused unreachable or inside the environment, counted far jumps.

        Raises:
            ValueError: unreachable (beyond the reach, or inside the environment).
        """
        try:
            check_reachable(position, 'goal', self.robot, self.environment)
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
        return self._nearest.select(obstacles, points())

    def markers_capped(self, tracker: CappedTracker) -> None:
        """Copy the tracker's counts of dropped markers (it logs through the rejections)."""
        self.counters['implausible_obstacles'] = tracker.implausible
        self.counters['obstacle_markers_capped'] = tracker.capped + self._unread_markers

    def oversize_array(self, total: int, kept: int) -> None:
        """Count a MarkerArray of ``total`` markers of which only ``kept`` were read."""
        self._unread_markers += total - kept
        self._count('oversize_marker_arrays', f'a MarkerArray of {total} markers: only the '
                    f'first {kept} were read')

    def joint_state_publishers(self, node: Node, topic: str = '/joint_states') -> int:
        """Count the publishers on ``topic`` beyond the first (one driver per arm), WARN once.

        Returns:
            How many extra publishers there are now.
        """
        others, names = self._other_publishers(node, topic, 'other_joint_state_publishers',
                                               'other_joint_state_publisher_detections')
        if others:
            self.log('other_joint_state_publishers', f'{others + 1} publishers on {topic}: '
                     f'{names}; states of two sources interleave')
        return others

    def command_publishers(self, node: Node, topic: str) -> int:
        """Count the publishers on ``topic`` other than ``node``'s own one, and report them.

        Returns:
            How many others there are now (0 when the node is the only one).
        """
        others, names = self._other_publishers(node, topic, 'other_command_publishers',
                                               'other_publisher_detections')
        if others:
            self.log('other_command_publishers', f'{others} other publisher(s) on {topic}: '
                     f'{names}; two controllers must not drive one arm', 'error')
        return others

    def _other_publishers(self, node: Node, topic: str, counter: str,
                          detections: str) -> tuple[int, list[str]]:
        """Set ``counter`` to the publishers on ``topic`` beyond one; count a new detection.

        Returns:
            How many extra publishers there are, and every publisher's node name (empty when
            there is none extra).
        """
        others = max(0, node.count_publishers(topic) - 1)
        if others and not self.counters[counter]:
            self.counters[detections] += 1
        self.counters[counter] = others
        names = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                       for i in node.get_publishers_info_by_topic(topic)) if others else []
        return others, names

    def parameter_refused(self, reason: str) -> None:
        """Count a refused parameter change (``params.declare`` logs the reason)."""
        self.counters['refused_parameters'] += 1
