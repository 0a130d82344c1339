"""Seeded random scenes for ``hqp-dmp sweep``: generation and classification (no ROS).

A scene is one run: a start configuration, one goal, 1-6 obstacles (spheres and ellipsoids of
semi-axes ``RADIUS_RANGE``, static or moving at up to ``MAX_SPEED`` across the path) and a
controller mode. :func:`generate` draws scene ``i`` of seed ``s`` from its own random stream
(``numpy.random.default_rng([s, i])``), so a scene does not depend on how many are drawn, and
checks every start and goal against the simulation's own collision geometry (MuJoCo, the
meshes ``/sim/clearance`` measures):

* starts and goals are random joint configurations whose links are at least ``CLEARANCE``
  clear of the pedestal and the floor and of each other (non-adjacent links), with tool0 within
  reach of the shoulder;
* the arm at the start is at least ``CLEARANCE`` clear of every obstacle at t = 0; in a scene
  whose goal is free, the arm at the goal configuration is too, over the last part of the run;
* a fraction ``GOAL_INSIDE_FRACTION`` of the scenes deliberately puts the goal inside a static
  obstacle (class "goal not free").

:func:`classify` tells avoidable from unavoidable scenes: an obstacle that sweeps the base
column (the pedestal, the base and the shoulder, which no joint moves out of the way: any point
of the obstacle within ``COLUMN_RADIUS`` of the column's axis segment) or a start in contact
(with an obstacle, the environment, or itself: non-adjacent links touching, which drawn starts
never are, see above).
"""

from dataclasses import dataclass
import math
from typing import Any, Sequence

from hqp_controller.arm_spec import robot_bodies
from hqp_controller.ellipsoid_distance import ellipsoid_distance
from hqp_controller.obstacles import Ellipsoid, equal_semi_axes
from hqp_controller.reach import ur10_farthest
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import DEFAULT_ROBOT, load
from hqp_controller.rotations import quaternion_matrix
from hqp_controller.segment_distance import segment_distance
from hqp_controller.tasks.self_avoidance import NEVER_TOUCHING
from hqp_controller.urdf import link_vertices
import mujoco
import numpy as np
from ur10_sim_bridge.model import ModelIndex, PEDESTAL_HEIGHT
from ur10_sim_bridge.sim import UR10Sim

#: Semi-axes (sphere radii) of the obstacles, m.
RADIUS_RANGE = (0.05, 0.35)
#: Speed range of the moving obstacles, m/s.
SPEED_RANGE = (0.05, 0.5)
MAX_SPEED = SPEED_RANGE[1]
#: Obstacles per scene (inclusive).
COUNT_RANGE = (1, 6)
#: Clearance of starts and goals from obstacles, pedestal and floor, m.
CLEARANCE = 0.03
#: Clearance between non-adjacent links in a start or goal configuration, m.
SELF_CLEARANCE = 0.01
#: Fractions of obstacles that are ellipsoids (not spheres) and that move.
ELLIPSOID_FRACTION = 0.5
MOVING_FRACTION = 0.5
#: Fraction of scenes with the goal inside a static obstacle.
GOAL_INSIDE_FRACTION = 0.1
#: Fraction of the drawn obstacles that sweep the base column which are kept: without this
#: choice, constant-velocity obstacles crossing paths sweep it in ~40 % of the scenes.
COLUMN_SWEEP_KEEP = 0.25
#: Fraction of scenes in tracking mode (the DMP's target); the rest use the goal attractor.
TRACKING_FRACTION = 0.5
#: DMP demonstrations the tracking scenes draw from (config/dmp_generator.yaml's ``demo``).
DEMOS = ('ellipsoid_arc', 'minimum_jerk')
#: Shoulder-lift axis in base_link, m (the UR10's d1 = 0.1273 m above base_link).
SHOULDER = np.array([0.0, 0.0, 0.1273])
#: tool0 distance from the shoulder of starts and goals, m (the reach is 1.354 m; the margin
#: keeps goals off the singular stretched arm).
REACH_RANGE = (0.35, 1.25)
#: Least tool0 distance between start and goal, m.
MIN_TRAVEL = 0.25
#: The base column: the axis from the floor to the top of the shoulder link (0.2154 m above
#: base_link) and its girth, the base link's largest radius (0.095 m, from its collision mesh;
#: the shoulder's own core is 0.075-0.09 m about the axis).
COLUMN_BOTTOM = np.array([0.0, 0.0, -PEDESTAL_HEIGHT])
COLUMN_TOP = np.array([0.0, 0.0, 0.2154])
COLUMN_RADIUS = 0.095
#: Radius about the goal that must be free for the goal to count as free (wrist_3's girth,
#: hqp_controller.robot_description.UR10_SEGMENTS), plus ``CLEARANCE``, m.
GOAL_TOOL_RADIUS = 0.047
#: The goal must be free from this fraction of the duration to the end, s/s: by then the arm
#: should have arrived (tracking: the DMP's tau is half the duration).
ARRIVAL_FRACTION = 0.6
#: Time step of the checks over time (obstacle motion, goal window), s.
CHECK_STEP = 0.02
#: When the goal is published, s of sim time.
GOAL_TIME = 0.2
#: Tool speed the crossing time of a moving obstacle assumes in attractor mode, m/s.
ATTRACTOR_SPEED = 0.25
_ATTEMPTS = 200
_JOINT_SPAN = 3.1


