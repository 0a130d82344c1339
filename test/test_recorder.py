"""The recorder over real rclpy/Fast DDS, read back with independent MCAP readers."""

from collections import defaultdict
import io
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ElementTree

from builtin_interfaces.msg import Time
from dmp_generator import mcap_reader
from graph_samples import message_type
from graph_samples import qos_for
from graph_samples import sample
from graph_samples import SpinningContext
from graph_samples import wait_for
from hqp_dmp_ros import msgdefs
from hqp_dmp_ros.mcap_writer import RosMcapWriter
from hqp_dmp_ros.recorder import GRAPH_TOPICS
from hqp_dmp_ros.recorder import Recorder
from hqp_dmp_ros.tf_from_joints import ur10_urdf_path
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.records import Message
from mcap.stream_reader import breakup_chunk
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_msgs.msg import UInt32
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REPEATS = 3


@pytest.fixture
def ros():
    spinning = SpinningContext()
    yield spinning
    spinning.shutdown()


def _same(expected, decoded, where: str = 'msg') -> None:
    """Assert that a decoded message (any reader) carries the rclpy message's values."""
    if hasattr(expected, 'get_fields_and_field_types'):
        for name in expected.get_fields_and_field_types():
            _same(getattr(expected, name), getattr(decoded, name), f'{where}.{name}')
    elif isinstance(expected, (list, tuple, np.ndarray)) or type(expected).__name__ == 'array':
        expected, decoded = list(expected), list(decoded)
        assert len(expected) == len(decoded), where
        for i, (e, d) in enumerate(zip(expected, decoded)):
            _same(e, d, f'{where}[{i}]')
    elif isinstance(expected, bytes) and isinstance(decoded, int):
        assert list(expected) == [decoded], where
    elif isinstance(expected, bytes):
        assert bytes(expected) == bytes(decoded), where
    else:
        assert expected == decoded, where


def _recorder(ros: SpinningContext, path: str, **parameters) -> Recorder:
    overrides = [Parameter('output', value=path), Parameter('flush_period', value=0.2)]
    overrides += [Parameter(k, value=v) for k, v in parameters.items()]
    recorder = Recorder(context=ros.context, parameter_overrides=overrides)
    ros.add(recorder)
    return recorder


