"""Is the arm blocked? Stopped short of its goal, or no longer getting closer to it.

A stack with hard avoidance rows stops the arm safely in front of an obstacle it cannot get
around (or short of a goal inside one), and the reference task's slack then just stays. This
monitor turns that, and every other way of not arriving, into a statement. Over the last
``window`` ticks:

* the goal is still farther than ``tolerance`` and came less than ``min_progress`` closer;
* tool0 moved less than ``min_progress`` (an arm going around an obstacle, or following a moving
  target at its tracking lag, is not blocked).

Then the arm is blocked by the obstacle (``ns/id``, ``environment/<shape>``) whose avoidance rows
were active (held at their bound, Alg. 1's active set) in the most ticks, when some were active
in at least half of them; else by the most frequent other limit the controller reports (e.g.
``joint_limits``: a joint held at its position bound; ``field/<name>``: a force field acting),
when one acted in at least half of them; else by ``no_progress`` (a local minimum of the lower
levels: the reference task's error stays and nothing above it says why).

An arm that keeps moving without coming closer (circling an obstacle, or pushed to and fro
between two) is blocked too, by ``no_progress``, once ``patience`` windows have passed without
the goal distance improving on its best by ``min_progress`` (or by a quarter of what was left
to the tolerance, see ``_progressed``).

An arm that keeps getting closer, ever more slowly, while avoidance rows (or another limit) hold
it in at least half of the window, is blocked by them too once its approach extrapolates to a
stop short of the goal (``_converging_short_of``): sliding along an obstacle's surface towards
the point nearest the goal, it converges to that point, a local minimum, and would be "progressing"
for ever.

An arm that keeps getting closer, but so slowly that at the approach of the last window it
would need more than ``arrival`` windows to reach the tolerance, while avoidance rows (or another
limit) hold it in at least half of the window, is blocked by them too (``_creeping``): it slides
along an obstacle's surface, or is held off the goal by a binding row, at a rate that does not
arrive in useful time, and the two tests above (it moves; it comes ``min_progress`` closer now
and then) would call that progress for ever. Linear extrapolation is the conservative estimate
for an approach that is slowing down (an exponential convergence with time constant T has
distance / approach rate = T, so the test flags convergence slower than T = ``arrival`` windows,
not the attractor's 1/3 s or a DMP's movement time). An approach speeding up (the last window
covered over ``SPEEDING_UP`` times the one before: the start of a minimum-jerk movement, whose
first second of a 10 s DMP covers 0.9 % of the path) is not creeping. It is released once the
approach of a window would arrive within ``arrival`` windows again, or the goal is reached.

An arm that gets farther from the goal over the window (by ``min_progress``, and is at its
farthest of the window now) while avoidance rows
are active in at least half of the window is being pushed away (a moving obstacle driving it
back): blocked by the obstacle of those rows, until it comes back ``min_progress`` closer
than the farthest it was pushed. Without that it is moving, so never "stopped short", and a run
that ends while an obstacle pushes the arm back ended without a report.

A goal that no tool0 can reach (inside an obstacle, or nearer its surface than the avoidance rows
let tool0 come, less the tolerance: :func:`occupying`) blocks the arm at once, by that obstacle,
for as long as the obstacle stays there: going on towards it cannot arrive, and an arm sliding
along the obstacle's surface towards the point nearest the goal keeps moving and creeping closer,
which the tests above would count as progress.

Once blocked, the arm stays blocked until it moves or gets ``min_progress`` closer to the goal
(for ``no_progress`` after circling: closer than its best), reaches it, or gets a new goal: the
report does not flicker with the active set.
"""

from collections import Counter, deque
import math
from operator import sub
from typing import Deque, Optional, Sequence, Tuple

from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import ObstacleSet
from hqp_controller.robot import RobotModel
from hqp_controller.stack import Stack
import numpy as np

#: Ticks looked back over (1 s at 100 Hz).
DEFAULT_WINDOW = 100
#: Progress towards the goal, and tool0 motion, over the window below which the arm counts as
#: stopped short, m.
DEFAULT_MIN_PROGRESS = 0.01
#: Distance to the goal within which the arm has arrived and is never blocked, m.
DEFAULT_TOLERANCE = 0.01
#: Windows without a new best goal distance after which a moving arm is blocked too.
DEFAULT_PATIENCE = 4
#: Windows within which an arm, at the approach of its last window, must be able to reach the
#: goal when rows hold it: longer than any movement the default stacks make (a DMP of tau 6 s
#: covers 3.5 % of its path in its first second, 27 s at that rate; the attractor converges at
#: 0.3 m/s and 3 /s), so only a real creep (< 1/30 of the rest a second) is flagged.
DEFAULT_ARRIVAL = 30
#: Ratio of the last window's approach to the one before above which an approach counts as
#: speeding up, never creeping (a linear creep has 1, a DMP's first two seconds 7 or more).
SPEEDING_UP = 1.5
#: Source of a block that neither an avoidance row nor another reported limit explains.
NO_PROGRESS = 'no_progress'
#: Source of a block by a joint held at its position bound.
JOINT_LIMITS = 'joint_limits'


