"""Seeded random scenes for ``hqp-dmp sweep``: generation and classification (no ROS).

A scene is one run: a start configuration, one goal, 1-6 obstacles (spheres and ellipsoids of
semi-axes ``RADIUS_RANGE``, static or moving at up to ``MAX_SPEED`` across the path) and a
controller mode; on another arm than the UR10 every length and speed drawn about the path is
scaled by the arm's reach over the UR10's (``ArmGeometry.scale``, :mod:`hqp_dmp.scene_model`).
:func:`generate` draws scene ``i`` of seed ``s`` from its own random stream
(``numpy.random.default_rng([s, i])``), so a scene does not depend on how many are drawn, and
checks every start and goal against the simulation's own collision geometry (MuJoCo, the
meshes ``/sim/clearance`` measures):

* starts and goals are random joint configurations whose links are at least ``CLEARANCE``
  clear of the pedestal and the floor and of each other (non-adjacent links), with tool0 within
  reach of the shoulder;
* the arm at the start is at least ``CLEARANCE`` clear of every obstacle at t = 0; in a scene
  whose goal is free, the arm at the goal configuration is too, over the last part of the run;
* a moving obstacle is seen coming (:mod:`hqp_dmp.seen_coming`): with the arm at rest at the
  start, none of the controller's hard avoidance rows against it is inside its braking envelope
  (docs/latency_budget.md) from t = 0 until a tracker can first know its velocity, so the scene
  could have begun earlier with the obstacle farther back on its line;
* the goal configuration keeps the margins the controller keeps (:mod:`hqp_dmp.goal_margins`:
  its link capsules the stack's ``safety_distance`` clear of the environment and, in a scene whose
  goal is free, of the obstacles), so that a goal called free is free for the controller too;
* a fraction ``GOAL_INSIDE_FRACTION`` of the scenes deliberately puts the goal inside a static
  obstacle (class "goal not free").

:func:`classify` tells avoidable from unavoidable scenes: an obstacle that sweeps the base
column (the pedestal, the base and the shoulder, which no joint moves out of the way: any point
of the obstacle within ``COLUMN_RADIUS`` of the column's axis segment), a moving obstacle no
controller within the joint bounds can keep off the arm from its start at rest
(:mod:`hqp_dmp.escape_bound`) or a start in contact
(with an obstacle, the environment, or itself: non-adjacent links touching, which drawn starts
never are, see above).

The records (scene, obstacle, class) and the constants are in :mod:`hqp_dmp.scene_model`, the
collision checks in :mod:`hqp_dmp.scene_checks`, the controller's margins in
:mod:`hqp_dmp.goal_margins`; this module draws scenes, gives :func:`classify` (the checks' class,
a goal free only with a witness of the margins) and every name of the others.
"""

from dataclasses import replace

from hqp_controller.robot_description import DEFAULT_ROBOT
from hqp_controller.rotations import quaternion_matrix
from hqp_dmp import scene_checks
from hqp_dmp.goal_margins import (environment_witness, Margins, obstacle_witness, stack_margins,
                                  witness_free)
from hqp_dmp.scene_checks import check_times, column_distance, goal_free, Workspace
from hqp_dmp.scene_model import (arm_geometry, ArmGeometry, ARRIVAL_FRACTION, ATTRACTOR_SPEED,
                                 CHECK_STEP, Classification, CLEARANCE, COLUMN_BOTTOM,
                                 COLUMN_RADIUS, COLUMN_SWEEP_KEEP, COLUMN_TOP, COUNT_RANGE, DEMOS,
                                 ELLIPSOID_FRACTION, GOAL_INSIDE_FRACTION, GOAL_TIME,
                                 GOAL_TOOL_RADIUS, MAX_SPEED, MIN_TRAVEL, MOVING_FRACTION,
                                 RADIUS_RANGE, REACH_RANGE, Scene, SceneObstacle, SELF_CLEARANCE,
                                 SHOULDER, SPEED_RANGE, TRACKING_FRACTION)
from hqp_dmp.seen_coming import seen_coming
import numpy as np

#: The names this module gives (its own and those of the modules it is made of).
__all__ = ['ARRIVAL_FRACTION', 'ArmGeometry', 'arm_geometry', 'ATTRACTOR_SPEED', 'CHECK_STEP',
           'Classification', 'classify', 'CLEARANCE', 'COLUMN_BOTTOM', 'column_distance',
           'COLUMN_RADIUS', 'COLUMN_SWEEP_KEEP', 'COLUMN_TOP', 'COUNT_RANGE', 'DEMOS',
           'ELLIPSOID_FRACTION', 'generate', 'generate_scene', 'goal_free',
           'GOAL_INSIDE_FRACTION', 'GOAL_TIME', 'GOAL_TOOL_RADIUS', 'MAX_SPEED', 'MIN_TRAVEL',
           'MOVING_FRACTION', 'quaternion_matrix', 'RADIUS_RANGE', 'REACH_RANGE', 'Scene',
           'SceneObstacle', 'SELF_CLEARANCE', 'SHOULDER', 'SPEED_RANGE', 'TRACKING_FRACTION',
           'witness_free', 'Workspace']
_ATTEMPTS = 200
_JOINT_SPAN = 3.1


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


