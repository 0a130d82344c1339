"""The pinch escape's fast path gives the reference computation's numbers and decisions.

Randomized cases (fixed seed) on the UR10 of the default stack: obstacles (spheres and rotated
ellipsoids, moving and static, with tracker margins) placed about the arm's links.

* ``escape_samples``: ``Placements.at`` + ``Configurations`` against ``FreeSpace.with_obstacles``
  of the moved ellipsoids, evaluated afresh: every number equal (``==``, not approximately).
* ``PinchEscape.candidates`` against the same candidates evaluated through ``with_obstacles``.
* ``PinchEscape._ranked`` (candidates left out once they provably cannot be taken) against all
  the candidates: ``decide``'s rule and ``unpinched``'s order give the same candidates.
"""

import math

from hqp_controller.controller import Controller
from hqp_controller.escape_samples import Configurations, Placements
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.pinch_escape import best_candidate, PinchEscape, profile
import numpy as np
import pytest
from test_pinch_escape import _stack

SEED = 20261218


@pytest.fixture(scope='module')
def escape() -> PinchEscape:
    controller = Controller({'stack': _stack(True)})
    return PinchEscape(controller.escape.config, controller.robot)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    matrix, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return matrix * np.sign(np.linalg.det(matrix))


def _case(rng: np.random.Generator, escape: PinchEscape, far: bool = False) -> tuple:
    """Return (q, qd, obstacles): 2-4 obstacles 20-45 cm from random points of the links.

    ``far``: static, 0.8-1.2 m from them (no candidate much better than braking).
    """
    robot = escape.robot
    q = rng.uniform(np.maximum(robot.q_min, -3.0) + 0.3, np.minimum(robot.q_max, 3.0) - 0.3)
    qd = rng.uniform(-0.3, 0.3, robot.dof) * robot.qd_max
    kinematics = robot.forward(q)
    obstacles = []
    for k in range(int(rng.integers(2, 5))):
        s = int(rng.integers(1, len(kinematics.capsule_starts)))
        point = kinematics.capsule_starts[s] + rng.uniform() * (
            kinematics.capsule_ends[s] - kinematics.capsule_starts[s])
        offset = rng.normal(size=3)
        offset *= rng.uniform(*((0.8, 1.2) if far else (0.2, 0.45))) / np.linalg.norm(offset)
        moving = not far and rng.uniform() < 0.7
        velocity = -offset / np.linalg.norm(offset) * rng.uniform(0.05, 0.4) if moving \
            else np.zeros(3)
        if rng.uniform() < 0.5:
            axes = np.full(3, rng.uniform(0.05, 0.15))
            rotation = np.eye(3)
        else:
            axes = rng.uniform(0.04, 0.16, 3)
            rotation = _rotation(rng)
        obstacles.append(Ellipsoid(point + offset, axes, rotation, velocity, f'o/{k}',
                                   float(rng.choice([0.0, rng.uniform(0.0, 0.03)]))))
    return q, qd, obstacles


def _moved(escape: PinchEscape, obstacles: list, time: float):
    """Return the reference free space: the obstacles moved as new ellipsoids."""
    return escape._free.with_obstacles([
        Ellipsoid(o.center + o.velocity * time, o.semi_axes, o.rotation, name=o.name,
                  margin=o.margin) for o in obstacles])


def test_placements_and_configurations_give_the_free_space_numbers(escape) -> None:
    rng = np.random.default_rng(SEED)
    for _ in range(12):
        q, qd, obstacles = _case(rng, escape)
        placements = Placements(escape._free, obstacles)
        samples = Configurations(escape._free)
        _, shifts = profile(qd, np.zeros(escape.robot.dof), escape._rate, 0.3,
                            escape._times[::3])
        for time, shift in zip(escape._times[::3], shifts):
            point = q + shift
            reference = _moved(escape, obstacles, float(time))
            fast = placements.at(float(time))
            for _ in range(2):  # the second time from the kept configuration parts
                assert samples.clearances(fast, point) == reference.clearances(point)
                for a, b in zip(samples.capsule_clearances(fast, point),
                                reference.capsule_clearances(point)):
                    assert np.array_equal(a, b)
                assert np.array_equal(samples.obstacle_clearances(fast, point),
                                      reference.obstacle_clearances(point))