@dataclass(frozen=True)
class ArmGeometry:
    """What drawing and classifying scenes needs to know of the arm (base_link, m).

    Attributes:
        robot: the robot's name.
        shoulder: (3,) the first joint's origin: reaches are measured from it.
        reach_range: tool distances from the shoulder of starts and goals.
        column_top: (3,) top of the base column (base and first link), on the base axis.
        column_radius: girth of the base column.
        goal_tool_radius: radius about the goal that must be free (the last capsule's girth).
        elbow: index of the joint whose straight position is singular (kept 0.25 rad away
            from 0), or None.
    """

    robot: str
    shoulder: np.ndarray
    reach_range: tuple[float, float]
    column_top: np.ndarray
    column_radius: float
    goal_tool_radius: float
    elbow: int | None


def arm_geometry(robot: str = DEFAULT_ROBOT) -> ArmGeometry:
    """Return the UR10's constants above, or the same facts measured on another shipped arm."""
    if robot == DEFAULT_ROBOT:
        return ArmGeometry(robot, SHOULDER, REACH_RANGE, COLUMN_TOP, COLUMN_RADIUS,
                           GOAL_TOOL_RADIUS, 2)
    description = load(robot)
    model = RobotModel(description)
    shoulder = np.array(model.model.jointPlacements[1].translation, dtype=float)
    farthest = ur10_farthest(robot)[1]
    bodies = robot_bodies(description)
    text = description.urdf_text()
    base = link_vertices(text, description.urdf_path, bodies[0], bodies)
    first = link_vertices(text, description.urdf_path, bodies[1], bodies)
    # The first joint turns about the base axis: its link's height is that of any angle.
    first_z = first[:, 2] + shoulder[2]
    top = float(max(base[:, 2].max(), first_z.max()))
    return ArmGeometry(robot, shoulder, (0.26 * farthest, 0.93 * farthest),
                       np.array([0.0, 0.0, top]),
                       float(np.linalg.norm(base[:, :2], axis=1).max()),
                       float(description.segments[-1].radius),
                       2 if description.joint_names[2] == 'elbow_joint' else None)


