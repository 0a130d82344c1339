"""Replay over real rclpy: record, replay, record again; clock, topic filter, loop, CLI."""

import os
import subprocess
import sys
import threading
import time

from dmp_generator import mcap_reader
from graph_samples import message_type
from graph_samples import qos_for
from graph_samples import sample
from graph_samples import SpinningContext
from graph_samples import wait_for
from hqp_dmp.replay import main
from hqp_dmp.replay import Player
from hqp_dmp.replay import PlayOptions
from hqp_dmp_ros.recorder import GRAPH_TOPICS
from hqp_dmp_ros.recorder import Recorder
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_msgs.msg import UInt32

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REPEATS = 3
GAP = 0.02


def _recorder(ros: SpinningContext, path: str) -> Recorder:
    recorder = Recorder(context=ros.context, parameter_overrides=[
        Parameter('output', value=path), Parameter('flush_period', value=0.2)])
    ros.add(recorder)
    return recorder


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Record every graph topic once per module, messages GAP apart."""
    path = str(tmp_path_factory.mktemp('replay') / 'first.mcap')
    ros = SpinningContext()
    try:
        node = ros.node('graph')
        recorder = _recorder(ros, path)
        publishers = {t: node.create_publisher(message_type(t), t, qos_for(t))
                      for t in GRAPH_TOPICS}
        assert wait_for(lambda: all(p.get_subscription_count() > 0
                                    for p in publishers.values()))
        for k in range(REPEATS):
            for topic, publisher in publishers.items():
                publisher.publish(sample(topic, k))
                time.sleep(GAP)
        assert wait_for(lambda: sum(recorder.counts.get(t, 0) for t in GRAPH_TOPICS)
                        == REPEATS * len(GRAPH_TOPICS))
        recorder.close()
    finally:
        ros.shutdown()
    return path


def test_record_replay_record_gives_the_same_messages(recording, tmp_path):
    second = str(tmp_path / 'second.mcap')
    ros = SpinningContext()
    player_ros = SpinningContext()
    try:
        recorder = _recorder(ros, second)
        player = Player(recording, PlayOptions(rate=2.0, wait_for_subscribers=15.0),
                        context=player_ros.context)
        # tf2_msgs is not installed: /tf and /tf_static are recomputed by the second recorder,
        # not replayed. /diagnostics (the recorder's copy of /hqp/status) is replayed.
        assert set(player.publishers_by_topic) == set(GRAPH_TOPICS) | {'/diagnostics'}
        published = player.play()
        assert published == REPEATS * (len(GRAPH_TOPICS) + 1)
        assert wait_for(lambda: sum(recorder.counts.values())
                        == len(list(mcap_reader.iter_messages(recording))))
        recorder.close()
        player.destroy_node()
    finally:
        player_ros.shutdown()
        ros.shutdown()
    # File order is reception order; log-time order leaves /joint_states and its /tf (equal
    # log times) in no defined order. Across topics, reception order is not defined either:
    # messages of two topics that wait in the same executor pass (a stall of the machine longer
    # than their 10 ms spacing) are taken in subscription order. Within a topic it is.
    first = list(mcap_reader.iter_messages(recording, log_time_order=False))
    again = list(mcap_reader.iter_messages(second, log_time_order=False))
    assert len(again) == len(first)
    for topic in sorted({m.topic for m in first} | {m.topic for m in again}):
        assert [m.data for m in again if m.topic == topic] == \
            [m.data for m in first if m.topic == topic], topic
    # The latched description is logged at each recorder's start, not when it was replayed.
    first_times = [m.log_time for m in first if m.topic != '/robot_description']
    again_times = [m.log_time for m in again if m.topic != '/robot_description']
    first_span = max(first_times) - min(first_times)
    again_span = max(again_times) - min(again_times)
    assert 0.4 < again_span / first_span < 0.75
    qos = {c.topic: c.metadata['offered_qos_profiles'] for c in mcap_reader.channels(second)}
    assert 'durability: transient_local' in qos['/robot_description']


def test_clock_and_topic_filter(recording):
    ros = SpinningContext()
    player_ros = SpinningContext()
    received = {'/clock': [], '/sim/clearance': [], '/joint_states': []}
    try:
        node = ros.node('listener')
        node.create_subscription(Clock, '/clock', lambda m: received['/clock'].append(
            m.clock.sec * 10 ** 9 + m.clock.nanosec), 100)
        node.create_subscription(Float64, '/sim/clearance',
                                 lambda m: received['/sim/clearance'].append(m.data), 100)
        node.create_subscription(JointState, '/joint_states',
                                 lambda m: received['/joint_states'].append(m), 100)
        player = Player(recording, PlayOptions(topics=['/sim/clearance', '/clock'],
                                               clock_hz=50.0, rate=1.0,
                                               wait_for_subscribers=15.0),
                        context=player_ros.context)
        assert set(player.publishers_by_topic) == {'/sim/clearance'}
        assert player.play() == REPEATS
        assert wait_for(lambda: len(received['/sim/clearance']) == REPEATS)
        time.sleep(0.2)
        player.destroy_node()
    finally:
        player_ros.shutdown()
        ros.shutdown()
    assert received['/sim/clearance'] == [sample('/sim/clearance', k).data
                                          for k in range(REPEATS)]
    assert received['/joint_states'] == []
    logs = [m.log_time for m in mcap_reader.iter_messages(recording, ['/sim/clearance'])]
    clocks = received['/clock']
    assert len(clocks) >= 5
    assert clocks == sorted(clocks)
    # The player's clock runs through the recorded log times, not the recorded /clock values.
    assert logs[0] <= clocks[0] and clocks[-1] <= logs[-1] + 10 ** 8


def test_loop_until_stopped(recording):
    ros = SpinningContext()
    player_ros = SpinningContext()
    received = []
    try:
        node = ros.node('looper')
        node.create_subscription(UInt32, '/sim/contacts', lambda m: received.append(m.data), 100)
        player = Player(recording, PlayOptions(topics=['/sim/contacts'], loop=True, rate=4.0,
                                               wait_for_subscribers=15.0),
                        context=player_ros.context)
        stop = threading.Event()
        thread = threading.Thread(target=player.play, args=(stop,))
        thread.start()
        assert wait_for(lambda: len(received) >= 2 * REPEATS + 1)
        stop.set()
        thread.join(timeout=10)
        assert not thread.is_alive()
        player.destroy_node()
    finally:
        player_ros.shutdown()
        ros.shutdown()
    once = [sample('/sim/contacts', k).data for k in range(REPEATS)]
    assert received[:2 * REPEATS + 1] == (once * 3)[:2 * REPEATS + 1]


def test_bad_input_is_refused(recording, tmp_path, capsys):
    assert main([str(tmp_path / 'missing.mcap')]) == 2
    assert 'no recording' in capsys.readouterr().err
    assert main([recording, '--topics', '/nope']) == 2
    assert '/sim/clearance' in capsys.readouterr().err
    with pytest.raises(ValueError, match='rate'):
        Player(recording, PlayOptions(rate=0.0))


def test_cli_replays_a_file(recording):
    ros = SpinningContext()
    received = []
    try:
        node = ros.node('cli_listener')
        node.create_subscription(Float64, '/sim/clearance', lambda m: received.append(m.data), 10)
        result = subprocess.run(
            [sys.executable, '-m', 'hqp_dmp.cli', 'replay', recording, '--topics',
             '/sim/clearance', '--rate', '5', '--wait-for-subscribers', '20'],
            cwd=ROOT, env=dict(os.environ), capture_output=True, text=True, timeout=60)
        assert wait_for(lambda: len(received) == REPEATS, timeout=30.0)
    finally:
        ros.shutdown()
    assert result.returncode == 0, result.stderr
    assert f'replayed {REPEATS} messages' in result.stdout
    assert received == [sample('/sim/clearance', k).data for k in range(REPEATS)]
