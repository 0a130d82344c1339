"""Pinch escapes (beyond the thesis): leave two obstacles' closing gap sideways, decided ahead.

The hard avoidance rows of Eqs. 3.11-3.12 (with the braking bound of docs/latency_budget.md)
and the prediction level's swept volumes act per row and per tick. When two or three
obstacles converge on a link from opposite sides (a pincer), their rows' normals lie along
the pinch axis: each row asks the link to move away from its own obstacle, towards the
other, the level becomes infeasible, and the least squares of the violated rows (Eqs.
2.13-2.16) changes direction from tick to tick, while the way out (sideways: the shoulder
pan for the upper arm) is asked for by no row.

A stack with a ``pinch_escape`` section sees the pinch as one thing. When the prediction level
or the hard avoidance level was infeasible on the last tick, a small set of joint-space
motions is evaluated against the obstacles' predicted motion (their centres moving at their
estimated velocities, as the prediction level assumes):

* each candidate moves some of ``joints`` (shoulder pan, shoulder lift, elbow by default) at
  ``speed`` of their speed limits in the directions {-1, 0, +1}, the other joints braking to
  rest, every joint's velocity changing at ``ramp`` of its acceleration limit (Eq. 3.7's
  bound, so the motion is one the arm can follow); after ``hold`` s it brakes to rest again;
* its clearance is the least, over samples every ``step`` s until it has stopped and
  ``settle`` s beyond, of the link capsules' clearance to the obstacles where they will be,
  to the environment and between the links (``hqp_controller.free_space.FreeSpace``, the
  distance code of the avoidance rows, with the stack's safety distances as margins);
* only a pinch is escaped: braking to rest (the candidate with no joint moving, what the hard
  level falls back on) must bring two obstacles within ``clear`` m of the same link or of
  neighbouring ones within ``pinch_horizon`` s, from opposite sides (their centres'
  directions from the links' nearest points more than 90 degrees apart), closing the gap at
  ``closing`` m/s at least. A single obstacle is the avoidance rows' (their braking bound
  guarantees it, docs/latency_budget.md);
* the candidate of greatest clearance is taken if it beats braking to rest by at least
  ``gain`` m.

The escape taken is then held as a level right below the hard avoidance level (every level
above it still in force), the joint velocities equal to the candidate's profile, until the
profile has come to rest: no flip from tick to tick. A pinch still there at its end is
evaluated afresh, the escape under way continued as a candidate of its own and preferred
unless another beats it by ``switch_margin`` m (hysteresis).

Certified escapes (``verified_after``). Below the hard level, an escape is what the hard rows
leave of it: in a pinch they are infeasible, their least squares takes the joints the escape
needs, and the arm follows neither (seed 59's scene 338: escapes predicted clear, the arm
touched at 3.07 s, bench/results/pincer_s7.md). So an escape whose whole motion is proven
clear is ranked higher, right below ``verified_after`` (the self level in the default stack,
so above the hard level), and followed exactly. The proof (``certify``) is over every instant,
not only the samples: the clearances sampled every ``step`` s, the motion between two samples
bounded by the capsules' joint-space Lipschitz rates and the obstacles' speeds, intervals
whose bound is negative split down to ``verify_step`` s; it bounds the distance of the
avoidance rows' capsules and the self level's hulls to the surfaces, under the obstacles'
predicted motion. It is checked again every ``recheck`` s against the obstacles as then
estimated; an escape that no longer passes ends on that tick, and the candidates are
evaluated afresh from the arm's state then (held below the hard level for the rest of its
course, it was what the infeasible rows left of it: seed 71's scene 285,
bench/results/c285_s10.md).

Obstacles that deviate from their estimate (``deviation``). Ranked above the hard level, a
certified escape is the only thing between the arm and the obstacles, so its certificate must
hold for every motion the obstacles can make while it is in force, not only for their
estimate: an obstacle that turns or accelerates, or whose estimate is wrong (seed 61's scene
205: an obstacle moving at 0.15 m/s still estimated static at the decision, its velocity fitted
30 ms later), was unguarded until the next recheck (bench/results/escape_s8.md). Certifying
against every motion the tracker allows over the whole escape cannot be done usefully: an
estimate may change at the tracker's ``max_acceleration`` (3 m/s^2,
``hqp_dmp_ros.obstacle_tracker``), 1/2 a t^2 = 1.5 m over the escape's second, and the
tracker may drop a velocity altogether (static, with its ``deadband`` plus
``max_obstacle_speed`` times the age as margin). So the certificate is of an envelope and the
envelope is watched every tick:

* ``certify`` proves the clearance to every obstacle's predicted placement inflated by
  ``deviation`` m (added to its margin): it holds for any motion of the obstacle whose every
  point stays within ``deviation`` of its prediction;
* every tick, before the level is ranked, each obstacle as now observed (its ellipsoid grown
  by its tracker margin, the region the tracker says it is in) must lie inside its certified
  envelope: ``|c - (c_0 + v_0 (t - t_0))| + m - m_0 <= deviation`` for the centre c and
  margin m observed now and c_0, v_0, m_0 those certified at t_0, with the same shape. On
  the first tick on which one does not (an obstacle that turns, accelerates or brakes, an
  estimate that changes, a margin that grows, a new obstacle) the rest of the escape is
  certified again, on that very tick, against the obstacles as now observed (the recheck,
  brought forward): if that fails the escape ends on that tick (the hard level gets its rank
  back) and a new one is decided as above; a recheck that passes makes the obstacles as then
  observed the new envelope's centre. (Dropping the escape without that recheck lost seed
  61's scene 205: its obstacle 0, moving at 0.15 m/s, was still estimated static at the
  decision; its velocity known 30 ms later, the escape was still clear of it.)

So no obstacle is ever unguarded outside what the certificate covers: while the escape
outranks the hard rows, every observation lies inside a certified envelope. The hard rows, like
the certificate, act on the observations; the motion between two observations is the
tracker's margin (docs/latency_budget.md). The alternatives weighed: keeping the hard rows of
the obstacles the escape does not escape above it guards those but not the pinching pair, whose
estimate can be as wrong, and the escape is then no longer followed exactly, which voids the
certificate; rechecking the whole certificate every tick costs 10-20 ms a tick, against a
3.8 ms tick. The envelope costs a few vector norms a tick, the recheck runs only on the ticks
an envelope is left and every ``recheck`` s. The price of ``deviation``: the
certificate needs that much more room (escapes certified less often), and a smaller envelope is
left sooner (an obstacle deviating at 3 m/s^2 leaves a 1 cm envelope after 82 ms). With markers
published between ticks (wall time, 20 Hz), an obstacle's held centre and growing margin take
up to 2 |v| age of the envelope (4 cm at 0.4 m/s, 50 ms): there envelopes are left, and the
escape rechecked, more often (never later).

A hard level infeasible without a pinch (``sustained``, ``sustained_every``). The hard level
also stays infeasible where no pinch is: a moving obstacle pressing a link against a static
one, the pedestal, or the joints the self level holds, two rows asking one joint each way, a
point an obstacle outruns (seed 61's scenes 86 and 138: bench/results/contacts61.md). Its least
squares then spreads the violation over the rows, and the arm touches 0.7-2.5 s later; the
braking bound covers one row at a time, not their conflict. So once the hard level
(``after_level``) has been infeasible for ``sustained`` s with no escape held, the candidates
are evaluated without the pinch test, and the best of them that beat braking by ``gain`` are
certified, best first, at most ``tries``: the first certified clear is taken and ranked as any
certified escape (above the hard level, its envelope watched every tick, rechecked). One not
certified is never taken: below the hard level it would only be what the infeasible rows leave
of it. The search (27 candidates and the certificates) cost ~40-50 plain ticks of CPU
(bench/results/infeasible_s9.md), about a tenth of that since placements and configurations
are not rebuilt and candidates that cannot be taken are cut short (``_ranked``,
``hqp_controller.escape_samples``, the same decisions: bench/results/escape_cost_s10.md); it
still runs at most once every ``sustained_every`` s while the level stays infeasible.
``sustained`` is 0 in the default stack: the room to get out goes fast (scene 86, searched
first 0.2 s into the infeasibility, finds every candidate 3-14 cm into an obstacle's predicted
placement; searched on its first tick, it takes two certified escapes and touches nothing).

Obstacles that take longer than ``hold`` to pass (``long_hold``). A candidate moves for
``hold`` s and then rests; its certificate ends ``settle`` s after it stops, and the obstacles
keep coming. A certified escape can so end where every candidate of the family, started from
rest, is in an obstacle's way before it can stop again (seed 71's scene 276: a certified
escape ended at 2.49 s, the hard level infeasible, braking predicted 12 cm into scenario/5 and
the best candidate 8 cm; the uncertified escape taken was ranked below the hard rows, the arm
touched 1.2 s later, bench/results/c276_s10.md). Moving on for longer is the way out there
(the shoulder pan held 2 s passes the obstacle's path before it arrives). So when an
evaluation (a pinch decision, or a search without a pinch) finds no certified escape, the same
27 directions held ``long_hold`` s are scored and the best ``tries`` that beat braking by
``gain`` certified; the first certified is taken, ranked as any certified escape. Only when the
``hold`` family has none, so every scene whose escapes were certified keeps them, and at most as
often as those evaluations run (one per pinch decision, one per ``sustained_every`` without a
pinch).
"""