@dataclass(frozen=True)
class SceneObstacle:
    """An obstacle of a scene: an ellipsoid moving at a constant velocity from t = 0.

    Attributes:
        center: (3,) centre at t = 0, m, base_link.
        semi_axes: (3,) m (all equal for a sphere).
        orientation: (4,) unit quaternion x, y, z, w of the axes.
        velocity: (3,) m/s (zeros: static).
    """

    center: tuple[float, float, float]
    semi_axes: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def moving(self) -> bool:
        """Whether it moves."""
        return any(self.velocity)

    @property
    def is_sphere(self) -> bool:
        """Whether all semi-axes are equal."""
        return equal_semi_axes(self.semi_axes)

    def at(self, t: float) -> Ellipsoid:
        """Return the obstacle at ``t`` (s) as an Ellipsoid (static: velocity zero)."""
        velocity = np.array(self.velocity)
        return Ellipsoid(center=np.array(self.center) + velocity * t,
                         semi_axes=np.array(self.semi_axes),
                         rotation=quaternion_matrix(self.orientation))

    def to_dict(self, name: str) -> dict[str, Any]:
        """Return its entry of a scenario's ``obstacles`` list."""
        entry: dict[str, Any] = {'name': name, 'appear': 0.0, 'center': list(self.center)}
        if self.is_sphere:
            entry['radius'] = self.semi_axes[0]
        else:
            entry['semi_axes'] = list(self.semi_axes)
            entry['orientation'] = list(self.orientation)
        if self.moving:
            entry['velocity'] = list(self.velocity)
        return entry


@dataclass(frozen=True)
class Scene:
    """One random scene.

    Attributes:
        name: scenario name, ``sweep_<seed>_<index>``.
        seed: campaign seed.
        index: scene number within the campaign.
        mode: ``tracking`` (the DMP's target) or ``attractor`` (the goal directly).
        duration: sim time of the run, s.
        initial_q: (n,) start configuration, rad.
        goal_q: (n,) a collision-free configuration at the goal, rad (for reference only: the
            controller picks its own).
        goal: (3,) goal of tool0, m, base_link.
        obstacles: the obstacles.
        goal_inside: generated with the goal inside an obstacle on purpose.
        demo: DMP demonstration (tracking mode).
        tau: DMP duration, s (tracking mode).
        stack: controller stack preset, or '' for config/controller.yaml's default.
        robot: the arm (a shipped robot's name).
    """

    name: str
    seed: int
    index: int
    mode: str
    duration: float
    initial_q: tuple[float, ...]
    goal_q: tuple[float, ...]
    goal: tuple[float, float, float]
    obstacles: tuple[SceneObstacle, ...]
    goal_inside: bool = False
    demo: str = DEMOS[0]
    tau: float = 5.0
    stack: str = ''
    robot: str = DEFAULT_ROBOT

    def to_scenario_dict(self) -> dict[str, Any]:
        """Return the scene as scenario data (``Scenario.from_dict``; YAML-ready plain types)."""
        data: dict[str, Any] = {
            'name': self.name,
            'description': (f'hqp-dmp sweep scene {self.index} of seed {self.seed}: '
                            f'{self.mode}, {len(self.obstacles)} obstacle(s), '
                            f'{sum(o.moving for o in self.obstacles)} moving'
                            + (', goal inside an obstacle' if self.goal_inside else '')),
            'duration': self.duration,
            'initial_q': list(self.initial_q),
        }
        if self.robot != DEFAULT_ROBOT:
            data['robot'] = self.robot
        if self.stack:
            data['stack'] = self.stack
        data['mode'] = self.mode
        if self.mode == 'tracking':
            data['dmp'] = {'demo': self.demo, 'tau': self.tau}
        data.update({
            'sim': {'mode': 'servo'},
            'goals': [{'t': GOAL_TIME, 'position': list(self.goal)}],
            'obstacles': [o.to_dict(f'obstacle_{i}') for i, o in enumerate(self.obstacles)],
            'expect': {'sweep': {'seed': self.seed, 'index': self.index,
                                 'goal_q': list(self.goal_q),
                                 'goal_inside': self.goal_inside}},
        })
        return data


@dataclass(frozen=True)
class Classification:
    """What kind of scene it is.

    Attributes:
        avoidable: no obstacle sweeps the base column and the start is not in contact.
        reasons: why not avoidable (``start_in_contact``, ``start_in_self_contact``,
            ``sweeps_base_column:<obstacle>``).
        goal_free: the goal's tool sphere is ``CLEARANCE`` clear of every obstacle from
            ``ARRIVAL_FRACTION`` of the duration on.
        start_clearance: ground-truth clearance of the arm at the start from the obstacles, m.
    """

    avoidable: bool
    reasons: tuple[str, ...]
    goal_free: bool
    start_clearance: float

    @property
    def label(self) -> str:
        """Table row of the scene, e.g. ``avoidable, goal free``."""
        return (('avoidable' if self.avoidable else 'unavoidable') + ', goal '
                + ('free' if self.goal_free else 'not free'))


