"""Link capsules: segments with a girth, fitted to collision geometry with every vertex inside.

A capsule is the control model of a link in the distance rows of Eq. 3.12 (the segment p1-p2 and
its part of d_0); ``fit_capsule`` makes a small one around a point cloud and ``fitted_segments``
one per link of a URDF, or two for a link with a joint housing (``fit_housing``): a capsule on
the joint's axis around the housing and one around the rest, so that the housing, which turns
about its own axis, is not wrapped in the girth of the whole link.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

from hqp_controller.urdf import link_triangles, parse_joints, UrdfJoint
import numpy as np


@dataclass(frozen=True)
class LinkSegment:
    """A capsule rigidly attached to a link: the segment p1-p2 inflated by ``radius``.

    Attributes:
        name: what part of the arm it covers.
        frame: the URDF link the end points are fixed in.
        start: (3,) end point p1 in the link frame, m.
        end: (3,) end point p2 in the link frame, m.
        radius: girth of the link about the segment, m (the link's part of d_0 in Eq. 3.12).
    """

    name: str
    frame: str
    start: tuple
    end: tuple
    radius: float


def fit_capsule(vertices: np.ndarray) -> Tuple[np.ndarray, np.ndarray, float]:
    """Fit a small capsule that holds every vertex.

    The axis is one of the principal axes of the points; about it, the centre line goes through
    the centre of the smallest circle around the points' projections (Badoiu-Clarkson
    iterations), which fixes the least radius r0. For a radius r >= r0, a point at axial
    coordinate s and distance d from the line lies inside when the segment reaches to within
    h = sqrt(r^2 - d^2) of s, so the shortest segment runs from min(s + h) to max(s - h). The
    capsule volume pi r^2 L + 4/3 pi r^3 is minimised over r and the three axes.

    Args:
        vertices: (V, 3) points in the link frame, m.

    Returns:
        (start (3,) m, end (3,) m, radius m), every vertex within the radius of the segment.
    """
    points = np.unique(np.asarray(vertices, dtype=float), axis=0)
    mean = points.mean(axis=0)
    _, _, axes = np.linalg.svd(points - mean, full_matrices=False)
    best = None
    for axis in axes:
        axial = (points - mean) @ axis
        planar = (points - mean) - np.outer(axial, axis)
        center = 0.5 * (planar.min(axis=0) + planar.max(axis=0))
        center -= (center @ axis) * axis
        for k in range(1, 150):
            far = planar[np.argmax(np.linalg.norm(planar - center, axis=1))]
            center = center + (far - center) / (k + 1)
        distance = np.linalg.norm(planar - center, axis=1)
        least = float(distance.max())
        for radius in least * np.linspace(1.0, 2.0, 41):
            reach = np.sqrt(np.maximum(radius * radius - distance * distance, 0.0))
            low, high = float(np.min(axial + reach)), float(np.max(axial - reach))
            if low > high:
                low = high = 0.5 * (low + high)
                radius = float(np.max(np.hypot(axial - low, distance)))
            volume = math.pi * radius * radius * (high - low) + 4.0 / 3.0 * math.pi * radius ** 3
            if best is None or volume < best[0]:
                line = mean + center
                best = (volume, line + low * axis, line + high * axis, radius)
    _, start, end, radius = best
    return start, end, radius


def segment_distances(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Return the (P,) distances (m) of the (P, 3) ``points`` (m) from the segment start-end."""
    direction = end - start
    length2 = float(direction @ direction)
    t = np.zeros(len(points)) if length2 <= 0.0 else np.clip(
        (points - start) @ direction / length2, 0.0, 1.0)
    return np.linalg.norm(points - (start + t[:, None] * direction), axis=1)


def capsule_gap(vertices: np.ndarray, segment: LinkSegment) -> float:
    """Return the largest distance of the (V, 3) ``vertices`` (m) from ``segment``'s line, m."""
    return float(np.max(segment_distances(vertices, np.array(segment.start, dtype=float),
                                          np.array(segment.end, dtype=float))))


def union_gap(points: np.ndarray, segments: Sequence[LinkSegment]) -> np.ndarray:
    """Return how far (m) each of the (P, 3) ``points`` (m) lies outside the capsules' union.

    Negative inside: the least over the capsules of the distance from the segment less the radius.
    """
    return np.min([segment_distances(points, np.array(s.start, dtype=float),
                                     np.array(s.end, dtype=float)) - s.radius
                   for s in segments], axis=0)


