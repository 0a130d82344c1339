"""The adaptive stream of thesis §4.3: a free vortex in a plane that follows the controlled point.

The stream frame (Eqs. 4.21-4.22; the geometry is in :mod:`hqp_controller.stream_geometry`) has
its origin at the obstacle p_ob, x_str pointing from the controlled point p_e to p_ob and z_str
normal to the plane through p_e, p_ob and the goal p_g. In that frame the stream force of Eq. 4.23
is rotated by a quarter turn (Eq. 4.24), which for p_e|str = (-d, 0, 0) gives f = (K_s / d) y_str:
a free vortex (ψ = -K_s ln r, Eq. 4.20) whose velocity is tangent to the circle about p_ob and
turns towards the goal's side.

:class:`AdaptiveStream` adds what the thesis describes in words:

- activation once the point is within ``danger_distance`` of an obstacle's surface while the
  angle p_e p_ob p_g is at least ``release_angle`` = π/4 (Figs. 4.16, 4.17); the stream then
  stays on, also outside the danger distance (Fig. 4.18), until that angle falls below π/4
  (Fig. 4.19) or the point is farther than ``release_distance``;
- the aligned-points singularity: when p_e, p_ob, p_g are (nearly) collinear, any plane containing
  p_ob - p_e is valid; the previous plane normal, projected to stay orthogonal to x_str, is kept
  (and blended with Eq. 4.21's near alignment), so the plane changes continuously;
- synchronisation of overlapping obstacles (Fig. 4.20): obstacles whose surfaces are closer than
  ``merge_gap`` form one cluster with one plane normal n, and the sense of rotation chosen when
  the cluster activates is kept while it stays active. Member i's vortex is then along
  n × (c_i - p_e); for u ∥ c_2 - c_1, n · ((c_1 - p_e) × u) = n · ((c_2 - p_e) × u), so the
  vortices about c_1 and c_2 always agree in sign along the line of centres and never act
  against each other across the concavity. They are blended with softmin weights of the surface
  distances, so the nearest member leads and the stream follows the union's boundary;
- the variant of §4.3.3: ``anchor='surface'`` uses the closest surface point instead of the
  centre, with the plane normal frozen at activation.

In the thesis the stream is an equality level above the attractor (Table 4.4), so while it is
active it sets the point's velocity. Summed with an attractor instead (ṗ = f_a + f_stream), the
stream, which is purely tangential, must dominate the attractor near the obstacles (K_s / d a few
times the attractor's speed), or the attractor's inward component drifts the point into them.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

from hqp_controller.ellipsoid_distance import ellipsoid_distance, EllipsoidDistance
from hqp_controller.obstacles import Ellipsoid, ObstacleSet
from hqp_controller.stream_geometry import (alignment_sine, angle_at_obstacle, any_perpendicular,
                                            frame_from_normal, plane_normal, stream_frame,
                                            stream_velocity, TINY)
from hqp_controller.vector3 import as_point, cross, dot, norm, saturate
import numpy as np

__all__ = ['AdaptiveStream', 'alignment_sine', 'ANCHORS', 'angle_at_obstacle',
           'any_perpendicular', 'frame_from_normal', 'obstacle_key', 'overlap_clusters',
           'plane_normal', 'stream_frame', 'stream_velocity', 'StreamConfig', 'StreamOutput']

ANCHORS = ('center', 'surface')


@dataclass(frozen=True)
class StreamConfig:
    """Parameters of the adaptive stream.

    Attributes:
        gain: K_s, m²/s: the stream speed is K_s / d at distance d from its centre.
        danger_distance: surface distance below which an obstacle activates the stream, m.
        release_distance: surface distance beyond which an active stream is released even if
            the angle is still large, m; ``None`` means 2 × ``danger_distance``.
        release_angle: the stream is released once p_e p_ob p_g < this, rad (π/4).
        anchor: ``'center'`` (the obstacle centre, §4.3.2) or ``'surface'`` (the closest surface
            point, §4.3.3, for sensors that only see distances; the plane is then fixed).
        merge_gap: obstacles whose surfaces are closer than this form one synchronised cluster,
            m. A gap the controlled body cannot pass through traps it like an overlap, so set
            this to about the body's diameter. Overlap of ellipsoids is tested conservatively
            (the other's bounding sphere against the exact ellipsoid), so near-touching
            ellipsoids may be merged too: that only synchronises them, which is harmless.
        max_speed: saturation of the total stream velocity, m/s.
        singular_sine: see :func:`plane_normal`.
        blend_sine: while active, the plane normal of Eq. 4.21 is blended with the previous
            one with weight min(1, sin / blend_sine), sin = :func:`alignment_sine`: full
            Eq. 4.21 away from alignment, continuity near it.
        blend_distance: within a cluster the members' vortices are blended with softmin
            weights exp(-(η_i - η_min) / blend_distance) of their surface distances η_i, m.
    """

    gain: float = 0.1
    danger_distance: float = 0.1
    release_distance: Optional[float] = None
    release_angle: float = math.pi / 4.0
    anchor: str = 'center'
    merge_gap: float = 0.0
    max_speed: float = 0.5
    singular_sine: float = 1e-3
    blend_sine: float = 0.1
    blend_distance: float = 0.02

    def __post_init__(self) -> None:
        for name in ('gain', 'danger_distance', 'max_speed', 'singular_sine', 'blend_sine',
                     'blend_distance'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0.0 and math.isfinite(value)):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if self.release_distance is not None and not (
                self.release_distance >= self.danger_distance):
            raise ValueError('release_distance must be >= danger_distance, got '
                             f'{self.release_distance!r}')
        if not 0.0 < self.release_angle < math.pi:
            raise ValueError(f'release_angle must be in (0, pi), got {self.release_angle!r}')
        if self.anchor not in ANCHORS:
            raise ValueError(f'anchor must be one of {ANCHORS}, got {self.anchor!r}')
        if not self.merge_gap >= 0.0:
            raise ValueError(f'merge_gap must be >= 0, got {self.merge_gap!r}')

    @property
    def effective_release_distance(self) -> float:
        """``release_distance``, or its default 2 × ``danger_distance``, m."""
        if self.release_distance is None:
            return 2.0 * self.danger_distance
        return float(self.release_distance)


class StreamOutput(NamedTuple):
    """What the stream asks for at one tick.

    Attributes:
        velocity: (3,) stream velocity, m/s, finite, norm <= ``max_speed``; zero when inactive.
        active: whether any stream acts (the task should be in the stack this tick).
        active_obstacles: names (or ``#index`` when unnamed) of the obstacles whose vortex
            contributes.
        frames: (3, 3) stream frame of each contributing obstacle, same order.
    """

    velocity: np.ndarray
    active: bool
    active_obstacles: Tuple[str, ...]
    frames: Tuple[np.ndarray, ...]


def obstacle_key(obstacle: Ellipsoid, index: int) -> str:
    """Return the key of an obstacle's stream state: its name, else ``#index``."""
    return obstacle.name if obstacle.name else f'#{index}'


def _overlap(a: Ellipsoid, b: Ellipsoid, gap: float) -> bool:
    spacing = norm(a.center - b.center)
    if a.is_sphere and b.is_sphere:
        return spacing <= float(a.semi_axes[0] + b.semi_axes[0]) + gap
    # A surface lies within its bounding radius of its centre: farther apart, neither test holds.
    if spacing > a.bounding_radius + b.bounding_radius + gap:
        return False
    return (ellipsoid_distance(b.center, a).distance <= b.bounding_radius + gap
            or ellipsoid_distance(a.center, b).distance <= a.bounding_radius + gap)


def _contains(obstacle: Ellipsoid, point: np.ndarray) -> bool:
    """Whether ``point`` is inside or on the surface of ``obstacle``."""
    if obstacle.is_sphere:
        # ``norm(point - center)`` on Python floats (the same operations).
        (p0, p1, p2), (c0, c1, c2) = point.tolist(), obstacle.center.tolist()
        x, y, z = p0 - c0, p1 - c1, p2 - c2
        return math.sqrt(x * x + y * y + z * z) <= float(obstacle.semi_axes[0])
    local = obstacle.rotation.T @ (point - obstacle.center)
    return norm(local / obstacle.semi_axes) <= 1.0


def _overlapping_pairs(obstacles: Sequence[Ellipsoid], gap: float) -> List[Tuple[int, int]]:
    """Return the pairs i < j that ``_overlap``, in order, testing the sphere pairs at once.

    The same arithmetic as ``_overlap`` on (O, O) arrays (so the same pairs, to the bit); only
    pairs with an ellipsoid whose bounding spheres meet take the exact test.
    """
    if len(obstacles) < 2:
        return []
    centers = np.array([o.center for o in obstacles])
    spheres = np.array([o.is_sphere for o in obstacles])
    radii = np.array([o.semi_axes[0] for o in obstacles])
    bounding = np.array([o.bounding_radius for o in obstacles])
    d = centers[:, None, :] - centers[None, :, :]
    spacing = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])
    both = spheres[:, None] & spheres[None, :]
    near = np.where(both, spacing <= (radii[:, None] + radii[None, :]) + gap,
                    spacing <= bounding[:, None] + bounding[None, :] + gap)
    rows, columns = np.nonzero(np.triu(near, 1))
    return [(i, j) for i, j in zip(rows.tolist(), columns.tolist())
            if both[i, j] or _overlap(obstacles[i], obstacles[j], gap)]