from dataclasses import dataclass, fields
import itertools
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from hqp_controller.environment import load as load_environment
from hqp_controller.escape_samples import Configurations, Placements
from hqp_controller.free_space import FreeSpace
from hqp_controller.hqp import Level
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_controller.tasks.self_avoidance import SelfCollisionModel
import numpy as np

#: ``PinchEscape.status`` while an escape is held.
ESCAPING = 'escaping'
#: Slack norm, m/s, above which a level counts as infeasible (the oracle's threshold).
INFEASIBLE = 1e-4
#: Distance, rad, a candidate keeps from the joint position limits.
LIMIT_MARGIN = 0.05
#: Clearance, m, standing for "no pair" (inf) in the certificate's arithmetic.
BIG = 1e3


@dataclass(frozen=True)
class PinchEscapeConfig:
    """A stack's ``pinch_escape`` section.

    Attributes:
        after_level: the level the escape is ranked right below (the hard avoidance level).
        watch: levels whose infeasibility on the last tick triggers an evaluation.
        joints: indices of the joints the candidates move (3 joints: 27 candidates).
        speed: the candidates' joint speed, a fraction in (0, 1] of each speed limit.
        ramp: their acceleration, a fraction in (0, 1] of each acceleration limit.
        hold: s at full speed before braking to rest.
        step: s between the evaluated samples.
        settle: s the arm at rest is evaluated on after a candidate has stopped.
        gain: m of least clearance the best candidate must add to braking to rest.
        clear: m; a pinch is two obstacles within this clearance of a link as the arm brakes.
        pinch_horizon: s of braking looked at for a pinch (the prediction level's horizon).
        closing: m/s at which a pinch's two obstacles close the gap between them at least
            (their velocities towards the link).
        switch_margin: m a new candidate must beat the escape under way by.
        obstacle_margin: m kept from the obstacles' surfaces in the evaluation.
        environment_margin: m kept from the pedestal and the floor.
        self_margin: m kept between the links' hulls.
        verified_after: the level a *verified* escape is ranked right below instead ('' for
            none: every escape below ``after_level``); see the module docstring.
        verify_step: s between the samples of the certificate of a verified escape.
        recheck: s between the re-certifications of a verified escape under way against
            the obstacles as they are then.
        deviation: m an obstacle may deviate from its certified prediction while a verified
            escape holds (the certificate's inflation; module docstring).
        sustained: s the hard level (``after_level``) must stay infeasible, no escape held,
            before an escape is looked for without a pinch; only a certified one is taken
            (module docstring).
        sustained_every: s between two such evaluations while it stays infeasible (the CPU
            bound); 0: never evaluated without a pinch.
        tries: how many of those candidates, best first, are certified at most.
        long_hold: s; when the escape an evaluation takes would not be certified (or a
            sustained search finds none), the candidates held this long instead are certified,
            best first, at most ``tries``; 0: never (module docstring).
    """

    after_level: str = 'collision_avoidance'
    watch: Tuple[str, ...] = ('collision_avoidance', 'prediction')
    joints: Tuple[int, ...] = (0, 1, 2)
    speed: float = 0.5
    ramp: float = 0.5
    hold: float = 0.6
    step: float = 0.1
    settle: float = 0.5
    gain: float = 0.02
    clear: float = 0.05
    closing: float = 0.05
    pinch_horizon: float = 1.0
    switch_margin: float = 0.02
    obstacle_margin: float = 0.02
    environment_margin: float = 0.02
    self_margin: float = 0.01
    verified_after: str = ''
    verify_step: float = 0.005
    recheck: float = 0.1
    deviation: float = 0.01
    sustained: float = 0.0
    sustained_every: float = 0.0
    tries: float = 3.0
    long_hold: float = 0.0

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> 'PinchEscapeConfig':
        """Build and check a configuration from a stack's ``pinch_escape`` mapping.

        Raises:
            ValueError: an unknown key, or a value of the wrong type or out of its range.
        """
        if not isinstance(mapping, Mapping):
            raise ValueError(f"a stack's pinch_escape must be a mapping, got {mapping!r}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(mapping) - set(names))
        if unknown:
            raise ValueError(f'unknown pinch_escape parameters {unknown}; known: {names}')
        values: dict = {}
        for name, value in mapping.items():
            if name == 'verified_after':
                if not isinstance(value, str):
                    raise ValueError(f'pinch_escape verified_after must be a level name or '
                                     f"'', got {value!r}")
                values[name] = value
            elif name == 'after_level':
                if not isinstance(value, str) or not value:
                    raise ValueError(f'pinch_escape after_level must be a level name, '
                                     f'got {value!r}')
                values[name] = value
            elif name in ('watch', 'joints'):
                if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or \
                        not value:
                    raise ValueError(f'pinch_escape {name} must be a non-empty list, '
                                     f'got {value!r}')
                if name == 'joints':
                    if any(isinstance(j, bool) or not isinstance(j, int) or j < 0
                           for j in value) or len(set(value)) != len(value):
                        raise ValueError(f'pinch_escape joints must be distinct joint indices, '
                                         f'got {value!r}')
                values[name] = tuple(value)
            else:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                        not math.isfinite(value):
                    raise ValueError(f'pinch_escape {name} must be a number, got {value!r}')
                values[name] = float(value)
        config = cls(**values)
        for name in ('speed', 'ramp'):
            if not 0.0 < getattr(config, name) <= 1.0:
                raise ValueError(f'pinch_escape {name} must be in (0, 1], '
                                 f'got {getattr(config, name)}')
        for name in ('hold', 'step', 'pinch_horizon', 'verify_step', 'recheck'):
            if not getattr(config, name) > 0.0:
                raise ValueError(f'pinch_escape {name} must be > 0 s, got {getattr(config, name)}')
        for name in ('settle', 'gain', 'clear', 'closing', 'switch_margin', 'obstacle_margin',
                     'environment_margin', 'self_margin', 'deviation', 'sustained',
                     'sustained_every', 'long_hold'):
            if not getattr(config, name) >= 0.0:
                raise ValueError(f'pinch_escape {name} must be >= 0, got {getattr(config, name)}')
        if config.tries < 1.0 or config.tries != int(config.tries):
            raise ValueError(f'pinch_escape tries must be a whole number >= 1, got {config.tries}')
        return config


def profile(qd0: np.ndarray, target: np.ndarray, rate: np.ndarray, hold: float,
            times: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Joint velocities and displacements of a candidate at ``times``.

    Each joint's velocity goes from ``qd0`` to ``target`` at ``rate``, stays there until
    ``hold``, then goes to zero at ``rate`` (velocities piecewise linear in time, so their
    integral is exact at any sample).

    Args:
        qd0: (n,) velocities at t = 0, rad/s.
        target: (n,) velocities held until ``hold``, rad/s, or (C, 1, n) for C candidates at
            once (the returns then (C, K, n)).
        rate: (n,) acceleration, rad/s^2 (> 0).
        hold: s at which braking starts.
        times: (K,) sample times, s, >= 0.

    Returns:
        (K, n) velocities, rad/s, and (K, n) displacements from t = 0, rad.
    """
    times = np.asarray(times, dtype=float)[:, None]
    rise = np.abs(target - qd0) / rate
    direction = np.sign(target - qd0)
    # Phase 1: ramp to target (possibly cut short by ``hold``).
    t1 = np.minimum(rise, hold)
    v1 = qd0 + direction * rate * t1
    velocities = np.where(times < t1, qd0 + direction * rate * times, v1)
    shift1 = qd0 * np.minimum(times, t1) + 0.5 * direction * rate * np.minimum(times, t1) ** 2
    cruise = np.clip(times - t1, 0.0, hold - t1)
    shift = shift1 + v1 * cruise
    # Phase 3: brake from v1 at ``hold``.
    stop = np.abs(v1) / rate
    braking = np.clip(times - hold, 0.0, stop)
    velocities = np.where(times > hold, v1 - np.sign(v1) * rate * braking, velocities)
    shift = shift + v1 * braking - 0.5 * np.sign(v1) * rate * braking ** 2
    return velocities, shift


@dataclass(frozen=True)
class Candidate:
    """One evaluated escape.

    Attributes:
        directions: (J,) -1, 0 or +1 per escape joint (all 0: brake to rest).
        target: (n,) velocities held until ``hold``, rad/s.
        clearance: least clearance over the evaluated samples, m (-inf: leaves the limits).
        mean: mean clearance over the samples, m (tie-break).
        hold: s at full speed before braking (the config's ``hold`` or ``long_hold``).
    """

    directions: Tuple[int, ...]
    target: np.ndarray
    clearance: float
    mean: float
    hold: float


def best_candidate(candidates: Sequence[Candidate]) -> Candidate:
    """Return the candidate of greatest least clearance (ties: greatest mean clearance)."""
    return max(candidates, key=lambda c: (round(c.clearance, 3), c.mean))


class PinchEscape:
    """Decides and holds pinch escapes for one controller (not thread-safe).

    Args:
        config: the stack's ``pinch_escape`` section.
        robot: the controller's arm (limits, kinematics).
        environment_file: the environment YAML the stack avoids; '' for the source tree's.
    """

    def __init__(self, config: PinchEscapeConfig, robot: RobotModel,
                 environment_file: str = '') -> None:
        if max(config.joints) >= robot.dof:
            raise ValueError(f'pinch_escape joints {config.joints} beyond the arm of '
                             f'{robot.dof} joints')
        self.config = config
        self.robot = robot
        self.environment = load_environment(environment_file or None)
        self._self_model = SelfCollisionModel(robot.description, environment_file)
        self._free = FreeSpace(robot, [], environment=self.environment,
                               obstacle_margin=config.obstacle_margin,
                               environment_margin=config.environment_margin,
                               self_margin=config.self_margin, horizon=0.0,
                               self_model=self._self_model)
        # Kinematics, self and environment pairs per configuration: every placement shares them.
        self._samples = Configurations(self._free)
        self._rate = config.ramp * robot.qdd_max
        self._speed = config.speed * robot.qd_max
        self._directions = list(itertools.product((-1, 0, 1), repeat=len(config.joints)))
        # Longest a candidate moves: reaching full speed from the fastest start, the hold,
        # braking; then ``settle`` at rest.
        stop = float(np.max(robot.qd_max / self._rate))
        self._spans = {hold: np.arange(1, int(math.ceil((hold + stop + config.settle)
                                                        / config.step)) + 1) * config.step
                       for hold in {config.hold, config.long_hold} if hold > 0.0}
        self._times = self._spans[config.hold]
        #: Escapes taken and evaluations made (counts over the controller's life); of them,
        #: escapes taken without a pinch and evaluations made for a sustained infeasibility.
        self.escapes = 0
        self.evaluations = 0
        self.sustained_escapes = 0
        self.sustained_evaluations = 0
        #: Searches of the ``long_hold`` family (``prolonged``).
        self.prolonged_evaluations = 0
        self.reset()

    def reset(self) -> None:
        """Forget any escape under way."""
        self.status = ''
        self.clearance = math.nan
        #: Whether the escape under way is certified clear (ranked below ``verified_after``).
        self.verified = False
        self._checked = 0.0
        # The certified obstacles by name and the time they were observed at (the envelope).
        self._envelope: Tuple[float, Mapping[str, Ellipsoid]] = (0.0, {})
        self._start = 0.0
        self._q0 = np.zeros(self.robot.dof)
        self._qd0 = np.zeros(self.robot.dof)
        self._chosen: Optional[Candidate] = None
        # Start of the hard level's current infeasible stretch with no escape held (None: it
        # is feasible), and when it was last evaluated without a pinch.
        self._infeasible_since: Optional[float] = None
        self._sustained_at = -math.inf

    def level(self, q: np.ndarray, qd: np.ndarray, obstacles: Sequence[Ellipsoid],
              slacks: Mapping[str, float], t: float, dt: float) -> Optional[Level]:
        """Return this tick's escape level, or None when no escape is held.

        Args:
            q: (n,) measured joint positions, rad.
            qd: (n,) the previous command, rad/s (where the candidates start from).
            obstacles: the obstacles now, base_link, with their estimated velocities.
            slacks: the last tick's ``slack_<level>`` norms by level name, m/s.
            t: time, s.
            dt: control period, s (the level asks for the profile's velocity a period on).
        """
        previous: Tuple[int, ...] = ()
        if slacks.get(self.config.after_level, 0.0) <= INFEASIBLE or self._chosen is not None:
            self._infeasible_since = None
        elif self._infeasible_since is None:
            self._infeasible_since = t
        if self._chosen is not None:
            elapsed = t - self._start + dt
            hold = self._chosen.hold
            velocities, _ = profile(self._qd0, self._chosen.target, self._rate, hold,
                                    np.array([elapsed]))
            under_way = elapsed < self._spans[hold][-1] - self.config.settle and \
                np.any(np.abs(velocities[0]) > 1e-6)
            if under_way and not (self.verified and (
                    t - self._checked >= self.config.recheck - 1e-9
                    or not self.within(obstacles, t)) and not self._recertified(obstacles, t)):
                return self._rows(velocities[0])
            previous = self._chosen.directions
            self.reset()
        if not obstacles or not any(slacks.get(name, 0.0) > INFEASIBLE
                                    for name in self.config.watch):
            return None
        sustained = self._sustained(t)
        if sustained:
            self._sustained_at = t
        chosen = self.decide(q, qd, obstacles, previous)
        pinch = chosen is not None
        if chosen is None and sustained:
            chosen = self.unpinched(q, qd, obstacles)
        certified = chosen is not None and (not pinch or bool(self.config.verified_after) and
                                            self.certify(q, qd, chosen.target, obstacles) >= 0.0)
        if not certified and (pinch or sustained):
            # The escape found would only be what the infeasible hard rows leave of it, or none
            # was found: obstacles that take longer than ``hold`` to pass (module docstring).
            prolonged = self.prolonged(q, qd, obstacles)
            if prolonged is not None:
                chosen, certified = prolonged, True
        if chosen is None:
            return None
        self.escapes += 1
        self.sustained_escapes += int(not pinch)
        self.status = ESCAPING
        self.clearance = chosen.clearance
        self._start, self._q0, self._qd0 = t, q.copy(), qd.copy()
        self._chosen = chosen
        self._checked = t
        self.verified = certified
        self._envelope = (t, _by_name(obstacles))
        velocities, _ = profile(qd, chosen.target, self._rate, chosen.hold, np.array([dt]))
        return self._rows(velocities[0])

    def _recertified(self, obstacles: Sequence[Ellipsoid], t: float) -> bool:
        """Certify the rest of the escape under way against the obstacles as now estimated.

        Run every ``recheck`` s and at once when an obstacle has left its envelope; the
        obstacles now become the envelope's centre. One that fails ends the escape on this
        tick and the candidates are evaluated afresh from the arm's state now (the escape
        under way kept unless another beats it by ``switch_margin``): its profile was chosen
        on estimates that no longer hold, and held below the hard level for the rest of its
        course it was what the infeasible rows left of it (seed 71's scene 285, an escape
        decided on the tracker's first velocity fits, bench/results/c285_s10.md).

        Args:
            obstacles: the obstacles now, base_link, with their estimated velocities.
            t: time, s.

        Returns:
            Whether the rest of the escape is still certified clear.
        """
        self._checked = t
        self.verified = self.certify(self._q0, self._qd0, self._chosen.target, obstacles,
                                     t - self._start, self._chosen.hold) >= 0.0
        self._envelope = (t, _by_name(obstacles))
        return self.verified

    def _sustained(self, t: float) -> bool:
        """Whether the hard level's infeasibility at ``t`` s asks for an escape without a pinch.

        It must have lasted ``sustained`` s with no escape held, and the last such evaluation
        be ``sustained_every`` s ago (the CPU bound: one evaluation per ``sustained_every`` s).
        """
        config = self.config
        return config.sustained_every > 0.0 and bool(config.verified_after) and \
            self._infeasible_since is not None and \
            t - self._infeasible_since >= config.sustained - 1e-9 and \
            t - self._sustained_at >= config.sustained_every - 1e-9

    def decide(self, q: np.ndarray, qd: np.ndarray, obstacles: Sequence[Ellipsoid],
               previous: Tuple[int, ...] = ()) -> Optional[Candidate]:
        """Evaluate the candidates from (q, qd); return the escape to take, None if none.

        Args:
            q: (n,) joint positions, rad.
            qd: (n,) joint velocities, rad/s.
            obstacles: the obstacles, base_link, with their velocities.
            previous: the directions of the escape just ended, () if none: kept unless
                another candidate beats it by ``switch_margin``.
        """
        self.evaluations += 1
        if not self.pinched(q, qd, obstacles):
            return None
        candidates = self._ranked(q, qd, obstacles, previous, 1)
        brake = next(c for c in candidates if not any(c.directions))
        best = best_candidate(candidates)
        if best.clearance < brake.clearance + self.config.gain:
            return None
        kept = [c for c in candidates if previous and c.directions == previous]
        if kept and kept[0].clearance + self.config.switch_margin >= best.clearance and \
                kept[0].clearance >= brake.clearance + self.config.gain:
            return kept[0]
        return best

    def unpinched(self, q: np.ndarray, qd: np.ndarray,
                  obstacles: Sequence[Ellipsoid]) -> Optional[Candidate]:
        """Return a certified escape from (q, qd) with no pinch required, None if none.

        For a sustained infeasibility of the hard level (``_sustained``, module docstring):
        the candidates that beat braking to rest by ``gain`` are certified, best first, at
        most ``tries`` of them; the first certified clear is returned.

        Args:
            q: (n,) joint positions, rad.
            qd: (n,) joint velocities, rad/s.
            obstacles: the obstacles, base_link, with their velocities.
        """
        self.sustained_evaluations += 1
        return self._first_certified(q, qd, obstacles, self.config.hold)

    def prolonged(self, q: np.ndarray, qd: np.ndarray,
                  obstacles: Sequence[Ellipsoid]) -> Optional[Candidate]:
        """Return a certified escape held ``long_hold`` s from (q, qd), None if none.

        Looked for when the evaluation of the ``hold`` family found no certified escape
        (module docstring): obstacles that take longer than ``hold`` to pass leave every
        move-then-rest motion of that family in their way at its end.

        Args:
            q: (n,) joint positions, rad.
            qd: (n,) joint velocities, rad/s.
            obstacles: the obstacles, base_link, with their velocities.
        """
        if not self.config.long_hold > 0.0 or not self.config.verified_after:
            return None
        self.prolonged_evaluations += 1
        return self._first_certified(q, qd, obstacles, self.config.long_hold)

    def _first_certified(self, q: np.ndarray, qd: np.ndarray, obstacles: Sequence[Ellipsoid],
                         hold: float) -> Optional[Candidate]:
        """Return the first certified of the best ``tries`` candidates held ``hold`` s.

        Only those that beat braking to rest by ``gain`` are certified; None if none passes.
        """
        candidates = self._ranked(q, qd, obstacles, (), int(self.config.tries), hold)
        brake = next(c for c in candidates if not any(c.directions))
        floor = brake.clearance + self.config.gain
        better = sorted((c for c in candidates if c.clearance >= floor),
                        key=lambda c: (round(c.clearance, 3), c.mean), reverse=True)
        for candidate in better[:int(self.config.tries)]:
            if self.certify(q, qd, candidate.target, obstacles, 0.0, hold) >= 0.0:
                return candidate
        return None

    def pinched(self, q: np.ndarray, qd: np.ndarray, obstacles: Sequence[Ellipsoid]) -> bool:
        """Whether braking to rest from (q, qd) lets two obstacles close on a link (docstring).

        Args:
            q: (n,) joint positions, rad.
            qd: (n,) joint velocities, rad/s.
            obstacles: the obstacles, base_link, with their velocities.
        """
        if len(obstacles) < 2:
            return False
        _, shift = profile(qd, np.zeros(self.robot.dof), self._rate, 0.0, self._times)
        clear = self.config.clear
        placements = Placements(self._free, obstacles)
        for time, point in zip(self._times, q + shift):
            if time > self.config.pinch_horizon + 1e-9:
                break
            clearances = self._samples.obstacle_clearances(placements.at(float(time)),
                                                           point)[:, 1:]
            near = clearances < clear
            if np.count_nonzero(near.any(axis=1)) < 2:
                continue
            starts, ends = self._samples.capsules(point)
            centers = np.array([o.center + o.velocity * time for o in obstacles])
            directions = _directions(starts[1:], ends[1:], centers)
            velocities = np.array([o.velocity for o in obstacles])
            pairs = [(o, s) for o, s in zip(*np.nonzero(near))]
            for (o1, s1), (o2, s2) in itertools.combinations(pairs, 2):
                d1, d2 = directions[o1, s1], directions[o2, s2]
                closing = -float(velocities[o1] @ d1 + velocities[o2] @ d2)
                if o1 != o2 and abs(s1 - s2) <= 1 and float(d1 @ d2) < 0.0 and \
                        closing >= self.config.closing:
                    return True
        return False

    def within(self, obstacles: Sequence[Ellipsoid], t: float) -> bool:
        """Whether every obstacle observed at ``t`` s lies inside its certified envelope.

        An obstacle's envelope is its certified ellipsoid moved at its certified velocity from
        the time it was certified at, grown by its certified margin plus ``deviation``; the
        obstacle now (its ellipsoid grown by its margin now) lies inside when it has the same
        shape and ``|c - c_pred| + m - m_0 <= deviation`` (module docstring). An obstacle
        not certified (new, or renamed) is outside; one no longer observed leaves nothing to
        guard.

        Args:
            obstacles: the obstacles now, base_link, with their estimated velocities and
                tracker margins.
            t: time, s.
        """
        since, certified = self._envelope
        for obstacle in obstacles:
            base = certified.get(obstacle.name)
            if base is None or not (np.array_equal(base.semi_axes, obstacle.semi_axes)
                                    and np.array_equal(base.rotation, obstacle.rotation)):
                return False
            predicted = base.center + base.velocity * (t - since)
            spread = float(np.linalg.norm(obstacle.center - predicted)) + obstacle.margin \
                - base.margin
            if spread > self.config.deviation + 1e-12:
                return False
        return True

    def candidates(self, q: np.ndarray, qd: np.ndarray, obstacles: Sequence[Ellipsoid],
                   hold: Optional[float] = None) -> List[Candidate]:
        """Every candidate from (q (n,) rad, qd (n,) rad/s), evaluated against ``obstacles``.

        ``hold``: s at full speed (None: the config's ``hold``; else ``hold`` or ``long_hold``).
        """
        hold = self.config.hold if hold is None else hold
        spaces = self._spaces(obstacles, hold)
        result = []
        for directions, target, path in self._paths(q, qd, hold):
            if path is None:
                result.append(Candidate(directions, target, -math.inf, -math.inf, hold))
                continue
            values = np.array([self._samples.clearances(space, point).least
                               for space, point in zip(spaces, path)])
            result.append(Candidate(directions, target, float(values.min()),
                                    float(values.mean()), hold))
        return result

    def _ranked(self, q: np.ndarray, qd: np.ndarray, obstacles: Sequence[Ellipsoid],
                keep: Tuple[int, ...], rank: int, hold: Optional[float] = None
                ) -> List[Candidate]:
        """Return the candidates ``decide`` and ``unpinched`` can take, as ``candidates`` has them.

        Each candidate is evaluated as :meth:`candidates` evaluates it, sample by sample, and
        left out as soon as its least clearance so far (an upper bound of its clearance)
        proves that neither method can take it: below braking's plus ``gain`` (both refuse
        such a candidate), or, unless its directions are ``keep`` (the escape just ended,
        whose clearance ``decide`` compares within ``switch_margin``), rounding to the mm of
        :func:`best_candidate`'s key below the rounded clearance of ``rank`` candidates
        evaluated in full (its key is below theirs whatever its mean: it is neither their
        maximum nor among the first ``rank`` of their sort). Braking is evaluated first, every
        candidate then once at braking's least sample, and the candidates in full from the
        best of those on, their samples in the order of braking's clearances (its tightest
        first): the order only decides how early one is left out.

        Args:
            q: (n,) joint positions, rad.
            qd: (n,) joint velocities, rad/s.
            obstacles: the obstacles, base_link, with their velocities.
            keep: directions never left out for their rank, () for none.
            rank: how many candidates a candidate left out for its rank ranks below (1 for
                ``decide``'s maximum, ``tries`` for ``unpinched``'s first ``tries``).
            hold: s at full speed (None: the config's ``hold``; else ``hold`` or ``long_hold``).

        Returns:
            The candidates not left out, in :meth:`candidates`' order, each with the same
            numbers as there: the maximum and the stable sort over them are those over all.
        """
        hold = self.config.hold if hold is None else hold
        spaces = self._spaces(obstacles, hold)
        count = len(spaces)
        samples = self._samples
        result: Dict[int, Candidate] = {}
        moving = []
        order = list(range(count))
        for index, (directions, target, path) in enumerate(self._paths(q, qd, hold)):
            if path is None:
                result[index] = Candidate(directions, target, -math.inf, -math.inf, hold)
            elif any(directions):
                moving.append((index, directions, target, path))
            else:
                values = np.array([samples.clearances(space, point).least
                                   for space, point in zip(spaces, path)])
                result[index] = Candidate(directions, target, float(values.min()),
                                          float(values.mean()), hold)
                order = np.argsort(values, kind='stable').tolist()
        floor = next(c for c in result.values() if not any(c.directions)).clearance + \
            self.config.gain
        first = order[0]
        probes = {index: samples.clearances(spaces[first], path[first]).least
                  for index, _, _, path in moving}
        moving.sort(key=lambda item: (item[1] != keep, -probes[item[0]], item[0]))
        rounded: List[float] = sorted((round(c.clearance, 3) for c in result.values()),
                                      reverse=True)
        for index, directions, target, path in moving:
            values = np.empty(count)
            values[first] = upper = probes[index]
            for k in order:
                if k != first:
                    values[k] = samples.clearances(spaces[k], path[k]).least
                    upper = min(upper, float(values[k]))
                if upper < floor or directions != keep and len(rounded) >= rank and \
                        round(upper, 3) < rounded[rank - 1]:
                    break
            else:
                result[index] = Candidate(directions, target, float(values.min()),
                                          float(values.mean()), hold)
                rounded = sorted(rounded + [round(result[index].clearance, 3)], reverse=True)
        return [result[index] for index in sorted(result)]

    def _spaces(self, obstacles: Sequence[Ellipsoid], hold: float) -> List[FreeSpace]:
        """Return the free space at every sample time of a ``hold`` s candidate.

        The obstacles are moved at their velocities.
        """
        placements = Placements(self._free, obstacles)
        return [placements.at(float(time)) for time in self._spans[hold]]

    def _paths(self, q: np.ndarray, qd: np.ndarray, hold: float
               ) -> List[Tuple[Tuple[int, ...], np.ndarray, Optional[np.ndarray]]]:
        """Return every candidate's directions, target (n,) rad/s and path (K, n) rad from q.

        Each holds its target ``hold`` s, then brakes.

        The path is None for a candidate that runs within ``LIMIT_MARGIN`` of a joint limit
        while moving towards it (its clearance counts as -inf).
        """
        config = self.config
        low = self.robot.q_min + LIMIT_MARGIN
        high = self.robot.q_max - LIMIT_MARGIN
        targets = np.zeros((len(self._directions), self.robot.dof))
        targets[:, list(config.joints)] = np.array(self._directions) * \
            self._speed[list(config.joints)]
        # All candidates in one profile (C, K, n): element by element the same as one each.
        _, shifts = profile(qd, targets[:, None, :], self._rate, hold, self._spans[hold])
        paths = q + shifts
        outside = np.any((paths < low) & (shifts < 0.0), axis=(1, 2)) | \
            np.any((paths > high) & (shifts > 0.0), axis=(1, 2))
        return [(directions, target, None if out else path) for directions, target, path, out
                in zip(self._directions, targets, paths, outside.tolist())]

    def certify(self, q0: np.ndarray, qd0: np.ndarray, target: np.ndarray,
                obstacles: Sequence[Ellipsoid], since: float = 0.0,
                hold: Optional[float] = None) -> float:
        """Return a lower bound of a candidate's clearance at every instant from ``since`` on.

        The candidate's profile from (``q0``, ``qd0``) towards ``target`` is sampled every
        ``step`` s from ``since`` until ``settle`` s after it has stopped, the obstacles moved
        from where they are now by their velocities; the clearances are the capsules' and
        hulls' distances to the surfaces (the evaluation's margins added back, an obstacle's own
        tracker margin kept, every obstacle grown by ``deviation``: its envelope, module
        docstring). Between two samples a Lipschitz bound covers the motion: a
        capsule point moves at most ``FreeSpace.capsule_rates`` @ |qd| (|qd| on an interval at
        most (|qd_a| + |qd_b| + ramp span) / 2 per joint, from its ends at the profile's rate,
        and at most max(|qd0|, |target|)), an obstacle at most its speed; so a clearance with
        samples c_a, c_b at the ends of an interval over which it changes by at most D is at
        least min(c_a, c_b, (c_a + c_b - D) / 2) on it (the self pairs with ``self_rates``, the
        environment without the obstacles' speed). An interval whose bound is negative while
        its ends are clear is split in two, down to ``verify_step`` s.

        Args:
            q0: (n,) joint positions at the candidate's start, rad.
            qd0: (n,) joint velocities there, rad/s.
            target: (n,) the velocities it holds, rad/s.
            obstacles: the obstacles at time ``since`` of the profile, with their velocities.
            since: s into the profile from which to certify (an escape under way).
            hold: s at full speed (None: the config's ``hold``).

        Returns:
            The bound, m (>= 0: no capsule or hull reaches a surface), or, when that fails,
            the negative bound or sample found.
        """
        config = self.config
        margins = (config.obstacle_margin, config.environment_margin, config.self_margin)
        obstacles = [Ellipsoid(o.center, o.semi_axes, o.rotation, o.velocity, o.name,
                               o.margin + config.deviation) for o in obstacles]
        hold = config.hold if hold is None else hold
        end = float(self._spans[hold][-1])
        top = np.maximum(np.abs(qd0), np.abs(target))
        obstacle_speed = max((float(np.linalg.norm(o.velocity)) for o in obstacles),
                             default=0.0)
        placements = Placements(self._free, obstacles)

        def sample(time: float, velocity: Optional[np.ndarray] = None,
                   shift: Optional[np.ndarray] = None
                   ) -> Tuple[np.ndarray, Tuple[np.ndarray, ...]]:
            if velocity is None or shift is None:
                velocities, shifts = profile(qd0, target, self._rate, hold,
                                             np.array([time]))
                velocity, shift = velocities[0], shifts[0]
            values = self._samples.capsule_clearances(placements.at(time - since), q0 + shift)
            return np.abs(velocity), tuple(np.minimum(v, BIG) + margin
                                           for v, margin in zip(values, margins))

        def least(values: Tuple[np.ndarray, ...]) -> float:
            return min(float(np.min(v, initial=math.inf)) for v in values)

        def bound(ta: float, a: tuple, tb: float, b: tuple) -> float:
            span = tb - ta
            # |qd| changes at most at the ramp rate: its peak over the interval.
            speeds = np.minimum(0.5 * (a[0] + b[0] + self._rate * span), top)
            arm = self._free.capsule_rates @ speeds
            rates = (arm + obstacle_speed, arm, self._free.self_rates @ speeds)
            return min(float(np.min(np.minimum(np.minimum(va, vb), 0.5 * (va + vb - span * rate)),
                                    initial=math.inf))
                       for va, vb, rate in zip(a[1], b[1], rates))

        times = np.append(np.arange(since, end, config.step), end)
        # One profile for all the samples: element by element the same as one per sample.
        velocities, shifts = profile(qd0, target, self._rate, hold, times)
        samples = [sample(float(time), velocity, shift)
                   for time, velocity, shift in zip(times, velocities, shifts)]
        lowest = min(least(values) for _, values in samples)
        if lowest < 0.0:
            return lowest
        pending = [(float(ta), a, float(tb), b)
                   for ta, a, tb, b in zip(times[:-1], samples[:-1], times[1:], samples[1:])]
        certified = lowest
        while pending:
            ta, a, tb, b = pending.pop()
            value = bound(ta, a, tb, b)
            if value >= 0.0:
                certified = min(certified, value)
                continue
            if tb - ta <= config.verify_step:
                return value
            middle = 0.5 * (ta + tb)
            m = sample(middle)
            if least(m[1]) < 0.0:
                return least(m[1])
            pending.extend([(ta, a, middle, m), (middle, m, tb, b)])
        return certified

    def _rows(self, velocities: np.ndarray) -> Level:
        """Return the escape as a level: every joint's velocity equal to the profile's, rad/s."""
        n = self.robot.dof
        return Level(np.eye(n), velocities.copy(), velocities.copy(), 'pinch_escape')


def _by_name(obstacles: Sequence[Ellipsoid]) -> Mapping[str, Ellipsoid]:
    """Return the obstacles by name (an envelope's certified obstacles)."""
    return {obstacle.name: obstacle for obstacle in obstacles}


def _directions(starts: np.ndarray, ends: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Return unit directions (O, S, 3) from each segment's point nearest each centre to it.

    Args:
        starts: (S, 3) segment starts, m.
        ends: (S, 3) segment ends, m.
        centers: (O, 3) obstacle centres, m.
    """
    axis = ends - starts
    length2 = np.maximum(np.einsum('ij,ij->i', axis, axis), 1e-12)
    share = np.clip(np.einsum('osk,sk->os', centers[:, None] - starts[None], axis) / length2,
                    0.0, 1.0)
    nearest = starts[None] + share[..., None] * axis[None]
    offsets = centers[:, None] - nearest
    norms = np.maximum(np.linalg.norm(offsets, axis=2, keepdims=True), 1e-12)
    return offsets / norms
