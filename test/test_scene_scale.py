"""Sweep scenes scaled to the arm: the UR10's unchanged bit for bit, a smaller arm's shrunk.

``hqp_dmp.scene_model`` scales every length and speed drawn about the path by the arm's reach
over the UR10's. The UR10's scenes must stay those drawn before the rule (held-out campaigns
compare against them): ``test/data/ur10_scene_specs.json`` was written by the generator at
f3a2444, before it. Before the rule the UR3 (tool reach 0.59 m against 1.34 m) met the UR10's
obstacles of up to 0.35 m, moving at up to 0.5 m/s.
"""

import json
import os

from hqp_controller.reach import ur10_farthest
from hqp_dmp import scenes
import numpy as np
import pytest

SPECS = os.path.join(os.path.dirname(__file__), 'data', 'ur10_scene_specs.json')
SEED = 7


def test_ur10_scenes_are_the_ones_drawn_before_the_arm_scale() -> None:
    with open(SPECS, encoding='utf-8') as stream:
        stored = json.load(stream)
    workspace = scenes.Workspace()
    assert workspace.geometry.scale == 1.0
    for spec in stored['specs']:
        scene = scenes.generate_scene(spec['seed'], spec['index'], stored['duration'],
                                      stored['stack'], workspace)
        # Through JSON as stored: floats keep every bit, tuples become lists.
        assert json.loads(json.dumps(scene.to_scenario_dict())) == spec['scenario']


@pytest.mark.parametrize('robot', ['ur5', 'ur3', 'panda'])
def test_the_scale_is_the_reach_over_the_ur10s(robot) -> None:
    geometry = scenes.arm_geometry(robot)
    assert geometry.scale == ur10_farthest(robot)[1] / ur10_farthest('ur10')[1]
    assert 0.3 < geometry.scale < 1.0
    assert geometry.scaled((1.0, 2.0)) == (geometry.scale, 2.0 * geometry.scale)


def test_a_small_arm_meets_obstacles_of_its_size() -> None:
    workspace = scenes.Workspace('ur3')
    drawn = [scenes.generate_scene(SEED, i, 12.0, '', workspace) for i in range(12)]
    low, high = workspace.geometry.scaled(scenes.RADIUS_RANGE)
    slow, fast = workspace.geometry.scaled(scenes.SPEED_RANGE)
    obstacles = [o for scene in drawn for o in scene.obstacles]
    axes = np.array([o.semi_axes for o in obstacles])
    # 0.1 mm: the scene keeps its numbers rounded to it.
    assert axes.min() >= low - 1e-4 and axes.max() <= high + 1e-4
    speeds = [float(np.linalg.norm(o.velocity)) for o in obstacles if o.moving]
    assert speeds and min(speeds) >= slow - 1e-3 and max(speeds) <= fast + 1e-3
    (travel,) = workspace.geometry.scaled((scenes.MIN_TRAVEL,))
    for scene in drawn:
        start = workspace.set_q(scene.initial_q)
        assert np.linalg.norm(np.asarray(scene.goal) - start) >= travel - 1e-4
