"""Is a sweep goal free with the margins the controller keeps? (no ROS).

The generator's own test of a goal (:func:`hqp_dmp.scene_checks.goal_free`, and its goal
configuration ``CLEARANCE`` clear on the simulation's meshes) is measured on other geometry than
the controller keeps clear: the controller's avoidance rows hold every link *capsule* (the robot
description's segments, which are thicker than the meshes) ``safety_distance`` away from the
obstacles (``collision_avoidance``) and from the pedestal and the floor
(``environment_avoidance``). A goal the generator called free could so be out of the
controller's reach: on seed 29's 640-scene campaign, none of the 9 free goals whose goal
configuration had a capsule less than 10 cm from the environment was reached.

:func:`witness_free` asks for a *witness*: the generator's goal configuration itself (``goal_q``)
must keep the controller's margins, with the margins read from the same stack preset the
controller runs (:func:`stack_margins`: the largest ``safety_distance`` of the stack's
``collision_avoidance`` tasks with segments, and of its ``environment_avoidance`` tasks). With a
witness, a configuration at the goal exists that no avoidance row forbids, so failing to get
there is the controller's failure, not the scene's. The braking part of the margins
(docs/latency_budget.md) is zero for an arm at rest at its goal, and the avoidance rows'
activation distance is where they start acting, not a clearance they keep, so neither counts.
Moving obstacles are checked over the arrival window (``ARRIVAL_FRACTION`` of the duration on),
as the generator checks them.

This is a sufficient condition: another configuration at the same goal might keep the margins
where the witness does not. The generator therefore draws only goal configurations that are
witnesses (a goal called free always has one), and :func:`hqp_dmp.scenes.classify` applies the
same test to scene files.
"""

from dataclasses import dataclass
import functools
from typing import Sequence

from hqp_controller import environment as environment_model
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import load
from hqp_controller.segment_distance import segment_distance
from hqp_controller.stack_presets import load_stack
from hqp_dmp.scene_model import ARRIVAL_FRACTION, SceneObstacle
from hqp_dmp_ros.package_files import package_path
import numpy as np
import yaml


@dataclass(frozen=True)
class Margins:
    """Clearances, m, that a stack's avoidance rows keep between link capsules and the world.

    Attributes:
        stack: the preset they were read from.
        obstacle: capsule surface to obstacle surface (0: no link avoidance in the stack).
        environment: capsule surface to the pedestal and the floor (0: none).
    """

    stack: str
    obstacle: float
    environment: float


def default_stack() -> str:
    """Return the stack preset the controller node runs by default (config/controller.yaml)."""
    with open(package_path('config', 'controller.yaml'), encoding='utf-8') as stream:
        return str(yaml.safe_load(stream)['controller']['ros__parameters']['stack'])


@functools.lru_cache(maxsize=None)
def stack_margins(stack: str = '', robot: str = 'ur10') -> Margins:
    """Read the link margins of ``stack`` ('' for the default stack) for ``robot``."""
    name = stack or default_stack()
    obstacle = environment = 0.0
    for level in load_stack(name, robot=load(robot)).levels:
        for task in level.tasks:
            params = task.params
            if task.type_name == 'collision_avoidance' and params.get('segments'):
                obstacle = max(obstacle, float(params['safety_distance']))
            elif task.type_name == 'environment_avoidance':
                environment = max(environment, float(params['safety_distance']))
    return Margins(name, obstacle, environment)


