"""A detour's joint-space path in time: where its reference is, and how fast it may go there.

A planned detour (``hqp_controller.detour_planner``) is a polyline in joint space. Followed at
full path speed, each segment takes the time of its slowest joint at the path's joint speeds.
Its corners are velocity steps: a joint running at 2 rad/s one way and then the other at a
waypoint would ask the arm to reverse within one tick, which the acceleration bounds
(Eqs. 3.5-3.7) spread over most of a second while the reference runs on. The arm then lags
the reference, the follower waits for it (at the gain of the joint tracking, ~1 s a time), and
a path planned for 3 s took over 10 (bench/results/goals_s7.md). So the path is slowed down at
each corner to the rate whose velocity step the arm absorbs within ``corner_lag`` rad of lag
(a step dv behind a joint braking and speeding up at a rad/s^2 leaves dv^2 / (2 a) of lag),
and braked in time to reach each corner at that rate and the end at rest.
"""

import math

import numpy as np


class TimedPath:
    """A polyline (K, n) rad timed at ``speeds`` (n,) rad/s, its corners at bounded rates.

    Args:
        path: (K, n) waypoints, rad (K >= 1).
        speeds: (n,) joint speeds at full path speed (rate 1), rad/s, > 0.
        accelerations: (n,) joint accelerations the arm can follow, rad/s^2, > 0.
        corner_lag: lag, rad, a corner's velocity step may leave behind, > 0.
    """

    def __init__(self, path: np.ndarray, speeds: np.ndarray, accelerations: np.ndarray,
                 corner_lag: float) -> None:
        path = np.asarray(path, dtype=float)
        # Repeated waypoints (a start the arm is already at) would be stops of their own.
        moves = np.abs(np.diff(path, axis=0)).max(axis=1) > 0.0 if len(path) > 1 else []
        self.path = path[np.concatenate(([True], moves))] if len(path) > 1 else path
        steps = np.diff(self.path, axis=0)
        #: (K - 1,) segment durations at rate 1, s.
        self.durations = (np.abs(steps) / speeds).max(axis=1) if len(steps) else np.zeros(0)
        #: (K - 1,) path times at the ends of the segments, s.
        self.ends = np.cumsum(self.durations)
        #: Path time at the end, s.
        self.total = float(self.ends[-1]) if len(self.ends) else 0.0
        durations = np.where(self.durations > 0.0, self.durations, np.inf)
        velocities = steps / durations[:, None]
        # Each inner waypoint's largest rate, at which every joint's velocity step leaves at
        # most corner_lag of lag: r |dv_j| <= sqrt(2 a_j corner_lag).
        jumps = np.abs(np.diff(velocities, axis=0))
        allowed = np.sqrt(2.0 * np.asarray(accelerations, dtype=float) * corner_lag)
        with np.errstate(divide='ignore'):
            rates = np.min(np.where(jumps > 0.0, allowed / np.maximum(jumps, 1e-12), np.inf),
                           axis=1) if len(jumps) else np.zeros(0)
        #: (K - 2,) the path times of the inner waypoints, s, and their largest rates.
        self.corner_times = self.ends[:-1]
        self.corner_rates = np.minimum(rates, 1.0)

    def point(self, tau: float) -> np.ndarray:
        """Return the path's configuration (n,) rad at path time ``tau``, s."""
        path, ends = self.path, self.ends
        if not len(ends) or tau >= ends[-1]:
            return path[-1].copy()
        index = int(np.searchsorted(ends, tau, side='right'))
        start = ends[index - 1] if index else 0.0
        duration = self.durations[index]
        share = 0.0 if duration <= 0.0 else (tau - start) / duration
        return path[index] + share * (path[index + 1] - path[index])

    def rate_limit(self, tau: float, deceleration: float) -> float:
        """Return the largest rate at ``tau`` (s) that can still brake, at ``deceleration``.

        Braking at ``deceleration`` (1/s^2 of rate) from it reaches every corner ahead at no
        more than its rate and the end at rest.
        """
        limit = math.sqrt(2.0 * deceleration * max(self.total - tau, 0.0))
        ahead = self.corner_times > tau
        if ahead.any():
            room = 2.0 * deceleration * (self.corner_times[ahead] - tau)
            limit = min(limit, float(np.min(np.sqrt(self.corner_rates[ahead] ** 2 + room))))
        return limit
