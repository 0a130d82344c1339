"""The simulation's ground truth per physics state: contacts, their count, and the clearance.

:class:`ContactMonitor` answers at every physics step which robot contacts there are (named,
``Contact``) and how many (robot geom, obstacle) pairs touch, and, when asked, the clearance.
The full checks (``ur10_sim_bridge.contacts``) run only at the states where the distance bounds
of ``ur10_sim_bridge.pair_bounds`` do not prove every pair apart; elsewhere there is no contact,
exactly, so the reports equal those of the full checks at every step.
"""

import functools
from typing import List, Sequence, Set, Tuple

from hqp_controller.environment import Environment
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import RobotDescription
import mujoco
from ur10_sim_bridge.contacts import compiled_detector, Contact, ContactDetector, ObstacleGaps
from ur10_sim_bridge.model import ModelIndex
from ur10_sim_bridge.pair_bounds import APART, candidate_pairs, PairBounds

_IN_DOUBT = (False, False)


@functools.lru_cache(maxsize=None)
def _pairs(description: RobotDescription, environment: Environment) -> Tuple[list, dict]:
    """Return ``candidate_pairs`` of the arm's detect-only model, once per process and world."""
    detector = compiled_detector(description, environment)
    index = ModelIndex.of(detector, description)
    return candidate_pairs(detector, index.robot_geoms, index.obstacle_geoms)


class ContactMonitor:
    """The robot's contacts and clearance at the physics states of a simulation.

    Args:
        description: the arm.
        environment: the static shapes of the world.
        index: the ids of the physics model.
        bodies: the robot's bodies from the base outwards.
        physics: the physics model and data (geom poses current when asked).
        bounded: skip the full checks where the bounds prove every pair apart; False runs them
            at every state (the reference the bounds are tested against: the same reports).
    """

    def __init__(self, description: RobotDescription, environment: Environment,
                 index: ModelIndex, bodies: Sequence[str],
                 physics: Tuple[mujoco.MjModel, mujoco.MjData], bounded: bool = True) -> None:
        model, data = physics
        self._bounded = bounded
        self._physics = data
        self._index = index
        self.detector = ContactDetector(description, environment, index, bodies, data)
        self._gaps = ObstacleGaps(model, data, index.robot_geoms)
        self._bounds = PairBounds(model, data, *_pairs(description, environment))
        #: The contacts found since ``restart``.
        self.found: Set[Contact] = set()
        #: (robot geom, obstacle) pairs in contact at the last counted state.
        self.contacts = 0
        #: Counted states since the last reset or obstacle change that had a contact.
        self.contact_steps = 0

    def set_obstacles(self, count: int) -> None:
        """Watch the obstacles of the first ``count`` slots from now on."""
        self._gaps.set_obstacles(self._index.obstacle_geoms[:count])
        self._bounds.set_obstacles(count)
        self.detector.mark_stale()

    def restart(self) -> None:
        """Forget the contacts found so far (at the start of a ``step`` call)."""
        self.found = set()

    def observe(self, moving: bool, obstacles: Sequence[Ellipsoid], name: bool,
                count: bool) -> None:
        """Check the current physics state.

        Args:
            moving: whether an obstacle moves (the detector then copies its position).
            obstacles: the obstacles by slot (for their names).
            name: add the state's contacts to ``found`` (expects the physics model's
                collisions to be current, ``mj_step1`` or ``mj_collision``).
            count: count the obstacle contacts into ``contacts`` and ``contact_steps``.
        """
        apart = self._bounds.check() if self._bounded else _IN_DOUBT
        if apart is APART:
            # The common case: no contact but the environment's.
            if name and self._physics.ncon:
                self.detector.environment(self.found)
            if count:
                self.contacts = 0
            return
        self_apart, obstacles_apart = apart
        if name:
            if self._physics.ncon:
                self.detector.environment(self.found)
            if not (self_apart and obstacles_apart):
                self.detector.check(moving, obstacles, self.found)
        if count:
            self.contacts = 0 if obstacles_apart else self._gaps.contacts()
            self.contact_steps += self.contacts > 0

    def clearance(self) -> float:
        """Return the ground-truth clearance at the current state (``PairBounds.clearance``)."""
        return self._bounds.clearance()

    def contact_pairs(self) -> List[Contact]:
        """Return the contacts found since ``restart``, sorted."""
        return sorted(self.found)
