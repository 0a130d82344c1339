"""Lower bounds of the robot's contact distances, kept between exact measurements.

The contact report runs a narrow phase on every pair of geoms at every physics step, though a
pair that was some centimetres apart a step ago cannot touch now. :class:`PairBounds` keeps,
per pair, the distance last measured (``mj_geomDistance``) and the relative pose it was measured
at; the ``pair_bounds`` kernel turns the motion since into a conservative lower bound of the
distance now (see its docstring), and a pair is measured again only when its bound falls to
``CONTACT_MARGIN``. A state where every pair's bound exceeds it has no contact, exactly: the
caller skips the narrow phase then, and runs it in full otherwise.

The pairs are those the detect-only model's own collision would test (``candidate_pairs``).
"""

import copy
import math
from typing import Dict, List, Optional, Tuple

from hqp_controller.jit import entry_point
import mujoco
import numpy as np
from ur10_sim_bridge.kernels import BOUND, DISTANCE, pair_bounds, PAIR_STATE, remember
from ur10_sim_bridge.model import PEDESTAL_HEIGHT

#: Pairs whose distance bound is at most this are checked in full (m): well above the
#: narrow phases' tolerances (~1e-6 m), so a pair proved farther than it cannot be reported;
#: below the UR10's base-to-shoulder gap (0.3 mm, a pair MuJoCo tests), which would otherwise
#: send every step to the full check.
CONTACT_MARGIN = 1e-4
# mj_geomDistance reports at most distmax: far enough for any clearance in an arm's workspace, m.
FAR = 100.0
# A margin beyond any distance between the geoms of an arm and its obstacles gathered at its
# base (m): with it, collision reports every pair it tests.
_HUGE_MARGIN = 10.0
#: ``PairBounds.check``'s answer when every pair is proved apart (this very tuple).
APART = (True, True)
# Angles evaluated at most to prove a hinge pair apart at every angle (each a few µs).
_ANGLE_EVALUATIONS = 20000
# The kernels' machine code, called without numba's type dispatch: the arguments are exactly
# the declared types (C-contiguous float64 and int64 arrays, ints, floats).
_PAIR_BOUNDS = entry_point(pair_bounds)
_REMEMBER = entry_point(remember)


def _tested_pairs(detector: mujoco.MjModel) -> List[Tuple[int, int]]:
    """Return the geom pairs (lower id first) that ``detector``'s collision tests."""
    probe = copy.deepcopy(detector)
    # The broad phase bounds bodies with body_margin, compiled from the geoms' margins.
    probe.geom_margin[:] = _HUGE_MARGIN
    probe.body_margin[:] = _HUGE_MARGIN
    probe.pair_margin[:] = _HUGE_MARGIN
    data = mujoco.MjData(probe)
    # Every obstacle near the arm, so that the margin reaches all of their pairs.
    data.mocap_pos[:] = (0.0, 0.0, PEDESTAL_HEIGHT)
    mujoco.mj_kinematics(probe, data)
    mujoco.mj_collision(probe, data)
    return sorted({(int(min(pair)), int(max(pair))) for pair in data.contact.geom[:data.ncon]})


def _hinge(model: mujoco.MjModel, first: int, second: int) -> Optional[Tuple[int, int]]:
    """Return (joint, child body) if one body is the other's child through one hinge alone."""
    for parent, child in ((first, second), (second, first)):
        if model.body_parentid[child] == parent and model.body_jntnum[child] == 1:
            joint = int(model.body_jntadr[child])
            if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_HINGE:
                return joint, child
    return None


def _apart_at_every_angle(model: mujoco.MjModel, pair: Tuple[int, int]) -> bool:
    """Return whether a parent-child pair across one hinge is apart at every angle, provably.

    Its distance d(theta) depends on the hinge's angle alone, and changes by at most
    ``reach`` |dtheta| (no point of the child's geom is farther than ``reach`` from the axis): a
    sample d at theta proves every angle up to theta + (d - CONTACT_MARGIN) / reach at least
    ``CONTACT_MARGIN`` apart, where the next sample is taken. The whole circle is swept,
    whatever the limits; False if an angle is found within the margin or the sweep grows long.
    """
    hinge = _hinge(model, int(model.geom_bodyid[pair[0]]), int(model.geom_bodyid[pair[1]]))
    if hinge is None:
        return False
    joint, child = hinge
    data = mujoco.MjData(model)
    address = model.jnt_qposadr[joint]
    mujoco.mj_kinematics(model, data)
    moving = pair[0] if model.geom_bodyid[pair[0]] == child else pair[1]
    # A point of the geom is at most its bounding radius farther from the axis than its centre.
    offset = data.geom_xpos[moving] - data.xanchor[joint]
    axis = data.xaxis[joint]
    reach = np.linalg.norm(offset - offset.dot(axis) * axis) + model.geom_rbound[moving]
    angle = -math.pi
    for _ in range(_ANGLE_EVALUATIONS):
        if angle >= math.pi:
            return True
        data.qpos[address] = angle
        mujoco.mj_kinematics(model, data)
        distance = mujoco.mj_geomDistance(model, data, *pair, FAR, None)
        if not distance > CONTACT_MARGIN:
            return False
        angle += (distance - CONTACT_MARGIN) / reach
    return False