def _random_obstacle(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray,
                     travel_time: float, geometry: ArmGeometry) -> SceneObstacle:
    """Draw an obstacle near the straight start-goal path; a moving one crosses it.

    Sizes, speeds and offsets are the UR10's scaled to ``geometry``'s arm.
    """
    radii = geometry.scaled(RADIUS_RANGE)
    # The crossing point's scatter and the static obstacles' stand-off, m on the UR10.
    scatter, stand_off = geometry.scaled((0.05, 0.1))
    if rng.random() < ELLIPSOID_FRACTION:
        semi_axes = rng.uniform(*radii, size=3)
        orientation = _random_quaternion(rng)
    else:
        semi_axes = np.full(3, rng.uniform(*radii))
        orientation = np.array([0.0, 0.0, 0.0, 1.0])
    path = goal - start
    if rng.random() < MOVING_FRACTION:
        s = rng.uniform(0.1, 0.9)
        crossing = start + s * path + rng.normal(scale=scatter, size=3)
        direction = _unit(rng)
        direction -= (direction @ path) / (path @ path) * path
        direction /= np.linalg.norm(direction)
        velocity = rng.uniform(*geometry.scaled(SPEED_RANGE)) * direction
        center = crossing - velocity * (GOAL_TIME + s * travel_time)
    else:
        s = rng.uniform(0.15, 0.85)
        center = start + s * path + _unit(rng) * rng.uniform(0.0, semi_axes.max() + stand_off)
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


def _goal_obstacle(rng: np.random.Generator, goal: np.ndarray,
                   geometry: ArmGeometry) -> SceneObstacle:
    """Draw a static obstacle with the goal well inside it (sizes scaled to the arm)."""
    semi_axes = rng.uniform(*geometry.scaled((max(RADIUS_RANGE[0], 0.1), RADIUS_RANGE[1])),
                            size=3)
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
                     goal_inside: bool, travel_time: float, duration: float,
                     margins: Margins) -> list[SceneObstacle] | None:
    """Draw ``count`` obstacles clear of the start (and of the goal unless ``goal_inside``).

    ``start`` and ``goal`` are (configuration (n,) rad, tool position (3,) m); ``margins``
    those of the controller the goal configuration must keep. Returns None when some obstacle
    cannot be placed (the caller draws another start and goal).
    """
    (q_start, p_start), (q_goal, p_goal) = start, goal
    geometry = workspace.geometry
    window = check_times(duration, ARRIVAL_FRACTION * duration)
    obstacles: list[SceneObstacle] = []
    while len(obstacles) < count:
        for _ in range(_ATTEMPTS):
            if goal_inside and not obstacles:
                obstacle = _goal_obstacle(rng, p_goal, geometry)
            else:
                obstacle = _random_obstacle(rng, p_start, p_goal, travel_time, geometry)
            if not _clear_at(workspace, q_start, obstacle, np.zeros(1)):
                continue
            if not seen_coming(q_start, obstacle, margins.stack, geometry.robot):
                continue
            if (column_distance(obstacle, duration, geometry.column_top,
                                geometry.column_radius) < geometry.column_radius
                    and rng.random() >= COLUMN_SWEEP_KEEP):
                continue
            if not goal_inside:
                times = window if obstacle.moving else np.zeros(1)
                if not (_clear_at(workspace, q_goal, obstacle, times)
                        and goal_free(p_goal, [obstacle], duration,
                                      geometry.goal_tool_radius)
                        and obstacle_witness(q_goal, [obstacle], duration, margins,
                                             geometry.robot)):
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
    margins = stack_margins(stack, workspace.geometry.robot)
    (min_travel,) = workspace.geometry.scaled((MIN_TRAVEL,))
    for _ in range(_ATTEMPTS):
        q_start = _random_configuration(rng, workspace)
        q_goal = _random_configuration(rng, workspace)
        start = workspace.set_q(q_start)
        goal = np.round(workspace.set_q(q_goal), 5)
        distance = float(np.linalg.norm(goal - start))
        if distance < min_travel:
            continue
        if not environment_witness(q_goal, margins, workspace.geometry.robot):
            continue
        travel_time = tau if mode == 'tracking' else distance / ATTRACTOR_SPEED
        obstacles = _place_obstacles(rng, workspace, count, (q_start, start), (q_goal, goal),
                                     goal_inside, travel_time, duration, margins)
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


def classify(scene: Scene, workspace: Workspace | None = None) -> Classification:
    """Classify ``scene`` (``scene_checks.classify``), its goal free only with a witness.

    The goal is free when the checks say so and the scene's goal configuration keeps the margins
    of the scene's stack (:func:`hqp_dmp.goal_margins.witness_free`).
    """
    found = scene_checks.classify(scene, workspace)
    if not found.goal_free or witness_free(scene.goal_q, scene.obstacles, scene.duration,
                                           scene.stack, scene.robot):
        return found
    return replace(found, goal_free=False)


def generate(count: int, seed: int, duration: float = 12.0, stack: str = '',
             robot: str = DEFAULT_ROBOT) -> list[Scene]:
    """Draw scenes ``0 .. count - 1`` of the campaign ``seed`` (see :func:`generate_scene`)."""
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count}')
    workspace = Workspace(robot)
    return [generate_scene(seed, i, duration, stack, workspace) for i in range(count)]
