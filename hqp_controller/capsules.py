"""Link capsules: segments with a girth, fitted to collision geometry with every vertex inside.

A capsule is the control model of a link in the distance rows of Eq. 3.12 (the segment p1-p2 and
its part of d_0); ``fit_capsule`` makes a small one around a point cloud and ``fitted_segments``
one per link of a URDF.
"""

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

from hqp_controller.urdf import link_vertices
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


def capsule_gap(vertices: np.ndarray, segment: LinkSegment) -> float:
    """Return the largest distance of the (V, 3) ``vertices`` (m) from ``segment``'s line, m."""
    start, end = np.array(segment.start, dtype=float), np.array(segment.end, dtype=float)
    direction = end - start
    length2 = float(direction @ direction)
    t = np.zeros(len(vertices)) if length2 <= 0.0 else np.clip(
        (vertices - start) @ direction / length2, 0.0, 1.0)
    return float(np.max(np.linalg.norm(vertices - (start + t[:, None] * direction), axis=1)))


def fitted_segments(text: str, urdf_path: str, capsule_links: Sequence[str],
                    moving: Sequence[str]) -> Tuple[LinkSegment, ...]:
    """Fit one capsule per link of ``capsule_links`` (see ``fit_capsule``), radii to the mm up.

    Args:
        text: URDF XML.
        urdf_path: the URDF file.
        capsule_links: the links, base to tip.
        moving: every link that is a body of its own (child of a controlled joint).

    Returns:
        The capsules, named after their links (``_link`` and a ``panda_`` prefix dropped).
    """
    segments = []
    for link in capsule_links:
        vertices = link_vertices(text, urdf_path, link, moving)
        start, end, radius = fit_capsule(vertices)
        name = link.removesuffix('_link').removeprefix('panda_')
        segments.append(LinkSegment(name, link, tuple(float(v) for v in start),
                                    tuple(float(v) for v in end),
                                    math.ceil(radius * 1000.0 + 1e-9) / 1000.0))
    return tuple(segments)
