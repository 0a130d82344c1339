"""Direct mode and the lockstep executor send the commands of rclpy's executor, bit for bit.

The reference is the DDS lockstep graph; direct mode (``hqp_dmp.direct``) runs the same node
classes on an in-memory bus, and ``LockstepExecutor`` serves the DDS graph from one wait set. The
runs are real: rclpy over Fast DDS, Pinocchio, MuJoCo, MCAP.
"""

import os
import time
from typing import Any

from dmp_generator.mcap_reader import iter_messages
from hqp_dmp.direct import Bus, direct_class, DirectLoop
from hqp_dmp.run import main as run_main, run, ScenarioUser
from hqp_dmp.scenario import resolve, Scenario
from hqp_dmp.sweep import prepare_scene
from hqp_dmp_ros.recorder import GRAPH_TOPICS, import_message, TF_TOPIC
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64, String

# Timings differ from run to run; everything else in a summary must not.
TIMING = ('wall_time_s', 'real_time_factor', 'solve_us_p50', 'solve_us_p99',
          'cycle_wall_ms_p50', 'cycle_wall_ms_p99', 'cpu_time_s', 'node_time_s', 'recording',
          'commands')
# Topics whose recorded messages hold no wall-clock measurement (/hqp/status has solver times).
DETERMINISTIC_TOPICS = ('/joint_states', '/forward_velocity_controller/commands',
                        '/hqp/end_effector', '/dmp/target', '/goal', '/obstacles', '/clock',
                        '/sim/clearance', '/sim/contacts', TF_TOPIC, '/robot_description')


@pytest.fixture(scope='module')
def scenario() -> Scenario:
    """Load the default scenario: DMP tracking around the §6.3 sphere (goal at 0.5 s)."""
    return Scenario.load(resolve('avoid_vortex'))


def _assert_same_run(reference: dict[str, Any], other: dict[str, Any]) -> None:
    assert not reference['stalled'] and not other['stalled']
    assert [t for t, _ in reference['commands']] == [t for t, _ in other['commands']]
    a = np.array([c for _, c in reference['commands']])
    b = np.array([c for _, c in other['commands']])
    assert np.max(np.abs(a)) > 0.05, 'nothing moved: identical zeros would prove nothing'
    np.testing.assert_array_equal(a, b)
    assert reference['commands'] == other['commands']
    assert {k: v for k, v in reference.items() if k not in TIMING} == \
        {k: v for k, v in other.items() if k not in TIMING}


def test_direct_mode_sends_the_commands_of_the_dds_lockstep(scenario: Scenario) -> None:
    dds = run(scenario, record=False, duration=2.0)
    direct = run(scenario, record=False, duration=2.0, direct=True)
    # Ticks at 0.01 ... 1.99 s; the run ends as the last command reaches the sim bridge, so
    # the monitor (served after it) has not taken that one.
    assert dds['command_count'] == direct['command_count'] == 198
    _assert_same_run(dds, direct)


def test_direct_mode_with_moving_obstacles_sends_the_dds_commands() -> None:
    # A sweep scene with four moving obstacles near the arm: the scenario user republishes each
    # one's marker every tick (updated in place), the receivers track their velocities.
    job = prepare_scene(0, 1, 2.0)
    assert job['scene']['moving'] >= 2
    moving = Scenario.from_dict(job['scenario'])
    dds = run(moving, record=False, duration=1.5)
    direct = run(moving, record=False, duration=1.5, direct=True)
    assert dds['command_count'] == direct['command_count'] == 148
    assert dds['min_clearance_m'] < 0.3, 'the obstacles must come near enough to matter'
    _assert_same_run(dds, direct)