def test_records_the_whole_graph_readably(ros, tmp_path):
    path = str(tmp_path / 'run.mcap')
    wall_start = time.time_ns()
    pub_node = ros.node('graph')
    # Published before the recorder exists: only a transient-local subscription gets it.
    latched = pub_node.create_publisher(message_type('/robot_description'),
                                        '/robot_description', qos_for('/robot_description'))
    description = sample('/robot_description', 1)
    latched.publish(description)
    recorder = _recorder(ros, path)
    publishers = {topic: pub_node.create_publisher(message_type(topic), topic, qos_for(topic))
                  for topic in GRAPH_TOPICS if topic != '/robot_description'}
    assert wait_for(lambda: all(p.get_subscription_count() > 0 for p in publishers.values())
                    and latched.get_subscription_count() > 0)
    published = defaultdict(list, {'/robot_description': [description]})
    for k in range(REPEATS):
        for topic, publisher in publishers.items():
            published[topic].append(sample(topic, k))
            publisher.publish(published[topic][-1])
            time.sleep(0.002)
    assert wait_for(lambda: all(recorder.counts.get(t, 0) == len(published[t])
                                for t in GRAPH_TOPICS))
    recorder.close()
    wall_end = time.time_ns()

    # mcap-ros2-support decodes every message from the schema texts in the file.
    by_topic = defaultdict(list)
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            by_topic[channel.topic].append((schema, channel, message, decoded))
    for topic in GRAPH_TOPICS:
        records = by_topic[topic]
        assert len(records) == len(published[topic]), topic
        for expected, (schema, channel, message, decoded) in zip(published[topic], records):
            assert schema.name == GRAPH_TOPICS[topic] and schema.encoding == 'ros2msg'
            assert schema.data.decode() == msgdefs.full_text(schema.name)
            assert channel.message_encoding == 'cdr'
            _same(expected, decoded, topic)
            assert deserialize_message(message.data, message_type(topic)) == expected
            assert wall_start <= message.publish_time <= message.log_time <= wall_end
    stats = summary.statistics
    assert stats.message_count == sum(recorder.counts.values())
    counts = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
    assert counts == recorder.counts
    qos = {c.topic: c.metadata['offered_qos_profiles'] for c in summary.channels.values()}
    assert 'durability: transient_local' in qos['/robot_description']
    assert 'reliability: best_effort' in qos['/clock']
    assert summary.chunk_indexes
    assert all(index.compression == 'zstd' for index in summary.chunk_indexes)

    # rosbags builds its own types from the same schema texts, /tf included.
    with AnyReader([Path(path)]) as reader:
        rosbags_topics = defaultdict(list)
        for connection, timestamp, raw in reader.messages():
            rosbags_topics[connection.topic].append(
                (timestamp, reader.deserialize(raw, connection.msgtype)))
    for topic in GRAPH_TOPICS:
        assert len(rosbags_topics[topic]) == len(published[topic])
        for expected, (_, decoded) in zip(published[topic], rosbags_topics[topic]):
            _same(expected, decoded, topic)
    _check_tf(published['/joint_states'], rosbags_topics['/tf'],
              [m.log_time for _, _, m, _ in by_topic['/joint_states']])
    _check_tf_static(published['/joint_states'][0], rosbags_topics['/tf_static'],
                     by_topic['/joint_states'][0][2].log_time)
    hashes = {c.topic: c.metadata['topic_type_hash'] for c in summary.channels.values()}
    assert hashes['/tf'] == hashes['/tf_static'] == msgdefs.type_hash('tf2_msgs/msg/TFMessage')
    assert hashes['/tf'].startswith('RIHS01_') and len(hashes['/tf']) == 7 + 64
    assert 'durability: transient_local' in qos['/tf_static']
    assert 'durability: volatile' in qos['/tf'] and 'reliability: reliable' in qos['/tf']


def _check_tf_static(first_state, tf_static: list, first_log_time: int) -> None:
    urdf = ElementTree.parse(ur10_urdf_path()).getroot()
    fixed = [j for j in urdf.findall('joint') if j.get('type') == 'fixed']
    assert [t for t, _ in tf_static] == [first_log_time]
    transforms = tf_static[0][1].transforms
    assert {(t.header.frame_id, t.child_frame_id) for t in transforms} == {
        (j.find('parent').get('link'), j.find('child').get('link')) for j in fixed}
    for transform in transforms:
        assert (transform.header.stamp.sec, transform.header.stamp.nanosec) == (
            first_state.header.stamp.sec, first_state.header.stamp.nanosec)


def _check_tf(joint_states: list, tf_messages: list, joint_log_times: list) -> None:
    urdf = ElementTree.parse(ur10_urdf_path()).getroot()
    joints = [j for j in urdf.findall('joint') if j.get('type') != 'fixed']
    pan = next(j for j in joints if j.get('name') == 'shoulder_pan_joint')
    pan_xyz = [float(v) for v in pan.find('origin').get('xyz').split()]
    assert [t for t, _ in tf_messages] == joint_log_times
    for state, (_, tf) in zip(joint_states, tf_messages):
        assert len(tf.transforms) == len(joints)
        assert {(t.header.frame_id, t.child_frame_id) for t in tf.transforms} == {
            (j.find('parent').get('link'), j.find('child').get('link')) for j in joints}
        for transform in tf.transforms:
            assert (transform.header.stamp.sec, transform.header.stamp.nanosec) == (
                state.header.stamp.sec, state.header.stamp.nanosec)
        shoulder = next(t.transform for t in tf.transforms if t.child_frame_id == 'shoulder_link')
        angle = state.position[state.name.index('shoulder_pan_joint')]
        r = shoulder.rotation
        assert [r.x, r.y, r.z, r.w] == pytest.approx(
            [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)], abs=1e-12)
        t = shoulder.translation
        assert [t.x, t.y, t.z] == pytest.approx(pan_xyz, abs=1e-12)


