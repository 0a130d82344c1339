"""The joint-velocity command a simulated arm holds, as the UR forward velocity controller does.

A command is one velocity per joint in the description's order; it is held until the next one,
and a malformed one is refused (``ValueError``) with the previous one kept. With a
``command_timeout`` the held command ramps to zero at ``timeout_deceleration`` once no command
has arrived for that long (the real controller has no timeout; neither has the default).
"""

import math
from typing import Optional, Sequence, Tuple

from hqp_controller.jit import entry_point
import numpy as np
from ur10_sim_bridge.kernels import all_finite
from ur10_sim_bridge.model import TIMESTEP

# The kernel's machine code, without numba's type dispatch: it is given a float64 vector.
_ALL_FINITE = entry_point(all_finite)


def joint_vector(value: object, what: str, names: Tuple[str, ...]) -> np.ndarray:
    """Return ``value`` as a finite (n,) float array, n = len(names), or raise ValueError."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        # The common case (a controller's command): no conversion.
        array = value.copy()
    else:
        array = _converted(value, what, names)
    if array.shape != (len(names),):
        raise ValueError(f'{what} must have shape ({len(names)},) in the order {names}, '
                         f'got shape {array.shape}')
    if not _ALL_FINITE(array):
        raise ValueError(f'{what} must be finite, got {array}')
    return array


def _converted(value: object, what: str, names: Tuple[str, ...]) -> np.ndarray:
    """Return ``value`` as a float array, or raise ValueError."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f'{what} must be {len(names)} numbers, got {value!r}') from error


class HeldCommand:
    """The command in force, after any timeout ramp.

    Args:
        names: the joint names, in the command's order.
        timeout: s without a new command after which the command ramps to zero; None: never.
        deceleration: rate of that ramp, rad/s^2.

    Raises:
        ValueError: a non-positive timeout or deceleration.
    """

    def __init__(self, names: Tuple[str, ...], timeout: Optional[float],
                 deceleration: float) -> None:
        if timeout is not None and not timeout > 0.0:
            raise ValueError(f'command_timeout must be > 0 s or None, got {timeout}')
        if not deceleration > 0.0:
            raise ValueError(f'timeout_deceleration must be > 0, got {deceleration}')
        self._names = names
        #: None, or the timeout in s.
        self.timeout = None if timeout is None else float(timeout)
        self._deceleration = float(deceleration)
        self.reset()

    def reset(self) -> None:
        """Command zero, as at time 0."""
        #: (n,) the command in force, rad/s.
        self.value = np.zeros(len(self._names))
        self._time = 0.0

    def hold(self, qdot: Sequence[float], time: float) -> None:
        """Hold ``qdot`` (n,) rad/s from ``time`` s on; a bad one raises ValueError, kept out."""
        self.value = joint_vector(qdot, 'command', self._names)
        self._time = time

    def ramp(self, time: float) -> None:
        """Apply one physics step of the timeout ramp at ``time`` s (if the command is stale)."""
        if time - self._time >= self.timeout:
            value = self.value
            self.value = np.sign(value) * np.maximum(
                np.abs(value) - self._deceleration * TIMESTEP, 0.0)


def physics_steps(dt: float) -> int:
    """Return the number of physics steps in ``dt`` s, or raise ValueError if not a multiple."""
    if dt == TIMESTEP:
        return 1
    ratio = dt / TIMESTEP if math.isfinite(dt) else math.nan
    steps = round(ratio) if math.isfinite(ratio) else 0
    if steps < 1 or abs(ratio - steps) > 1e-6:
        raise ValueError(f'dt must be a positive multiple of {TIMESTEP} s, got {dt}')
    return steps
