"""FreeSpace: clearances with margins, the environment, exclusions, swept obstacles, segments.

Real Pinocchio kinematics and MuJoCo hulls; the hand computations use the UR10's home posture,
where the forearm capsule lies along x at a height of 0.7393 m.
"""

from hqp_controller import environment
from hqp_controller.environment import Box, Environment
from hqp_controller.free_space import FreeSpace
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
import numpy as np
import pytest

#: Shoulder up, elbow at a right angle: the forearm from (0, 0.049, 0.739) to (0.572, ...).
HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
FOREARM_RADIUS = 0.089
#: The forearm axis at HOME: y and z, and its x range.
AXIS_Y, AXIS_Z, AXIS_X = 0.04904, 0.7393, (0.0, 0.5723)
NO_SHAPES = Environment(())


@pytest.fixture(scope='module')
def robot() -> RobotModel:
    return RobotModel()


def test_home_forearm_where_the_hand_computations_assume(robot):
    kinematics = robot.forward(HOME)
    start, end = kinematics.segment_starts[1], kinematics.segment_ends[1]
    np.testing.assert_allclose(start, [AXIS_X[0], AXIS_Y, AXIS_Z], atol=1e-4)
    np.testing.assert_allclose(end, [AXIS_X[1], AXIS_Y, AXIS_Z], atol=1e-4)
    assert kinematics.segment_radii[1] == FOREARM_RADIUS


def test_clearance_is_the_capsule_sphere_distance_less_the_margin(robot):
    # 0.25 m above the forearm's middle: every other capsule is farther (upper arm 0.43 m).
    sphere = Ellipsoid.sphere([0.3, AXIS_Y, AXIS_Z + 0.25], 0.1)
    space = FreeSpace(robot, [sphere], environment=NO_SHAPES, obstacle_margin=0.05)
    clearances = space.clearances(HOME)
    assert clearances.obstacles == pytest.approx(0.25 - FOREARM_RADIUS - 0.1 - 0.05, abs=1e-6)
    assert clearances.environment == np.inf
    assert space.clearance(HOME) == pytest.approx(clearances.least, abs=1e-12)
    assert space.checks == 2


def test_an_ellipsoid_is_measured_exactly_not_by_its_bounding_sphere(robot):
    # Flat (0.05 m thick) and wide: its bounding sphere (0.3 m) would reach through the forearm.
    flat = Ellipsoid(center=[0.3, AXIS_Y, AXIS_Z + 0.2], semi_axes=[0.3, 0.3, 0.05])
    clearances = FreeSpace(robot, [flat], environment=NO_SHAPES).clearances(HOME)
    assert clearances.obstacles == pytest.approx(0.2 - 0.05 - FOREARM_RADIUS - 0.05, abs=1e-6)


def test_a_capsule_through_a_sphere_is_not_free(robot):
    through = Ellipsoid.sphere([0.3, AXIS_Y, AXIS_Z], 0.1)
    space = FreeSpace(robot, [through], environment=NO_SHAPES)
    assert space.clearance(HOME) == pytest.approx(-0.1 - FOREARM_RADIUS - 0.05, abs=1e-6)
    assert not space.free(HOME)
    assert FreeSpace(robot, [], environment=NO_SHAPES).free(HOME)


def test_an_obstacles_own_margin_adds_to_the_planners(robot):
    sphere = Ellipsoid(center=[0.3, AXIS_Y, AXIS_Z + 0.25], semi_axes=np.full(3, 0.1),
                       margin=0.03)
    clearances = FreeSpace(robot, [sphere], environment=NO_SHAPES).clearances(HOME)
    assert clearances.obstacles == pytest.approx(0.25 - FOREARM_RADIUS - 0.1 - 0.08, abs=1e-6)


def test_the_environment_counts(robot):
    # A box 0.2 m below the forearm (x 0.3-0.5): the forearm is its nearest capsule.
    table = Box('table', (0.3, -0.1, AXIS_Z - 0.4), (0.5, 0.2, AXIS_Z - 0.2))
    space = FreeSpace(robot, [], environment=Environment((table,)), environment_margin=0.04)
    clearances = space.clearances(HOME)
    assert clearances.environment == pytest.approx(0.2 - FOREARM_RADIUS - 0.04, abs=1e-6)
    assert clearances.obstacles == np.inf
    # The pedestal of config/environment.yaml: shoulder lift down, the wrist beside the column.
    into_pedestal = np.array([-1.268, 1.519, 1.396, -1.767, 2.073, 0.991])
    pedestal = FreeSpace(robot, [])
    assert pedestal.clearances(into_pedestal).environment < -0.05
    assert not pedestal.free(into_pedestal)
    assert FreeSpace(robot, [], environment=NO_SHAPES).free(into_pedestal)


