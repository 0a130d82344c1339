"""``hqp-dmp run`` on scenarios nobody should write: a clear line, exit status 2, no traceback.

Each scenario is the shipped ``avoid_vortex`` with one thing wrong: a node parameter of the wrong
type, out of range or unknown to the node (rclpy would drop it silently), a stack that does not
exist, a demonstration file that is empty, has one row, NaN or times that go back, or a file
that is not YAML text at all. ``report`` and ``replay`` refuse limits and rates that are not
finite, and ``replay --loop`` over nothing to play ends instead of spinning a core.
"""

import math
import os
import subprocess
import sys
from typing import Any

from conftest import ROOT
from hqp_dmp import replay, report, run
from hqp_dmp.scenario import Scenario, ScenarioError
from hqp_dmp_ros import recorder
import pytest
import yaml

pytestmark = pytest.mark.ros

BASE = os.path.join(ROOT, 'config', 'scenarios', 'avoid_vortex.yaml')
CSV_HEAD = 't,x,y,z\n'
#: 150 samples of a line: fewer than two per basis function of the scenario's 100.
SPARSE = CSV_HEAD + ''.join(f'{k / 150},{0.5 + k / 1000},0.5,-0.4\n' for k in range(150))


def _scenario(tmp_path: Any, change: dict[str, Any], csv: str | None = None) -> str:
    with open(BASE, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    if csv is not None:
        path = os.path.join(tmp_path, 'demo.csv')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(csv)
        data['dmp'].update({'demo': 'csv', 'demo_path': path})
    for section, values in change.items():
        if isinstance(values, dict):
            data.setdefault(section, {})
            for key, value in values.items():
                if isinstance(value, dict):
                    data[section].setdefault(key, {}).update(value)
                else:
                    data[section][key] = value
        else:
            data[section] = values
    path = os.path.join(tmp_path, 'bad.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(data, stream)
    return path


@pytest.mark.parametrize('change, csv, reason', [
    ({'stack': 'no_such_stack'}, None, 'no stack preset'),
    ({'dmp': {'tau': -3.0}}, None, 'tau'),
    ({'dmp': {'tau': 'ten'}}, None, 'tau'),
    ({'sim': {'mode': 'teleport'}}, None, 'mode must be one of'),
    ({'parameters': {'controller': {'state_timout': 0.1}}}, None,
     "['state_timout'] are not parameters of the controller node"),
    ({'parameters': {'controller': {'state_timeout': 5}}}, None, 'state_timeout'),
    ({}, CSV_HEAD, 'no samples'),
    ({}, CSV_HEAD + '0,0.5,0.5,-0.4\n', 'at least 3 samples'),
    ({}, CSV_HEAD + '0,0.5,0.5,-0.4\n0.5,nan,0.5,-0.4\n1,0.6,0.5,-0.4\n', 'finite'),
    ({}, CSV_HEAD + '0,0.5,0.5,-0.4\n1,0.55,0.5,-0.4\n0.5,0.6,0.5,-0.4\n2,0.6,0.5,-0.4\n',
     'strictly increasing'),
    ({}, SPARSE, 'fewer than 2 per basis function'),
])
def test_a_scenario_the_nodes_refuse_exits_2_with_the_reason(
        tmp_path: Any, capsys: Any, change: dict, csv: str | None, reason: str) -> None:
    path = _scenario(str(tmp_path), change, csv)
    code = run.main([path, '--no-record', '--duration', '0.1'])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.startswith('hqp-dmp run: ')]
    assert len(lines) == 1 and path in lines[0] and reason in lines[0], err


@pytest.mark.parametrize('content', [b'\x00\xff\xfe not text', b'name: x\nduration: [1\n'])
def test_a_scenario_file_that_is_not_yaml_text_exits_2(tmp_path: Any, capsys: Any,
                                                       content: bytes) -> None:
    path = os.path.join(str(tmp_path), 'junk.yaml')
    with open(path, 'wb') as stream:
        stream.write(content)
    assert run.main([path, '--no-record']) == 2
    assert 'not valid YAML' in capsys.readouterr().err


@pytest.mark.parametrize('option, value', [('--safety-distance', 'nan'),
                                           ('--safety-distance', '-1'),
                                           ('--accel-limit', 'inf'), ('--accel-limit', '0')])
def test_report_refuses_a_limit_that_is_not_a_positive_number(capsys: Any, option: str,
                                                              value: str) -> None:
    assert report.main(['/no/such/run.mcap', option, value]) == 2
    assert f'{option} must be a finite number' in capsys.readouterr().err


@pytest.mark.parametrize('options', [['--loop'], ['--loop', '--clock', '50']])
def test_replay_of_a_recording_with_nothing_to_play_does_not_loop_forever(
        tmp_path: Any, options: list[str]) -> None:
    path = os.path.join(str(tmp_path), 'empty.mcap')
    open(path, 'wb').close()
    done = subprocess.run([sys.executable, '-m', 'hqp_dmp.cli', 'replay', path, *options],
                          capture_output=True, text=True, timeout=120.0, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert 'no message to replay: not looping' in done.stderr
    assert 'Traceback' not in done.stderr


@pytest.mark.parametrize('clock', [math.nan, math.inf, -1.0])
def test_replay_refuses_a_clock_rate_that_is_not_finite(tmp_path: Any, clock: float) -> None:
    path = os.path.join(str(tmp_path), 'empty.mcap')
    open(path, 'wb').close()
    with pytest.raises(ValueError, match='clock rate must be finite'):
        replay.Player(path, replay.PlayOptions(clock_hz=clock))


@pytest.mark.parametrize('command, argv, reason', [
    ('record', ['--ros-args', '--params-file', '/no/such/params.yaml'], 'params file'),
    ('replay', ['x.mcap', '--ros-args', '--params-file', '/no/such/params.yaml'], 'params file'),
    ('record', ['--chunk-size', '-5'], 'chunk_size'),
])
def test_record_and_replay_refuse_bad_ros_arguments_and_parameters(
        tmp_path: Any, capsys: Any, command: str, argv: list[str], reason: str) -> None:
    module = recorder if command == 'record' else replay
    if command == 'record':
        argv = ['--output', os.path.join(str(tmp_path), 'bag')] + argv
    assert module.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'hqp-dmp {command}: ') and reason in err, err


def test_a_number_yaml_reads_as_text_is_named_with_the_way_to_write_it(tmp_path: Any) -> None:
    path = os.path.join(str(tmp_path), 'exponent.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('duration: 1e1\n')
    with pytest.raises(ScenarioError, match=r"got '1e1' \(YAML reads it as text.*1\.0e\+3"):
        Scenario.load(path)
