"""What a sweep scene is (``hqp_dmp.scenes``): its constants, obstacles, scene and class (no ROS).

The ranges and clearances scenes are drawn with, the arm's facts that drawing and classifying
need (:class:`ArmGeometry`), and the plain records :class:`SceneObstacle`, :class:`Scene` and
:class:`Classification`.

The ranges are the UR10's. Another arm's scenes are the UR10's scaled to its size: every
length and speed of what is drawn about the path (obstacle semi-axes ``RADIUS_RANGE``, their
speeds ``SPEED_RANGE``, the placement offsets of :mod:`hqp_dmp.scenes` and ``MIN_TRAVEL``) is
multiplied by :attr:`ArmGeometry.scale`, the arm's reach over the UR10's (both measured the
same way from the robot description, ``hqp_controller.reach.ur10_farthest``): 0.71 for the UR5
and the Panda, 0.44 for the UR3. Times stay: a scaled scene is the UR10's scene seen through a
lens, obstacles crossing the path in the same time. Without it the UR3 (tool0 at most 0.59 m
from its shoulder, the UR10's 1.34 m) met obstacles of up to 0.35 m. What is not scaled: the
margins the controller keeps (``CLEARANCE``, ``SELF_CLEARANCE``, the stack's), the same on
every arm, and the arm's own base column and the 1.2 m pedestal, measured as they are; the
UR3's column is 2.4 times as wide for its reach as the UR10's, so about half of its scenes
still sweep it (bench/results/sweep_robots.md, session 8). The UR10's scale is exactly 1, so its
scenes are the same bit for bit.
"""

from dataclasses import dataclass
from typing import Any

from hqp_controller.arm_spec import robot_bodies
from hqp_controller.obstacles import Ellipsoid, equal_semi_axes
from hqp_controller.reach import ur10_farthest
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import DEFAULT_ROBOT, load
from hqp_controller.rotations import quaternion_matrix
from hqp_controller.urdf import link_vertices
import numpy as np
from ur10_sim_bridge.model import PEDESTAL_HEIGHT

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
#: hqp_controller.shipped_robots.UR10_SEGMENTS), plus ``CLEARANCE``, m.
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
        scale: the arm's reach over the UR10's, m/m: the factor of the scene's lengths and
            speeds (module docstring; exactly 1 for the UR10).
    """

    robot: str
    shoulder: np.ndarray
    reach_range: tuple[float, float]
    column_top: np.ndarray
    column_radius: float
    goal_tool_radius: float
    elbow: int | None
    scale: float = 1.0

    def scaled(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """Return UR10 lengths or speeds ``values`` (m, m/s) scaled to this arm."""
        return tuple(self.scale * value for value in values)


def arm_geometry(robot: str = DEFAULT_ROBOT) -> ArmGeometry:
    """Return the UR10's constants above, or the same facts measured on another shipped arm.

    The scale is the ratio of the two reaches (``ur10_farthest``); the UR10's own is 1.
    """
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
                       2 if description.joint_names[2] == 'elbow_joint' else None,
                       farthest / ur10_farthest(DEFAULT_ROBOT)[1])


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
        avoidable: no obstacle sweeps the base column or outruns the arm, and the start is
            not in contact.
        reasons: why not avoidable (``start_in_contact``, ``start_in_self_contact``,
            ``sweeps_base_column:<obstacle>``, ``outruns_the_arm:<obstacle>``:
            ``hqp_dmp.escape_bound``).
        goal_free: the goal's tool sphere is ``CLEARANCE`` clear of every obstacle from
            ``ARRIVAL_FRACTION`` of the duration on, and the goal configuration keeps the
            controller's link margins (``hqp_dmp.goal_margins``; ``hqp_dmp.scenes.classify``).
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
