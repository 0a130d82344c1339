"""The braking bound of the avoidance rows: margins derived from the acceleration bounds.

The thesis's row (Eqs. 3.11-3.12) lets the clearance x = d - d_0 close at kappa / dt x, a speed
that can need more deceleration than Eq. 3.7 allows, and it acts on a state that is ``latency``
old. ``Braking`` bounds the closing speed to what the acceleration bounds can stop within the
clearance after the latency, and turns a row on early enough for that: activation >=
v^2 / (2 a) + v L + safety distance (issue 13, item 2), with a the deceleration the joint
acceleration bounds give along that very row. Used by ``collision_avoidance``,
``environment_avoidance``, ``self_avoidance`` and the orientation cone.
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, Optional, Union

from hqp_controller.tasks.base import TickState
import numpy as np

#: Share of a row's best-case deceleration (all joints at their acceleration bound, Eq. 3.7)
#: that the braking bound plans with: half of it is the peak the linear part of the bound may
#: ask, and half of that is left to the other rows binding at the same time.
BRAKING_SHARE = 0.25


@dataclass(frozen=True)
class Braking:
    """What keeps avoidance rows meetable under the acceleration bounds of the top level.

    A row n^T J qd >= ... moves its clearance at x' = n^T J qd - n^T v_o. Its best-case
    acceleration, all joints at their bound (Eq. 3.7), is sum_i |(n^T J)_i| qdd_max_i, and its
    top speed sum_i |(n^T J)_i| qd_max_i = s. The bound plans with a = ``BRAKING_SHARE`` times
    that acceleration. The closing speed allowed at x is the speed v from which a stops within
    x after a reaction time L: v L + v^2 / (2 a) <= x, i.e. v = sqrt((a L)^2 + 2 a x) - a L,
    L = ``reaction_time``. A row closing at v_r next tick (the current closing speed, arm and
    obstacle, plus one tick of acceleration) turns on at its stopping distance
    x <= max(activation, v_r L + v_r tau) + safety_distance, tau = min(v_r / (2 a),
    ``planning_time``): where the braking curve reaches v_r, so the row never turns on asking
    more than the command already gives (issue 13's activation >= v^2 / (2 a) + v L + safety).
    That holds for an obstacle faster than the row's point can ever move (v_r > s) too: such a
    row once planned with its top speed s, u (2 v_r - u) / (2 a) with u = min(v_r, s), and
    turned on already binding, above what one tick of acceleration could give (seed 61's scene
    70, bench/results/contacts61.md). ``planning_time`` bounds tau so that every task's broad
    phase (``reach``) holds every row that can be on. No floor: a row that barely moves its
    point (the upper arm at the shoulder, a few cm/rad) plans with the little it can do and
    turns on that much earlier.

    Attributes:
        qd_previous: (n,) previous command, rad/s (this tick's closing speeds).
        qdd_max: (n,) joint acceleration bounds, rad/s^2.
        dt: control period, s.
        latency: worst age of the joint state the command is computed from plus the command's
            delay to the joints, s.
        safety_distance: clearance kept between surfaces, m.
        qd_max: (n,) joint speed bounds, rad/s, or None (no top speed: T_top = inf).
    """

    qd_previous: np.ndarray
    qdd_max: np.ndarray
    dt: float
    latency: float
    safety_distance: float
    qd_max: Optional[np.ndarray] = None

    @property
    def reaction_time(self) -> float:
        """The L of the braking curve, s: e (latency + dt).

        The curve's slope at contact is 1 / L; a loop delayed by latency + dt (the state's age
        and the tick the command is held) settles onto the margin without overshoot only when
        that gain times the delay is at most 1 / e.
        """
        return math.e * (self.latency + self.dt)

    @property
    def _arm_time(self) -> float:
        """T_arm of ``reach``, s: (max_i |qd_i| / qdd_max_i + dt) / ``BRAKING_SHARE``."""
        qdd = np.asarray(self.qdd_max, dtype=float)
        return (float(np.max(np.abs(self.qd_previous) / qdd)) + self.dt) / BRAKING_SHARE

    @property
    def _top_time(self) -> float:
        """T_top of ``reach``, s: max_i qd_max_i / qdd_max_i / ``BRAKING_SHARE`` (inf without)."""
        if self.qd_max is None:
            return math.inf
        qdd = np.asarray(self.qdd_max, dtype=float)
        return float(np.max(np.asarray(self.qd_max, dtype=float) / qdd)) / BRAKING_SHARE

    @property
    def planning_time(self) -> float:
        """Longest planning time tau = v_r / (2 a) of a row's turn-on, s: max(T_arm, T_top).

        ``reach`` bounds every turn-on clearance by v_r (L + max(T_arm, T_top)) against a moving
        obstacle, so a row planned over at most this long is within every task's broad phase.
        Against a static shape v_r / a <= T_arm already (the closing speed is the arm's own).
        """
        return max(self._arm_time, self._top_time)

    def reach(self, activation: float, speed: float,
              obstacle_speed: Union[float, np.ndarray] = 0.0) -> Union[float, np.ndarray]:
        """Largest clearance, m, at which any row closing at most at ``speed`` m/s can turn on.

        For every row, v_r / a <= T_arm = (max_i |qd_i| / qdd_max_i + dt) / ``BRAKING_SHARE``
        when the closing speed is the arm's own (v_r <= the row's best case times that), and
        the planning time tau is at most ``planning_time`` = max(T_arm, T_top) always (T_top =
        max_i qd_max_i / qdd_max_i / ``BRAKING_SHARE``), so the turn-on clearance
        v_r (L + tau) is at most v_r (L + T_arm / 2) against static shapes and
        v_r (L + max(T_arm, T_top)) against moving ones.

        Args:
            activation: the configured activation, m.
            speed: bound of the closing speed, arm and obstacle, m/s.
            obstacle_speed: the obstacles' speeds, m/s (scalar or (O,)): 0 for static shapes.
        """
        arm, top = self._arm_time, self._top_time
        horizon = np.where(np.asarray(obstacle_speed) > 0.0, max(arm, top), 0.5 * arm)
        on = speed * (self.reaction_time + horizon)
        reach = np.maximum(activation, on) + self.safety_distance
        return float(reach) if np.ndim(reach) == 0 else reach


def check_latency(task: str, latency: Any) -> None:
    """Refuse a ``latency`` parameter (s) of a braking task that is not a number in [0, 1).

    Raises:
        ValueError: naming ``task`` and the value.
    """
    if not (isinstance(latency, (int, float)) and 0.0 <= latency < 1.0):
        raise ValueError(f'{task}: latency must be a number of s in [0, 1), got {latency!r}')


def braking_of(state: TickState, params: Dict[str, Any], safety: float) -> Optional[Braking]:
    """Return the braking bound of an avoidance task this tick, or None when ``braking`` is off.

    Args:
        state: the tick (previous command, speed and acceleration limits, period).
        params: the task's parameters, with ``braking`` (bool) and ``latency`` (s).
        safety: its safety distance, m.
    """
    if not params['braking']:
        return None
    return Braking(state.qd_previous, state.robot.qdd_max, state.dt, float(params['latency']),
                   safety, state.robot.qd_max)


def prediction_gain(x: np.ndarray, times: np.ndarray, gain: float,
                    braking: Optional[Braking]) -> Union[float, np.ndarray]:
    """Gains (m,) 1/s of avoidance rows against obstacles' swept volumes (a moving obstacle).

    A row whose clearance x is taken to where the obstacle will be tau* s from now (the closest
    approach over the prediction horizon) and is negative has tau* s to clear the gap -x, not
    one tick: it asks for the escape speed -x / (tau* - L) (L = ``Braking.reaction_time``, the
    time the command takes to act; 0 without braking), at most the thesis's ``gain`` (kappa /
    dt). A row with x >= 0 keeps ``gain``: it approaches the swept volume as Eq. 3.11 does an
    obstacle. So a link in a moving obstacle's path moves out of it sideways (the closest
    approach's normal is orthogonal to the obstacle's velocity), early and gently, instead of
    being pushed ahead of it once it is close (two obstacles closing from opposite sides then
    push the same way, not against each other).

    Args:
        x: (m,) clearances to the swept volumes, m.
        times: (m,) times tau* of the closest approaches, s (0: where the obstacle is now).
        gain: kappa / dt, 1/s.
        braking: the braking bound (for L), or None.
    """
    late = (x < 0.0) & (times > 0.0)
    if not late.any():
        return gain
    reaction = 0.0 if braking is None else braking.reaction_time
    gains = np.full(len(x), float(gain))
    gains[late] = 1.0 / np.maximum(times[late] - reaction, 1.0 / gain)
    return gains


def avoidance_lower(x: np.ndarray, rows: np.ndarray, normal_velocity: np.ndarray,
                    gain: Union[float, np.ndarray], activation: float,
                    braking: Optional[Braking], rowwise: bool = False) -> np.ndarray:
    """Lower bounds (m,) of avoidance rows n^T J qd >= ... (Eqs. 3.11-3.12, ``Braking``).

    Args:
        x: (m,) clearances beyond the margins, d - d_0, m.
        rows: (m, n) the rows n^T J, m/rad.
        normal_velocity: (m,) n^T v_o, m/s.
        gain: kappa / dt, 1/s, or (m,) per row (``prediction_gain``).
        activation: clearance, m, beyond which a row of the thesis is unbounded.
        braking: the braking bound, or None for the thesis's row alone.
        rowwise: take each row's products with the limit vectors one row at a time, as for a
            single row (a matrix product rounds differently): the bounds of m rows equal
            those of m calls with one row each.
    """
    if braking is None:
        lower = normal_velocity - gain * x
        lower[x > activation] = -np.inf
        return lower
    product = _rowwise_product if rowwise else np.matmul
    magnitudes = np.abs(rows)
    capability = product(magnitudes, braking.qdd_max)
    deceleration = BRAKING_SHARE * capability
    closing = np.maximum(normal_velocity - product(rows, braking.qd_previous), 0.0)
    closing += capability * braking.dt
    reaction = braking.reaction_time
    # Turn-on clearance v_r L + v_r tau, tau = min(v_r / (2 a), planning time); a row that
    # cannot move (a = 0) has nothing to brake with (left unbounded below).
    planning = np.divide(closing, 2.0 * deceleration, out=np.zeros_like(closing),
                         where=deceleration > 0.0)
    on = closing * (reaction + np.minimum(planning, braking.planning_time))
    lag = deceleration * reaction
    # (Rows far beyond reach have x = inf and may have a = 0: their product counts as 0.)
    room = np.multiply(deceleration, np.maximum(x, 0.0), out=np.zeros_like(closing),
                       where=deceleration > 0.0)
    stopping = np.sqrt(lag * lag + 2.0 * room) - lag
    lower = normal_velocity - np.minimum(gain * x, stopping)
    lower[x > np.maximum(on, activation) + braking.safety_distance] = -np.inf
    # A row that moves nothing (a point on every joint axis) cannot be helped: unbounded.
    lower[capability <= 0.0] = -np.inf
    return lower


def _rowwise_product(rows: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``rows @ vector`` for rows (m, n) and vector (n,), each row's product as a (1, n) one."""
    return np.array([(rows[i:i + 1] @ vector)[0] for i in range(rows.shape[0])])
