"""What the experiments measure beyond :mod:`hqp_dmp.report`, from the same recording.

- Avoidance (de)activations, the "rebounds" of §6.3.1: from ``/hqp/status``, the number of
  times the collision-avoidance level's active set (the rows of Eqs. 3.11-3.12 that bind,
  ``active_collision_avoidance``) turns non-empty, and the number of times an avoidance field
  (``active_fields``, e.g. the adaptive stream of Table 4.4) switches on.
- Time to goal: the first time after which tool0 stays within a tolerance of the last goal.
- How far tool0 moved over the last second (a stuck arm does not move), how far it left a
  workspace box, and the DMP's path without obstacles (Fig. 6.14's green curve).
"""

from dataclasses import fields

from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp.recorded_run import Run
import numpy as np

CONSTRAINT_KEY = 'active_collision_avoidance'
FIELD_KEY = 'active_fields'


def rising_edges(flags: list[bool]) -> int:
    """Count the False -> True transitions, a leading True included."""
    count, previous = 0, False
    for flag in flags:
        count += flag and not previous
        previous = flag
    return count


def avoidance_activations(status: list[dict[str, str]]) -> tuple[int | None, int | None]:
    """Return (constraint activations, field activations); None where the stack has neither.

    Args:
        status: the key/values of every ``/hqp/status`` message, in order.
    """
    constraint = [values[CONSTRAINT_KEY] for values in status if CONSTRAINT_KEY in values]
    field = [values[FIELD_KEY] for values in status if FIELD_KEY in values]
    has_field = any('obstacle_avoidance' in key for values in status for key in values)
    constraint_count = rising_edges([_count(v) > 0 for v in constraint]) if constraint else None
    field_count = rising_edges([bool(v.strip()) for v in field]) if has_field else None
    return constraint_count, field_count


def _count(value: str) -> float:
    try:
        return float(value)
    except ValueError:
        return 0.0


def time_to_goal(run: Run, goal: np.ndarray, tolerance: float = 0.01) -> float | None:
    """Return the first time (s from the recording's start) after which tool0 stays near ``goal``.

    Args:
        run: the recording.
        goal: (3,) m.
        tolerance: distance, m.

    Returns:
        The time, or None if tool0 is not within ``tolerance`` at the end.
    """
    if not len(run.ee):
        return None
    far = np.linalg.norm(run.ee - np.asarray(goal, float), axis=1) > tolerance
    if far[-1]:
        return None
    if not np.any(far):
        return float(run.ee_t[0])
    return float(run.ee_t[np.flatnonzero(far)[-1] + 1])


def final_displacement(run: Run, window: float = 1.0) -> float | None:
    """Return how far (m) tool0 moved over the last ``window`` s of the recording."""
    if len(run.ee) < 2:
        return None
    recent = run.ee[run.ee_t >= run.ee_t[-1] - window]
    return float(np.max(np.linalg.norm(recent - recent[-1], axis=1)))


def box_excess(run: Run, p_min: np.ndarray, p_max: np.ndarray) -> float | None:
    """Return the farthest tool0 went outside the box ``[p_min, p_max]``, m (<= 0 inside)."""
    if not len(run.ee):
        return None
    excess = np.maximum(run.ee - np.asarray(p_max, float), np.asarray(p_min, float) - run.ee)
    return float(np.max(excess))


def box_border_distance(point: np.ndarray, p_min: np.ndarray, p_max: np.ndarray) -> float:
    """Return the distance (m) from a point inside the box to the box's nearest face."""
    point = np.asarray(point, float)
    return float(np.min(np.concatenate([point - np.asarray(p_min, float),
                                        np.asarray(p_max, float) - point])))


def dmp_nominal_path(dmp_parameters: dict, start: np.ndarray, goal: np.ndarray,
                     dt: float = 0.01) -> np.ndarray:
    """Roll out the scenario's DMP from ``start`` to ``goal`` with no obstacle and no feedback.

    Args:
        dmp_parameters: the DMP node's parameters (node-only ones are ignored).
        start: (3,) m.
        goal: (3,) m.
        dt: sample period, s.

    Returns:
        (N, 3) positions, m.
    """
    known = {f.name for f in fields(GeneratorConfig)}
    config = GeneratorConfig.from_dict({k: v for k, v in dmp_parameters.items() if k in known})
    generator = Generator(config)
    generator.set_goal(goal, start)
    return np.asarray(generator.nominal_path(dt).positions)


def ellipsoid_clearance(points: np.ndarray, obstacle: Ellipsoid) -> float:
    """Return the least distance (m) from ``points`` (N, 3) to an ellipsoid's surface."""
    return float(min(ellipsoid_distance(p, obstacle).distance for p in np.asarray(points)))