class Workspace:
    """The simulation's collision geometry, for checking configurations (kinematic, no ROS).

    Distances are MuJoCo's ``mj_geomDistance`` between the robot's collision meshes and the
    obstacles, the pedestal and the floor: what ``/sim/clearance`` and the contacts measure.
    """

    def __init__(self, robot: str = DEFAULT_ROBOT) -> None:
        self.geometry = arm_geometry(robot)
        self.sim = UR10Sim(mode='kinematic', robot=robot)
        model = self.sim.model
        self._model, self._data = model, self.sim.data
        robot = [int(g) for g in ModelIndex.of(model, self.sim.description).robot_geoms]
        self._robot = np.array(robot)
        depth = {g: self._depth(int(model.geom_bodyid[g])) for g in robot}
        environment = [model.geom('floor').id, model.geom('pedestal').id]
        # The base and the shoulder sit on the pedestal whatever the joints do.
        self._environment_pairs = [(g, e) for g in robot if depth[g] >= 2 for e in environment]
        # Non-adjacent links but the pairs no posture brings together (the UR's wrist 1 and
        # wrist 3); the Panda's link 5 and link 7, three joints from the tip, do touch.
        never = {frozenset(pair) for pair in NEVER_TOUCHING}
        body = {g: model.body(int(model.geom_bodyid[g])).name for g in robot}
        self._self_pairs = [(a, b) for a in robot for b in robot
                            if a < b and abs(depth[a] - depth[b]) >= 2
                            and frozenset((body[a], body[b])) not in never]
        self.q_min, self.q_max = self.sim.q_min, self.sim.q_max

    def _depth(self, body: int) -> int:
        """Count the joints between ``body`` and the world (base_link: 0)."""
        depth = 0
        while body != 0:
            depth += int(self._model.body_jntnum[body] > 0)
            body = int(self._model.body_parentid[body])
        return depth

    def _min_distance(self, pairs: list[tuple[int, int]]) -> float:
        best = 1.0
        for a, b in pairs:
            best = min(best, mujoco.mj_geomDistance(self._model, self._data, a, b, best, None))
        return best

    def set_q(self, q: Sequence[float]) -> np.ndarray:
        """Put the arm at ``q`` (n,) rad; returns the tool's position (3,) m in base_link."""
        self.sim.reset(q)
        return self.sim.tool0_pose()[0]

    def environment_distance(self) -> float:
        """Distance of the moving links from the pedestal and the floor at the current q, m."""
        return self._min_distance(self._environment_pairs)

    def self_distance(self) -> float:
        """Least distance between links that are not neighbours at the current q, m."""
        return self._min_distance(self._self_pairs)

    def clearance_over(self, obstacle: SceneObstacle, times: np.ndarray,
                       enough: float = CLEARANCE) -> float:
        """Least clearance of the arm at the current q from ``obstacle`` at ``times`` (T,) s.

        Exact (``obstacle_distance``) at the times when bounding spheres say it may be below
        ``enough`` (m); a lower bound above ``enough`` when it never is.
        """
        model, data = self._model, self._data
        geoms = self._robot
        # geom_xpos is in the world frame, base_link is PEDESTAL_HEIGHT above it.
        centers = _centers(obstacle, times) + np.array([0.0, 0.0, PEDESTAL_HEIGHT])
        gaps = (np.linalg.norm(centers[:, None, :] - data.geom_xpos[geoms][None], axis=2)
                - model.geom_rbound[geoms][None] - max(obstacle.semi_axes)).min(axis=1)
        near = times[gaps < enough]
        if not len(near):
            return float(gaps.min())
        return min(self.obstacle_distance([obstacle.at(t)]) for t in near)

    def obstacle_distance(self, obstacles: Sequence[Ellipsoid]) -> float:
        """Ground-truth clearance of the arm at the current q from ``obstacles``, m."""
        self.sim.set_obstacles([Ellipsoid(center=o.center, semi_axes=o.semi_axes,
                                          rotation=o.rotation) for o in obstacles])
        return self.sim.clearance()


