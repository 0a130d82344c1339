"""Parameters nobody meant: every parameter of every node set wrong, at run time and at start.

Each node must refuse a bad value with a reason and keep the one it has, refuse a request that
mixes good and bad values as a whole, refuse what rclpy's own services would die on or take
(an unreadable type, an empty or undeclared name), and keep working. At start, a bad override
ends the executable with one line naming the reason and a non-zero status, not a traceback.
"""

import math
import os
import subprocess
import sys
from typing import Any

from conftest import ROOT
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from ros_graph import RosGraph

pytestmark = pytest.mark.ros

#: Values of every kind, each wrong for most parameters; what a parameter admits is skipped.
BAD_VALUES = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0, -5, True, '', 'x', [1.0],
              [math.nan] * 6, [1.0] * 7, ['a'], [True], None]
#: A run-time parameter per node and a good new value for it.
LIVE = {'controller': ('state_timeout', 0.07), 'dmp_generator': ('feedback_timeout', 0.3),
        'sim_bridge': ('lockstep_kick', 0.7)}


def _nodes(graph: RosGraph) -> dict[str, Any]:
    return {'controller': graph.controller(sim_time=False), 'dmp_generator': graph.dmp(),
            'sim_bridge': graph.sim(lockstep=True)}


def _parameter(name: str, value: object) -> Parameter:
    if value is None:
        return Parameter(name, Parameter.Type.NOT_SET)
    return Parameter(name, value=value)


def _admissible(node: Any, name: str, value: object) -> bool:
    """Whether ``value`` is of the parameter's type and within its range (then not bad)."""
    current = node.get_parameter(name).value
    if value is None or type(value) is not type(current) or isinstance(value, list):
        return False
    if isinstance(value, str):
        return False  # strings are checked by the nodes' choices, not here
    descriptor = node.describe_parameter(name)
    ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
    return all(r.from_value <= value <= r.to_value for r in ranges) and bool(ranges)


def test_every_parameter_of_every_node_refuses_bad_values_and_keeps_its_own(
        graph: RosGraph) -> None:
    nodes = _nodes(graph)
    tried = 0
    for key, node in nodes.items():
        for name in sorted(node._parameters):
            before = node.get_parameter(name).value
            for value in BAD_VALUES:
                if _admissible(node, name, value):
                    continue
                (result,) = node.set_parameters([_parameter(name, value)])
                tried += 1
                assert not result.successful, (key, name, value)
                assert result.reason, (key, name, value)
                assert node.has_parameter(name), (key, name, 'undeclared by a NOT_SET value')
                after = node.get_parameter(name).value
                assert after == before or (isinstance(before, float) and math.isnan(before)
                                           and math.isnan(after)), (key, name, value)
        # A good and a bad value together: refused as a whole, the good one not applied.
        name, good = LIVE[key]
        before = node.get_parameter(name).value
        result = node.set_parameters_atomically([Parameter(name, value=good),
                                                 Parameter(name, value=math.nan)])
        assert not result.successful and node.get_parameter(name).value == before, key
        result = node.set_parameters_atomically([Parameter(name, value=good)])
        assert result.successful and node.get_parameter(name).value == good, key
    assert tried > 1000
    # Every refusal at run time is counted by the controller.
    assert nodes['controller'].counters['refused_parameters'] >= 26


def _request_parameters(name: str) -> list[ParameterMsg]:
    double = ParameterType.PARAMETER_DOUBLE
    return [ParameterMsg(name=name, value=ParameterValue(type=10)),
            ParameterMsg(name=name, value=ParameterValue(type=200)),
            ParameterMsg(name=name, value=ParameterValue(type=double, double_value=math.nan)),
            ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_NOT_SET)),
            ParameterMsg(name=name, value=ParameterValue(
                type=ParameterType.PARAMETER_BYTE_ARRAY, byte_array_value=[b'\x01'])),
            ParameterMsg(name='', value=ParameterValue(type=double, double_value=1.0)),
            ParameterMsg(name='no_such.parameter', value=ParameterValue(type=double,
                                                                        double_value=1.0))]


def test_malformed_mixed_and_nameless_parameter_requests_leave_every_node_serving(
        graph: RosGraph) -> None:
    nodes = _nodes(graph)
    user = graph.user(sim_time=False)

    def call(service: Any, path: str, request: Any) -> Any:
        client = user.create_client(service, path)
        assert client.wait_for_service(timeout_sec=30.0), path
        future = client.call_async(request)
        # A node whose service raises ends this spin with the exception: the test fails here.
        assert graph.spin_until(future.done, 30.0), path
        return future.result()

    for key, node in nodes.items():
        name, good = LIVE[key]
        before = node.get_parameter(name).value
        for bad in _request_parameters(name):
            response = call(SetParameters, f'/{key}/set_parameters',
                            SetParameters.Request(parameters=[bad]))
            (result,) = response.results
            assert not result.successful and result.reason, (key, bad)
            response = call(SetParametersAtomically, f'/{key}/set_parameters_atomically',
                            SetParametersAtomically.Request(parameters=[ParameterMsg(
                                name=name, value=ParameterValue(
                                    type=ParameterType.PARAMETER_DOUBLE, double_value=good)),
                                bad]))
            assert not response.result.successful, (key, bad)
            assert node.get_parameter(name).value == before, (key, bad)
        assert not node.has_parameter(''), f'{key}: an empty name was declared'
        # Still serving: a good request is applied.
        response = call(SetParameters, f'/{key}/set_parameters', SetParameters.Request(
            parameters=[Parameter(name, value=good).to_parameter_msg()]))
        assert response.results[0].successful and node.get_parameter(name).value == good
    counters = nodes['controller'].counters
    assert counters['malformed_parameter_requests'] == 4
    assert counters['unknown_parameters'] == 4


def _start(executable: str, *overrides: str) -> subprocess.CompletedProcess:
    script = os.path.join(os.path.dirname(sys.executable), executable)
    return subprocess.run([script, '--ros-args', *overrides], capture_output=True, text=True,
                          timeout=120.0, cwd=ROOT)


@pytest.mark.parametrize('executable, overrides, reason', [
    ('controller', ['-p', 'rate:=-1.0'], 'rate'),
    ('controller', ['-p', 'state_timeout:=soon'], 'state_timeout'),
    ('controller', ['--params-file', '/no/such/params.yaml'], 'params file'),
    ('dmp_generator', ['-p', 'demo:=csv', '-p', 'demo_path:=/no/such/demo.csv'],
     'no such CSV file'),
    ('sim_bridge', ['-p', 'mode:=teleport'], 'mode must be one of'),
])
def test_a_bad_start_up_override_exits_non_zero_with_one_line_naming_it(
        executable: str, overrides: list[str], reason: str) -> None:
    done = _start(executable, *overrides)
    assert done.returncode != 0
    output = done.stdout + done.stderr
    assert 'Traceback' not in output, output
    lines = [line for line in done.stderr.splitlines() if 'cannot start' in line]
    assert len(lines) == 1 and lines[0].startswith(f'{executable}: '), output
    assert reason in lines[0], lines[0]
