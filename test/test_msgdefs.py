"""Schema texts in rosbag2's ``ros2msg`` format, and QoS profiles in rosbag2's YAML."""

import json
import os
import sys

from hqp_dmp_ros import bag_qos
from hqp_dmp_ros import msgdefs
from hqp_dmp_ros.recorder import GRAPH_TOPICS
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys.msg import get_types_from_msg
from rosidl_adapter.parser import parse_message_string

RECORDED_TYPES = sorted(set(GRAPH_TOPICS.values()) | {msgdefs.TF_MESSAGE})
DELIMITER_LINE = '=' * 80


def _write_msgs(prefix: str, package: str, files: dict[str, str]) -> None:
    directory = os.path.join(prefix, 'share', package, 'msg')
    os.makedirs(directory, exist_ok=True)
    for name, text in files.items():
        with open(os.path.join(directory, name + '.msg'), 'w') as stream:
            stream.write(text)


def test_rosbag2_reference_example(tmp_path):
    # rosbag2_cpp's own test (test_local_message_definition_source.cpp, can_find_msg_deps).
    _write_msgs(str(tmp_path), 'rosbag2_test_msgdefs', {
        'BasicMsg': 'float32 c\n', 'ComplexMsg': 'rosbag2_test_msgdefs/BasicMsg b\n'})
    source = msgdefs.MessageDefinitions(prefixes=[str(tmp_path)], hand_written={})
    assert source.full_text('rosbag2_test_msgdefs/ComplexMsg') == (
        'rosbag2_test_msgdefs/BasicMsg b\n'
        '\n'
        '================================================================================\n'
        'MSG: rosbag2_test_msgdefs/BasicMsg\n'
        'float32 c\n')


def test_dependencies_depth_first_sorted_each_once(tmp_path):
    _write_msgs(str(tmp_path), 'p', {
        'Top': '# comment naming q/Nope\nZed z\np/Mid m  # inline\nfloat64[3] x\n',
        'Mid': 'Zed[] zs\nstring<=5 s\n',
        'Zed': 'int8 A=1\nuint8 v\n',
    })
    source = msgdefs.MessageDefinitions(prefixes=[str(tmp_path)], hand_written={})
    text = source.full_text('p/msg/Top')
    sep = '\n' + DELIMITER_LINE + '\n'
    # Sorted: p/Mid before p/Zed; Zed is reached first through Mid and not repeated at top level.
    assert text == (
        '# comment naming q/Nope\nZed z\np/Mid m  # inline\nfloat64[3] x\n'
        + sep + 'MSG: p/Mid\nZed[] zs\nstring<=5 s\n'
        + sep + 'MSG: p/Zed\nint8 A=1\nuint8 v\n')


def _sections(text: str) -> list[tuple[str, str]]:
    parts = text.split('\n' + DELIMITER_LINE + '\n')
    sections = [('', parts[0])]
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        assert header.startswith('MSG: '), header
        sections.append((header[len('MSG: '):], body))
    return sections


def _installed_text(type_name: str) -> str:
    if type_name in msgdefs.HAND_WRITTEN:
        return msgdefs.HAND_WRITTEN[type_name]
    package, namespace, name = msgdefs.split_type_name(type_name)
    with open(os.path.join(sys.prefix, 'share', package, namespace, name + '.msg')) as stream:
        return stream.read()


def _field_types(type_name: str) -> list[str]:
    package, _, name = msgdefs.split_type_name(type_name)
    spec = parse_message_string(package, name, _installed_text(type_name))
    return sorted({f'{f.type.pkg_name}/{f.type.type}' for f in spec.fields
                   if not f.type.is_primitive_type()})


def _expected_order(root: str) -> list[str]:
    # rosbag2's traversal, driven by rosidl's own parser instead of the regex under test.
    seen: set[str] = set()
    order: list[str] = []

    def visit(type_name: str) -> None:
        for dependency in _field_types(type_name):
            if dependency not in seen:
                seen.add(dependency)
                order.append(dependency)
                visit(dependency)

    visit(root)
    return order