def _unit(rng: np.random.Generator) -> np.ndarray:
    vector = rng.normal(size=3)
    return vector / np.linalg.norm(vector)


def _random_configuration(rng: np.random.Generator, workspace: Workspace) -> np.ndarray:
    """Draw a configuration clear of the environment and itself, tool0 within reach."""
    geometry = workspace.geometry
    low = np.maximum(workspace.q_min, -_JOINT_SPAN)
    high = np.minimum(workspace.q_max, _JOINT_SPAN)
    for _ in range(_ATTEMPTS):
        # Rounded as the scenario file keeps it; the UR elbow stays inside its +-pi limits.
        q = np.round(rng.uniform(low, high), 6)
        if geometry.elbow is not None and abs(q[geometry.elbow]) < 0.25:
            continue
        tool = workspace.set_q(q)
        reach = float(np.linalg.norm(tool - geometry.shoulder))
        if not geometry.reach_range[0] <= reach <= geometry.reach_range[1]:
            continue
        if workspace.environment_distance() < CLEARANCE:
            continue
        if workspace.self_distance() < SELF_CLEARANCE:
            continue
        return q
    raise RuntimeError('no valid random configuration found')


def _times(duration: float, start: float = 0.0) -> np.ndarray:
    return np.arange(start, duration + 1e-9, CHECK_STEP)


def _near_times(obstacle: SceneObstacle, times: np.ndarray, distances: np.ndarray,
                reach: float) -> np.ndarray:
    """Return the ``times`` at which the obstacle's bounding sphere comes within ``reach`` (m).

    ``distances`` (T,) are its centre's distances (m) from the thing checked at those times:
    the exact distance needs computing only there.
    """
    return times[distances - max(obstacle.semi_axes) < reach]


def _centers(obstacle: SceneObstacle, times: np.ndarray) -> np.ndarray:
    """(T, 3) centres at ``times`` (T,) s, m."""
    return np.asarray(obstacle.center) + np.outer(times, obstacle.velocity)


def goal_free(goal: Sequence[float], obstacles: Sequence[SceneObstacle], duration: float,
              tool_radius: float = GOAL_TOOL_RADIUS) -> bool:
    """Whether the goal's tool sphere (``tool_radius``, m) is clear over the arrival window."""
    goal = np.asarray(goal, dtype=float)
    reach = tool_radius + CLEARANCE
    for obstacle in obstacles:
        times = (_times(duration, ARRIVAL_FRACTION * duration) if obstacle.moving
                 else np.zeros(1))
        centers = np.linalg.norm(_centers(obstacle, times) - goal, axis=1)
        for t in _near_times(obstacle, times, centers, reach):
            if ellipsoid_distance(goal, obstacle.at(t)).distance < reach:
                return False
    return True


def column_distance(obstacle: SceneObstacle, duration: float, top: np.ndarray = COLUMN_TOP,
                    radius: float = COLUMN_RADIUS) -> float:
    """Least distance of ``obstacle`` from the base column's axis segment over the run, m.

    Returns ``inf`` when its bounding sphere never comes within ``radius`` (m) of the axis up to
    ``top`` (3,) m.
    """
    times = _times(duration) if obstacle.moving else np.zeros(1)
    centers = _centers(obstacle, times)
    heights = np.clip(centers[:, 2], COLUMN_BOTTOM[2], top[2])
    axis = np.linalg.norm(centers - np.column_stack(
        [np.zeros_like(heights), np.zeros_like(heights), heights]), axis=1)
    near = _near_times(obstacle, times, axis, radius)
    return min((segment_distance(COLUMN_BOTTOM, top, obstacle.at(t)).distance
                for t in near), default=math.inf)