def test_direct_mode_with_a_dmp_coupling_sends_the_dds_commands() -> None:
    # With an obstacle coupling the DMP node reads /obstacles too: the bus converts each
    # MarkerArray once for it and the controller (``direct_convert``), which on DDS take the
    # message each by their own path (the DMP node deserialized, the controller's CDR reader).
    job = prepare_scene(0, 2, 2.0)
    assert job['scene']['mode'] == 'tracking' and job['scene']['moving'] >= 2
    job['scenario']['dmp']['coupling'] = 'dynamic_potential'
    coupled = Scenario.from_dict(job['scenario'])
    dds = run(coupled, record=False, duration=1.0)
    direct = run(coupled, record=False, duration=1.0, direct=True)
    assert dds['command_count'] == direct['command_count'] == 98
    _assert_same_run(dds, direct)


def test_bus_converts_a_publication_once_for_the_callbacks_sharing_a_conversion(
        context: Context) -> None:
    bus = Bus()
    node = direct_class(Node)('convert_test', bus=bus, context=context)
    try:
        converted: list[float] = []

        def halve(message: Float64) -> list[float]:
            converted.append(message.data)
            return [message.data / 2.0]

        got: dict[str, list] = {'typed': [], 'raw': [], 'plain': []}

        def typed(values: list[float]) -> None:
            got['typed'].append(values)

        def raw(values: list[float]) -> None:
            got['raw'].append(values)

        typed.direct_convert = raw.direct_convert = halve
        node.create_subscription(Float64, '/x', typed, 10)
        node.create_subscription(Float64, '/x', raw, 10, raw=True)
        node.create_subscription(Float64, '/x', lambda m: got['plain'].append(m), 10, raw=True)
        publisher = node.create_publisher(Float64, '/x', 10)
        publisher.publish(Float64(data=3.0))
        publisher.publish(Float64(data=5.0))
        assert DirectLoop(bus, [node]).drain() == 6
        assert converted == [3.0, 5.0], 'one conversion per publication'
        assert got['typed'] == got['raw'] == [[1.5], [2.5]]
        assert got['typed'][0] is got['raw'][0], 'the converted value is shared'
        # A raw reader without a conversion still gets the CDR bytes.
        assert got['plain'] == [serialize_message(Float64(data=v)) for v in (3.0, 5.0)]
    finally:
        node.destroy_node()


def test_lockstep_executor_sends_the_commands_of_rclpys_executor(scenario: Scenario) -> None:
    reference = run(scenario, record=False, duration=1.5, executor='rclpy')
    lean = run(scenario, record=False, duration=1.5)
    _assert_same_run(reference, lean)


def test_events_executor_sends_the_commands_of_the_lockstep(scenario: Scenario) -> None:
    # rclpy's EventsExecutor calls callbacks with the message alone; the controller's joint-state
    # callback takes the message info too, and no command was sent before run() adapted it.
    reference = run(scenario, record=False, duration=1.0)
    events = run(scenario, record=False, duration=1.0, executor='events')
    assert not events['stalled']
    # It serves the monitor, which counts the commands, in arrival order: it may see one more.
    assert events['command_count'] in (reference['command_count'],
                                       reference['command_count'] + 1)
    assert events['commands'][:reference['command_count']] == reference['commands']


def test_a_machine_stall_does_not_change_the_run(scenario: Scenario, monkeypatch: Any) -> None:
    reference = run(scenario, record=False, duration=1.0, direct=True)
    on_tick = ScenarioUser.on_tick
    stalls = []

    def stalling(self: Any) -> None:
        on_tick(self)
        if len(stalls) < len(modes) and self.get_clock().now().nanoseconds > 600_000_000 \
                and self not in stalls:
            stalls.append(self)
            # This VM stops for that long at times: longer than the bridge's default 0.5 s
            # lockstep_kick, whose republished state would come between a command and a tick.
            time.sleep(0.7)

    modes = (True, False)
    monkeypatch.setattr(ScenarioUser, 'on_tick', stalling)
    for direct in modes:
        _assert_same_run(reference, run(scenario, record=False, duration=1.0, direct=direct))
    assert len(stalls) == len(modes)