@pytest.mark.parametrize('type_name', RECORDED_TYPES)
def test_recorded_type_matches_rosbag2_layout(type_name):
    text = msgdefs.full_text(type_name)
    sections = _sections(text)
    assert sections[0][1] == _installed_text(type_name)
    names = [name for name, _ in sections[1:]]
    assert [msgdefs.canonical_type_name(n) for n in names] == [
        msgdefs.canonical_type_name(n) for n in _expected_order(type_name)]
    for name, body in sections[1:]:
        assert body == _installed_text(msgdefs.canonical_type_name(name))
    # Independent parsers accept it and find the fields of the installed Python message.
    types = get_types_from_msg(text, type_name)
    schema = Schema(id=1, name=type_name, encoding='ros2msg', data=text.encode())
    assert DecoderFactory().decoder_for('cdr', schema) is not None
    if type_name != msgdefs.TF_MESSAGE:
        package, namespace, name = type_name.split('/')
        module = __import__(f'{package}.{namespace}', fromlist=[name])
        fields = list(getattr(module, name).get_fields_and_field_types())
        assert [f[0] for f in types[type_name][1]] == fields


def test_type_names_and_missing_definitions():
    assert msgdefs.canonical_type_name('std_msgs/String') == 'std_msgs/msg/String'
    with pytest.raises(ValueError, match='pkg/msg/Type'):
        msgdefs.split_type_name('String')
    with pytest.raises(msgdefs.DefinitionNotFoundError):
        msgdefs.full_text('no_such_pkg/msg/Thing')
    assert msgdefs.type_hash('std_msgs/msg/String').startswith('RIHS01_')
    assert msgdefs.type_hash('no_such_pkg/msg/Thing') == ''


def test_qos_yaml_is_rosbag2_v9_text():
    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=9223372036, nanoseconds=854775807))
    text = bag_qos.to_yaml([profile, QoSProfile(depth=7)])
    first = text.split('\n- ')[0]
    assert first == (
        '- history: keep_last\n  depth: 1\n  reliability: reliable\n'
        '  durability: transient_local\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: system_default\n'
        '  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
        '  avoid_ros_namespace_conventions: false')
    parsed = parse_qos(text)
    assert [p.depth for p in parsed] == [1, 7]
    assert parsed[0].durability.name == 'TRANSIENT_LOCAL'
    assert parsed[0].deadline.sec == 9223372036
    back = bag_qos.from_yaml(text)
    assert back[0] == profile and back[1].depth == 7
    assert bag_qos.to_yaml([]) == ''


def test_qos_adaptation_follows_rosbag2():
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    request = bag_qos.adapt_request_to_offers([latched, latched])
    assert request.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert request.reliability == ReliabilityPolicy.RELIABLE
    mixed = bag_qos.adapt_request_to_offers([latched, best_effort])
    assert mixed.durability == DurabilityPolicy.VOLATILE
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    offer = bag_qos.adapt_offer_to_recorded_offers([latched])
    assert offer.durability == DurabilityPolicy.TRANSIENT_LOCAL and offer.depth == 10
    assert bag_qos.adapt_offer_to_recorded_offers([latched, best_effort]) == QoSProfile(depth=10)
    with pytest.raises(ValueError):
        bag_qos.from_yaml('- history: sometimes\n')
    with pytest.raises(ValueError):
        bag_qos.from_yaml('history: keep_last')


def test_type_hash_algorithm_reproduces_every_installed_hash():
    checked = 0
    for package in ('geometry_msgs', 'sensor_msgs', 'visualization_msgs', 'std_msgs'):
        folder = os.path.join(sys.prefix, 'share', package, 'msg')
        for name in sorted(os.listdir(folder)):
            if not name.endswith('.json'):
                continue
            with open(os.path.join(folder, name), encoding='utf-8') as stream:
                installed = json.load(stream)
            own = installed['type_hashes'][0]
            assert msgdefs.compute_type_hash(installed['type_description_msg']) == \
                own['hash_string'], own['type_name']
            checked += 1
    assert checked > 50


def test_tf_message_hash_is_computed_from_its_description():
    description = msgdefs.hand_written_description(msgdefs.TF_MESSAGE)
    assert [r['type_name'] for r in description['referenced_type_descriptions']] == [
        'builtin_interfaces/msg/Time', 'geometry_msgs/msg/Quaternion',
        'geometry_msgs/msg/Transform', 'geometry_msgs/msg/TransformStamped',
        'geometry_msgs/msg/Vector3', 'std_msgs/msg/Header']
    tf_hash = msgdefs.type_hash(msgdefs.TF_MESSAGE)
    assert tf_hash == msgdefs.compute_type_hash(description)
    assert tf_hash.startswith('RIHS01_') and len(tf_hash) == 71
