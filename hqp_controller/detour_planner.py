"""A budgeted joint-space detour for an arm the reactive controller holds in a local minimum.

Beyond the thesis: its controller (ch. 3-4) is purely reactive, so an arm can come to rest with
a link held by an obstacle's avoidance rows (Eq. 3.12) while tool0 is pulled at the goal
(bench/results/sweep_goals.md, classes A-C). :class:`DetourPlanner` plans a way out in joint
space, in :class:`hqp_controller.free_space.FreeSpace` (the controller's capsules and hulls with
margins above its safety distances), in four phases:

1. start: the blocked arm's own configuration, whatever its clearance (it is where the arm is;
   a blocked arm is usually inside the margins, ~2 cm from an obstacle against a 5 cm margin);
2. goal configurations: damped-least-squares IK of tool0's position (the Jacobian of
   ``RobotModel.forward``), seeded first with the start, then with random configurations
   within pi of the start (so no joint winds up) and the joint limits; up to
   ``goal_configurations`` of them ``DISTINCT`` rad apart, each free or inside the margins by
   no more than ``goal_slack`` (a goal the controller's own margins allow may lie inside the
   planner's wider ones);
3. RRT-Connect (Kuffner and LaValle 2000) between the start and the goal configurations (one
   tree rooted at all of them, and after ``TURN_AFTER`` checks also at their turns by 2 pi at
   one joint), steps of ``STEP`` rad, ``GOAL_BIAS`` of the samples a root of the other
   tree, edges checked with ``FreeSpace.segment_checks``; started again from new trees every
   ``RESTART`` checks;
4. shortcut smoothing (``hqp_controller.detour_smoothing``): random pairs of waypoints, then
   of points on segments, joined where the straight segment keeps the levels of the part it
   replaces.

Levels: every node has a (3,) level L = min(c, 0) per kind of pair (obstacles, environment,
self collision; c its least clearance of that kind); a root (the start, a goal configuration)
its own. An edge from a node keeps each kind's clearance >= the node's L at every sample and
ends at a free node (L = 0) or one whose levels sum at least ``ESCAPE_RISE`` higher. So a
path never goes deeper into any margin than its ends are (an obstacle the arm is held by does
not license a deeper self contact), climbs out of the start's margins in steps, is free in the
middle and descends into a goal's only at the end. Roots that are free make a free path.

The work is a generator advanced a budget of clearance evaluations at a time (an IK iteration,
one forward kinematics, counts ``IK_WORK`` of one), so the controller can spread it over ticks;
the result depends on the seed only, not on how the work was split.
"""

from dataclasses import dataclass
from typing import Generator, List, Optional, Sequence, Tuple, Union

from hqp_controller.detour_smoothing import smooth
from hqp_controller.free_space import FreeSpace
import numpy as np

#: RRT step, rad (Euclidean in joint space).
STEP = 0.3
#: Share of the samples that are a root of the other tree.
GOAL_BIAS = 0.1
#: Largest joint step between the samples of a segment check, rad.
RESOLUTION = 0.05
#: Kept from the joint position limits by the samples and the IK, rad.
LIMIT_MARGIN = 0.05
#: Iterations and damping (lambda^2, m^2) of the IK; its largest step, rad.
IK_ITERATIONS = 100
IK_DAMPING = 1e-3
IK_STEP = 0.5
#: Work of one IK iteration, in clearance evaluations (a forward kinematics is ~1/10 of one).
IK_WORK = 0.1
#: Goal configurations closer than this to one found already are not kept, rad (Euclidean).
DISTINCT = 0.5
#: Null-space steps of the goal configuration repair, and their size (rad, per joint).
REPAIRS = 60
REPAIR_STEP = 0.15
#: Checks of RRT-Connect after which the goal configurations turned by 2 pi at one joint become
#: roots too (the long way round a joint, tried when the short way has not been found).
TURN_AFTER = 2000
#: Checks after which a search that has not met starts again from new trees (searches that
#: succeed mostly do so within a few thousand checks; the rest run long: restarts cut the tail).
RESTART = 6000
#: How much higher the sum of its levels a node inside the margins must be than its parent's, m.
ESCAPE_RISE = 0.005
#: How deep into the (obstacle, environment, self) margins a goal configuration may lie, m: with
#: FreeSpace's default margins, 2.5 cm from obstacles and the environment, 1 cm between hulls,
#: each above the default stack's safety distances.
GOAL_SLACK = (0.025, 0.015, 0.0)
_FREE = np.zeros(3)
Work = Generator[float, None, None]
#: A goal configuration (n,) rad and its (3,) level, m.
Goal = Tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class DetourPlan:
    """A planned detour.

    Attributes:
        path: (K, n) waypoints, rad: path[0] the start, path[-1] ``goal_q``.
        goal_q: (n,) rad, tool0 within the planner's ``goal_tolerance`` of the goal.
        checks: clearance evaluations spent.
        levels: (K - 1, 3) m, the least clearances by kind (obstacles, environment, self
            collision) each segment keeps:
            ``FreeSpace.segment_free(path[k], path[k + 1], threshold=levels[k])``. Zeros (free)
            but next to a start or goal inside the margins (the module docstring).
    """

    path: np.ndarray
    goal_q: np.ndarray
    checks: int
    levels: np.ndarray


