"""Acceptance of issue 18's pose tracking: the pick approach scenario in direct mode, real MuJoCo.

The demonstrated approach (position and "gripper down", config/demos/pick_approach.csv) is
reproduced past a sphere on its path: the orientation error stays under 2 deg and the gripper
never leaves its 10 deg cone, measured from the recording (tool0 by forward kinematics of every
/joint_states sample, against the last /dmp/target).
"""

import math
import os

from dmp_generator.demos import load_csv, load_mcap
from dmp_generator.dmp import DmpParameters
from dmp_generator.quaternion_dmp import QuaternionDmp
from hqp_controller import rotations
from hqp_dmp.pose_metrics import pose_series
from hqp_dmp.run import run
from hqp_dmp.scenario import package_path, resolve, Scenario
import numpy as np
import pytest

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def pick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    scenario = Scenario.load(resolve('pick_approach'))
    out = str(tmp_path_factory.mktemp('pick') / 'pick_approach')
    summary = run(scenario, out_dir=out, direct=True)
    recording = os.path.join(out, 'pick_approach_0.mcap')
    return scenario, summary, pose_series(recording), recording


def test_pick_approach_reaches_the_goal_past_the_sphere_without_contact(pick_run):
    scenario, summary, series, _ = pick_run
    assert summary['contact_steps'] == scenario.expect['contacts'] == 0
    assert summary['goal_error_m'] < scenario.expect['goal_error']
    assert summary['min_clearance_m'] > 0.02
    assert summary['safe_exits'] == 0
    # The sphere is on the demonstrated path: the tool went around it, not through its centre.
    sphere = scenario.obstacles[0].at(0.0)
    closest = np.linalg.norm(series.position - sphere.center, axis=1).min()
    assert closest > sphere.semi_axes[0] + 0.02


def test_pick_approach_orientation_error_and_cone(pick_run):
    scenario, _, series, _ = pick_run
    assert math.degrees(series.orientation_error.max()) < scenario.expect['orientation_error_deg']
    assert math.degrees(series.cone_angle.max()) <= scenario.expect['cone_half_angle_deg']


def test_pick_approach_reproduces_the_demonstrated_orientations(pick_run):
    """The tool's orientations follow the demonstration's, sample by sample, within 1 deg RMS.

    Phase stopping barely acts (the arm keeps up), so the run's time since the goal is the
    demonstration's time.
    """
    scenario, _, series, _ = pick_run
    demo = load_csv(package_path('config', 'demos', 'pick_approach.csv'))
    goal_time = scenario.goals[0].t
    moving = (series.t >= goal_time) & (series.t <= goal_time + demo.duration)
    assert np.count_nonzero(moving) > 500
    index = np.clip(np.searchsorted(demo.times, series.t[moving] - goal_time), 0,
                    len(demo.times) - 1)
    errors = np.array([rotations.angle_between(tool, shown) for tool, shown in
                       zip(series.orientation[moving], demo.orientations[index])])
    assert math.degrees(math.sqrt(np.mean(errors ** 2))) < 1.0


def test_the_recording_is_a_demonstration_with_orientations(pick_run):
    """The run's /hqp/end_effector poses (MCAP PoseStamped) teach a quaternion DMP again."""
    scenario, _, _, recording = pick_run
    demo = load_mcap(recording, '/hqp/end_effector')
    assert demo.orientations is not None and len(demo.orientations) > 500
    moving = demo.times >= scenario.goals[0].t - 0.1
    times, quaternions = demo.times[moving], demo.orientations[moving]
    dmp = QuaternionDmp.learn(times - times[0], quaternions, DmpParameters(n_basis=60))
    t, q, _ = dmp.rollout(quaternions[0], quaternions[-1], dt=0.01)
    index = np.clip(np.searchsorted(times - times[0], t - 1e-9), 0, len(times) - 1)
    errors = np.array([rotations.angle_between(a, b) for a, b in zip(q, quaternions[index])])
    assert math.degrees(math.sqrt(np.mean(errors ** 2))) < 1.0