class CapsuleArm:
    """The controller's capsules of an arm, to measure a configuration with them (base_link, m).

    Args:
        robot: a shipped robot's name.
    """

    def __init__(self, robot: str = 'ur10') -> None:
        self.description = load(robot)
        self.model = RobotModel(self.description)
        self.environment = environment_model.load()
        names = [segment.name for segment in self.description.segments]
        excluded = set(self.description.environment_excluded)
        #: (shape, capsule index) pairs with an environment row (the task's ``exclude: robot``).
        self.environment_pairs = [(shape, i) for shape in self.environment.shapes
                                  for i, name in enumerate(names)
                                  if (shape.name, name) not in excluded]

    def capsules(self, q: Sequence[float]) -> tuple:
        """Return the capsules at ``q`` (n,) rad: starts (S, 3) m, ends (S, 3) m, radii (S,) m."""
        kinematics = self.model.forward(np.asarray(q, dtype=float))
        return kinematics.segment_starts, kinematics.segment_ends, kinematics.segment_radii

    def environment_clearance(self, q: Sequence[float]) -> float:
        """Least capsule-surface distance from the environment shapes at ``q``, m."""
        starts, ends, radii = self.capsules(q)
        best = np.inf
        for shape in {shape for shape, _ in self.environment_pairs}:
            _, distances, _ = environment_model.segment_distances(shape, starts, ends)
            for pair_shape, i in self.environment_pairs:
                if pair_shape is shape:
                    best = min(best, float(distances[i] - radii[i]))
        return best

    def obstacle_clearance(self, q: Sequence[float], obstacles: Sequence[SceneObstacle],
                           times: np.ndarray, enough: float) -> float:
        """Least capsule-surface distance from ``obstacles`` at ``times`` (T,) s, m.

        Exact where a bounding sphere test says it may be below ``enough`` (m); otherwise a
        lower bound above ``enough``.
        """
        starts, ends, radii = self.capsules(q)
        middles, halves = 0.5 * (starts + ends), 0.5 * np.linalg.norm(ends - starts, axis=1)
        best = np.inf
        for obstacle in obstacles:
            when = np.asarray(times if obstacle.moving else np.zeros(1), dtype=float)
            centers = np.asarray(obstacle.center) + np.outer(when, obstacle.velocity)
            bounds = (np.linalg.norm(centers[:, None, :] - middles[None], axis=2)
                      - halves[None] - radii[None] - max(obstacle.semi_axes))
            near = bounds < enough
            if not near.all():
                best = min(best, float(bounds[~near].min()))
            for k, i in zip(*np.nonzero(near)):
                ellipsoid = obstacle.at(float(when[k]))
                best = min(best, segment_distance(starts[i], ends[i], ellipsoid).distance
                           - float(radii[i]))
        return best


@functools.lru_cache(maxsize=None)
def capsule_arm(robot: str = 'ur10') -> CapsuleArm:
    """One :class:`CapsuleArm` per robot (loading the model costs tens of ms)."""
    return CapsuleArm(robot)


def environment_witness(q_goal: Sequence[float], margins: Margins, robot: str = 'ur10') -> bool:
    """Whether the capsules at ``q_goal`` keep ``margins.environment`` from the environment."""
    return capsule_arm(robot).environment_clearance(q_goal) >= margins.environment


def obstacle_witness(q_goal: Sequence[float], obstacles: Sequence[SceneObstacle],
                     duration: float, margins: Margins, robot: str = 'ur10') -> bool:
    """Whether the capsules at ``q_goal`` keep ``margins.obstacle`` from ``obstacles``.

    Moving obstacles are checked from ``ARRIVAL_FRACTION`` of ``duration`` (s) to its end.
    """
    times = np.arange(ARRIVAL_FRACTION * duration, duration + 1e-9, 0.02)
    clearance = capsule_arm(robot).obstacle_clearance(q_goal, obstacles, times,
                                                      margins.obstacle)
    return clearance >= margins.obstacle


def witness_free(q_goal: Sequence[float], obstacles: Sequence[SceneObstacle], duration: float,
                 stack: str = '', robot: str = 'ur10') -> bool:
    """Whether ``q_goal`` (n,) rad is a witness: at the goal, keeping the stack's margins."""
    margins = stack_margins(stack, robot)
    return (environment_witness(q_goal, margins, robot)
            and obstacle_witness(q_goal, obstacles, duration, margins, robot))