def test_excluded_environment_pairs_are_not_counted(robot):
    rest = np.array(robot.description.rest)
    space = FreeSpace(robot, [], environment_margin=0.04)
    kinematics = robot.forward(rest)
    pedestal = space.environment.shape('pedestal')
    _, distances, _ = environment.segment_distances(pedestal, kinematics.segment_starts,
                                                    kinematics.segment_ends)
    upper_arm = robot.segment_names.index('upper_arm')
    assert ('pedestal', 'upper_arm') in robot.description.environment_excluded
    # The upper arm's capsule is within the margin of the pedestal, but the pair has no row.
    assert distances[upper_arm] - kinematics.segment_radii[upper_arm] - 0.04 < 0.0
    assert space.clearances(rest).environment > 0.0
    assert space.free(rest)


def test_a_moving_obstacle_counts_as_its_swept_sphere(robot):
    # At x = 0 (above the forearm's start) now, 0.6 m/s along x: over 1 s, the sphere about
    # x = 0.3 of radius 0.1 + 0.3 m.
    moving = Ellipsoid.sphere([0.0, AXIS_Y, AXIS_Z + 0.25], 0.1, velocity=[0.6, 0.0, 0.0])
    swept = FreeSpace(robot, [moving], environment=NO_SHAPES, horizon=1.0)
    assert swept.clearances(HOME).obstacles == pytest.approx(
        0.25 - FOREARM_RADIUS - 0.4 - 0.05, abs=1e-6)
    assert not swept.free(HOME)
    now = FreeSpace(robot, [moving], environment=NO_SHAPES, horizon=0.0)
    assert now.clearances(HOME).obstacles == pytest.approx(
        0.25 - FOREARM_RADIUS - 0.1 - 0.05, abs=1e-6)


def test_segment_free_finds_an_obstacle_between_free_ends(robot):
    qa, qb = HOME.copy(), HOME.copy()
    qa[0], qb[0] = -0.9, 0.9
    sphere = Ellipsoid.sphere([0.4, AXIS_Y, AXIS_Z], 0.05)
    space = FreeSpace(robot, [sphere], environment=NO_SHAPES)
    assert space.free(qa) and space.free(qb)
    assert not space.free(HOME)
    assert not space.segment_free(qa, qb)
    assert not space.segment_free(qb, qa)
    assert FreeSpace(robot, [], environment=NO_SHAPES).segment_free(qa, qb)
    with pytest.raises(ValueError):
        space.segment_free(qa, qb, resolution=0.0)


def test_segment_free_is_the_grid_check_with_fewer_evaluations(robot):
    """Certified skips never pass a grid sample below the threshold (seeded property)."""
    rng = np.random.default_rng(5)
    obstacles = [Ellipsoid.sphere(rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.0]),
                                  rng.uniform(0.1, 0.2)) for _ in range(3)]
    space = FreeSpace(robot, obstacles, self_margin=0.0)
    agreed = skipped = 0
    for _ in range(30):
        qa = HOME + rng.uniform(-1.0, 1.0, 6)
        qb = qa + rng.uniform(-0.8, 0.8, 6)
        grid = int(np.ceil(np.abs(qb - qa).max() / 0.05))
        samples = [space.clearance(qa + k / grid * (qb - qa)) >= 0.0 for k in range(grid + 1)]
        before = space.checks
        free = space.segment_free(qa, qb)
        assert free == all(samples)
        assert free == space.segment_free(qb, qa)
        agreed += 1
        if free and space.checks - before < grid + 1:
            skipped += 1
    assert agreed == 30
    assert skipped > 0


def test_per_kind_thresholds(robot):
    through = Ellipsoid.sphere([0.3, AXIS_Y, AXIS_Z], 0.1)
    space = FreeSpace(robot, [through], environment=NO_SHAPES)
    inside = space.clearances(HOME).obstacles
    assert not space.segment_free(HOME, HOME)
    assert space.segment_free(HOME, HOME, threshold=(inside, 0.0, 0.0))
    assert not space.segment_free(HOME, HOME, threshold=(inside + 1e-3, 0.0, 0.0))


def test_bad_margins_are_refused(robot):
    with pytest.raises(ValueError):
        FreeSpace(robot, [], obstacle_margin=-0.01)
    with pytest.raises(ValueError):
        FreeSpace(robot, [], horizon=float('nan'))
