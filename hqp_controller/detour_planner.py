"""A budgeted joint-space detour for an arm the reactive controller holds in a local minimum.

Beyond the thesis: its controller (ch. 3-4) is purely reactive, so an arm can come to rest with
a link held by an obstacle's avoidance rows (Eq. 3.12) while tool0 is pulled at the goal
(bench/results/sweep_goals.md, classes A-C). :class:`DetourPlanner` plans a way out in joint
space, in :class:`hqp_controller.free_space.FreeSpace` (the controller's capsules and hulls with
margins above its safety distances), in four phases:

1. start: the blocked arm's own configuration, whatever its clearance c0 (it is where the arm
   is; a blocked arm is usually inside the margins, ~2 cm from an obstacle against a 5 cm
   margin). Each node of the start tree has a level L = min(c, 0) per kind of pair (obstacles,
   environment, self collision; c its least clearance of that kind), the start's from c0: a
   segment from a node keeps each kind's clearance >= its L at every sample and ends free
   (L = 0) or with the sum of the levels at least ``ESCAPE_RISE`` higher. So the way out never
   goes deeper into any margin than the arm already is (an obstacle the arm is held by does not
   license a deeper self contact), climbs out in steps, and is free from the first free node
   on;
2. goal configurations: damped-least-squares IK of tool0's position (the Jacobian of
   ``RobotModel.forward``), seeded first with the start, then with random configurations
   within pi of the start (so no joint winds up) and the joint limits; up to
   ``goal_configurations`` free ones, ``DISTINCT`` rad apart;
3. RRT-Connect (Kuffner and LaValle 2000) between the start and the goal configurations (one
   tree rooted at all of them), steps of ``STEP`` rad, ``GOAL_BIAS`` of the samples a root of
   the other tree, edges checked with ``FreeSpace.segment_checks``;
4. shortcut smoothing: ``SHORTCUTS`` random pairs of waypoints joined where the straight
   segment is free.

The work is a generator advanced a budget of clearance evaluations at a time (an IK iteration,
one forward kinematics, counts ``IK_WORK`` of one), so the controller can spread it over ticks;
the result depends on the seed only, not on how the work was split.
"""

