"""``/hqp/status`` of the controller node: one DiagnosticArray, built once, updated in place.

Each status carries the node's counters and state, the p50 and p99 of the tick times of the
window since the last status (``WINDOW_KEYS``), and the core's diagnostics flattened to
``key.sub`` names. :func:`status_level` says how the controller is doing, most serious first.
"""

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hqp_controller.blocked import describe as describe_blocked
from hqp_controller.detour import FOLLOWING, PLANNING
from hqp_controller.pinch_escape import ESCAPING
import numpy as np

WINDOW_KEYS = ('node_tick_cpu_us', 'node_tick_time_us', 'step_cpu_us', 'solve_time_us')


class StatusReport:
    """The status message, its window of tick times and its rate.

    Args:
        period: s of node clock between statuses; 0 publishes one every tick.
    """

    def __init__(self, period: float) -> None:
        self.period = period
        #: Tick times (us) since the last status, by ``WINDOW_KEYS``: appended by the node.
        self.window: dict[str, list[float]] = {k: [] for k in WINDOW_KEYS}
        self._msg = DiagnosticArray(status=[DiagnosticStatus(name='hqp_controller',
                                                             hardware_id='ur10')])
        self._values: dict[str, KeyValue] = {}
        self._last: float | None = None

    def due(self, now: float) -> bool:
        """Whether a status is due at ``now`` (node clock, s); if so, the period restarts."""
        last = self._last
        if last is not None and last <= now < last + self.period - 1e-9:
            return False
        self._last = now
        return True

    def build(self, stamp: Any, values: dict[str, Any], diagnostics: dict[str, Any], level: int,
              message: str) -> DiagnosticArray:
        """Return the status: ``values``, the window's percentiles, then ``diagnostics``.

        The window is emptied. New keys (a level's rows appearing) are appended to the list.
        """
        values['window_ticks'] = len(self.window['node_tick_cpu_us'])
        for key, samples in self.window.items():
            samples.sort()
            values[f'{key}_p50'] = percentile(samples, 50.0)
            values[f'{key}_p99'] = percentile(samples, 99.0)
            samples.clear()
        for key, value in diagnostics.items():
            _flatten(values, key, value)
        array = self._msg
        status = array.status[0]
        status.level, status.message = level, message
        kept = self._values
        for key, value in values.items():
            entry = kept.get(key)
            if entry is None:
                entry = kept[key] = KeyValue(key=key)
                status.values.append(entry)
            entry.value = _text(value)
        array.header.stamp = stamp
        return array


def status_level(controlling: bool, watchdog: str, reference: str, faulted: bool,
                 diagnostics: dict[str, Any], counters: dict[str, int], command_topic: str
                 ) -> tuple[int, str]:
    """Return the status level and message, the most serious condition first.

    Args:
        controlling: a joint state is known and its velocities agree with the positions.
        watchdog: the watchdog's state, ``ok`` or why not.
        reference: what the controller follows.
        faulted: an exception is being recovered from.
        diagnostics: the core's last diagnostics.
        counters: the input guard's counters.
        command_topic: the command topic (named in the message of a second publisher).
    """
    if not controlling:
        return DiagnosticStatus.WARN, watchdog
    if watchdog != 'ok':
        return DiagnosticStatus.ERROR, watchdog
    if counters['other_command_publishers']:
        return DiagnosticStatus.ERROR, (f'{counters["other_command_publishers"]} other '
                                        f'publisher(s) on {command_topic}')
    if faulted:
        return DiagnosticStatus.ERROR, 'fault: bringing the arm to rest'
    if diagnostics.get('safe_exit') or diagnostics.get('clamped') or diagnostics.get('error'):
        # Before "blocked": a solver that fails is the cause of an arm that does not arrive.
        return DiagnosticStatus.WARN, (f'{reference}; safe exit {diagnostics.get("safe_exit")!r}, '
                                       f'clamped {diagnostics.get("clamped")}, '
                                       f'error {diagnostics.get("error")!r}')
    if diagnostics.get('pinch_escape') == ESCAPING:
        # Obstacles closing on a link from opposite sides: the arm leaves their gap sideways.
        return DiagnosticStatus.WARN, f'escaping a pinch between obstacles; {reference}'
    if diagnostics.get('blocked_by'):
        # A detour followed but held (hqp_controller.detour_progress) says so too.
        planning = {PLANNING: '; planning a detour', FOLLOWING: '; on a detour held there'}.get(
            diagnostics.get('detour', ''), '')
        return DiagnosticStatus.WARN, (f'blocked by {describe_blocked(diagnostics["blocked_by"])}'
                                       f'{planning}; {reference}')
    if diagnostics.get('detour') == FOLLOWING:
        return DiagnosticStatus.OK, f'following a detour round a block; {reference}'

    if counters['other_joint_state_publishers']:
        return DiagnosticStatus.WARN, (f'{counters["other_joint_state_publishers"] + 1} '
                                       f'publishers on /joint_states')
    return DiagnosticStatus.OK, reference


def percentile(ordered: list[float], q: float) -> float:
    """Return numpy's linear percentile ``q`` of sorted samples, to the bit; nan if none.

    A status carries eight of these: numpy's call overhead would cost more than the sort.
    """
    if not ordered:
        return math.nan
    virtual = (len(ordered) - 1) * (q / 100.0)
    below = math.floor(virtual)
    low, high = ordered[below], ordered[min(below + 1, len(ordered) - 1)]
    gamma = virtual - below
    # numpy's lerp: from the nearer end, so that the result is monotonic in q.
    if gamma >= 0.5:
        return high - (high - low) * (1.0 - gamma)
    return low + (high - low) * gamma


def _flatten(into: dict[str, Any], key: str, value: Any) -> None:
    if isinstance(value, dict):
        for sub, item in value.items():
            _flatten(into, f'{key}.{sub}', item)
    else:
        into[key] = value


def _text(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.ndarray):
        return str(value.tolist())
    return str(value)
