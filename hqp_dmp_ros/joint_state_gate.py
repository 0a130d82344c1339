"""How the controller node takes joint states, and when a (re)started controller may control.

* :class:`TakenByTheLoop`: on wall time no executor runs the joint-state subscription; the loop
  thread takes the newest state itself before each cycle (:func:`take_newest`), so thousands of
  states a second cost one take per cycle, not an executor wake-up each.
* :func:`sent`: the sender's sequence number and source time of a sample, which time the
  sender's rate whatever this process's load.
* :class:`StartGate`: after a (re)start the controller does not know what the driver holds. It
  controls only once a state's velocities agree with the finite difference of the positions
  (``docs/safety.md``: what a driver must provide).
"""

from typing import Any, Callable

from hqp_dmp_ros.input_checks import InputGuard, VELOCITY_AGREEMENT
import numpy as np
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.subscription import Subscription

#: s: two states farther apart than this give no finite-difference velocity.
MAX_DIFFERENCE_GAP = 0.1


class TakenByTheLoop(CallbackGroup):
    """A callback group that no executor runs: its subscriptions are taken by their owner.

    The executor leaves an entity whose group cannot execute out of its wait set, so a sample on
    such a subscription neither wakes the executor nor runs Python in it.
    """

    def can_execute(self, entity: Any) -> bool:
        """Never: the owner takes the samples."""
        return False

    def beginning_execution(self, entity: Any) -> bool:
        """Never: the owner takes the samples."""
        return False

    def ending_execution(self, entity: Any) -> None:
        """Nothing to release."""


def take_newest(subscription: Subscription, on_error: Callable[[Exception], None]) -> None:
    """Run ``subscription``'s callback on the sample queued (keep last 1: the newest), if any.

    Args:
        subscription: a subscription of a :class:`TakenByTheLoop` group.
        on_error: called with what taking raised (the loop thread must survive it); nothing is
            called once the node is being destroyed.
    """
    try:
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    except InvalidHandle:
        return  # the node is being destroyed
    except Exception as error:  # noqa: B902 - the loop thread must survive whatever it is
        on_error(error)
        return
    if taken is not None:
        subscription.callback(*taken)


def sent(info: dict | None) -> tuple[int, float] | None:
    """(publication sequence number, source time s) of a sample, when the middleware gives them."""
    if not info or not info.get('publication_sequence_number') or not info.get(
            'source_timestamp'):
        return None
    return int(info['publication_sequence_number']), info['source_timestamp'] * 1e-9


class StartGate:
    """Whether the measured joint velocities can be controlled from, learnt from the states.

    Args:
        step: (n,) rad/s, one acceleration step per joint (``qdd_max / rate``), or one for
            every joint: velocities all within it are "at rest".
        guard: counts and logs velocities that disagree with the positions.
    """

    def __init__(self, step: float | np.ndarray, guard: InputGuard) -> None:
        self.step = step
        self.guard = guard
        #: The last state's velocities are all within one step of zero.
        self.at_rest = False
        #: A state's velocities have agreed with the positions' motion: control may start.
        self.velocities_known = False
        self._previous: tuple[np.ndarray, float] | None = None
        self._previous_difference: np.ndarray | None = None

    def learn(self, q: np.ndarray, qdot: np.ndarray | None, t: float) -> np.ndarray | None:
        """Take a state; return its velocity (rad/s) once it agrees with the positions' motion.

        Args:
            q: (n,) positions, rad.
            qdot: (n,) reported velocities, rad/s, or None (the finite difference of the
                previous two states is the reference then).
            t: the state's time, s.

        Returns:
            The agreed velocity (n,) rad/s (and ``velocities_known`` is set), or None.
        """
        self.at_rest = qdot is not None and bool(np.all(np.abs(qdot) <= self.step))
        previous, self._previous = self._previous, (q, t)
        if previous is None or not 0.0 < t - previous[1] <= MAX_DIFFERENCE_GAP:
            self._previous_difference = None
            return None
        difference = (q - previous[0]) / (t - previous[1])
        reference = qdot if qdot is not None else self._previous_difference
        self._previous_difference = difference
        if reference is None:
            return None
        absolute, relative = VELOCITY_AGREEMENT
        if np.any(np.abs(reference - difference) > absolute + relative * np.abs(difference)):
            self.guard.counters['inconsistent_joint_velocities'] += 1
            self.guard.log('inconsistent_joint_velocities', f'joint velocities '
                           f'{np.round(reference, 3).tolist()} disagree with the motion of the '
                           f'positions {np.round(difference, 3).tolist()}: not controlling yet')
            return None
        self.velocities_known = True
        return reference