def refined_triangles(triangles: np.ndarray, spacing: float) -> np.ndarray:
    """Split (T, 3, 3) triangles (m) at their longest edge's middle until no edge exceeds it.

    Returns:
        (T', 3, 3) triangles covering exactly the same surface, every edge <= ``spacing`` m.
    """
    done, pending = [], np.asarray(triangles, dtype=float)
    while len(pending):
        edges = np.stack([np.linalg.norm(pending[:, (k + 1) % 3] - pending[:, k], axis=1)
                          for k in range(3)], axis=1)
        long = edges.max(axis=1) > spacing
        done.append(pending[~long])
        pending, edges = pending[long], edges[long]
        # Corners k (the longest edge's start), k + 1 and k + 2, and the edge's middle.
        k = np.argmax(edges, axis=1)
        rows = np.arange(len(pending))
        a, b, c = (pending[rows, (k + i) % 3] for i in range(3))
        middle = 0.5 * (a + b)
        pending = np.concatenate((np.stack((a, middle, c), axis=1),
                                  np.stack((middle, b, c), axis=1)))
    return np.concatenate(done)


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    """Return the vertices of the points' convex hull (all points when too few or flat)."""
    # Imported here: scipy.spatial costs about a second of start-up, and only a link fitted
    # with housings (a robot description without shipped capsules) needs it.
    from scipy.spatial import ConvexHull
    try:
        return points[ConvexHull(points).vertices]
    except Exception:  # qhull refuses flat or tiny sets: the points themselves then
        return points


def _capsule_volume(start: np.ndarray, end: np.ndarray, radius: float) -> float:
    return math.pi * radius * radius * float(np.linalg.norm(end - start)) \
        + 4.0 / 3.0 * math.pi * radius ** 3


#: Cell size (m) the housing fit refines the mesh to: every cell lies wholly in one capsule.
HOUSING_SPACING = 0.02
#: Housing radii tried, m.
HOUSING_RADII = tuple(np.arange(0.03, 0.1201, 0.005))


def _axis_capsule(corners: np.ndarray, origin: np.ndarray, axis: np.ndarray,
                  radius: float) -> Optional[Tuple[np.ndarray, np.ndarray, float]]:
    """Return the capsule of ``radius`` on the axis line around the corners near the line."""
    relative = corners - origin
    axial = relative @ axis
    off_axis = np.linalg.norm(relative - np.outer(axial, axis), axis=1)
    near = off_axis <= radius
    if not near.any():
        return None
    reach = np.sqrt(radius * radius - off_axis[near] ** 2)
    low, high = float(np.min(axial[near] + reach)), float(np.max(axial[near] - reach))
    if low > high:
        low = high = 0.5 * (low + high)
    return origin + low * axis, origin + high * axis, float(radius)


def _housing_fits(corners: np.ndarray, housings: Sequence[Optional[tuple]]) -> Tuple[float, list]:
    """Return the volume and capsules: the housings, then one around the cells they miss."""
    fits = [fit for fit in housings if fit is not None]
    held = np.zeros(len(corners), dtype=bool)
    for start, end, radius in fits:
        held |= segment_distances(corners, start, end) <= radius
    rest = corners[~held.reshape(-1, 3).all(axis=1).repeat(3)]
    if len(rest):
        fits.append(fit_capsule(_hull_vertices(rest)))
    return sum(_capsule_volume(*fit) for fit in fits), fits


def fit_housing(triangles: np.ndarray, axes: Sequence[Tuple[np.ndarray, np.ndarray]],
                spacing: float = HOUSING_SPACING) -> List[Tuple[np.ndarray, np.ndarray, float]]:
    """Fit a capsule on each joint axis around its housing and one around the rest.

    The triangles are refined to cells of at most ``spacing``. For a housing radius r, the
    housing capsule lies on the axis line and reaches as far along it as the points within r
    of the line need (``fit_capsule``'s shortest-segment rule). A cell is some housing's when
    its three corners are; ``fit_capsule`` wraps the corners of the others. A cell is convex,
    so it lies wholly inside a capsule holding its corners: the union holds the whole surface.
    The radii (``HOUSING_RADII``, or no housing) minimise the sum of the volumes: the same for
    all, then one axis at a time (twice round).

    Args:
        triangles: (T, 3, 3) the link's collision triangles in the link frame, m.
        axes: per housing, a point of the joint axis (3,) m and its direction (3,).
        spacing: the largest cell edge, m.

    Returns:
        The housing capsules kept (start (3,) m, end (3,) m, radius m), then the rest's if any.
    """
    lines = [(np.asarray(o, dtype=float), np.asarray(a, dtype=float) / np.linalg.norm(a))
             for o, a in axes]
    corners = refined_triangles(triangles, spacing).reshape(-1, 3)
    choices = [[None] + [_axis_capsule(corners, o, a, r) for r in HOUSING_RADII]
               for o, a in lines]
    # First every housing with the same radius (one alone may not pay while the rest's capsule
    # is as wide for the other end), then one axis at a time.
    best, picked = _housing_fits(corners, [None] * len(lines)), [0] * len(lines)
    for option in range(1, len(HOUSING_RADII) + 1):
        result = _housing_fits(corners, [c[option] for c in choices])
        if result[0] < best[0]:
            best, picked = result, [option] * len(lines)
    for _ in range(2):
        for index, options in enumerate(choices):
            for option in range(len(options)):
                trial = list(picked)
                trial[index] = option
                result = _housing_fits(corners, [c[k] for c, k in zip(choices, trial)])
                if result[0] < best[0]:
                    best, picked = result, trial
    return best[1]


