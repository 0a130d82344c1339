"""The recorder's default output is a rosbag2 (Jazzy) bag folder: rosbags reads it as one.

``metadata.yaml`` is checked against rosbag2's schema of bag format version 9, written here
from rosbag2's own definition (``rosbag2_storage/bag_metadata.hpp``, ``topic_metadata.hpp`` and
the yaml-cpp converters of ``rosbag2_storage/yaml.hpp``; Jazzy's ``BagMetadata::version`` is
9): exactly these keys under ``rosbag2_bagfile_information``, with these types.
"""

from pathlib import Path

from dmp_generator import mcap_reader
from graph_samples import SpinningContext
from graph_samples import wait_for
from hqp_dmp.replay import Player
from hqp_dmp.replay import PlayOptions
from hqp_dmp.run_metrics import compute_metrics
from hqp_dmp_ros.mcap_writer import DEFAULT_CHUNK_SIZE
from hqp_dmp_ros.recorder import Recorder
from mcap.reader import make_reader
from mcap.records import Header
from mcap.records import Metadata
from mcap.stream_reader import StreamReader
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores
from std_msgs.msg import Float64
from std_msgs.msg import String
import yaml

NANOSECONDS = {'nanoseconds': int}
SINCE_EPOCH = {'nanoseconds_since_epoch': int}
DURATION = {'sec': int, 'nsec': int}
QOS = {'history': str, 'depth': int, 'reliability': str, 'durability': str,
       'deadline': DURATION, 'lifespan': DURATION, 'liveliness': str,
       'liveliness_lease_duration': DURATION, 'avoid_ros_namespace_conventions': bool}
# Version 9 (Jazzy): QoS profiles are a YAML sequence of maps with policy names.
TOPIC_METADATA = {'name': str, 'type': str, 'serialization_format': str,
                  'offered_qos_profiles': [QOS], 'type_description_hash': str}
BAG_METADATA_V9 = {
    'version': int,
    'storage_identifier': str,
    'duration': NANOSECONDS,
    'starting_time': SINCE_EPOCH,
    'message_count': int,
    'topics_with_message_count': [{'topic_metadata': TOPIC_METADATA, 'message_count': int}],
    'compression_format': str,
    'compression_mode': str,
    'relative_file_paths': [str],
    'files': [{'path': str, 'starting_time': SINCE_EPOCH, 'duration': NANOSECONDS,
               'message_count': int}],
    'custom_data': (dict, type(None)),  # yaml-cpp writes an empty map as null
    'ros_distro': str,
}
POLICY_NAMES = {
    'history': {'system_default', 'keep_last', 'keep_all', 'unknown'},
    'reliability': {'system_default', 'reliable', 'best_effort', 'unknown', 'best_available'},
    'durability': {'system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'},
    'liveliness': {'system_default', 'automatic', 'manual_by_topic', 'unknown',
                   'best_available'},
}


