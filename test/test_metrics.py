"""``run``'s summary and ``report`` give the same metric, with the same definition, for a run."""

import json
import os

from dmp_generator import mcap_reader
from hqp_dmp import metrics
from hqp_dmp import recorded_run, report, run_metrics, run_plots
from hqp_dmp.run import format_summary
from hqp_dmp.run import main as run_main
import pytest
import yaml


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp('metrics') / 'avoid_vortex')
    assert run_main(['avoid_vortex', '--out', out, '--duration', '1.5']) == 0
    with open(os.path.join(out, 'summary.json'), encoding='utf-8') as stream:
        return out, json.load(stream)


def test_goal_error_is_one_number(short_run, capsys):
    out, summary = short_run
    measured = run_metrics.compute_metrics(out)
    # After 1.5 s the arm is far from the goal and moving fast: any difference in the state or
    # the kinematics used would show.
    assert summary['goal_error_m'] > 0.05
    assert measured['goal_error_m'] == summary['goal_error_m']
    assert measured['min_clearance_m'] == summary['min_clearance_m']
    goal_line = next(line for line in format_summary(summary).splitlines()
                     if 'goal error' in line)
    assert metrics.DEFINITIONS['goal_error_m'] in goal_line
    assert report.main([out, '--no-plots']) == 0
    text = capsys.readouterr().out
    line = next(line for line in text.splitlines() if line.startswith('goal_error_m'))
    assert metrics.DEFINITIONS['goal_error_m'] in line


def test_goal_error_needs_a_state_and_a_goal():
    assert metrics.goal_error(None, [0.0, 0.0, 0.0]) is None
    assert metrics.goal_error([0.0] * 6, None) is None
    tool0 = metrics.tool0_position([0.0] * 6)
    assert metrics.goal_error([0.0] * 6, tool0 + [0.0, 0.3, 0.4]) == pytest.approx(0.5)
    assert metrics.min_clearance([]) is None
    assert metrics.min_clearance([0.3, 0.1, 0.2]) == 0.1


def test_the_bag_describes_its_run(short_run):
    out, _ = short_run
    with open(os.path.join(out, 'metadata.yaml'), encoding='utf-8') as stream:
        custom = yaml.safe_load(stream)['rosbag2_bagfile_information']['custom_data']
    assert custom['scenario'] == 'avoid_vortex'
    with open(custom['scenario_file'], encoding='utf-8') as stream:
        assert custom['scenario_yaml'] == stream.read()
    commit = custom['git_commit'].removesuffix('-dirty')
    assert len(commit) == 40 and int(commit, 16) >= 0
    parameters = json.loads(custom['parameters'])
    assert parameters['sim_bridge']['lockstep'] is True and 'controller' in parameters
    assert mcap_reader.metadata(out + '/avoid_vortex_0.mcap')['hqp_dmp']['scenario'] == (
        'avoid_vortex')
    assert run_plots.plot_title(recorded_run.load_run(out)).startswith('avoid_vortex \u2014 ')
