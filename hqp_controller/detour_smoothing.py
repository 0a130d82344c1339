"""Shortcut smoothing of a detour's joint-space path (the detour planner's last phase).

RRT-Connect (``hqp_controller.detour_planner``) returns a zig-zag of steps of 0.3 rad. Every
waypoint is a corner the follower must slow down for (``hqp_controller.detour_path``): seed
59's scene 310 planned 36 segments for a way round that a few straight ones make, and followed
them at a fifth of the path speed. Two passes shorten it, each keeping, on a shortcut, the
lowest levels (m, by kind: obstacles, environment, self collision) of the segments it replaces,
so it goes no deeper into a margin than the path did there:

1. ``WAYPOINT_SHORTCUTS`` random pairs of waypoints joined by a straight segment;
2. ``PARTIAL_SHORTCUTS`` random pairs of points on two different segments joined the same way
   (partial shortcuts: they cut the corners the waypoint pass cannot, whose waypoints lie on
   the wrong side of an obstacle).
"""

from typing import Callable, Generator, List, Optional

import numpy as np

#: Shortcut attempts between waypoints.
WAYPOINT_SHORTCUTS = 40
#: Shortcut attempts between points on segments.
PARTIAL_SHORTCUTS = 60
#: Smallest share of a segment a partial shortcut leaves on either side (no tiny segments).
END_SHARE = 0.05
#: A segment check: the level (3,) m its end keeps, or None if it does not keep ``level``.
Segment = Callable[[np.ndarray, np.ndarray, np.ndarray],
                   Generator[float, None, Optional[np.ndarray]]]


def smooth(path: List[np.ndarray], levels: List[np.ndarray], rng: np.random.Generator,
           segment: Segment, keep: Callable[[List[np.ndarray], List[np.ndarray]], None]
           ) -> Generator[float, None, None]:
    """Shortcut ``path`` (waypoints (n,) rad) and the (3,) levels of its segments, m.

    The result is what ``keep`` was last handed (``path`` itself if no shortcut kept its
    levels): a planner cut short between two checks keeps the best path so far that way.

    Args:
        path: the waypoints, start first.
        levels: the least clearances by kind each segment keeps, one per segment.
        rng: the planner's random generator (the same seed, the same result).
        segment: checks a straight segment at a level (the planner's budgeted check).
        keep: called with each shorter path and its levels.
    """
    for _ in range(WAYPOINT_SHORTCUTS):
        if len(path) <= 2:
            return
        i, j = sorted(int(k) for k in rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        lowest = np.min(levels[i:j], axis=0)
        reached = yield from segment(path[i], path[j], lowest)
        if reached is not None:
            path = path[:i + 1] + path[j:]
            levels = levels[:i] + [lowest] + levels[j:]
            keep(path, levels)
    for _ in range(PARTIAL_SHORTCUTS):
        if len(path) <= 2:
            break
        i, j = sorted(int(k) for k in rng.choice(len(path) - 1, 2, replace=False))
        s, u = rng.uniform(END_SHARE, 1.0 - END_SHARE, 2)
        a = path[i] + s * (path[i + 1] - path[i])
        b = path[j] + u * (path[j + 1] - path[j])
        lowest = np.min(levels[i:j + 1], axis=0)
        # a lies on a segment that keeps levels[i] >= lowest: known to keep it.
        reached = yield from segment(a, b, lowest)
        if reached is not None:
            path = path[:i + 1] + [a, b] + path[j + 1:]
            levels = levels[:i] + [levels[i], lowest, levels[j]] + levels[j + 1:]
            keep(path, levels)