from dataclasses import dataclass
from typing import Generator, List, Optional, Tuple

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
#: Shortcut attempts of the smoothing.
SHORTCUTS = 40
#: How much higher the sum of its levels a node inside the margins must be than its parent's, m.
ESCAPE_RISE = 0.005
_FREE = np.zeros(3)
Work = Generator[float, None, None]
#: Waypoints and their (3,) levels (m).
Path = List[Tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class DetourPlan:
    """A planned detour.

    Attributes:
        path: (K, n) waypoints, rad: path[0] the start, path[-1] ``goal_q``.
        goal_q: (n,) rad, tool0 within the planner's ``goal_tolerance`` of the goal.
        checks: clearance evaluations spent.
        levels: (K, 3) m, the least clearances by kind (obstacles, environment, self
            collision) the segment from each waypoint keeps
            (``FreeSpace.segment_free(path[k], path[k + 1], threshold=levels[k])``): zeros
            (free) but for a start inside the margins (the module docstring); nondecreasing;
            the last row zeros.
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

    def branch(self, index: int) -> List[Tuple[np.ndarray, np.ndarray]]:
        """Return the nodes and levels from ``index`` up to its root."""
        out = []
        while index >= 0:
            out.append((self.nodes[index].copy(), self.levels[index]))
            index = self.parents[index]
        return out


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

    Attributes:
        reason: why the planner failed ('' otherwise).

    Raises:
        ValueError: a start or goal of the wrong shape, or a bad parameter.
    """

    def __init__(self, space: FreeSpace, q_start: np.ndarray, goal_position: np.ndarray, *,
                 seed: int = 0, goal_tolerance: float = 0.005, max_checks: int = 20000,
                 goal_configurations: int = 3) -> None:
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
        self.reason = ''
        self._rng = np.random.default_rng(seed)
        self._lower = np.maximum(robot.q_min + LIMIT_MARGIN, self.q_start - np.pi)
        self._upper = np.minimum(robot.q_max - LIMIT_MARGIN, self.q_start + np.pi)
        self._checks = 0
        self._plan: Optional[DetourPlan] = None
        self._failed = False
        #: The path found, while it is being smoothed.
        self._path: Optional[Path] = None
        self._start_level = _FREE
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
                    self._finish(self._path)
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

    def _finish(self, path: Path) -> None:
        array = np.array([q for q, _ in path])
        self._plan = DetourPlan(array, array[-1].copy(), self._checks,
                                np.array([level for _, level in path]))

    def _run(self) -> Work:
        """All the phases, yielding the work of each step."""
        clearances = self.space.clearances(self.q_start)
        self._checks += 1
        yield 1.0
        self._start_level = np.minimum([clearances.obstacles, clearances.environment,
                                        clearances.self_collision], 0.0)
        goals = yield from self._goal_configurations()
        if not goals:
            self._fail('no free configuration at the goal')
            return
        path = yield from self._connect(goals)
        self._path = path
        yield from self._smooth(path)
        self._finish(self._path)

    def _clearance(self, q: np.ndarray) -> Generator[float, None, float]:
        value = self.space.clearance(q)
        self._checks += 1
        yield 1.0
        return value

    def _segment(self, qa: np.ndarray, qb: np.ndarray,
                 level: np.ndarray) -> Generator[float, None, Optional[np.ndarray]]:
        """Return the (3,) level of qb reached from qa at ``level`` (m), None if not allowed."""
        checks = self.space.segment_checks(qa, qb, RESOLUTION, level, start_known=True)
        while True:
            try:
                next(checks)
            except StopIteration as stop:
                end = stop.value
                break
            self._checks += 1
            yield 1.0
        if end is None:
            return None
        reached = np.minimum(end, 0.0)
        if not reached.any():
            return _FREE
        return reached if reached.sum() >= level.sum() + ESCAPE_RISE else None

    def _inverse(self, seed: np.ndarray) -> Generator[float, None, Optional[np.ndarray]]:
        """Damped least squares on tool0's position from ``seed`` (n,); None if not reached.

        Levenberg-Marquardt damping: halved after a step that brings tool0 closer, quadrupled
        (and the step undone) after one that does not.
        """
        robot = self.space.robot
        q = np.clip(seed, self._lower, self._upper)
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

    def _goal_configurations(self) -> Generator[float, None, List[np.ndarray]]:
        """Free IK solutions at the goal: from the start, then from random seeds."""
        goals: List[np.ndarray] = []
        attempts = 10 * self.goal_configurations + 10
        for attempt in range(attempts):
            if len(goals) >= self.goal_configurations:
                break
            seed = self.q_start if attempt == 0 else self._sample()
            q = yield from self._inverse(seed)
            if q is None or any(np.linalg.norm(q - g) < DISTINCT for g in goals):
                continue
            clearance = yield from self._clearance(q)
            if clearance >= 0.0:
                goals.append(q)
        return goals

    def _sample(self) -> np.ndarray:
        return self._rng.uniform(self._lower, self._upper)

    def _connect(self, goals: List[np.ndarray]) -> Generator[float, None, Path]:
        """RRT-Connect from the start to any of ``goals``; the path, start first."""
        start_tree, goal_tree = _Tree(len(self.q_start)), _Tree(len(self.q_start))
        start_tree.add(self.q_start, -1, self._start_level)
        for goal in goals:
            goal_tree.add(goal, -1, _FREE)
        for goal in goals:
            direct = yield from self._segment(self.q_start, goal, self._start_level)
            if direct is not None:
                return [(self.q_start.copy(), self._start_level), (goal.copy(), _FREE)]
        trees = (start_tree, goal_tree)
        while True:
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
                    # Both trees hold the node they met at: the start tree's has its level.
                    return start_tree.branch(first)[::-1] + goal_tree.branch(last)[1:]
            trees = (other, grow)

    def _extend(self, tree: _Tree, target: np.ndarray) -> Generator[float, None, Optional[int]]:
        """One step of ``tree`` towards ``target``; the new node's index, None if blocked."""
        near = tree.nearest(target)
        origin = tree.nodes[near].copy()
        offset = target - origin
        distance = float(np.linalg.norm(offset))
        if distance < 1e-9:
            return None
        q = target if distance <= STEP else origin + offset * (STEP / distance)
        level = yield from self._segment(origin, q, tree.levels[near])
        return None if level is None else tree.add(q, near, level)

    def _reach(self, tree: _Tree, target: np.ndarray) -> Generator[float, None, Optional[int]]:
        """Step ``tree`` towards ``target`` until there (its index) or blocked (None)."""
        while True:
            index = yield from self._extend(tree, target)
            if index is None:
                return None
            if float(np.linalg.norm(tree.nodes[index] - target)) < 1e-9:
                return index

    def _smooth(self, path: Path) -> Work:
        """Shortcut random pairs of waypoints of ``path`` (``_path`` holds the current one).

        A shortcut from a waypoint keeps its level; the level of the waypoint it leads to,
        at least as high (levels rise along the path), stays as it was.
        """
        for _ in range(SHORTCUTS):
            if len(path) <= 2:
                return
            i, j = sorted(int(k) for k in self._rng.choice(len(path), 2, replace=False))
            if j - i < 2:
                continue
            level = yield from self._segment(path[i][0], path[j][0], path[i][1])
            if level is not None:
                path = path[:i + 1] + path[j:]
                self._path = path


def plan_all(planner: DetourPlanner, chunk: int = 1000) -> Tuple[Optional[DetourPlan], int]:
    """Advance ``planner`` until done (benches, tests); the plan and the checks spent."""
    while not planner.done:
        planner.advance(chunk)
    return planner.plan, planner.checks