def classify(scene: Scene, workspace: Workspace | None = None) -> Classification:
    """Classify ``scene``: avoidable or not, goal free or not (see the module docstring)."""
    workspace = workspace or Workspace(scene.robot)
    geometry = workspace.geometry
    reasons = []
    workspace.set_q(scene.initial_q)
    clearance = (workspace.obstacle_distance([o.at(0.0) for o in scene.obstacles])
                 if scene.obstacles else math.inf)
    if clearance <= 0.0 or workspace.environment_distance() <= 0.0:
        reasons.append('start_in_contact')
    # Drawn starts are SELF_CLEARANCE clear of themselves; a scene file's may not be. The sim's
    # own report at the start decides, with its pairs (no neighbours, no base / upper arm).
    if any(contact.kind == 'self' for contact in workspace.sim.contact_pairs()):
        reasons.append('start_in_self_contact')
    for i, obstacle in enumerate(scene.obstacles):
        if column_distance(obstacle, scene.duration, geometry.column_top,
                           geometry.column_radius) < geometry.column_radius:
            reasons.append(f'sweeps_base_column:obstacle_{i}')
    return Classification(avoidable=not reasons, reasons=tuple(reasons),
                          goal_free=goal_free(scene.goal, scene.obstacles, scene.duration,
                                              geometry.goal_tool_radius),
                          start_clearance=float(clearance))


def _random_obstacle(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray,
                     travel_time: float) -> SceneObstacle:
    """Draw an obstacle near the straight start-goal path; a moving one crosses it."""
    if rng.random() < ELLIPSOID_FRACTION:
        semi_axes = rng.uniform(*RADIUS_RANGE, size=3)
        orientation = _random_quaternion(rng)
    else:
        semi_axes = np.full(3, rng.uniform(*RADIUS_RANGE))
        orientation = np.array([0.0, 0.0, 0.0, 1.0])
    path = goal - start
    if rng.random() < MOVING_FRACTION:
        s = rng.uniform(0.1, 0.9)
        crossing = start + s * path + rng.normal(scale=0.05, size=3)
        direction = _unit(rng)
        direction -= (direction @ path) / (path @ path) * path
        direction /= np.linalg.norm(direction)
        velocity = rng.uniform(*SPEED_RANGE) * direction
        center = crossing - velocity * (GOAL_TIME + s * travel_time)
    else:
        s = rng.uniform(0.15, 0.85)
        center = start + s * path + _unit(rng) * rng.uniform(0.0, semi_axes.max() + 0.1)
        velocity = np.zeros(3)
    return _obstacle(center, semi_axes, orientation, velocity)


def _obstacle(center: np.ndarray, semi_axes: np.ndarray, orientation: np.ndarray,
              velocity: np.ndarray) -> SceneObstacle:
    # Rounded to 0.1 mm (speeds to 0.1 mm/s) so that the YAML files stay readable.
    def rounded(values: np.ndarray, digits: int = 4) -> tuple:
        return tuple(round(float(v), digits) for v in values)
    return SceneObstacle(center=rounded(center), semi_axes=rounded(semi_axes),
                         orientation=rounded(orientation, 6), velocity=rounded(velocity))


def _random_quaternion(rng: np.random.Generator) -> np.ndarray:
    quaternion = rng.normal(size=4)
    return quaternion / np.linalg.norm(quaternion)


def _goal_obstacle(rng: np.random.Generator, goal: np.ndarray) -> SceneObstacle:
    """Draw a static obstacle with the goal well inside it."""
    semi_axes = rng.uniform(max(RADIUS_RANGE[0], 0.1), RADIUS_RANGE[1], size=3)
    if rng.random() >= ELLIPSOID_FRACTION:
        semi_axes = np.full(3, semi_axes[0])
    center = goal + _unit(rng) * rng.uniform(0.0, 0.5) * semi_axes.min()
    return _obstacle(center, semi_axes, _random_quaternion(rng), np.zeros(3))


def _clear_at(workspace: Workspace, q: np.ndarray, obstacle: SceneObstacle,
              times: np.ndarray) -> bool:
    workspace.set_q(q)
    return workspace.clearance_over(obstacle, times) >= CLEARANCE