def capsule_pieces(triangles: np.ndarray, segments: Sequence[LinkSegment],
                   spacing: float = HOUSING_SPACING) -> List[np.ndarray]:
    """Split a link's surface into convex pieces, each inside one of its capsules.

    The triangles are refined to cells of at most ``spacing`` (as ``fit_housing`` does); a cell
    goes to the first capsule holding its three corners. The convex hull of a piece's corners
    lies in that capsule, so a simulation colliding the pieces' hulls collides nothing outside
    the capsules, where the hull of the whole link would stick out of them (the UR5's upper arm
    hull spans both housings' width along the tube: 2.4 cm beyond its tube capsule).

    Args:
        triangles: (T, 3, 3) the link's collision triangles in the link frame, m.
        segments: the link's capsules (in that frame).
        spacing: the largest cell edge, m.

    Returns:
        Per capsule holding any cell, the (V, 3) corners of its cells, m.

    Raises:
        ValueError: a cell that no capsule holds.
    """
    cells = refined_triangles(triangles, spacing)
    corners = cells.reshape(-1, 3)
    owner = np.full(len(cells), -1)
    for index, segment in enumerate(segments):
        held = segment_distances(corners, np.array(segment.start, dtype=float),
                                 np.array(segment.end, dtype=float)) <= segment.radius
        owner[(owner < 0) & held.reshape(-1, 3).all(axis=1)] = index
    if np.any(owner < 0):
        raise ValueError(f'{np.count_nonzero(owner < 0)} cells of {segments[0].frame} lie in '
                         'none of its capsules')
    return [np.unique(cells[owner == index].reshape(-1, 3), axis=0)
            for index in range(len(segments)) if np.any(owner == index)]


def _rounded(name: str, frame: str, fit: Tuple[np.ndarray, np.ndarray, float]) -> LinkSegment:
    start, end, radius = fit
    return LinkSegment(name, frame, tuple(float(v) for v in start), tuple(float(v) for v in end),
                       math.ceil(radius * 1000.0 + 1e-9) / 1000.0)


def fitted_segments(text: str, urdf_path: str, capsule_links: Sequence[str],
                    moving: Sequence[str],
                    housings: Sequence[str] = ()) -> Tuple[LinkSegment, ...]:
    """Fit one capsule per link of ``capsule_links`` (see ``fit_capsule``), radii to the mm up.

    Args:
        text: URDF XML.
        urdf_path: the URDF file.
        capsule_links: the links, base to tip.
        moving: every link that is a body of its own (child of a controlled joint).
        housings: links fitted with ``fit_housing`` about the axes of the joint that moves
            them and of the joints they carry: ``<name>_housing``, ``<name>_housing_2``, ...,
            then ``<name>`` around the rest.

    Returns:
        The capsules, named after their links (``_link`` and a ``panda_`` prefix dropped).
    """
    joints: Dict[str, UrdfJoint] = {joint.child: joint for joint in parse_joints(text)}
    segments = []
    for link in capsule_links:
        triangles = link_triangles(text, urdf_path, link, moving)
        name = link.removesuffix('_link').removeprefix('panda_')
        if link in housings:
            # A joint's axis is given in its child's frame: the link's own through its origin,
            # a carried joint's through that joint's origin.
            axes = [(np.zeros(3), joints[link].axis)] + [
                (joint.origin[:3, 3], joint.origin[:3, :3] @ joint.axis)
                for joint in joints.values() if joint.parent == link and joint.child in moving]
            fits = fit_housing(triangles, axes)
            names = [name] if len(fits) == 1 else [
                name + '_housing' + ('' if k == 0 else f'_{k + 1}') for k in range(len(fits) - 1)
            ] + [name]
            segments.extend(_rounded(n, link, fit) for n, fit in zip(names, fits))
        else:
            segments.append(_rounded(name, link, fit_capsule(triangles.reshape(-1, 3))))
    return tuple(segments)
