"""Sweep scenes draw moving obstacles seen coming: outside the braking envelope at the start.

``hqp_dmp.seen_coming``: the rule on a sphere flying at the still tool, on a scene the old
generator drew with an obstacle inside the envelope (seed 29, scene 2), and on drawn scenes; the
random stream of a scene the rule rejects nothing in is what it was (seed 29, scenes 0 and 1).
"""

from hqp_controller.obstacles import Ellipsoid
from hqp_dmp import scenes
from hqp_dmp.goal_margins import capsule_arm
from hqp_dmp.scene_model import SceneObstacle
from hqp_dmp.seen_coming import inside_envelope, seen_coming, seen_time
from hqp_dmp_ros.obstacle_tracker import MIN_SPAN, ObstacleTracker
import numpy as np
import pytest

# tool0 at (0.53, 0.57, -0.47) m, as in config/scenarios/avoid_vortex.yaml.
Q_ARC_START = (0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0)
#: Seed 29's scene 2 as drawn before the rule: its start and its obstacle 0, a 0.25 m sphere at
#: 0.39 m/s a few cm from the arm at t = 0 (bench/results/sweep_contacts.md).
Q_29_2 = (-0.318897, -2.42427, -1.674415, -2.740268, 1.831675, 1.829346)
OBSTACLE_29_2 = SceneObstacle(center=(0.4237, 0.607, 0.0456), semi_axes=(0.2525,) * 3,
                              velocity=(-0.3409, -0.13, 0.1814))


@pytest.fixture(scope='module')
def workspace() -> scenes.Workspace:
    return scenes.Workspace()


def _flying_at_tool(q: np.ndarray, gap: float, speed: float) -> SceneObstacle:
    """Return a 0.1 m sphere ``gap`` m beyond tool0 (away from the base) flying at it."""
    tool = capsule_arm().model.forward(q).capsule_starts[0]
    away = tool / np.linalg.norm(tool)
    center = tool + away * (0.1 + gap)
    return SceneObstacle(center=tuple(center), semi_axes=(0.1,) * 3,
                         velocity=tuple(-speed * away))


def test_seen_time_is_the_trackers_first_velocity() -> None:
    assert seen_time(0.0) == 0.0
    assert seen_time(0.5) == MIN_SPAN
    # 2 cm of deadband at 0.05 m/s: 0.4 s; slower, the window's 0.5 s.
    assert seen_time(0.05) == pytest.approx(ObstacleTracker.deadband / 0.05)
    assert seen_time(0.01) == ObstacleTracker.velocity_window


def test_envelope_grows_with_the_closing_speed() -> None:
    q = np.array(Q_ARC_START)
    fast = _flying_at_tool(q, 0.25, 0.5)
    shape = fast.at(0.0)
    assert not inside_envelope(q, [shape]).any()
    moving = Ellipsoid(center=shape.center, semi_axes=shape.semi_axes,
                       velocity=np.asarray(fast.velocity))
    assert inside_envelope(q, [moving]).any()
    # The same gap: inside the envelope of a fast sphere, not of a slow or a static one.
    assert not seen_coming(q, fast)
    assert seen_coming(q, _flying_at_tool(q, 0.25, 0.1))
    assert seen_coming(q, SceneObstacle(center=fast.center, semi_axes=fast.semi_axes))
    # Far enough back on its line, the fast sphere is seen coming.
    assert seen_coming(q, _flying_at_tool(q, 0.7, 0.5))
    # Flying away from the tool instead: no closing speed, no envelope.
    away = SceneObstacle(center=fast.center, semi_axes=fast.semi_axes,
                         velocity=tuple(-np.asarray(fast.velocity)))
    assert seen_coming(q, away)


def test_the_old_scene_with_an_unannounced_obstacle_is_redrawn(workspace) -> None:
    assert not seen_coming(Q_29_2, OBSTACLE_29_2)
    assert seen_coming(Q_29_2, SceneObstacle(center=OBSTACLE_29_2.center,
                                             semi_axes=OBSTACLE_29_2.semi_axes))
    scene = scenes.generate_scene(29, 2, 12.0, '', workspace)
    # The start was drawn before the obstacles: the same; the obstacles are drawn again.
    assert scene.initial_q == Q_29_2
    assert OBSTACLE_29_2 not in scene.obstacles
    assert any(o.moving for o in scene.obstacles)
    assert all(seen_coming(scene.initial_q, o) for o in scene.obstacles)


def test_scenes_the_rule_rejects_nothing_in_are_unchanged(workspace) -> None:
    # Seed 29's scenes 0 and 1 as the generator drew them before the rule (both have moving
    # obstacles, every one of them seen coming).
    first = scenes.generate_scene(29, 0, 12.0, '', workspace)
    assert first.initial_q == (0.704904, -1.665073, -1.437817, -0.735355, 0.426923, 1.441603)
    assert len(first.obstacles) == 4
    assert first.obstacles[0].center == (-0.7892, -1.1732, 2.2888)
    assert first.obstacles[0].velocity == (0.1358, 0.2582, -0.3115)
    second = scenes.generate_scene(29, 1, 12.0, '', workspace)
    assert second.initial_q == (-0.995625, -2.855663, 0.712773, -0.987455, -0.479684, 0.814105)
    assert second.obstacles == (SceneObstacle(center=(-0.7178, -0.05, 0.0153),
                                              semi_axes=(0.2419,) * 3,
                                              velocity=(0.3091, 0.1396, 0.3133)),)


def test_drawn_moving_obstacles_are_seen_coming(workspace) -> None:
    drawn = [scenes.generate_scene(13, i, 12.0, '', workspace) for i in range(6)]
    moving = [(scene, o) for scene in drawn for o in scene.obstacles if o.moving]
    assert len(moving) >= 4
    assert all(seen_coming(scene.initial_q, o) for scene, o in moving)
