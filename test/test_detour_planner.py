"""DetourPlanner: seeded scenes where the straight joint path collides, budgets, the Panda, a miss.

Every plan is checked with a fresh FreeSpace (no state shared with the planner): it starts at the
start, ends at tool0 within the tolerance of the goal, and each segment keeps its level.
"""

from typing import Tuple

from hqp_controller.detour_planner import DetourPlanner, GOAL_SLACK, plan_all
from hqp_controller.free_space import FreeSpace
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_dmp.scene_model import SceneObstacle
import numpy as np
import pytest

HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])


@pytest.fixture(scope='module')
def ur10() -> RobotModel:
    return RobotModel()


def blocked_scene(robot: RobotModel, rng: np.random.Generator,
                  centre: np.ndarray) -> Tuple[np.ndarray, np.ndarray, list]:
    """Draw a start, a goal and a sphere (r 0.1-0.25 m) that the straight joint path hits."""
    while True:
        q_start = centre + rng.uniform(-1.2, 1.2, robot.dof)
        q_goal = centre + rng.uniform(-1.2, 1.2, robot.dof)
        goal = robot.forward(q_goal).tool_position
        middle = robot.forward(0.5 * (q_start + q_goal))
        # On the middle configuration's forearm-ish capsule (or tool0): the path passes there.
        segment = int(rng.integers(len(middle.capsule_starts)))
        point = 0.5 * (middle.capsule_starts[segment] + middle.capsule_ends[segment])
        sphere = [Ellipsoid.sphere(point, rng.uniform(0.1, 0.25))]
        space = FreeSpace(robot, sphere)
        if (space.free(q_start) and space.free(q_goal)
                and not space.segment_free(q_start, q_goal)):
            return q_start, goal, sphere


def assert_valid(plan, robot: RobotModel, obstacles: list, q_start: np.ndarray,
                 goal: np.ndarray, tolerance: float = 0.005) -> None:
    """Check the plan's path with a fresh free space."""
    assert plan is not None
    path = plan.path
    np.testing.assert_array_equal(path[0], q_start)
    np.testing.assert_array_equal(path[-1], plan.goal_q)
    assert np.linalg.norm(robot.forward(plan.goal_q).tool_position - goal) <= tolerance
    assert plan.levels.shape == (len(path) - 1, 3)
    assert np.all(plan.levels <= 0.0)
    fresh = FreeSpace(robot, obstacles)
    for k in range(len(path) - 1):
        assert fresh.segment_free(path[k], path[k + 1], threshold=plan.levels[k])
    goal_clearances = fresh.clearances(plan.goal_q)
    assert goal_clearances.obstacles >= -GOAL_SLACK[0]
    assert goal_clearances.environment >= -GOAL_SLACK[1]
    assert goal_clearances.self_collision >= -GOAL_SLACK[2]
    assert np.all(path >= robot.q_min) and np.all(path <= robot.q_max)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_plans_round_a_sphere_on_the_straight_path(ur10, seed):
    q_start, goal, obstacles = blocked_scene(ur10, np.random.default_rng(seed), HOME)
    planner = DetourPlanner(FreeSpace(ur10, obstacles), q_start, goal, seed=seed)
    plan, checks = plan_all(planner)
    assert_valid(plan, ur10, obstacles, q_start, goal)
    assert not planner.failed and planner.done
    # A free start and free goal configurations (those are tried first): a free path.
    if FreeSpace(ur10, obstacles).free(plan.goal_q):
        np.testing.assert_array_equal(plan.levels, 0.0)
    assert plan.checks == checks <= 20000
    assert len(plan.path) >= 3
    # Found the short way: no joint turned more than pi from the start.
    assert np.all(np.abs(plan.path - q_start) <= np.pi + 1e-9)
    again, _ = plan_all(DetourPlanner(FreeSpace(ur10, obstacles), q_start, goal, seed=seed))
    np.testing.assert_array_equal(again.path, plan.path)


def test_budgeted_advances_reach_the_same_plan(ur10):
    q_start, goal, obstacles = blocked_scene(ur10, np.random.default_rng(4), HOME)
    whole, _ = plan_all(DetourPlanner(FreeSpace(ur10, obstacles), q_start, goal, seed=7),
                        chunk=100000)
    chunked = DetourPlanner(FreeSpace(ur10, obstacles), q_start, goal, seed=7)
    calls = 0
    while not chunked.done:
        before = chunked.checks
        chunked.advance(30)
        calls += 1
        # An IK step is a tenth of a check: the budget is overrun by less than one check.
        assert chunked.checks - before <= 31
    assert calls > 1
    np.testing.assert_array_equal(chunked.plan.path, whole.path)
    assert chunked.plan.checks == whole.checks


def test_a_goal_inside_an_obstacle_fails(ur10):
    goal = ur10.forward(HOME + 0.3).tool_position
    obstacles = [Ellipsoid.sphere(goal, 0.12)]
    planner = DetourPlanner(FreeSpace(ur10, obstacles), HOME, goal, seed=0)
    plan, checks = plan_all(planner)
    assert plan is None and planner.failed and planner.done
    assert 'goal' in planner.reason
    # The IK attempts within pi of the start, the same within the limits, and the repair.
    assert checks < 200