def test_log_time_is_sim_time_with_use_sim_time(ros, tmp_path):
    path = str(tmp_path / 'sim.mcap')
    node = ros.node('sim')
    clock = node.create_publisher(Clock, '/clock', qos_for('/clock'))
    clearance = node.create_publisher(Float64, '/sim/clearance', 10)
    recorder = _recorder(ros, path, use_sim_time=True, topics=['/sim/clearance'])
    assert wait_for(lambda: clearance.get_subscription_count() > 0
                    and clock.get_subscription_count() > 0)
    for count, seconds in enumerate((42.5, 43.25), start=1):
        stamp = Clock()
        stamp.clock.sec, stamp.clock.nanosec = int(seconds), int(seconds % 1 * 1e9)
        clock.publish(stamp)
        assert wait_for(lambda: recorder.get_clock().now().nanoseconds == int(seconds * 1e9))
        clearance.publish(Float64(data=seconds))
        assert wait_for(lambda: recorder.counts.get('/sim/clearance') == count)
    recorder.close()
    messages = list(mcap_reader.iter_messages(path))
    assert [m.log_time for m in messages] == [42_500_000_000, 43_250_000_000]
    info = mcap_reader.metadata(path)['hqp_dmp']
    assert info['use_sim_time'] == 'True'
    assert int(info['wall_end_ns']) > int(info['wall_start_ns']) > 10 ** 18
    assert (int(info['log_start_ns']), int(info['log_end_ns'])) == (42_500_000_000,
                                                                    43_250_000_000)


def test_bad_parameters_are_refused(ros, tmp_path):
    with pytest.raises(ValueError, match='compression'):
        _recorder(ros, str(tmp_path / 'a.mcap'), compression='rar')
    with pytest.raises(ValueError, match='absolute'):
        _recorder(ros, str(tmp_path / 'b.mcap'), topics=['sim/clearance'])
    assert not os.path.exists(tmp_path / 'a.mcap')


def _start_recorder(path: str, *extra: str) -> subprocess.Popen:
    command = [sys.executable, '-m', 'hqp_dmp_ros.recorder', '-o', path, '--topics',
               '/sim/clearance', '/sim/contacts', '--flush-period', '0.1', *extra]
    return subprocess.Popen(command, cwd=ROOT, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _publish_to(process: subprocess.Popen, ros: SpinningContext, count: int) -> list[float]:
    node = ros.node(f'feed_{process.pid}')
    clearance = node.create_publisher(Float64, '/sim/clearance', 100)
    contacts = node.create_publisher(UInt32, '/sim/contacts', 100)
    assert wait_for(lambda: clearance.get_subscription_count() > 0
                    and contacts.get_subscription_count() > 0, timeout=30.0)
    values = []
    for k in range(count):
        values.append(0.5 - 0.01 * k)
        clearance.publish(Float64(data=values[-1]))
        contacts.publish(UInt32(data=k))
        time.sleep(0.003)
    return values


def _readable(path: str) -> int:
    """Messages in the complete chunks of a file being written."""
    if not os.path.isfile(path) or os.path.getsize(path) < 64:
        return 0
    return sum(1 for _ in mcap_reader.iter_messages(path, log_time_order=False))


def _decoded(path: str, topic: str, msg_type: type) -> list:
    return [deserialize_message(m.data, msg_type).data
            for m in mcap_reader.iter_messages(path, [topic])]


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_the_file_cleanly(ros, tmp_path, signum):
    path = str(tmp_path / f'{signum.name}.mcap')
    process = _start_recorder(path)
    try:
        values = _publish_to(process, ros, 20)
        # Every message is in a flushed chunk once the file reads them: all were received.
        assert wait_for(lambda: _readable(path) == 40, timeout=30.0)
        process.send_signal(signum)
        out, err = process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert 'Traceback' not in err
    assert f'{signum.name} received, stopping' in err
    assert 'recorded 40 messages' in out
    assert mcap_reader.has_summary(path)
    with open(path, 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.message_count == 40
    assert _decoded(path, '/sim/clearance', Float64) == values
    assert _decoded(path, '/sim/contacts', UInt32) == list(range(20))


def test_sigkill_leaves_the_flushed_chunks_readable(ros, tmp_path):
    path = str(tmp_path / 'killed.mcap')
    process = _start_recorder(path, '--chunk-size', '400')
    try:
        values = _publish_to(process, ros, 30)
        assert wait_for(lambda: _readable(path) == 60, timeout=30.0)
        process.send_signal(signal.SIGKILL)
        process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == -signal.SIGKILL
    assert not mcap_reader.has_summary(path)
    assert _decoded(path, '/sim/clearance', Float64) == values
    assert _decoded(path, '/sim/contacts', UInt32) == list(range(30))
    assert {c.topic for c in mcap_reader.channels(path)} == {'/sim/clearance', '/sim/contacts'}


def _chunk_spans(path: str) -> list[tuple[int, int]]:
    """Return ``(end offset, messages)`` of every chunk, from the file's own index."""
    with open(path, 'rb') as stream:
        data = stream.read()
        summary = make_reader(io.BytesIO(data)).get_summary()
    spans = []
    for index in summary.chunk_indexes:
        start, length = index.chunk_start_offset, index.chunk_length
        # A record is an opcode byte and a uint64 length, then the body.
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[start + 9:start + length])))
        spans.append((start + length, sum(isinstance(r, Message) for r in breakup_chunk(chunk))))
    return spans


