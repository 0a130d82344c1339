"""A sweep goal is free only with the margins the controller keeps (``hqp_dmp.goal_margins``)."""

from dataclasses import replace

from hqp_controller.robot_description import load
from hqp_controller.stack_presets import load_stack
from hqp_dmp import goal_margins, scene_checks, scenes
from hqp_dmp.scene_model import SceneObstacle
import numpy as np
import pytest


@pytest.fixture(scope='module')
def workspace() -> scenes.Workspace:
    return scenes.Workspace()


def test_the_margins_are_the_default_stacks_safety_distances() -> None:
    margins = goal_margins.stack_margins()
    assert margins.stack == goal_margins.default_stack()
    params = [task.params for level in load_stack(margins.stack, robot=load('ur10')).levels
              for task in level.tasks]
    links = [p['safety_distance'] for p in params if p.get('segments') is True]
    environment = [p['safety_distance'] for p in params
                   if 'exclude' in p and 'safety_distance' in p]
    assert links and environment
    assert margins.obstacle == max(links)
    assert margins.environment == max(environment)
    # A thesis preset without link or environment rows keeps nothing for them.
    assert goal_margins.stack_margins('table_4_3') == goal_margins.Margins('table_4_3', 0.0, 0.0)


def _touching_forearm(q: np.ndarray, gap: float, radius: float = 0.05) -> SceneObstacle:
    """Return a static sphere ``gap`` (m) from the forearm capsule at ``q``, beside its middle."""
    starts, ends, radii = goal_margins.capsule_arm().capsules(q)
    axis = ends[1] - starts[1]
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    center = 0.5 * (starts[1] + ends[1]) + side * (radii[1] + gap + radius)
    return SceneObstacle(center=tuple(center), semi_axes=(radius,) * 3)


def test_a_capsule_inside_the_safety_distance_is_no_witness() -> None:
    q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    margins = goal_margins.stack_margins()
    for gap, witness in ((0.5 * margins.obstacle, False), (2.0 * margins.obstacle, True)):
        obstacle = _touching_forearm(q, gap)
        clearance = goal_margins.capsule_arm().obstacle_clearance(q, [obstacle], np.zeros(1),
                                                                  margins.obstacle)
        if not witness:
            assert clearance == pytest.approx(gap, abs=1e-6)
        assert goal_margins.witness_free(q, [obstacle], 12.0) is witness
    # A moving obstacle counts over the arrival window only: one that has left by then is none.
    passing = replace(_touching_forearm(q, 0.0), velocity=(0.0, 0.0, 0.5))
    passing = replace(passing, center=tuple(np.array(passing.center) - [0.0, 0.0, 0.5]))
    assert goal_margins.witness_free(q, [passing], 12.0)


def test_environment_margin_is_kept_by_every_drawn_goal(workspace) -> None:
    margins = goal_margins.stack_margins()
    arm = goal_margins.capsule_arm()
    for index in range(8):
        scene = scenes.generate_scene(3, index, 12.0, '', workspace)
        assert arm.environment_clearance(scene.goal_q) >= margins.environment, scene.name
        if not scene.goal_inside:
            assert goal_margins.witness_free(scene.goal_q, scene.obstacles, scene.duration)
            assert scenes.classify(scene, workspace).goal_free, scene.name


def test_classify_calls_a_goal_within_the_link_margins_not_free(workspace) -> None:
    scene = next(s for s in (scenes.generate_scene(5, i, 12.0, '', workspace) for i in range(20))
                 if not s.goal_inside and scenes.classify(s, workspace).goal_free)
    obstacle = _touching_forearm(np.array(scene.goal_q), 0.01)
    # Far from tool0 at the goal: the tool sphere test of the checks still calls it free.
    assert np.linalg.norm(np.array(obstacle.center) - scene.goal) > 0.2
    crowded = replace(scene, obstacles=scene.obstacles + (obstacle,))
    assert scene_checks.classify(crowded, workspace).goal_free
    assert not scenes.classify(crowded, workspace).goal_free
    assert scenes.classify(crowded, workspace).label.endswith('goal not free')
