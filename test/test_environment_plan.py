"""The environment rows' fast path: the task's kept layout and the compiled near test.

``EnvironmentAvoidanceTask`` keeps its rows' layout between ticks and searches the pairs
excluded from rows only when some pair is near (``environment_avoidance._closest_control_rows``);
these tests check that it gives the rows of ``environment_avoidance`` (which builds everything
afresh) bit for bit, and the distances of ``shape_distance.closest_rows`` whenever they are read.
"""

from hqp_controller.controller_kernels import near_pairs
from hqp_controller.robot import RobotModel
from hqp_controller.shape_distance import closest_rows
from hqp_controller.tasks.base import TickState
from hqp_controller.tasks.braking import braking_of
from hqp_controller.tasks.environment_avoidance import _closest_control_rows
from hqp_controller.tasks.environment_avoidance import environment_avoidance
from hqp_controller.tasks.environment_avoidance import EnvironmentAvoidanceTask
import numpy as np
import pytest

SEED = 20261218


def _state(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> TickState:
    return TickState(robot, robot.forward(q), qd, None, (), 0.0, 0.01, 0.2)


def _configurations(robot: RobotModel, count: int) -> list:
    """Seeded joint positions within the limits (+-pi where unlimited) and previous commands."""
    rng = np.random.default_rng(SEED)
    low = np.maximum(robot.q_min, -np.pi)
    high = np.minimum(robot.q_max, np.pi)
    return [(rng.uniform(low, high), rng.uniform(-0.5, 0.5) * robot.qd_max)
            for _ in range(count)]


@pytest.mark.parametrize('braking', [False, True])
def test_the_task_gives_the_rows_built_afresh_across_robots(braking: bool) -> None:
    robots = [RobotModel('ur10'), RobotModel('panda')]
    task = EnvironmentAvoidanceTask(exclude='robot', braking=braking)
    near_ticks = 0
    for tick, (q_ur10, qd_ur10) in enumerate(_configurations(robots[0], 120)):
        robot = robots[(tick // 10) % 2]  # the layout must follow a change of robot
        q, qd = (q_ur10, qd_ur10) if robot is robots[0] else _configurations(robot, 1 + tick)[-1]
        state = _state(robot, q, qd)
        rows = task.rows(state)
        exclude = {}
        for shape, capsule in robot.description.environment_excluded:
            exclude.setdefault(shape, []).append(capsule)
        expected, sources = environment_avoidance(
            state.kinematics, task.environment, 0.2, 0.01, exclude=exclude,
            capsule_names=('tool0',) + tuple(robot.segment_names),
            braking=braking_of(state, task.params, 0.02))
        np.testing.assert_array_equal(rows.A, expected.A)
        np.testing.assert_array_equal(rows.lower, expected.lower)
        np.testing.assert_array_equal(rows.upper, expected.upper)
        assert task.sources == sources
        near_ticks += int(np.isfinite(rows.lower).any())
    # Both paths were taken: some ticks with a row on, some with none.
    assert 0 < near_ticks < 120


def test_the_compiled_near_test_reads_the_distances_of_closest_rows() -> None:
    robot = RobotModel('ur10')
    task = EnvironmentAvoidanceTask(exclude='robot', braking=False)
    kinds, params = task.environment.kernel_arrays()
    checked = {False: 0, True: 0}
    for q, qd in _configurations(robot, 200):
        state = _state(robot, q, qd)
        kin = state.kinematics
        plan = task._plan_of(state, kin, 0.02)
        first, last = plan.span
        links = slice(max(first, 1), last)
        starts = np.concatenate((kin.capsule_starts[first:last], kin.capsule_starts[links],
                                 kin.capsule_ends[links]))
        ends = np.concatenate((kin.capsule_ends[first:last], kin.capsule_starts[links],
                               kin.capsule_ends[links]))
        full = closest_rows(starts, ends, kinds, params, plan.margins + 0.1)
        out, near = _closest_control_rows(kin.capsule_starts, kin.capsule_ends, first, last,
                                          kinds, params, plan.margins, 0.1, plan.skipped_flat)
        assert near == near_pairs(full, plan.margins, 0.1, plan.skipped_flat)
        if near:
            # Read by the rows: every pair's, the excluded ones' included.
            np.testing.assert_array_equal(out, full)
        else:
            kept = ~plan.skipped_flat
            np.testing.assert_array_equal(out[kept], full[kept])
        checked[bool(near)] += 1
    assert checked[False] and checked[True]