def test_direct_recording_holds_the_messages_of_the_dds_recording(
        scenario: Scenario, tmp_path: Any) -> None:
    files = {}
    for direct in (False, True):
        out = os.path.join(str(tmp_path), 'direct' if direct else 'dds')
        summary = run(scenario, out_dir=out, duration=1.0, direct=direct)
        files[direct] = summary['recording']
    for topic in DETERMINISTIC_TOPICS:
        dds, direct = ([(m.log_time, _decoded(topic, m.data)) for m in iter_messages(
            files[d], [topic], log_time_order=False)] for d in (False, True))
        assert dds, f'nothing recorded on {topic}'
        assert dds == direct, topic
    status = [list(iter_messages(files[d], ['/hqp/status'])) for d in (False, True)]
    # /hqp/status comes at the controller's status_rate, 10 Hz by default.
    assert len(status[0]) == len(status[1]) >= 9


def _decoded(topic: str, data: bytes) -> Any:
    """Decode a recorded CDR buffer; /tf (no tf2_msgs here) stays bytes.

    rmw_serialize (direct mode's serializer) sizes a buffer by its estimate, which can leave a few
    trailing bytes after the CDR data that a DDS take does not have; readers ignore them.
    """
    if topic == TF_TOPIC:
        return data
    return deserialize_message(data, import_message(GRAPH_TOPICS[topic]))


def test_repeated_direct_runs_leave_no_threads_or_files_behind(scenario: Scenario) -> None:
    def resources() -> tuple[int, int]:
        # OS threads (Fast DDS's among them) and open files.
        return len(os.listdir('/proc/self/task')), len(os.listdir('/proc/self/fd'))

    run(scenario, record=False, duration=0.2, direct=True)
    before = resources()
    for _ in range(3):
        summary = run(scenario, record=False, duration=0.2, direct=True)
        assert summary['command_count'] == 18
    assert resources() == before


def test_hqp_dmp_run_direct_prints_a_summary(tmp_path: Any, capsys: Any) -> None:
    assert run_main(['avoid_vortex', '--direct', '--no-record', '--duration', '0.3',
                     '--out', str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert 'real-time factor' in printed and 'commands          28 ' in printed
    assert os.path.exists(os.path.join(str(tmp_path), 'summary.json'))


@pytest.fixture
def context() -> Any:
    """Make an rclpy context of the test's own, shut down afterwards."""
    ctx = Context()
    rclpy.init(args=[], context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_bus_applies_depth_reliability_and_transient_local(context: Context) -> None:
    bus = Bus()
    node = direct_class(Node)('bus_test', bus=bus, context=context)
    try:
        got: dict[str, list] = {'reliable': [], 'best_effort': [], 'late': [], 'raw': []}
        node.create_subscription(Float64, '/x', lambda m: got['reliable'].append(m.data),
                                 QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE))
        node.create_subscription(Float64, '/x', lambda m: got['best_effort'].append(m.data),
                                 QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
        best_effort = node.create_publisher(
            Float64, '/x', QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
        reliable = node.create_publisher(Float64, '/x', 10)
        best_effort.publish(Float64(data=1.0))
        for value in (2.0, 3.0, 4.0):
            reliable.publish(Float64(data=value))
        latched_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        latched = node.create_publisher(String, '/latched', latched_qos)
        latched.publish(String(data='old'))
        latched.publish(String(data='description'))
        node.create_subscription(String, '/latched', lambda m: got['late'].append(m.data),
                                 latched_qos)
        node.create_subscription(String, '/latched', lambda m, info: got['raw'].append(
            (m, info['source_timestamp'])), latched_qos, raw=True)
        loop = DirectLoop(bus, [node])
        served = loop.drain()
        assert served == 2 + 4 + 1 + 1
        # Keep-last 2 keeps the newest; a reliable reader does not hear a best-effort writer.
        assert got['reliable'] == [3.0, 4.0]
        assert got['best_effort'] == [1.0, 2.0, 3.0, 4.0]
        assert got['late'] == ['description']
        ((data, stamp),) = got['raw']
        assert data == serialize_message(String(data='description')) and stamp > 0
    finally:
        node.destroy_node()
