"""The per-cycle shortcuts of the lockstep path give what the plain code gave.

The status percentiles without numpy, the cached joint order of ``/joint_states`` and the
scenario user's velocity key are each compared with what they replace.
"""

from hqp_dmp.run import ScenarioUser
from hqp_dmp.scenario import resolve, Scenario
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_status import percentile
import numpy as np
import pytest
from sensor_msgs.msg import JointState

NAMES = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
         'wrist_2_joint', 'wrist_3_joint']


def test_status_percentiles_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(17)
    for trial in range(3000):
        size = int(rng.integers(1, 60))
        samples = (rng.integers(0, 6, size).astype(float) if trial % 3 == 0
                   else rng.uniform(0.0, 2000.0, size))
        ordered = sorted(samples.tolist())
        for q in (50.0, 99.0, 0.0, 100.0, 12.5):
            assert percentile(ordered, q) == float(np.percentile(samples, q))
    assert np.isnan(percentile([], 50.0))


def test_joint_order_is_cached_per_name_list_and_errors_are_raised_every_time() -> None:
    order = [3, 0, 5, 1, 4, 2]
    msg = JointState(name=[NAMES[i] for i in order], position=[float(i) for i in order],
                     velocity=[-float(i) for i in order])
    for _ in range(2):
        q, qdot = conversions.joint_state_to_arrays(msg, NAMES)
        np.testing.assert_array_equal(q, np.arange(6.0))
        np.testing.assert_array_equal(qdot, -np.arange(6.0))
        # Callers own what they get: changing it leaves the next read as it was.
        q[:] = 99.0
    repeated = JointState(name=NAMES[:5] + [NAMES[0]], position=[0.0] * 6)
    missing = JointState(name=NAMES[:5], position=[0.0] * 5)
    for _ in range(2):
        with pytest.raises(ValueError, match='repeats'):
            conversions.joint_state_to_arrays(repeated, NAMES)
        with pytest.raises(ValueError, match='lacks'):
            conversions.joint_state_to_arrays(missing, NAMES)
    msg.position[2] = float('nan')
    with pytest.raises(ValueError, match='not finite'):
        conversions.joint_state_to_arrays(msg, NAMES)


def test_scenario_user_velocity_key_is_that_of_the_evaluated_obstacle() -> None:
    scenario = Scenario.load(resolve('avoid_vortex'))
    obstacle = scenario.obstacles[0]
    moving = Scenario.from_dict({
        'name': 'keys', 'duration': 2.0, 'obstacles': [
            {'name': 'line', 'appear': 0.5, 'center': [0.5, 0.5, 0.2], 'radius': 0.1,
             'velocity': [0.1, -0.2, 0.0]},
            {'name': 'path', 'appear': 0.2, 'center': [0.5, 0.0, 0.2], 'radius': 0.1,
             'moves': [{'t': 1.2, 'center': [0.5, 0.4, 0.2]}]}],
    }).obstacles
    for candidate in (obstacle, *moving):
        for t in np.arange(0.0, 2.0, 0.01):
            if candidate.present(t + 1e-9):
                expected = tuple(candidate.at(t).velocity.tolist())
                assert ScenarioUser.obstacle_velocity(candidate, float(t), {}) == expected
                evaluated = {candidate.marker_id: candidate.at(t)}
                assert ScenarioUser.obstacle_velocity(candidate, float(t), evaluated) == expected
                motion = candidate.motion(float(t))
                # The scenario user's markers take the centre of the motion: at(t)'s, bit for bit.
                assert motion.center.tolist() == candidate.at(t).center.tolist()
                evaluated = {candidate.marker_id: motion}
                assert ScenarioUser.obstacle_velocity(candidate, float(t), evaluated) == expected