def overlap_clusters(obstacles: Sequence[Ellipsoid], gap: float = 0.0) -> List[List[int]]:
    """Group obstacles into clusters of (transitively) overlapping ones.

    Args:
        obstacles: the obstacles.
        gap: surfaces closer than this count as overlapping, m.

    Returns:
        Lists of obstacle indices, each sorted, ordered by their first index.
    """
    parent = list(range(len(obstacles)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in _overlapping_pairs(obstacles, gap):
        parent[root(j)] = root(i)
    groups: Dict[int, List[int]] = {}
    for i in range(len(obstacles)):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda members: members[0])


class AdaptiveStream:
    """Stateful adaptive stream for one controlled point (§4.3, Eqs. 4.21-4.24).

    Call :meth:`update` once per control tick with the current point, goal and obstacles; call
    :meth:`reset` when the motion restarts. Per obstacle it remembers whether its cluster's
    stream is active and the plane normal last used.
    """

    def __init__(self, config: Optional[StreamConfig] = None) -> None:
        """Create an inactive stream.

        Args:
            config: parameters; defaults of :class:`StreamConfig` if None.
        """
        self.config = config if config is not None else StreamConfig()
        self._normals: Dict[str, np.ndarray] = {}
        self._active: Dict[str, bool] = {}

    def reset(self) -> None:
        """Forget all state: every stream inactive, no remembered plane."""
        self._normals.clear()
        self._active.clear()

    def update(self, p_e: np.ndarray, p_g: np.ndarray,
               obstacles: Sequence[Ellipsoid]) -> StreamOutput:
        """Advance the stream by one tick.

        Args:
            p_e: (3,) controlled point, m.
            p_g: (3,) goal, m.
            obstacles: current obstacles.

        Returns:
            The stream velocity and activity.

        Raises:
            ValueError: on non-finite or malformed points, or non-Ellipsoid obstacles.
        """
        p_e = as_point(p_e, 'p_e')
        p_g = as_point(p_g, 'p_g')
        given, obstacles = obstacles, list(obstacles)
        for obstacle in obstacles:
            if not isinstance(obstacle, Ellipsoid):
                raise ValueError(f'obstacles must be Ellipsoid instances, got {obstacle!r}')
        keys = [obstacle_key(obstacle, i) for i, obstacle in enumerate(obstacles)]
        where = [ellipsoid_distance(p_e, obstacle) for obstacle in obstacles]
        anchors = [self._anchor(obstacle, distance)
                   for obstacle, distance in zip(obstacles, where)]
        total = np.zeros(3)
        names: List[str] = []
        frames: List[np.ndarray] = []
        seen = set()
        gap = self.config.merge_gap
        # The clusters depend on the obstacles alone (O^2 / 2 pair tests): once per set.
        clusters = (given.derived(('overlap_clusters', gap),
                                  lambda: tuple(map(tuple, overlap_clusters(obstacles, gap))))
                    if isinstance(given, ObstacleSet) else overlap_clusters(obstacles, gap))
        for members in clusters:
            member_keys = [keys[i] for i in members]
            seen.update(member_keys)
            goal_inside = any(_contains(obstacles[i], p_g) for i in members)
            normal = self._cluster_step(p_e, p_g, members, member_keys, where, anchors,
                                        goal_inside)
            if normal is None:
                continue
            weights = self._member_weights([where[i].distance for i in members])
            for i, weight in zip(members, weights):
                frame, velocity = self._member_stream(p_e, anchors[i], normal, p_g)
                total += weight * saturate(velocity, 1e3 * self.config.max_speed)
                names.append(keys[i])
                frames.append(frame)
        for key in list(self._active):
            if key not in seen:
                del self._active[key]
                self._normals.pop(key, None)
        speed = norm(total)
        if speed > self.config.max_speed:
            total *= self.config.max_speed / speed
        return StreamOutput(total, bool(names), tuple(names), tuple(frames))

    def _member_weights(self, distances: List[float]) -> List[float]:
        """Softmin weights of a cluster's members over their surface distances (sum to one).

        The vortex of the member nearest to the point dominates: the cluster's stream then
        follows the boundary of the union (Fig. 4.20) instead of superposing vortices whose
        sum, at a concave crease, would point into one of the members.
        """
        nearest = min(distances)
        scale = self.config.blend_distance
        weights = [math.exp((nearest - eta) / scale) for eta in distances]
        total = sum(weights)
        return [weight / total for weight in weights]

    def _member_stream(self, p_e: np.ndarray, p_ob: np.ndarray, normal: np.ndarray,
                       p_g: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Frame and Eq. 4.24 velocity of one member's vortex for the cluster normal.

        With z_str = normal made orthogonal to x_str, y_str = z_str × x_str is the unit vector
        along normal × x_str, and for p_e|str = (-d, 0, 0) Eq. 4.24 is (K_s / d) y_str: the
        same as :func:`frame_from_normal` and :func:`stream_velocity`, without their overhead.
        """
        offset = p_ob - p_e
        d = norm(offset)
        if d > TINY:
            x = offset / d
            y = cross(normal, x)
            y_norm = norm(y)
            if y_norm > 1e-9:
                y = y / y_norm
                frame = np.array([x, y, cross(x, y)]).T
                return frame, (self.config.gain / d) * y
        frame = frame_from_normal(p_e, p_ob, normal, fallback_x=p_g - p_ob)
        return frame, stream_velocity(p_e, p_ob, frame, self.config.gain)

    def _anchor(self, obstacle: Ellipsoid, where: EllipsoidDistance) -> np.ndarray:
        if self.config.anchor == 'surface':
            return where.closest_point
        return obstacle.center

    def _cluster_step(self, p_e: np.ndarray, p_g: np.ndarray, members: List[int],
                      member_keys: List[str], where: List[EllipsoidDistance],
                      anchors: List[np.ndarray], goal_inside: bool) -> Optional[np.ndarray]:
        """Update one cluster's activity; return its plane normal if active, else None.

        A cluster containing the goal never streams: going round it cannot reach the goal, and
        circling forever is worse than resting at the surface, held by collision avoidance.
        """
        config = self.config
        distances = [where[i].distance for i in members]
        closest = min(distances)
        nearest = members[distances.index(closest)]  # the first nearest, as np.argmin
        threatening = [i for i in members if where[i].distance < config.danger_distance]
        angle = max(angle_at_obstacle(p_e, anchors[i], p_g) for i in (threatening or [nearest]))
        was_active = any(self._active.get(key, False) for key in member_keys)
        previous = self._previous_normal(member_keys)
        if goal_inside:
            active = False
        elif was_active:
            active = (angle >= config.release_angle
                      and closest < config.effective_release_distance)
        else:
            active = closest < config.danger_distance and angle >= config.release_angle
        if not active:
            for key in member_keys:
                self._active[key] = False
            return None
        normal = self._choose_normal(p_e, p_g, anchors[nearest], previous, was_active)
        for key in member_keys:
            self._active[key] = True
            self._normals[key] = normal
        return normal

    def _previous_normal(self, member_keys: List[str]) -> Optional[np.ndarray]:
        active_first = sorted(member_keys, key=lambda key: not self._active.get(key, False))
        for key in active_first:
            if key in self._normals:
                return self._normals[key]
        return None

    def _choose_normal(self, p_e: np.ndarray, p_g: np.ndarray, p_ob: np.ndarray,
                       previous: Optional[np.ndarray], was_active: bool) -> np.ndarray:
        """Plane normal of a cluster this tick: Eq. 4.21, made continuous by the state.

        While active, the geometric normal is sign-aligned with the previous one (the sense of
        rotation chosen at activation is kept) and, as the points approach alignment, blended
        with it: the plane of three nearly aligned points turns arbitrarily fast, while any
        plane containing p_ob - p_e is valid there.
        """
        config = self.config
        fallback_x = p_g - p_ob
        if config.anchor == 'surface' and was_active and previous is not None:
            return frame_from_normal(p_e, p_ob, previous, fallback_x)[:, 2]
        candidate = plane_normal(p_e, p_ob, p_g, config.singular_sine)
        if candidate is None:
            reference = previous if previous is not None else np.zeros(3)
            return frame_from_normal(p_e, p_ob, reference, fallback_x)[:, 2]
        if not was_active or previous is None:
            return candidate
        if dot(candidate, previous) < 0.0:
            candidate = -candidate
        weight = min(1.0, alignment_sine(p_e, p_ob, p_g) / config.blend_sine)
        blended = weight * candidate + (1.0 - weight) * previous
        return frame_from_normal(p_e, p_ob, blended, fallback_x)[:, 2]