def _reference_candidates(escape: PinchEscape, q: np.ndarray, qd: np.ndarray,
                          obstacles: list, hold: float) -> list:
    """Return every candidate's (directions, least, mean) through ``with_obstacles``."""
    spaces = [_moved(escape, obstacles, float(time)) for time in escape._spans[hold]]
    result = []
    for directions, _, path in escape._paths(q, qd, hold):
        if path is None:
            result.append((directions, -math.inf, -math.inf))
            continue
        values = np.array([space.clearances(point).least for space, point in zip(spaces, path)])
        result.append((directions, float(values.min()), float(values.mean())))
    return result


def test_the_candidates_are_those_of_the_reference_evaluation(escape) -> None:
    rng = np.random.default_rng(SEED + 1)
    # Both families: ``hold`` and ``long_hold``.
    assert len(escape._spans) == 2
    for _ in range(4):
        q, qd, obstacles = _case(rng, escape)
        for hold in escape._spans:
            fast = [(c.directions, c.clearance, c.mean)
                    for c in escape.candidates(q, qd, obstacles, hold)]
            assert fast == _reference_candidates(escape, q, qd, obstacles, hold)


def _decided(candidates: list, previous: tuple, escape: PinchEscape):
    """Return ``decide``'s choice among ``candidates`` (after its pinch test), or None."""
    config = escape.config
    brake = next(c for c in candidates if not any(c.directions))
    best = best_candidate(candidates)
    if best.clearance < brake.clearance + config.gain:
        return None
    kept = [c for c in candidates if previous and c.directions == previous]
    if kept and kept[0].clearance + config.switch_margin >= best.clearance and \
            kept[0].clearance >= brake.clearance + config.gain:
        return kept[0]
    return best


def _tried(candidates: list, escape: PinchEscape) -> list:
    """Return the candidates ``unpinched`` certifies, in its order."""
    brake = next(c for c in candidates if not any(c.directions))
    floor = brake.clearance + escape.config.gain
    better = sorted((c for c in candidates if c.clearance >= floor),
                    key=lambda c: (round(c.clearance, 3), c.mean), reverse=True)
    return better[:int(escape.config.tries)]


def _plain(candidate) -> tuple:
    return None if candidate is None else (candidate.directions, candidate.target.tobytes(),
                                           candidate.clearance, candidate.mean)


def test_candidates_left_out_change_no_decision(escape) -> None:
    rng = np.random.default_rng(SEED + 2)
    decided = cut = 0
    for case in range(16):
        q, qd, obstacles = _case(rng, escape, far=case % 4 == 3)
        every = escape.candidates(q, qd, obstacles)
        for previous in [(), tuple(int(v) for v in rng.integers(-1, 2, 3))]:
            ranked = escape._ranked(q, qd, obstacles, previous, 1)
            numbers = {c.directions: _plain(c) for c in every}
            assert all(_plain(c) == numbers[c.directions] for c in ranked)
            assert _plain(_decided(ranked, previous, escape)) == \
                _plain(_decided(every, previous, escape))
            decided += _decided(every, previous, escape) is not None
            cut += len(every) - len(ranked)
        for hold in escape._spans:
            tries = escape._ranked(q, qd, obstacles, (), int(escape.config.tries), hold)
            assert [_plain(c) for c in _tried(tries, escape)] == \
                [_plain(c) for c in _tried(escape.candidates(q, qd, obstacles, hold), escape)]
    # The cases are of both kinds, and candidates were left out.
    assert 0 < decided < 32 and cut > 0