def describe(source: str) -> str:
    """Words for a ``blocked_by`` source, as the status and the log say it."""
    if source == NO_PROGRESS:
        return 'no progress towards the goal (a local minimum, no limit binding)'
    if source == JOINT_LIMITS:
        return 'joint limits'
    if source.startswith('field/'):
        return f'force field {source[len("field/"):]}'
    return f'obstacle {source}'


def goal_clearance(stack: Stack, robot: RobotModel) -> float:
    """Least clearance, m, of tool0 from an obstacle surface that the stack's avoidance keeps.

    Each ``collision_avoidance`` task keeps tool0 ``tool_radius`` plus ``safety_distance`` from
    every obstacle and, with ``segments``, every link capsule ``safety_distance`` beyond its
    girth; a capsule reaching past tool0 (the UR's wrist_3 ends at tool0, 4.7 cm thick) holds
    tool0 back by its girth less its axis's distance from tool0. Rigid links: the rest posture
    gives the same distances as any other. 0 without such a task.
    """
    kinematics = robot.forward(np.asarray(robot.description.rest, dtype=float))
    tool = kinematics.tool_position
    reach_past_tool = [radius - _point_segment_distance(tool, start, end) for radius, start, end
                       in zip(kinematics.segment_radii, kinematics.segment_starts,
                              kinematics.segment_ends)]
    clearance = 0.0
    for level in stack.levels:
        for task in level.tasks:
            if task.type_name != 'collision_avoidance':
                continue
            params = task.params
            girth = float(params['tool_radius']) if params['tool'] else 0.0
            if params['segments'] and reach_past_tool:
                girth = max(girth, max(reach_past_tool))
            clearance = max(clearance, girth + float(params['safety_distance']))
    return clearance