def test_cut_file_reads_every_complete_chunk(ros, tmp_path):
    path = str(tmp_path / 'whole.mcap')
    node = ros.node('cut')
    publisher = node.create_publisher(Float64, '/sim/clearance', 100)
    recorder = _recorder(ros, path, topics=['/sim/clearance'], chunk_size=300, tf=False)
    assert wait_for(lambda: publisher.get_subscription_count() > 0)
    for k in range(60):
        publisher.publish(Float64(data=float(k)))
    assert wait_for(lambda: recorder.counts.get('/sim/clearance') == 60)
    recorder.close()
    spans = _chunk_spans(path)
    assert len(spans) > 5
    with open(path, 'rb') as stream:
        whole = stream.read()
    full = _decoded(path, '/sim/clearance', Float64)
    assert full == [float(k) for k in range(60)]
    for cut in range(40, spans[-1][0] + 1, 97):
        cut_path = str(tmp_path / f'cut_{cut}.mcap')
        with open(cut_path, 'wb') as stream:
            stream.write(whole[:cut])
        got = _decoded(cut_path, '/sim/clearance', Float64)
        complete = sum(n for end, n in spans if end <= cut)
        assert got == full[:complete], cut
    with open(path, 'rb') as stream:
        assert all(r.compression == 'zstd' for r in StreamReader(stream, emit_chunks=True).records
                   if isinstance(r, Chunk))


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_writer_compressions_and_misuse(tmp_path, compression):
    path = str(tmp_path / f'{compression}.mcap')
    writer = RosMcapWriter(path, compression=compression, chunk_size=64)
    channel = writer.add_channel('/sim/contacts', 'std_msgs/UInt32')
    assert writer.add_channel('/sim/contacts', 'std_msgs/msg/UInt32') == channel
    with pytest.raises(ValueError, match='recorded as'):
        writer.add_channel('/sim/contacts', 'std_msgs/msg/Float64')
    for k in range(10):
        # rclpy pads serialize_message() to its size estimate; the CDR of a UInt32 is 8 bytes.
        writer.write(channel, bytes(serialize_message(UInt32(data=k)))[:8], 10 + k, 5 + k)
    with pytest.raises(KeyError):
        writer.write(channel + 7, b'\x00\x01\x00\x00', 1, 1)
    writer.close()
    writer.close()
    with pytest.raises(ValueError, match='closed'):
        writer.write(channel, b'\x00\x01\x00\x00\x01\x00\x00\x00', 99, 99)
    with open(path, 'rb') as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if isinstance(r, Chunk)]
    assert len(chunks) >= 5
    assert {c.compression for c in chunks} == {'' if compression == 'none' else compression}
    with AnyReader([Path(path)]) as reader:
        values = [(t, reader.deserialize(raw, c.msgtype).data) for c, t, raw in reader.messages()]
    assert values == [(10 + k, k) for k in range(10)]
    info = mcap_reader.metadata(path)['rosbag2']
    bag = yaml.safe_load(info['serialized_metadata'])
    assert bag['version'] == 9 and bag['message_count'] == 10
    assert bag['topics_with_message_count'][0]['message_count'] == 10
    assert bag['topics_with_message_count'][0]['topic_metadata']['type'] == 'std_msgs/msg/UInt32'
    with pytest.raises(ValueError, match='compression'):
        RosMcapWriter(str(tmp_path / 'x.mcap'), compression='gzip')


