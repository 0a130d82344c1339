"""Moving obstacles of a sweep scene are seen coming: outside the braking envelope at the start.

A scene's obstacles appear at t = 0 already moving at full speed. A real cell does not do that:
an obstacle comes from somewhere, and a detector sees it coming. The controller's guarantee
(docs/latency_budget.md) is that an avoidance row turns on early enough for the arm to brake:
at its stopping distance x <= v_r L + v_r tau + safety_distance beyond its margin, tau =
min(v_r / (2 a), the braking bound's planning time)
(``hqp_controller.tasks.braking``), v_r the closing speed, a a quarter of the row's own
best-case deceleration under the joint acceleration bounds, L the reaction time e (latency +
dt). An obstacle that *starts* inside that envelope has skipped the part of its approach where
the controller would have acted on it; and until a tracker has seen it for long enough its
velocity is not known at all (``hqp_dmp_ros.obstacle_tracker``: ``MIN_SPAN`` s of stamped poses
and a displacement of at least its ``deadband``).

The rule (:func:`seen_coming`): a moving obstacle is drawn only if, with the arm at rest at the
start, **no hard avoidance row against it is inside its braking envelope from t = 0 until the
tracker can first know its velocity** (t_seen = max(``MIN_SPAN``, deadband / speed), at most the
velocity window): the controller's own rows (``collision_avoidance`` with the stack's hard-level
parameters, its latency, the robot's qd_max and qdd_max, the arm at rest, the node's control
rate), evaluated with the static ``activation`` set to 0, are all unbounded at the obstacle's
positions over [0, t_seen]. So the scene could have begun earlier, with the obstacle farther
back on its line, and the controller would have seen it and had its velocity before it came
within braking distance. Static obstacles keep the ``CLEARANCE`` rule (the arm at rest meets
their rows).

This is a rule of how scenes are drawn, not a class of outcomes: a scene file is classified as
before (``hqp_dmp.scenes.classify``).
"""

import functools
from typing import Sequence

from hqp_controller.obstacles import Ellipsoid
from hqp_controller.stack_presets import load_stack
from hqp_controller.tasks.base import LATENCY
from hqp_controller.tasks.braking import Braking
from hqp_controller.tasks.collision_avoidance import collision_avoidance, CollisionAvoidanceTask
from hqp_dmp.goal_margins import capsule_arm, default_stack
from hqp_dmp.scene_model import CHECK_STEP, SceneObstacle
from hqp_dmp_ros.obstacle_tracker import MIN_SPAN, ObstacleTracker
from hqp_dmp_ros.package_files import package_path
import numpy as np
import yaml


@functools.lru_cache(maxsize=None)
def control_period() -> float:
    """Return the controller node's default control period, s (config/controller.yaml's rate)."""
    with open(package_path('config', 'controller.yaml'), encoding='utf-8') as stream:
        return 1.0 / float(yaml.safe_load(stream)['controller']['ros__parameters']['rate'])


#: Inequality gain of the rows (it does not change which rows are on, only their bounds).
KAPPA = 0.2


@functools.lru_cache(maxsize=None)
def hard_avoidance(stack: str = '') -> dict:
    """Parameters of the hard ``collision_avoidance`` task of ``stack`` ('' for the default).

    The first such task with the rows of where the obstacles are (``present``); a stack without
    one (no link avoidance) gets the task's defaults with links and braking, the default stack's
    margins.
    """
    for level in load_stack(stack or default_stack()).levels:
        for task in level.tasks:
            if task.type_name == 'collision_avoidance' and task.params.get('present', True):
                return dict(task.params)
    return {**CollisionAvoidanceTask.defaults, 'segments': True, 'tool': True, 'braking': True}


def seen_time(speed: float) -> float:
    """Time, s, before a tracker can first trust the velocity of an obstacle moving at ``speed``.

    At least ``MIN_SPAN`` s of stamps, and a displacement of at least the ``deadband``; at most
    the velocity window (an obstacle slower than deadband / window is held static).
    """
    if speed <= 0.0:
        return 0.0
    return min(max(MIN_SPAN, ObstacleTracker.deadband / speed), ObstacleTracker.velocity_window)


def inside_envelope(q: Sequence[float], obstacles: Sequence[Ellipsoid], stack: str = '',
                    robot: str = 'ur10') -> np.ndarray:
    """Which of the hard level's rows at ``q`` (n,) rad, arm at rest, are inside their envelope.

    Args:
        q: the configuration, rad.
        obstacles: the obstacles, with their velocities (m/s), base_link.
        stack: the controller's stack preset ('' for the default).
        robot: a shipped robot's name.

    Returns:
        (rows,) bool: the rows of ``collision_avoidance`` with the activation 0 that are bounded
        (their braking turn-on clearance reached).
    """
    params = hard_avoidance(stack)
    arm = capsule_arm(robot)
    description = arm.description
    safety = float(params['safety_distance'])
    latency = float(params.get('latency', LATENCY))
    n = len(description.joint_names)
    dt = control_period()
    braking = Braking(np.zeros(n), np.asarray(description.qdd_max, dtype=float), dt, latency,
                      safety, np.asarray(description.qd_max, dtype=float))
    rows = collision_avoidance(arm.model.forward(np.asarray(q, dtype=float)), list(obstacles),
                               KAPPA, dt, safety_distance=safety, activation=0.0,
                               segments=bool(params['segments']), tool=bool(params['tool']),
                               tool_radius=float(params['tool_radius']), braking=braking)
    return np.isfinite(rows.lower)


def seen_coming(q: Sequence[float], obstacle: SceneObstacle, stack: str = '',
                robot: str = 'ur10') -> bool:
    """Whether a moving ``obstacle`` stays out of the braking envelope of the arm at rest at ``q``.

    Checked every ``CHECK_STEP`` s from t = 0 to :func:`seen_time` (module docstring); a static
    obstacle always passes.
    """
    if not obstacle.moving:
        return True
    velocity = np.asarray(obstacle.velocity, dtype=float)
    until = seen_time(float(np.linalg.norm(velocity)))
    times = np.arange(0.0, until + 1e-9, CHECK_STEP)
    if times[-1] < until - 1e-9:
        times = np.append(times, until)
    moving = [Ellipsoid(center=shape.center, semi_axes=shape.semi_axes, rotation=shape.rotation,
                        velocity=velocity) for shape in (obstacle.at(float(t)) for t in times)]
    for shape in moving:
        if inside_envelope(q, [shape], stack, robot).any():
            return False
    return True
