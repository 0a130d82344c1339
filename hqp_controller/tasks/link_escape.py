"""The ``link_escape`` task: a link held at an obstacle slides round it (thesis Eq. 4.12, §4.3).

The stream of §4.3 guides tool0 only. A link (the upper arm, the forearm) pressed against an
obstacle by the attraction of tool0 is held there by its avoidance rows: a local minimum of the
links, which the blocked monitor reports and nothing escapes. Eq. 4.12 superposes avoidance
fields over several control points; this task is that field at one more point, used only when
needed: once tool0 has come no ``STALL_PROGRESS`` closer to its goal for ``stall_time`` s while
a link capsule is within ``danger_distance`` of an obstacle, the closest point p_l of that link
is given the velocity ``speed`` (I - n n^T) u / |(I - n n^T) u| (an equality of three rows,
J_l qd = v_l): tangent to the obstacle at p_l (n its outward normal), along u = p_g - p_e, the
way tool0 is attracted, so the link slides round the obstacle towards the goal's side, as the
stream turns tool0. It acts for at most ``escape_time`` s or until tool0 gets ``STALL_PROGRESS``
closer than its best; an escape that ends without progress reverses the sense of the next one
(the other way round the obstacle). Outside an escape its rows are unbounded.

Off in every stack preset: as a level between the stream and the reference of the default stack
it reached 1 of 10 goals of arms held this way (seeds 29 and 33, bench/results/sweep_goals.md);
the other nine went from resting at the obstacle to moving without progress, some farther away.
"""

import math
from typing import Any, Optional

from hqp_controller.segment_distance import segment_distance
from hqp_controller.tasks.base import Rows, Task, TickState
import numpy as np

#: Approach to the goal, m, that counts as progress.
STALL_PROGRESS = 0.01


class LinkEscapeTask(Task):
    """Slide a held link round its obstacle when tool0 stalls (see the module docstring)."""

    type_name = 'link_escape'
    defaults = {'name': None, 'stall_time': 1.0, 'escape_time': 2.0, 'speed': 0.1,
                'danger_distance': 0.05}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        for key in ('stall_time', 'escape_time', 'speed', 'danger_distance'):
            value = float(self.params[key])
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f'link_escape: {key} must be a finite number > 0, got {value!r}')
        self.reset()

    def reset(self) -> None:
        """Forget the stall record and any escape in progress."""
        self._goal: Optional[np.ndarray] = None
        self._best = math.inf
        self._since = 0.0
        self._escape: Optional[tuple] = None
        self._sense = 1.0
        self.active = False

    def rows(self, state: TickState) -> Rows:
        """Return the held link's three rows during an escape, else three unbounded rows."""
        kin = state.kinematics
        n = kin.q.size
        goal = state.goal if state.goal is not None else (
            None if state.target is None else state.target.position)
        velocity, jacobian = None, kin.tool_jacobian
        if goal is not None and len(state.obstacles):
            goal = np.asarray(goal, dtype=float)
            found = self._update(state, goal)
            if found is not None:
                velocity, jacobian = found
        self.active = velocity is not None
        if velocity is None:
            return Rows(np.zeros((3, n)), np.full(3, -np.inf), np.full(3, np.inf), self.name)
        return Rows.equality(jacobian, velocity, self.name)

    def _update(self, state: TickState, goal: np.ndarray) -> Optional[tuple]:
        """Advance the stall record and the escape; its (velocity (3,), Jacobian (3, n))."""
        kin, t = state.kinematics, float(state.t)
        distance = float(np.linalg.norm(goal - kin.tool_position))
        if self._goal is None or np.abs(goal - self._goal).max() > 1e-3:
            self.reset()
            self._goal, self._since = goal.copy(), t
        if distance < self._best - STALL_PROGRESS:
            self._best, self._since = distance, t
            self._escape = None
        if self._escape is not None and t - self._escape[2] >= float(self.params['escape_time']):
            # No progress the whole escape: the next goes the other way round.
            self._escape, self._sense, self._since = None, -self._sense, t
        if self._escape is None and t - self._since >= float(self.params['stall_time']):
            held = self._held_link(state)
            if held is not None:
                self._escape = (*held, t)
        if self._escape is None:
            return None
        segment, obstacle, _ = self._escape
        if obstacle >= len(state.obstacles):
            self._escape = None
            return None
        return self._slide(state, goal, segment, state.obstacles[obstacle])

    def _held_link(self, state: TickState) -> Optional[tuple]:
        """Return (segment, obstacle) indices of the link capsule nearest an obstacle, if near."""
        kin = state.kinematics
        starts, ends, radii = kin.segment_starts, kin.segment_ends, kin.segment_radii
        best, found = float(self.params['danger_distance']), None
        for k, obstacle in enumerate(state.obstacles):
            for i in range(len(radii)):
                gap = segment_distance(starts[i], ends[i], obstacle).distance - radii[i]
                if gap < best:
                    best, found = gap, (i, k)
        return found

    def _slide(self, state: TickState, goal: np.ndarray, segment: int,
               obstacle: Any) -> Optional[tuple]:
        """Return the tangent velocity (3,) m/s of the link's closest point and its Jacobian."""
        kin = state.kinematics
        closest = segment_distance(kin.segment_starts[segment], kin.segment_ends[segment],
                                   obstacle)
        normal = np.asarray(closest.normal, dtype=float)
        pull = goal - kin.tool_position
        tangent = pull - (pull @ normal) * normal
        size = float(np.linalg.norm(tangent))
        if size < 1e-6:
            tangent = np.cross(normal, [0.0, 0.0, 1.0])
            size = float(np.linalg.norm(tangent))
            if size < 1e-6:
                return None
        velocity = self._sense * float(self.params['speed']) * tangent / size
        s = float(closest.t)
        jacobian = ((1.0 - s) * kin.start_jacobians[segment] + s * kin.end_jacobians[segment])
        return velocity, jacobian
