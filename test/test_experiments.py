"""The thesis's experiments (issue 8): scenario files, the extra metrics, and acceptance runs.

The fast subset runs in ``make test``: the measurement helpers on hand-made series, every
scenario file's frame and start, and four scenarios end to end through ``hqp-dmp run``'s code
path (``workspace_limit`` shortened to the border ride, ``goal_on_obstacle``, ``concave`` stuck
and ``concave_stream`` escaped), about a minute in all. The long ones (scenarios 3-7, 6p, 7p
and 9, 12-16 s of sim time each) run under ``make experiments`` (``hqp-dmp experiments`` checks
the same acceptance rules, and the §6.3.3-vs-§6.3.1 comparison, and exits non-zero on a
failure), or here when selected with ``HQP_DMP_EXPERIMENTS=1 pytest test/test_experiments.py``.
"""

import glob
import os

from hqp_dmp import experiment_metrics as em
from hqp_dmp import experiments as ex
from hqp_dmp.recorded_run import Run
from hqp_dmp.scenario import node_parameters, resolve, Scenario
import numpy as np
import pytest
from ur10_sim_bridge.sim import UR10Sim

SCENARIO_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                            'config', 'scenarios')
LONG = [e.name for e in ex.SCENARIOS
        if e.name not in ('workspace_limit', 'goal_on_obstacle', 'concave', 'concave_stream')]
long_runs = pytest.mark.skipif(os.environ.get('HQP_DMP_EXPERIMENTS') != '1',
                               reason='long: make experiments, or HQP_DMP_EXPERIMENTS=1')


def _run(ee: list[list[float]], dt: float = 0.1) -> Run:
    points = np.array(ee, dtype=float)
    return Run(path='', ee=points, ee_t=np.arange(len(points)) * dt)


def test_rising_edges_count_activations_not_samples():
    assert em.rising_edges([]) == 0
    assert em.rising_edges([True, True, False, True, False, False, True]) == 3
    assert em.rising_edges([False] * 5) == 0


def test_avoidance_activations_from_status():
    status = [{'active_collision_avoidance': n, 'active_fields': f,
               'rows_obstacle_avoidance': '3'}
              for n, f in [('0', ''), ('2', ''), ('1', 'stream'), ('0', 'stream'), ('0', ''),
                           ('1', ''), ('0', 'stream')]]
    assert em.avoidance_activations(status) == (2, 2)
    plain = [{'rows_tracking': '3'}] * 4
    assert em.avoidance_activations(plain) == (None, None)


def test_time_to_goal_is_the_last_entry_into_the_tolerance():
    run = _run([[1.0, 0, 0], [0.005, 0, 0], [0.02, 0, 0], [0.009, 0, 0], [0.001, 0, 0]])
    assert em.time_to_goal(run, np.zeros(3), 0.01) == pytest.approx(0.3)
    assert em.time_to_goal(_run([[0.0, 0, 0], [0.5, 0, 0]]), np.zeros(3), 0.01) is None


def test_final_displacement_and_box():
    run = _run([[0, 0, 0]] * 20 + [[0, 0, 0.003 * i] for i in range(11)])
    assert em.final_displacement(run, window=1.0) == pytest.approx(0.03)
    assert em.box_excess(run, [-1, -1, -1], [1, 1, 0.01]) == pytest.approx(0.02)
    assert em.box_excess(run, [-1, -1, -1], [1, 1, 1]) < 0.0
    assert em.box_border_distance([0.2, 0.0, -0.05], [-1, -1, -1], [1, 1, 0.0]) == \
        pytest.approx(0.05)


def test_dmp_path_without_obstacle_goes_from_start_to_goal():
    scenario = Scenario.load(resolve('avoid_vortex'))
    start, goal = np.array([0.53, 0.57, -0.47]), scenario.goals[0].position
    path = em.dmp_nominal_path(node_parameters(scenario, 'dmp_generator'), start, goal)
    np.testing.assert_allclose(path[0], start, atol=1e-9)
    assert np.linalg.norm(path[-1] - goal) < 0.01
    # The learned arc of Table 6.1 bulges towards +y (u_y = 0.5 m), not straight to the goal.
    assert path[:, 1].max() > start[1] + 0.4