def _place_obstacles(rng: np.random.Generator, workspace: Workspace, count: int,
                     start: tuple[np.ndarray, np.ndarray], goal: tuple[np.ndarray, np.ndarray],
                     goal_inside: bool, travel_time: float,
                     duration: float) -> list[SceneObstacle] | None:
    """Draw ``count`` obstacles clear of the start (and of the goal unless ``goal_inside``).

    ``start`` and ``goal`` are (configuration (n,) rad, tool position (3,) m). Returns None
    when some obstacle cannot be placed (the caller draws another start and goal).
    """
    (q_start, p_start), (q_goal, p_goal) = start, goal
    geometry = workspace.geometry
    window = _times(duration, ARRIVAL_FRACTION * duration)
    obstacles: list[SceneObstacle] = []
    while len(obstacles) < count:
        for _ in range(_ATTEMPTS):
            if goal_inside and not obstacles:
                obstacle = _goal_obstacle(rng, p_goal)
            else:
                obstacle = _random_obstacle(rng, p_start, p_goal, travel_time)
            if not _clear_at(workspace, q_start, obstacle, np.zeros(1)):
                continue
            if (column_distance(obstacle, duration, geometry.column_top,
                                geometry.column_radius) < geometry.column_radius
                    and rng.random() >= COLUMN_SWEEP_KEEP):
                continue
            if not goal_inside:
                times = window if obstacle.moving else np.zeros(1)
                if not (_clear_at(workspace, q_goal, obstacle, times)
                        and goal_free(p_goal, [obstacle], duration,
                                      geometry.goal_tool_radius)):
                    continue
            obstacles.append(obstacle)
            break
        else:
            return None
    return obstacles


def generate_scene(seed: int, index: int, duration: float = 12.0, stack: str = '',
                   workspace: Workspace | None = None) -> Scene:
    """Draw scene ``index`` of the campaign ``seed`` (see the module docstring).

    Args:
        seed: campaign seed.
        index: scene number; its random stream is ``default_rng([seed, index])``.
        duration: sim time of the run, s (> 1).
        stack: controller stack preset, '' for the configured default.
        workspace: collision geometry to reuse (one of the UR10 is made if None); its arm is
            the scene's.

    Returns:
        The scene.

    Raises:
        ValueError: a duration of 1 s or less.
    """
    if not duration > 1.0:
        raise ValueError(f'duration must be > 1 s, got {duration}')
    workspace = workspace or Workspace()
    rng = np.random.default_rng([seed, index])
    mode = 'tracking' if rng.random() < TRACKING_FRACTION else 'attractor'
    demo = DEMOS[int(rng.integers(len(DEMOS)))]
    tau = round(0.5 * duration, 3)
    goal_inside = bool(rng.random() < GOAL_INSIDE_FRACTION)
    count = int(rng.integers(COUNT_RANGE[0], COUNT_RANGE[1] + 1))
    for _ in range(_ATTEMPTS):
        q_start = _random_configuration(rng, workspace)
        q_goal = _random_configuration(rng, workspace)
        start = workspace.set_q(q_start)
        goal = np.round(workspace.set_q(q_goal), 5)
        distance = float(np.linalg.norm(goal - start))
        if distance < MIN_TRAVEL:
            continue
        travel_time = tau if mode == 'tracking' else distance / ATTRACTOR_SPEED
        obstacles = _place_obstacles(rng, workspace, count, (q_start, start), (q_goal, goal),
                                     goal_inside, travel_time, duration)
        if obstacles is not None:
            break
    else:
        raise RuntimeError(f'scene {index} of seed {seed}: no clear start, goal and obstacles')
    return Scene(name=f'sweep_{seed}_{index:04d}', seed=seed, index=index, mode=mode,
                 duration=float(duration), initial_q=tuple(float(v) for v in q_start),
                 goal_q=tuple(float(v) for v in q_goal), goal=tuple(float(v) for v in goal),
                 obstacles=tuple(obstacles),
                 goal_inside=goal_inside, demo=demo, tau=tau, stack=stack,
                 robot=workspace.geometry.robot)


def generate(count: int, seed: int, duration: float = 12.0, stack: str = '',
             robot: str = DEFAULT_ROBOT) -> list[Scene]:
    """Draw scenes ``0 .. count - 1`` of the campaign ``seed`` (see :func:`generate_scene`)."""
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count}')
    workspace = Workspace(robot)
    return [generate_scene(seed, i, duration, stack, workspace) for i in range(count)]