class _Tree:
    """Nodes (N, n) rad with their parents (-1: a root) and (3,) levels (m, see DetourPlan)."""

    def __init__(self, dof: int) -> None:
        self.nodes = np.empty((64, dof))
        self.parents: List[int] = []
        self.levels: List[np.ndarray] = []

    def add(self, q: np.ndarray, parent: int, level: np.ndarray) -> int:
        count = len(self.parents)
        if count == len(self.nodes):
            self.nodes = np.concatenate((self.nodes, np.empty_like(self.nodes)))
        self.nodes[count] = q
        self.parents.append(parent)
        self.levels.append(level)
        return count

    def nearest(self, q: np.ndarray) -> int:
        offsets = self.nodes[:len(self.parents)] - q
        return int(np.argmin(np.einsum('ij,ij->i', offsets, offsets)))

    def branch(self, index: int) -> Tuple[List[np.ndarray], List[np.ndarray]]:
        """Return the nodes from ``index`` up to its root and the levels of their edges.

        Edge k joins node k and node k + 1 of the list; its level is that of the parent.
        """
        nodes, levels = [], []
        while index >= 0:
            nodes.append(self.nodes[index].copy())
            index = self.parents[index]
            if index >= 0:
                levels.append(self.levels[index])
        return nodes, levels