def test_every_scenario_file_is_an_experiment_with_a_frame_and_a_clear_start():
    files = {os.path.splitext(os.path.basename(p))[0]
             for p in glob.glob(os.path.join(SCENARIO_DIR, '*.yaml'))}
    assert {e.name for e in ex.SCENARIOS} <= files
    for entry in ex.SCENARIOS:
        scenario = Scenario.load(resolve(entry.name))
        assert 'base_link' in scenario.frame and 'pedestal' in scenario.frame, entry.name
        assert scenario.expect.get('contacts') == 0 or scenario.expect.get('contacts_expected')
        sim = UR10Sim(mode='kinematic', q0=node_parameters(scenario, 'sim_bridge')['initial_q'])
        sim.set_obstacles(scenario.obstacles_at(0.0))
        assert sim.clearance() > 0.05, entry.name


def test_acceptance_rules_on_measured_numbers():
    def outcome(name: str, contacts: int, clearance: float, error: float) -> ex.Outcome:
        metrics = {'contact_samples': contacts, 'min_clearance_m': clearance,
                   'max_velocity_ratio': [0.5] * 6, 'sim_goal_error_m': error}
        summary = {'stalled': False, 'contact_steps': contacts, 'safe_exits': 0,
                   'max_command_ratio': [0.5] * 6}
        return ex.Outcome(ex.BY_NAME[name], Scenario.load(resolve(name)), summary, metrics,
                          _run([[0.0, 0.0, 0.0]]))

    assert ex.check(outcome('avoid_in_stack', 0, 0.03, 0.001)) == []
    assert len(ex.check(outcome('avoid_in_stack', 3, -0.01, 0.02))) == 3
    # The printed §6.3.2 set-up must show its contact; without one the run is not what it claims.
    assert ex.check(outcome('avoid_in_dmp_plain', 5, -0.09, 0.001)) == []
    assert ex.check(outcome('avoid_in_dmp_plain', 0, 0.05, 0.001)) != []


def test_unknown_scenario_is_refused(capsys):
    assert ex.main(['no_such_scenario', '--no-write']) == 2
    assert 'unknown scenarios' in capsys.readouterr().err


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Run the fast subset once, sequentially, like ``hqp-dmp experiments`` does."""
    out = str(tmp_path_factory.mktemp('experiments'))
    durations = {'workspace_limit': 8.0}
    return {name: ex.run_one(ex.BY_NAME[name], out, durations.get(name))
            for name in ('workspace_limit', 'goal_on_obstacle', 'concave', 'concave_stream')}


def test_workspace_limit_stops_at_the_border(runs):
    outcome = runs['workspace_limit']
    assert outcome.passed, outcome.failures
    z = outcome.run.ee[:, 2]
    # The arc climbs to z = 0.47 m; tool0 rides the border z = 0 instead of following it.
    assert z.max() <= 0.005
    assert z[-1] > -0.01
    # Without the box tool0 would follow the DMP's path, which leaves it by over 0.4 m; the DMP,
    # restarted from the measured tool0, keeps pulling it up against the border.
    nominal = em.dmp_nominal_path(node_parameters(outcome.scenario, 'dmp_generator'),
                                  outcome.run.ee[0], outcome.scenario.goals[0].position)
    assert nominal[:, 2].max() > 0.4
    assert outcome.run.target[-1, 2] > z[-1]


def test_goal_on_obstacle_stops_at_the_surface_within_the_bounds(runs):
    outcome = runs['goal_on_obstacle']
    assert outcome.passed, outcome.failures
    m = outcome.metrics
    assert m['contact_samples'] == 0 and m['min_clearance_m'] > 0.0
    assert 0.15 < m['sim_goal_error_m'] < 0.25
    assert max(outcome.summary['max_command_ratio']) <= 1.0 + 1e-6
    assert m['constraint_activations'] >= 1


def test_concave_stuck_with_avoidance_and_escaped_with_the_stream(runs):
    stuck, stream = runs['concave'], runs['concave_stream']
    assert stuck.passed, stuck.failures
    assert stream.passed, stream.failures
    assert stuck.metrics['sim_goal_error_m'] > 0.5
    assert stuck.metrics['final_displacement_m'] < 0.01
    assert stream.metrics['sim_goal_error_m'] < 0.01
    assert stream.metrics['field_activations'] >= 1
    claims = ex.compare({'concave': stuck, 'concave_stream': stream})
    assert claims and all(c.holds for c in claims)


@long_runs
@pytest.mark.parametrize('name', LONG)
def test_long_experiment_passes(name, tmp_path):
    outcome = ex.run_one(ex.BY_NAME[name], str(tmp_path))
    assert outcome.passed, outcome.failures