def test_early_subscriptions_need_no_discovery(ros, tmp_path):
    path = str(tmp_path / 'early.mcap')
    recorder = _recorder(ros, path, wait_for_publishers=False, discovery_period=60.0,
                         topics=['/robot_description', '/sim/contacts', '/goal'])
    assert sorted(recorder.subscribed_topics) == ['/goal', '/robot_description',
                                                  '/sim/contacts']
    node = ros.node('late')
    latched = node.create_publisher(message_type('/robot_description'), '/robot_description',
                                    qos_for('/robot_description'))
    contacts = node.create_publisher(UInt32, '/sim/contacts', 10)
    assert wait_for(lambda: latched.get_subscription_count() > 0
                    and contacts.get_subscription_count() > 0)
    latched.publish(sample('/robot_description', 4))
    for k in range(5):
        contacts.publish(UInt32(data=k))
    assert wait_for(lambda: recorder.counts['/sim/contacts'] == 5
                    and recorder.counts['/robot_description'] == 1)
    recorder.close()
    channels = {c.topic: c for c in mcap_reader.channels(path)}
    # Channels come with the subscriptions: /goal, which never published, is in the file too.
    assert sorted(channels) == ['/goal', '/robot_description', '/sim/contacts']
    assert recorder.counts['/goal'] == 0
    assert 'transient_local' in channels['/robot_description'].metadata['offered_qos_profiles']
    assert _decoded(path, '/sim/contacts', UInt32) == list(range(5))


def test_latched_message_is_logged_at_the_recording_start(ros, tmp_path):
    path = str(tmp_path / 'latched.mcap')
    recorder = _recorder(ros, path, wait_for_publishers=False, use_sim_time=True,
                         topics=['/clock', '/robot_description', '/sim/contacts'])
    node = ros.node('late_description')
    clock = node.create_publisher(Clock, '/clock', qos_for('/clock'))
    latched = node.create_publisher(message_type('/robot_description'), '/robot_description',
                                    qos_for('/robot_description'))
    contacts = node.create_publisher(UInt32, '/sim/contacts', 10)
    assert wait_for(lambda: clock.get_subscription_count() >= 2
                    and contacts.get_subscription_count() > 0)
    clock.publish(Clock(clock=Time(sec=5)))
    # The clock runs before the description arrives: its receive time would be 5 s.
    assert wait_for(lambda: recorder.get_clock().now().nanoseconds == 5 * 10 ** 9)
    latched.publish(sample('/robot_description', 2))
    contacts.publish(UInt32(data=1))
    assert wait_for(lambda: recorder.counts['/robot_description'] == 1
                    and recorder.counts['/sim/contacts'] == 1)
    recorder.close()
    times = {m.topic: m.log_time for m in mcap_reader.iter_messages(path)}
    assert times['/robot_description'] == 0
    assert times['/sim/contacts'] == 5 * 10 ** 9