class DetourPlanner:
    """Plan a free joint-space path from ``q_start`` to a configuration at ``goal_position``.

    Args:
        space: the free space (its obstacles, environment and margins).
        q_start: (n,) rad, the arm's configuration.
        goal_position: (3,) tool0's goal in base_link, m.
        seed: of the random generator (the same seed, the same plan).
        goal_tolerance: how close the goal configurations put tool0 to the goal, m (> 0).
        max_checks: clearance evaluations after which the planner fails (> 0).
        goal_configurations: goal configurations to plan to at most (>= 1).
        goal_slack: how deep into the margins a goal configuration may lie, m, for all kinds
            or (3,) per kind (obstacles, environment, self collision); ``GOAL_SLACK`` if None.

    Attributes:
        reason: why the planner failed ('' otherwise).

    Raises:
        ValueError: a start or goal of the wrong shape, or a bad parameter.
    """

    def __init__(self, space: FreeSpace, q_start: np.ndarray, goal_position: np.ndarray, *,
                 seed: int = 0, goal_tolerance: float = 0.005, max_checks: int = 20000,
                 goal_configurations: int = 3,
                 goal_slack: Union[float, Sequence[float], None] = None) -> None:
        robot = space.robot
        self.space = space
        self.q_start = np.array(q_start, dtype=float).reshape(-1)
        self.goal_position = np.array(goal_position, dtype=float).reshape(-1)
        if self.q_start.shape != (robot.dof,) or not np.all(np.isfinite(self.q_start)):
            raise ValueError(f'q_start must be {robot.dof} finite joint positions, rad')
        if self.goal_position.shape != (3,) or not np.all(np.isfinite(self.goal_position)):
            raise ValueError('goal_position must be 3 finite coordinates, m')
        if not goal_tolerance > 0.0 or not max_checks > 0 or not goal_configurations >= 1:
            raise ValueError('DetourPlanner needs goal_tolerance > 0, max_checks > 0 and '
                             'goal_configurations >= 1')
        self.goal_tolerance = float(goal_tolerance)
        self.max_checks = int(max_checks)
        self.goal_configurations = int(goal_configurations)
        slack = GOAL_SLACK if goal_slack is None else goal_slack
        self.goal_slack = np.array(np.broadcast_to(np.asarray(slack, dtype=float), (3,)))
        if not np.all(self.goal_slack >= 0.0):
            raise ValueError(f'goal_slack must be >= 0 m, got {slack!r}')
        self.reason = ''
        self._rng = np.random.default_rng(seed)
        #: The joint limits, and the box within pi of the start the search keeps to first.
        self._limits = (robot.q_min + LIMIT_MARGIN, robot.q_max - LIMIT_MARGIN)
        self._lower = np.maximum(self._limits[0], self.q_start - np.pi)
        self._upper = np.minimum(self._limits[1], self.q_start + np.pi)
        self._checks = 0
        self._plan: Optional[DetourPlan] = None
        self._failed = False
        #: The path found and its segments' levels, while it is being smoothed.
        self._path: Optional[Tuple[List[np.ndarray], List[np.ndarray]]] = None
        self._work = self._run()

    @property
    def plan(self) -> Optional[DetourPlan]:
        """Return the plan once found and smoothed, else None."""
        return self._plan

    @property
    def failed(self) -> bool:
        """Return whether the planner gave up (``reason`` says why)."""
        return self._failed

    @property
    def done(self) -> bool:
        """Return whether there is a plan or the planner failed."""
        return self._plan is not None or self._failed

    @property
    def checks(self) -> int:
        """Return the clearance evaluations spent so far."""
        return self._checks

    def advance(self, checks: int) -> None:
        """Do about ``checks`` more clearance evaluations of work (nothing once done)."""
        budget = float(checks)
        while budget > 0.0 and not self.done:
            if self._checks >= self.max_checks:
                if self._path is not None:
                    self._finish(*self._path)
                else:
                    self._fail(f'no path within {self.max_checks} clearance checks')
                return
            try:
                budget -= next(self._work)
            except StopIteration:
                return

    def _fail(self, reason: str) -> None:
        self._failed = True
        self.reason = reason

    def _finish(self, path: List[np.ndarray], levels: List[np.ndarray]) -> None:
        array = np.array(path)
        self._plan = DetourPlan(array, array[-1].copy(), self._checks,
                                np.array(levels).reshape(len(levels), 3))

    def _run(self) -> Work:
        """All the phases, yielding the work of each step."""
        start_level = yield from self._level(self.q_start)
        goals = yield from self._goal_configurations()
        if not goals:
            self._fail('no free configuration at the goal')
            return
        path, levels = yield from self._connect(start_level, goals)
        self._path = path, levels
        yield from smooth(path, levels, self._rng, self._segment, self._keep)
        self._finish(*self._path)

    def _level(self, q: np.ndarray) -> Generator[float, None, np.ndarray]:
        """Return the (3,) level of ``q``: its least clearances by kind, at most 0 (m)."""
        clearances = self.space.clearances(q)
        self._checks += 1
        yield 1.0
        return np.minimum([clearances.obstacles, clearances.environment,
                           clearances.self_collision], 0.0)

    def _segment(self, qa: np.ndarray, qb: np.ndarray,
                 level: np.ndarray) -> Generator[float, None, Optional[np.ndarray]]:
        """Return qb's (3,) level if qa-qb keeps ``level`` (m; qa does), else None."""
        checks = self.space.segment_checks(qa, qb, RESOLUTION, level, start_known=True)
        while True:
            try:
                next(checks)
            except StopIteration as stop:
                end = stop.value
                break
            self._checks += 1
            yield 1.0
        return None if end is None else np.minimum(end, 0.0)

    def _edge(self, qa: np.ndarray, qb: np.ndarray,
              level: np.ndarray) -> Generator[float, None, Optional[np.ndarray]]:
        """Return the level of a new node qb from a node at ``level``, None if not allowed."""
        reached = yield from self._segment(qa, qb, level)
        if reached is None or not reached.any():
            return reached
        return reached if reached.sum() >= level.sum() + ESCAPE_RISE else None

    def _inverse(self, seed: np.ndarray) -> Generator[float, None, Optional[np.ndarray]]:
        """Damped least squares on tool0's position from ``seed`` (n,); None if not reached.

        Levenberg-Marquardt damping: halved after a step that brings tool0 closer, quadrupled
        (and the step undone) after one that does not.
        """
        robot = self.space.robot
        q = np.clip(seed, self._lower, self._upper)
        kinematics = robot.forward(q)
        # A joint whose axis runs through tool0 (the UR10's wrist 3, the Panda's joint 7) does
        # not move it: it stays where the start has it rather than at a random seed's angle.
        still = np.linalg.norm(kinematics.tool_jacobian, axis=0) < 1e-9
        if still.any():
            q[still] = np.clip(self.q_start, self._lower, self._upper)[still]
            kinematics = robot.forward(q)
        error = self.goal_position - kinematics.tool_position
        distance = float(np.linalg.norm(error))
        damping = IK_DAMPING
        for _ in range(IK_ITERATIONS):
            if distance < 0.2 * self.goal_tolerance:
                return q
            jacobian = kinematics.tool_jacobian
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping * np.eye(3),
                                                error)
            norm = float(np.linalg.norm(step))
            if norm > IK_STEP:
                step *= IK_STEP / norm
            trial = np.clip(q + step, self._lower, self._upper)
            trial_kinematics = robot.forward(trial)
            yield IK_WORK
            trial_error = self.goal_position - trial_kinematics.tool_position
            trial_distance = float(np.linalg.norm(trial_error))
            if trial_distance < distance:
                q, kinematics, error = trial, trial_kinematics, trial_error
                distance = trial_distance
                damping = max(0.5 * damping, 1e-6)
            else:
                damping *= 4.0
        return q if distance < self.goal_tolerance else None

    def _goal_configurations(self) -> Generator[float, None, List[Goal]]:
        """IK solutions at the goal within the slack, with their levels (free ones first).

        When the attempts within pi of the start find none, as many more are made within the
        joint limits (the search box then grows to hold the goals). When that leaves fewer than
        wanted, the IK solution nearest to the slack is moved in the null space of tool0's
        position (``REPAIRS`` random steps, each projected back onto the goal, kept when it
        gets nearer) until it is within it.
        """
        goals: List[Goal] = []
        best: Optional[Tuple[float, np.ndarray]] = None
        near = (self._lower, self._upper)
        attempts = 10 * self.goal_configurations + 10
        for attempt in range(2 * attempts):
            if len(goals) >= self.goal_configurations:
                break
            if attempt == attempts:
                if goals:
                    break
                self._lower, self._upper = self._limits
            seed = self.q_start if attempt == 0 else self._sample()
            q = yield from self._inverse(seed)
            if q is None or any(np.linalg.norm(q - g) < DISTINCT for g, _ in goals):
                continue
            level = yield from self._level(q)
            score = float(np.min(level + self.goal_slack))
            if score >= 0.0:
                goals.append((q, level))
            elif best is None or score > best[0]:
                best = (score, q)
        if len(goals) < self.goal_configurations and best is not None:
            repaired = yield from self._repair(*best)
            if repaired is not None and all(np.linalg.norm(repaired[0] - g) >= DISTINCT
                                            for g, _ in goals):
                goals.append(repaired)
        self._lower, self._upper = near
        return sorted(goals, key=lambda goal: -float(goal[1].sum()))

    def _turns(self, goals: List[Goal]) -> List[Goal]:
        """Return the goals turned by 2 pi at one joint the other way round from the start.

        The same placement of every link, so the same clearances: roots for free. They let
        the search go round a joint's forbidden band (the UR10's wrist 1 folds wrist 2 into
        the forearm over a third of its turn) when the short way is blocked. The search box
        grows to hold every root.
        """
        turned = []
        for goal, level in goals:
            for joint in range(len(goal)):
                variant = goal.copy()
                variant[joint] -= np.copysign(2.0 * np.pi, goal[joint] - self.q_start[joint])
                if self._limits[0][joint] <= variant[joint] <= self._limits[1][joint]:
                    turned.append((variant, level))
        for goal, _ in goals + turned:
            self._lower = np.maximum(self._limits[0], np.minimum(self._lower, goal - DISTINCT))
            self._upper = np.minimum(self._limits[1], np.maximum(self._upper, goal + DISTINCT))
        return turned

    def _repair(self, score: float, q: np.ndarray) -> Generator[float, None, Optional[Goal]]:
        """Climb from the goal configuration ``q`` (``score`` m short of the slack) into it."""
        robot = self.space.robot
        size = REPAIR_STEP
        for _ in range(REPAIRS):
            jacobian = robot.forward(q).tool_jacobian
            null = np.eye(len(q)) - np.linalg.pinv(jacobian) @ jacobian
            trial = yield from self._inverse(q + null @ self._rng.normal(0.0, size, len(q)))
            level = None if trial is None else (yield from self._level(trial))
            if level is not None and float(np.min(level + self.goal_slack)) > score:
                score, q = float(np.min(level + self.goal_slack)), trial
                if score >= 0.0:
                    return q, level
                size = min(2.0 * REPAIR_STEP, 1.5 * size)
            else:
                size = max(0.1 * REPAIR_STEP, 0.7 * size)
        return None

    def _sample(self) -> np.ndarray:
        return self._rng.uniform(self._lower, self._upper)

    def _connect(self, start_level: np.ndarray, goals: List[Goal]
                 ) -> Generator[float, None, Tuple[List[np.ndarray], List[np.ndarray]]]:
        """Try the straight segments to ``goals``, then RRT-Connect searches until one meets.

        Returns:
            The path (start first) and the levels of its segments.
        """
        for goal, level in goals:
            lowest = np.minimum(start_level, level)
            direct = yield from self._segment(self.q_start, goal, lowest)
            if direct is not None:
                return [self.q_start.copy(), goal.copy()], [lowest]
        near = self._lower, self._upper
        while True:
            self._lower, self._upper = near
            found = yield from self._search(start_level, goals, self._checks + RESTART)
            if found is not None:
                return found

    def _search(self, start_level: np.ndarray, goals: List[Goal], deadline: int
                ) -> Generator[float, None, Optional[Tuple[List[np.ndarray],
                                                           List[np.ndarray]]]]:
        """One RRT-Connect search from new trees, given up at ``deadline`` checks (None)."""
        start_tree, goal_tree = _Tree(len(self.q_start)), _Tree(len(self.q_start))
        start_tree.add(self.q_start, -1, start_level)
        for goal, level in goals:
            goal_tree.add(goal, -1, level)
        turn_at: Optional[int] = self._checks + TURN_AFTER
        trees = (start_tree, goal_tree)
        while self._checks < deadline:
            if turn_at is not None and self._checks >= turn_at:
                for goal, level in self._turns(goals):
                    goal_tree.add(goal, -1, level)
                turn_at = None
            grow, other = trees
            if self._rng.random() < GOAL_BIAS:
                roots = [i for i, p in enumerate(other.parents) if p < 0]
                target = other.nodes[roots[int(self._rng.integers(len(roots)))]].copy()
            else:
                target = self._sample()
            added = yield from self._extend(grow, target)
            if added is not None:
                reached = yield from self._reach(other, grow.nodes[added].copy())
                if reached is not None:
                    first, last = (added, reached) if grow is start_tree else (reached, added)
                    # Both trees hold the node they met at: once in the path.
                    start_nodes, start_levels = start_tree.branch(first)
                    goal_nodes, goal_levels = goal_tree.branch(last)
                    return (start_nodes[::-1] + goal_nodes[1:],
                            start_levels[::-1] + goal_levels)
            trees = (other, grow)
        return None

    def _extend(self, tree: _Tree, target: np.ndarray) -> Generator[float, None, Optional[int]]:
        """One step of ``tree`` towards ``target``; the new node's index, None if blocked."""
        near = tree.nearest(target)
        origin = tree.nodes[near].copy()
        offset = target - origin
        distance = float(np.linalg.norm(offset))
        if distance < 1e-9:
            return None
        q = target if distance <= STEP else origin + offset * (STEP / distance)
        level = yield from self._edge(origin, q, tree.levels[near])
        return None if level is None else tree.add(q, near, level)

    def _reach(self, tree: _Tree, target: np.ndarray) -> Generator[float, None, Optional[int]]:
        """Step ``tree`` towards ``target`` until there (its index) or blocked (None)."""
        while True:
            index = yield from self._extend(tree, target)
            if index is None:
                return None
            if float(np.linalg.norm(tree.nodes[index] - target)) < 1e-9:
                return index

    def _keep(self, path: List[np.ndarray], levels: List[np.ndarray]) -> None:
        self._path = path, levels


def plan_all(planner: DetourPlanner, chunk: int = 1000) -> Tuple[Optional[DetourPlan], int]:
    """Advance ``planner`` until done (benches, tests); the plan and the checks spent."""
    while not planner.done:
        planner.advance(chunk)
    return planner.plan, planner.checks