def validate(value, schema, where: str = 'rosbag2_bagfile_information') -> None:
    """Assert that ``value`` has exactly the keys and types of ``schema``."""
    if isinstance(schema, dict):
        assert isinstance(value, dict), where
        assert set(value) == set(schema), (where, sorted(set(value) ^ set(schema)))
        for key, sub in schema.items():
            validate(value[key], sub, f'{where}.{key}')
    elif isinstance(schema, list):
        assert isinstance(value, list), where
        for i, item in enumerate(value):
            validate(item, schema[0], f'{where}[{i}]')
    elif schema is int:
        assert isinstance(value, int) and not isinstance(value, bool), where
    else:
        assert isinstance(value, schema), (where, value)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Record /sim/clearance (3 messages), latched /robot_description (1), /goal (none)."""
    folder = tmp_path_factory.mktemp('bags') / 'demo_bag'
    ros = SpinningContext()
    try:
        recorder = Recorder(context=ros.context, parameter_overrides=[
            Parameter('output', value=str(folder)), Parameter('wait_for_publishers', value=False),
            Parameter('topics', value=['/sim/clearance', '/robot_description', '/goal'])])
        ros.add(recorder)
        node = ros.node('bag_feed')
        clearance = node.create_publisher(Float64, '/sim/clearance', 10)
        latched = node.create_publisher(String, '/robot_description', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert wait_for(lambda: clearance.get_subscription_count() > 0
                        and latched.get_subscription_count() > 0)
        latched.publish(String(data='<robot name="ur10"/>'))
        for k in range(3):
            clearance.publish(Float64(data=0.1 * k))
        assert wait_for(lambda: recorder.counts['/sim/clearance'] == 3
                        and recorder.counts['/robot_description'] == 1)
        path = recorder.close()
    finally:
        ros.shutdown()
    return folder, path


def test_folder_layout_and_metadata_yaml_validates(bag):
    folder, path = bag
    assert Path(path) == folder / 'demo_bag_0.mcap'
    assert sorted(p.name for p in folder.iterdir()) == ['demo_bag_0.mcap', 'metadata.yaml']
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())
    assert list(info) == ['rosbag2_bagfile_information']
    info = info['rosbag2_bagfile_information']
    validate(info, BAG_METADATA_V9)
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['demo_bag_0.mcap']
    assert info['files'][0]['path'] == 'demo_bag_0.mcap'
    assert info['message_count'] == 4 == info['files'][0]['message_count']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {'/sim/clearance': 3, '/robot_description': 1, '/goal': 0}
    for topic in info['topics_with_message_count']:
        assert topic['topic_metadata']['type_description_hash'].startswith('RIHS01_')
        for profile in topic['topic_metadata']['offered_qos_profiles']:
            for policy, names in POLICY_NAMES.items():
                assert profile[policy] in names
    # The same metadata, serialized, in the file's last rosbag2 metadata record.
    serialized = mcap_reader.metadata(path)['rosbag2']['serialized_metadata']
    assert yaml.safe_load(serialized) == info


def test_rosbags_reads_the_folder_as_a_rosbag2_bag(bag):
    folder, _ = bag
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Rosbag2Reader(folder) as reader:
        assert reader.message_count == 4
        assert {c.topic: c.msgcount for c in reader.connections} == {
            '/sim/clearance': 3, '/robot_description': 1, '/goal': 0}
        by_topic = {c.topic: c for c in reader.connections}
        latched = by_topic['/robot_description'].ext.offered_qos_profiles[0]
        assert latched.durability.name == 'TRANSIENT_LOCAL'
        values = [typestore.deserialize_cdr(raw, c.msgtype).data
                  for c, _, raw in reader.messages(connections=[by_topic['/sim/clearance']])]
    assert values == pytest.approx([0.0, 0.1, 0.2])


def test_rosbag2_file_settings(bag):
    _, path = bag
    with open(path, 'rb') as stream:
        records = list(StreamReader(stream).records)
    header = records[0]
    assert isinstance(header, Header) and header.profile == 'ros2'
    name, version = header.library.split(' ')[:2]
    assert name == 'hqp_dmp' and version[0].isdigit()
    rosbag2 = [r for r in records if isinstance(r, Metadata) and r.name == 'rosbag2']
    # One record at open (the distro), one at close (the bag's metadata as well).
    assert [sorted(r.metadata) for r in rosbag2] == [
        ['ROS_DISTRO'], ['ROS_DISTRO', 'serialized_metadata']]
    assert DEFAULT_CHUNK_SIZE == 768 * 1024


def test_report_and_replay_take_the_folder(bag):
    folder, path = bag
    assert compute_metrics(str(folder))['messages'] == compute_metrics(path)['messages']
    ros = SpinningContext()
    try:
        player = Player(str(folder), PlayOptions(rate=100.0), context=ros.context)
        assert player.path == path and player.coverage.complete
        player.destroy_node()
    finally:
        ros.shutdown()


def test_single_file_option(tmp_path):
    ros = SpinningContext()
    try:
        recorder = Recorder(context=ros.context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'one.mcap')),
            Parameter('topics', value=['/sim/clearance'])])
        path = recorder.close()
        recorder.destroy_node()
    finally:
        ros.shutdown()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['one.mcap']
    with open(path, 'rb') as stream:
        assert make_reader(stream).get_summary() is not None