def test_the_budget_ends_the_search(ur10):
    q_start, goal, obstacles = blocked_scene(ur10, np.random.default_rng(2), HOME)
    planner = DetourPlanner(FreeSpace(ur10, obstacles), q_start, goal, seed=2, max_checks=40)
    plan, checks = plan_all(planner)
    assert plan is None and planner.failed
    assert 'checks' in planner.reason
    assert checks == 40


def test_works_on_the_panda():
    panda = RobotModel('panda')
    rest = np.array(panda.description.rest)
    q_start, goal, obstacles = blocked_scene(panda, np.random.default_rng(11), rest)
    planner = DetourPlanner(FreeSpace(panda, obstacles), q_start, goal, seed=0)
    plan, _ = plan_all(planner)
    assert_valid(plan, panda, obstacles, q_start, goal)
    assert plan.path.shape[1] == 7


def test_bad_input_is_refused(ur10):
    space = FreeSpace(ur10, [])
    with pytest.raises(ValueError):
        DetourPlanner(space, HOME[:5], [0.5, 0.0, 0.5])
    with pytest.raises(ValueError):
        DetourPlanner(space, HOME, [0.5, 0.0])
    with pytest.raises(ValueError):
        DetourPlanner(space, HOME, [0.5, 0.0, 0.5], max_checks=0)


#: Two class-A misses of bench/results/sweep_goals.md, as ``scenes.generate_scene(29, i)`` draws
#: them (commit a29691d; copied so that a change of the generator leaves the test as it
#: is): the goal, the obstacles, and the configuration the arm ends in at 12 s, a link held
#: 2 cm from a static obstacle (the last q of ``bench/goals_misses.py --seed 29 --out DIR i``).
MISSES = {
    6: (
        (0.01479, 0.74228, 0.64452),
        (SceneObstacle((-0.3962, 0.2355, -0.0637), (0.112, 0.2675, 0.28),
                       (0.588118, -0.530664, -0.603766, 0.089328)),
         SceneObstacle((1.1195, -1.1781, 0.9507), (0.1204, 0.1204, 0.1204),
                       velocity=(-0.2991, 0.3455, -0.1176))),
        [-4.4388712463905655, -1.1936029120154508, 1.102719848551569, 0.3796201935623071,
         -3.0397453643865666, -0.3610757393042751]),
    232: (
        (-0.77615, 0.20348, 0.89974),
        (SceneObstacle((-0.6004, 0.0116, 0.0836), (0.1562, 0.1562, 0.1562),
                       velocity=(0.06, -0.0587, 0.1364)),
         SceneObstacle((-0.4273, -0.0749, 0.628), (0.0682, 0.2814, 0.0579),
                       (-0.030249, -0.30531, 0.926307, 0.218693)),
         SceneObstacle((0.0147, -0.7682, 0.2479), (0.0532, 0.2649, 0.0656),
                       (0.224155, -0.316113, -0.55147, 0.738721)),
         SceneObstacle((-0.2748, 0.2201, 0.1717), (0.0848, 0.0708, 0.1116),
                       (-0.241947, -0.427378, -0.363419, 0.791667),
                       velocity=(-0.0108, -0.1181, 0.1085)),
         SceneObstacle((-0.2748, -0.2956, 0.1474), (0.1091, 0.1091, 0.1091),
                       velocity=(0.0937, -0.0157, 0.1346))),
        [-3.830261580314112, -1.5020955218844896, 0.9714990393294376, -0.5885524075798698,
         6.031134181483349, 1.04423]),
}


@pytest.mark.parametrize('index', sorted(MISSES))
def test_plans_out_of_a_sweep_miss(ur10, index):
    """From inside the margins: the way out never goes deeper into them than the start."""
    goal, scene_obstacles, blocked = MISSES[index]
    end = 12.0
    obstacles = [Ellipsoid(center=o.at(end).center, semi_axes=o.at(end).semi_axes,
                           rotation=o.at(end).rotation, velocity=o.velocity)
                 for o in scene_obstacles]
    q_start = np.array(blocked)
    space = FreeSpace(ur10, obstacles)
    start = space.clearances(q_start)
    assert -0.031 < start.obstacles < 0.0
    planner = DetourPlanner(space, q_start, np.array(goal), seed=0)
    plan, _ = plan_all(planner)
    assert_valid(plan, ur10, obstacles, q_start, np.array(goal))
    start_level = np.minimum([start.obstacles, start.environment, start.self_collision], 0.0)
    # Never deeper into a margin than the start (or the goal configuration) is.
    goal_clearances = space.clearances(plan.goal_q)
    goal_level = np.minimum([goal_clearances.obstacles, goal_clearances.environment,
                             goal_clearances.self_collision], 0.0)
    assert np.all(plan.levels >= np.minimum(start_level, goal_level) - 1e-12)