def _point_segment_distance(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    """Distance, m, of ``point`` (3,) from the segment ``start``-``end`` ((3,) each, m)."""
    axis = end - start
    length = float(axis @ axis)
    t = 0.0 if length <= 0.0 else min(1.0, max(0.0, float((point - start) @ axis) / length))
    return float(np.linalg.norm(point - (start + t * axis)))


def occupying(goal: np.ndarray, obstacles: ObstacleSet, clearance: float) -> str:
    """Name of the obstacle that keeps tool0 from the goal, '' when none does.

    Args:
        goal: (3,) where tool0 is to go, m.
        obstacles: the tick's obstacles (each ``margin`` is kept clear too).
        clearance: least distance, m, from an obstacle's surface (plus its margin) at which
            tool0 may still arrive; 0 or less: none is checked.

    Returns:
        The ``name`` (``ns/id``; 'unnamed' without one) of the obstacle nearest the goal among
        those closer to it than ``clearance``.
    """
    if clearance <= 0.0 or not len(obstacles) or obstacles.beyond(
            goal, clearance + float(obstacles.margins.max())):
        return ''
    nearest, name = math.inf, ''
    for obstacle in obstacles:
        gap = ellipsoid_distance(goal, obstacle).distance - obstacle.margin
        if gap < clearance and gap < nearest:
            nearest, name = gap, obstacle.name or 'unnamed'
    return name


class BlockedMonitor:
    """Tick-by-tick decision "blocked by <source>" (see the module docstring).

    Args:
        window: ticks looked back over, >= 2.
        min_progress: m over the window.
        tolerance: m.
        patience: windows, >= 1, a moving arm may go without a new best distance.
        arrival: windows, > 1, within which a held arm must be able to arrive at the approach
            rate of its last window (``_creeping``); ``math.inf`` turns the test off.
    """

    def __init__(self, window: int = DEFAULT_WINDOW, min_progress: float = DEFAULT_MIN_PROGRESS,
                 tolerance: float = DEFAULT_TOLERANCE, patience: int = DEFAULT_PATIENCE,
                 arrival: float = DEFAULT_ARRIVAL) -> None:
        if int(window) < 2:
            raise ValueError(f'blocked window must be >= 2 ticks, got {window}')
        if not (min_progress > 0.0 and tolerance >= 0.0):
            raise ValueError(f'blocked min_progress must be > 0 and tolerance >= 0 m, got '
                             f'{min_progress}, {tolerance}')
        if int(patience) < 1:
            raise ValueError(f'blocked patience must be >= 1 window, got {patience}')
        if not float(arrival) > 1.0:
            raise ValueError(f'blocked arrival must be > 1 window, got {arrival}')
        self.arrival = float(arrival)
        self.window = int(window)
        self.min_progress = float(min_progress)
        self.tolerance = float(tolerance)
        self.patience = int(patience) * self.window
        self._history: Deque[Tuple[float, np.ndarray, Tuple[str, ...], Tuple[str, ...]]] = \
            deque(maxlen=self.window)
        self._distances: Deque[float] = deque(maxlen=2 * self.window + 1)
        self._goal: Optional[np.ndarray] = None
        self._since: Optional[Tuple[float, np.ndarray]] = None
        self._best = math.inf
        self._best_tick = 0
        self._ticks = 0
        self._occupied = False
        self._pushed = False
        self._slow = False
        self.blocked_by = ''
        self.distance = math.nan

    def reset(self) -> None:
        """Forget the history (a new goal, a restart)."""
        self._history.clear()
        self._distances.clear()
        self._goal = None
        self._since = None
        self._best = math.inf
        self._best_tick = self._ticks = 0
        self._occupied = False
        self._pushed = False
        self._slow = False
        self.blocked_by = ''
        self.distance = math.nan

    def update(self, tool: np.ndarray, goal: Optional[np.ndarray],
               active_sources: Sequence[str], limits: Sequence[str] = (),
               occupied: str = '') -> str:
        """Record one tick and return what blocks the arm ('' when nothing does).

        Args:
            tool: (3,) tool0 position, m.
            goal: (3,) where the arm is going (the movement's goal, else the reference), m;
                None without one (never blocked). A goal that moves starts the window over.
            active_sources: the sources (obstacle ``ns/id``, ``environment/<shape>``) of this
                tick's active avoidance rows, one entry per active row.
            limits: other limits acting this tick (``joint_limits``, ``field/<name>``).
            occupied: the obstacle that keeps tool0 from the goal this tick (:func:`occupying`),
                '' if none: it blocks the arm at once, until it leaves the goal.
        """
        if goal is None:
            self.reset()
            return ''
        distance, tool = self._record(tool, goal, active_sources, limits)
        if occupied and distance > self.tolerance:
            self.blocked_by, self._occupied = occupied, True
            self._since = (distance, tool)
            return occupied
        if self._occupied:
            # The obstacle left the goal: judge the arm afresh, from now on.
            self._occupied, self._since, self.blocked_by = False, None, ''
            self._slow = self._pushed = False
            entry = self._history[-1]
            self._history.clear()
            self._distances.clear()
            self._history.append(entry)
            self._distances.append(distance)
        if self._since is not None and self._slow:
            if distance > self.tolerance and self._creeping(distance):
                return self.blocked_by
            self._since, self._slow, self.blocked_by = None, False, ''
        if self._since is not None:
            if self._pushed and distance > self._since[0]:
                # Still pushed back: released on the way back, from the farthest point.
                self._since = (distance, _NO_MOTION)
            if not self._progressed(distance, tool, *self._since):
                return self.blocked_by
            self._since, self._pushed = None, False
            self.blocked_by = ''
        if len(self._history) < self.window or distance <= self.tolerance:
            return ''
        return self._judge(distance, tool)

    def _record(self, tool: np.ndarray, goal: np.ndarray, active_sources: Sequence[str],
                limits: Sequence[str]) -> Tuple[float, np.ndarray]:
        """Add one tick to the history (a new goal starts it over); its distance m and tool."""
        goal = np.array(goal, dtype=float)
        if self._goal is None or _moved(goal, self._goal):
            self.reset()
            self._goal = goal
        tool = np.array(tool, dtype=float)
        self.distance = distance = _norm(goal - tool)
        self._ticks += 1
        if distance <= self._best - self._needed(self._best) or distance <= self.tolerance:
            self._best, self._best_tick = distance, self._ticks
        self._history.append((distance, tool, tuple(active_sources), tuple(limits)))
        self._distances.append(distance)
        return distance, tool

    def _judge(self, distance: float, tool: np.ndarray) -> str:
        """Decide on a full window of an arm not yet blocked (see the module docstring)."""
        history = self._history
        if self._ticks - self._best_tick >= self.patience:
            self.blocked_by = NO_PROGRESS
            # Released by a new best distance, not by motion: the arm was moving all along.
            self._since = (self._best, _NO_MOTION)
            return self.blocked_by
        limit = self._converging_short_of(distance)
        held = (most_frequent([entry[2] for entry in history])
                or most_frequent([entry[3] for entry in history]))
        if limit is not None and held:
            # Creeping along the obstacle (or a limit) towards a point short of the goal:
            # released once the arm gets nearer than that point.
            self.blocked_by = held
            self._since = (limit, _NO_MOTION)
            return held
        if held and distance < history[0][0] and self._creeping(distance) \
                and not self._speeding_up(distance):
            # Closing in too slowly to arrive: released once the approach picks up.
            self.blocked_by, self._slow = held, True
            self._since = (distance, _NO_MOTION)
            return held
        pusher = most_frequent([entry[2] for entry in history])
        if (pusher and distance - history[0][0] >= self.min_progress
                and distance >= max(entry[0] for entry in history)):
            self.blocked_by, self._pushed = pusher, True
            self._since = (distance, _NO_MOTION)
            return pusher
        if self._progressed(distance, tool, *history[0][:2]):
            return ''
        self.blocked_by = held or NO_PROGRESS
        self._since = (distance, tool)
        return self.blocked_by

    def _converging_short_of(self, distance: float) -> Optional[float]:
        """Return the goal distance (m) the approach converges to, if short of the goal.

        With p0 and p1 the approach over the last two windows, a slowing approach (0 < p1 <
        p0) that goes on slowing at the rate r = p1 / p0 covers p1 r / (1 - r) more (the
        geometric series; Aitken's extrapolation of the distances, exact for an exponential
        convergence to any limit). A convergence to the goal itself (the attractor's
        paraboloidal field) extrapolates to about 0; a convergence to the point of an
        obstacle's surface nearest the goal, to that point's distance. None unless that limit
        is beyond the tolerance by ``min_progress`` twice over (a safety factor of 2 on the
        extrapolated approach: a decay slower than exponential, as a minimum-jerk tail, stops
        later than the series says).
        """
        distances, w = self._distances, self.window
        if len(distances) < 2 * w + 1:
            return None
        p0 = distances[-2 * w - 1] - distances[-w - 1]
        p1 = distances[-w - 1] - distance
        if not 0.0 < p1 < p0:
            return None
        ratio = p1 / p0
        limit = distance - 2.0 * p1 * ratio / (1.0 - ratio)
        return limit if limit > self.tolerance + 2.0 * self.min_progress else None

    def _creeping(self, distance: float) -> bool:
        """Whether the last window's approach (m) would take over ``arrival`` windows to arrive.

        ``distance`` is this tick's goal distance, m; the approach is measured from the window's
        first tick, and one that is none (or negative) never arrives.
        """
        approach = self._history[0][0] - distance
        return approach * self.arrival < distance - self.tolerance

    def _speeding_up(self, distance: float) -> bool:
        """Whether the last window approached ``SPEEDING_UP`` times more than the one before.

        ``distance`` is this tick's goal distance, m. Before two windows are recorded the
        approach counts as speeding up (a movement's start).
        """
        distances, w = self._distances, self.window
        if len(distances) < 2 * w + 1:
            return True
        before = distances[-2 * w - 1] - distances[-w - 1]
        return distance < distances[-w - 1] - SPEEDING_UP * max(before, 0.0)

    def _progressed(self, distance: float, tool: np.ndarray, then_distance: float,
                    then_tool: np.ndarray) -> bool:
        """Whether the arm arrived, came closer or moved since ``then`` (distance m, tool (3,)).

        Closer means by ``min_progress``, or by a quarter of what was left to the tolerance:
        an arm converging on the goal at 1 /s (the attractor's paraboloidal field) covers less
        than ``min_progress`` a window once within 1.6 cm, and is arriving, not blocked. A
        ``then_tool`` of NaNs counts no motion (``no_progress`` of a moving arm).
        """
        return (distance <= self.tolerance
                or then_distance - distance >= self._needed(then_distance)
                or _norm(tool - then_tool) >= self.min_progress)

    def _needed(self, then_distance: float) -> float:
        """Least approach, m, from ``then_distance`` (m) that counts as progress."""
        return min(self.min_progress, 0.25 * (then_distance - self.tolerance))


def most_frequent(ticks: Sequence[Tuple[str, ...]]) -> str:
    """Return the source named in the most ticks, if named in at least half of them.

    Ties go to the source named first: each tick's names are made unique in their order, not
    through a ``set``, whose order of strings changes from process to process.
    """
    named = [sources for sources in ticks if sources]
    if not named or 2 * len(named) < len(ticks):
        return ''
    counts = Counter(source for sources in named for source in dict.fromkeys(sources))
    return counts.most_common(1)[0][0]


#: A ``then_tool`` of :meth:`BlockedMonitor._progressed` that counts no motion.
_NO_MOTION = np.full(3, np.nan)


def _moved(goal: np.ndarray, before: np.ndarray) -> bool:
    """Whether finite goals (3,) m differ by more than 1 mm in some coordinate.

    ``np.abs(goal - before).max() > 1e-3`` on Python floats: the same differences, a fraction
    of the cost of three numpy calls.
    """
    return max(map(abs, map(sub, goal.tolist(), before.tolist()))) > 1e-3


def _norm(vector: np.ndarray) -> float:
    """Euclidean norm of a (3,) vector: ``np.linalg.norm``'s sqrt(x . x), without its overhead."""
    return math.sqrt(vector.dot(vector))