def candidate_pairs(detector: mujoco.MjModel, robot_geoms: np.ndarray,
                    obstacle_geoms: np.ndarray) -> Tuple[List[Tuple[int, int]],
                                                         Dict[int, List[Tuple[int, int]]]]:
    """Return the pairs a contact could be reported for: self pairs, and per obstacle slot.

    The self pairs are those the detect-only model's collision tests, as MuJoCo's own filters
    decide (contact bits, welded and parent-child bodies, excluded body pairs, explicit pairs):
    the model is collided once with a margin larger than the world, which reports every pair
    that passes them. Left out: a link and its parent welded to the world (which MuJoCo
    tests), when their hulls are apart at every angle of the hinge between them
    (``_apart_at_every_angle``; the UR10's base and shoulder are 0.3 mm apart). A slot's pairs
    are its obstacle with every robot geom (``ObstacleGaps`` counts those), and any other pair
    of it the detector tests.

    Args:
        detector: the detect-only model (``build_detector_model``).
        robot_geoms: (R,) the robot's geom ids.
        obstacle_geoms: (OBSTACLE_SLOTS,) the obstacle geom ids, by slot.

    Returns:
        (self pairs (robot geom, robot geom), {slot: [(obstacle geom, robot geom), ...]}).
    """
    pairs = _tested_pairs(detector)
    robot = [int(g) for g in robot_geoms]
    slot_of = {int(g): slot for slot, g in enumerate(obstacle_geoms)}
    self_pairs = [pair for pair in pairs if pair[0] in robot and pair[1] in robot
                  and not _apart_at_every_angle(detector, pair)]
    per_slot: Dict[int, List[Tuple[int, int]]] = {
        slot: [(geom, other) for other in robot] for geom, slot in slot_of.items()}
    for first, second in pairs:
        obstacle, other = (first, second) if first in slot_of else (second, first)
        if obstacle in slot_of and (obstacle, other) not in per_slot[slot_of[obstacle]]:
            per_slot[slot_of[obstacle]].append((obstacle, other))
    return self_pairs, per_slot


class PairBounds:
    """Conservative distance bounds of the robot's contact pairs, refreshed when in doubt.

    Args:
        model: the physics model (its geoms are the detector's, in the same order).
        data: its data, whose geom poses are current when asked (after ``mj_step1`` or
            ``mj_kinematics``).
        self_pairs: the robot's own candidate pairs.
        slot_pairs: per obstacle slot, its candidate pairs (obstacle geom, robot geom).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData,
                 self_pairs: List[Tuple[int, int]],
                 slot_pairs: Dict[int, List[Tuple[int, int]]]) -> None:
        self._model, self._data = model, data
        # Views of MjModel / MjData buffers, valid as long as they are.
        self._positions, self._rotations = data.geom_xpos, data.geom_xmat
        self._radii = model.geom_rbound
        self._self_pairs = [tuple(pair) for pair in self_pairs]
        self._slot_pairs = slot_pairs
        self.set_obstacles(0)

    def set_obstacles(self, count: int) -> None:
        """Bound the self pairs and those of the first ``count`` obstacle slots, none measured."""
        pairs = list(self._self_pairs)
        self.obstacle_start = len(pairs)
        for slot in range(count):
            pairs += self._slot_pairs[slot]
        self._pairs = np.array(pairs, dtype=np.int64).reshape(len(pairs), 2)
        self._pair_list = [tuple(pair) for pair in pairs]
        self._state = np.zeros((len(pairs), PAIR_STATE))
        self._state[:, DISTANCE] = -math.inf
        self._doubtful = np.empty(len(pairs), dtype=np.int64)
        self._arguments = (self._positions, self._rotations, self._radii, self._pairs,
                           self._state, CONTACT_MARGIN, self._doubtful)
        # The obstacle pairs alone, for the clearance (rows of C-contiguous arrays: views).
        start = self.obstacle_start
        self._obstacle_arguments = (self._positions, self._rotations, self._radii,
                                    self._pairs[start:], self._state[start:], CONTACT_MARGIN,
                                    self._doubtful[start:])

    def check(self) -> Tuple[bool, bool]:
        """Prove the pairs apart at the current state, measuring those whose bound is in doubt.

        Returns:
            (self pairs apart, obstacle pairs apart): False where some pair is within
            ``CONTACT_MARGIN``, which a full check must then decide.
        """
        count = _PAIR_BOUNDS(*self._arguments)
        if count == 0:
            return APART
        self_apart = obstacles_apart = True
        model, data, pairs = self._model, self._data, self._pair_list
        for number in self._doubtful[:count].tolist():
            distance = mujoco.mj_geomDistance(model, data, *pairs[number], FAR, None)
            self._remember(number, distance)
            if not distance > CONTACT_MARGIN:
                if number < self.obstacle_start:
                    self_apart = False
                else:
                    obstacles_apart = False
        return self_apart, obstacles_apart

    def clearance(self) -> float:
        """Return the smallest distance of an obstacle pair at the current state, exactly, m.

        The pairs in the order of their bounds; the search stops at the first bound no closer
        than the best so far. Each pair is measured in full (not only whether it is closer
        than the best): its exact distance is the tightest reference for its later bounds.
        ``inf`` without obstacle pairs, at most ``FAR``.
        """
        start = self.obstacle_start
        if start == len(self._pair_list):
            return math.inf
        _PAIR_BOUNDS(*self._obstacle_arguments)
        bounds = self._state[start:, BOUND].copy()
        model, data, pairs = self._model, self._data, self._pair_list
        best = FAR
        # Nearest bound first; usually one or two pairs are measured, so no full sort.
        while True:
            offset = int(bounds.argmin())
            if not bounds[offset] < best:
                return best
            bounds[offset] = math.inf
            number = start + offset
            distance = mujoco.mj_geomDistance(model, data, *pairs[number], FAR, None)
            self._remember(number, distance)
            best = min(best, distance)

    def _remember(self, number: int, distance: float) -> None:
        """Take ``distance`` (a lower bound of the pair's distance now) as its new reference."""
        _REMEMBER(self._state, number, distance)
