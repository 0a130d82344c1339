"""The ``record`` node: topics of the running graph to a rosbag2 bag that ``ros2 bag`` can play.

The output is a rosbag2 bag folder (``metadata.yaml`` and ``<folder name>_0.mcap``, see
:mod:`hqp_dmp_ros.mcap_writer`) unless its name ends in ``.mcap``: then it is that single MCAP
file, without ``metadata.yaml`` (``ros2 bag`` and Foxglove open such a file too).

Like ``ros2 bag record``, the node subscribes to each configured topic once a publisher of it
appears (polling the graph every ``discovery_period``), with a QoS adapted to what the
publishers offer (so transient-local ``/robot_description`` is received even when published
before the recorder started, and best-effort publishers are heard), and stores the serialized
messages untouched. Inside a process that runs the graph itself, ``wait_for_publishers: false``
subscribes to the graph's topics at once instead (with the QoS the graph documents), so nothing
published after the start is missed. Either way a topic's channel is created when it is
subscribed (with the offers of its publishers, or else the QoS the graph's nodes offer), so a
topic that never publishes is still listed in the bag, with zero messages.

Log time is the receive time on the node clock (sim time with ``use_sim_time``); publish time
is the publisher's source timestamp (wall clock), which is what lets the report compute the
real-time factor. Each ``/joint_states`` message also yields a ``/tf`` message of the movable
joints (:mod:`hqp_dmp_ros.tf_from_joints`) at the same times, and the first one a ``/tf_static``
message of the fixed joints, so Foxglove can move the robot of ``/robot_description``; their
channels carry tf2_msgs' type hash and the QoS rosbag2 records from tf2's broadcasters. Each
``/hqp/status`` message is also written on ``/diagnostics`` (parameter ``diagnostics``), where
Foxglove's diagnostics panels look by default. The first
message of a transient-local topic (``/robot_description``) is history the topic held before the
recording, so it is logged at the recording's start (the node clock when the recorder was made:
0 in sim time before ``/clock`` runs), whatever the race between it and the first ``/clock``.

Closing (``close()``, ``destroy_node()``, SIGINT or SIGTERM in ``main``) writes the summary and
a metadata record ``hqp_dmp`` with the wall and log time spans (``wall_start_ns``,
``wall_end_ns``, ``log_start_ns``, ``log_end_ns``) and ``use_sim_time``. Chunks are closed at
``chunk_size`` (rosbag2's 768 KiB by default); with ``flush_period`` > 0 also at least that
often, so a killed recorder loses at most that much.
"""

import argparse
from datetime import datetime
from datetime import timezone
import importlib
import json
import os
import sys
import threading
import time
from typing import Any

from hqp_dmp_ros import bag_qos
from hqp_dmp_ros.mcap_writer import COMPRESSIONS
from hqp_dmp_ros.mcap_writer import DEFAULT_CHUNK_SIZE
from hqp_dmp_ros.mcap_writer import RosMcapWriter
from hqp_dmp_ros.msgdefs import canonical_type_name
from hqp_dmp_ros.msgdefs import TF_MESSAGE
from hqp_dmp_ros.params import declare, declare_robot, Param
from hqp_dmp_ros.spin import plain_arguments, spin_node, STARTUP_ERRORS
from hqp_dmp_ros.tf_from_joints import TfFromJoints
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

# Every topic of the graph (docs/ARCHITECTURE.md), with its type.
GRAPH_TOPICS = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/forward_velocity_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/hqp/end_effector': 'geometry_msgs/msg/PoseStamped',
    '/dmp/target': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/goal': 'geometry_msgs/msg/PointStamped',
    '/obstacles': 'visualization_msgs/msg/MarkerArray',
    '/hqp/status': 'diagnostic_msgs/msg/DiagnosticArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/robot_description': 'std_msgs/msg/String',
    '/sim/clearance': 'std_msgs/msg/Float64',
    '/sim/contacts': 'std_msgs/msg/UInt32',
}
TF_TOPIC = '/tf'
STATUS_TOPIC = '/hqp/status'
# Where Foxglove's and rqt's diagnostics panels look by default.
DIAGNOSTICS_TOPIC = '/diagnostics'
TF_STATIC_TOPIC = '/tf_static'
JOINT_STATES = '/joint_states'
# What rosbag2 records for tf2's broadcasters (reliable; the static one transient local).
TF_QOS = bag_qos.discovered_offer()
TF_STATIC_QOS = bag_qos.discovered_offer(durability=DurabilityPolicy.TRANSIENT_LOCAL)
# What the graph's own nodes offer (reliable, volatile; the description latched), as discovery
# reports it: the channel's QoS for a topic subscribed before any publisher exists.
GRAPH_OFFERS = {
    '/robot_description': bag_qos.discovered_offer(durability=DurabilityPolicy.TRANSIENT_LOCAL),
}
DEFAULT_OFFER = bag_qos.discovered_offer()
# Subscriptions made before any publisher exists (wait_for_publishers false): the graph's QoS.
EARLY_QOS = {
    '/robot_description': QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
    '/clock': QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT),
}


def import_message(type_name: str) -> type:
    """Return the Python class of ``pkg/msg/Type``.

    Raises:
        ImportError: The message package is not installed.
    """
    package, namespace, name = canonical_type_name(type_name).split('/')
    module = importlib.import_module(f'{package}.{namespace}')
    try:
        return getattr(module, name)
    except AttributeError:
        raise ImportError(f'{package}.{namespace} has no message {name}') from None


def default_output() -> str:
    """Return the bag folder ``run_<UTC date>_<time>`` in the working directory."""
    return os.path.abspath(datetime.now(timezone.utc).strftime('run_%Y%m%d_%H%M%S'))


def is_single_file(output: str) -> bool:
    """Whether an output path names a single MCAP file rather than a bag folder."""
    return output.endswith('.mcap')


PARAMETERS = (
    Param('output', '', 'Bag folder to write (metadata.yaml and <name>_0.mcap), or a single file '
          'if it ends in .mcap; empty for the folder run_<UTC time> in the working directory.',
          read_only=True),
    Param('topics', list(GRAPH_TOPICS), 'Topics to record (types come from the graph). '
          'Default: every topic of the graph.', read_only=True),
    Param('compression', 'zstd', 'Chunk compression.', choices=tuple(sorted(COMPRESSIONS)),
          read_only=True),
    Param('chunk_size', DEFAULT_CHUNK_SIZE, 'Uncompressed bytes per chunk (rosbag2: 768 KiB).',
          low=1, high=1 << 30, read_only=True),
    Param('flush_period', 0.0, 'Wall-clock seconds after which the chunk in progress is written '
          'out at the latest (bounds what a killed recorder loses); 0 for chunks of chunk_size '
          'only.', low=0.0, high=3600.0, read_only=True),
    Param('discovery_period', 0.1, 'Wall-clock seconds between looks at the graph for new '
          'publishers.', low=0.01, high=60.0, read_only=True),
    Param('queue_depth', 1000, 'Keep-last depth of each subscription.', low=1, high=100000,
          read_only=True),
    Param('wait_for_publishers', True, 'Subscribe to a topic once it has a publisher, with a QoS '
          'adapted to its offers (as ros2 bag record). False: subscribe to the graph topics at '
          'once with their documented QoS, so that nothing published after the start is missed '
          '(in-process use).', read_only=True),
    Param('run_metadata', '', 'JSON object of strings describing the run (scenario, its YAML, git '
          'commit, parameters: hqp_dmp.run_metadata), written into the custom_data of the bag '
          'and the hqp_dmp metadata record.', read_only=True),
    Param('diagnostics', True, 'Write each /hqp/status message also on /diagnostics (same type), '
          'where the diagnostics panels of Foxglove look by default.', read_only=True),
    Param('tf', True, 'Write /tf and /tf_static (tf2_msgs/TFMessage of the UR10 links) computed '
          'from /joint_states.', read_only=True),
)


class Recorder(Node):
    """Records topics to MCAP; add it to any executor, call :meth:`close` when done.

    In another process's executor, for example::

        recorder = Recorder(context=context, parameter_overrides=[
            Parameter('output', value='run.mcap'), Parameter('use_sim_time', value=True),
            Parameter('wait_for_publishers', value=False)])
        executor.add_node(recorder)
        ...
        recorder.close()

    Args:
        node_name: Node name.
        **kwargs: Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``...).
    """

    def __init__(self, node_name: str = 'recorder', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(self, PARAMETERS)
        output, topics, compression = values['output'], values['topics'], values['compression']
        run_metadata, self._depth = values['run_metadata'], values['queue_depth']
        chunk_size, flush_period = values['chunk_size'], values['flush_period']
        try:
            self._run_metadata = {str(k): str(v) for k, v in
                                  (json.loads(run_metadata) if run_metadata else {}).items()}
        except (ValueError, AttributeError):
            raise ValueError(f'run_metadata must be a JSON object, got {run_metadata!r}') from None
        if not topics or any(not t.startswith('/') for t in topics):
            raise ValueError(f'topics must be absolute topic names, got {list(topics)}')
        self._wanted = list(dict.fromkeys(topics))
        target = os.path.abspath(output) if output else default_output()
        self._writer = RosMcapWriter(target, compression=compression, chunk_size=chunk_size,
                                     bag_folder=not is_single_file(target))
        self.output = self._writer.path
        self.bag_folder = self._writer.folder
        robot = declare_robot(self)
        self._tf = (TfFromJoints(robot.urdf_path) if values['tf'] and JOINT_STATES in self._wanted
                    else None)
        self.counts: dict[str, int] = ({TF_TOPIC: 0, TF_STATIC_TOPIC: 0} if self._tf is not None
                                       else {})
        self._tf_channel: int | None = None
        self._tf_static_channel: int | None = None
        if self._tf is not None:
            self._tf_channel = self._writer.add_channel(TF_TOPIC, TF_MESSAGE, [TF_QOS])
            self._tf_static_channel = self._writer.add_channel(TF_STATIC_TOPIC, TF_MESSAGE,
                                                               [TF_STATIC_QOS])
        self._diagnostics_channel: int | None = None
        mirror = values['diagnostics']
        if mirror and STATUS_TOPIC in self._wanted and DIAGNOSTICS_TOPIC not in self._wanted:
            self._diagnostics_channel = self._writer.add_channel(
                DIAGNOSTICS_TOPIC, GRAPH_TOPICS[STATUS_TOPIC], [DEFAULT_OFFER])
            self.counts[DIAGNOSTICS_TOPIC] = 0
        self._start_log_time = self.get_clock().now().nanoseconds
        self._latched: set[str] = set()
        self._record_lock = threading.Lock()
        self._record_subs: dict[str, Any] = {}
        self._channels: dict[str, int | None] = {}
        self._warned: set[str] = set()
        self._wall_start = time.time_ns()
        self._log_span: list[int] = []
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(values['discovery_period'],
                                                  self.discover, clock=steady)
        self._flush_timer = (self.create_timer(flush_period, self._writer.flush, clock=steady)
                             if flush_period > 0.0 else None)
        if not values['wait_for_publishers']:
            for topic in self._wanted:
                if topic in GRAPH_TOPICS:
                    self._subscribe(topic, [GRAPH_TOPICS[topic]], None)
        self.discover()
        self.get_logger().info(
            f'recording {len(self._wanted)} topics to {self.bag_folder or self.output}')

    @property
    def subscribed_topics(self) -> list[str]:
        """Topics subscribed so far."""
        return list(self._record_subs)

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        if self._writer.closed:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in self._wanted:
            if topic in self._record_subs or topic not in graph:
                continue
            offers = self.get_publishers_info_by_topic(topic)
            if not offers:
                continue
            self._subscribe(topic, graph[topic], offers)

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _subscribe(self, topic: str, types: list[str], offers: list | None) -> None:
        expected = GRAPH_TOPICS.get(topic)
        if len(types) != 1 or (expected and types[0] != expected):
            self._warn_once(topic, f'not recording {topic}: its type is {types}, '
                                   f'expected {expected or "a single type"}')
            return
        try:
            msg_type = import_message(types[0])
        except ImportError as error:
            self._warn_once(topic, f'not recording {topic}: {error}')
            return
        if offers is None:
            qos = EARLY_QOS.get(topic, QoSProfile(depth=self._depth))
            offered = self.get_publishers_info_by_topic(topic)
            profiles = ([info.qos_profile for info in offered] if offered
                        else [GRAPH_OFFERS.get(topic, DEFAULT_OFFER)])
        else:
            profiles = [info.qos_profile for info in offers]
            qos = bag_qos.adapt_request_to_offers(profiles, depth=self._depth)
        channel = self._writer.add_channel(topic, types[0], profiles)
        if all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles):
            self._latched.add(topic)
        self.counts.setdefault(topic, 0)
        self._channels[topic] = channel

        def on_message(data: bytes, info: dict) -> None:
            self._record(topic, types[0], data, info)

        self._record_subs[topic] = self.create_subscription(
            msg_type, topic, on_message, qos, raw=True)
        self.get_logger().debug(f'recording {topic} [{types[0]}]')

    def _record(self, topic: str, type_name: str, data: bytes, info: dict) -> None:
        log_time = self.get_clock().now().nanoseconds
        publish_time = int(info.get('source_timestamp') or 0) or time.time_ns()
        with self._record_lock:
            if self._writer.closed:
                return
            if topic in self._latched and self.counts[topic] == 0:
                log_time = self._start_log_time
            self._writer.write(self._channels[topic], data, log_time, publish_time)
            self.counts[topic] += 1
            self._log_span = [min(self._log_span[0], log_time), max(self._log_span[1], log_time)
                              ] if self._log_span else [log_time, log_time]
            if topic == STATUS_TOPIC and self._diagnostics_channel is not None:
                self._writer.write(self._diagnostics_channel, data, log_time, publish_time)
                self.counts[DIAGNOSTICS_TOPIC] += 1
            if topic == JOINT_STATES and self._tf is not None:
                self._record_tf(data, log_time, publish_time)

    def _record_tf(self, data: bytes, log_time: int, publish_time: int) -> None:
        try:
            result = self._tf.tf_from_joint_state(data)
        except (ValueError, TypeError) as error:
            self._warn_once('tf', f'no /tf for a joint state: {error}')
            return
        if result is None:
            return
        tf, stamp = result
        if self.counts[TF_STATIC_TOPIC] == 0:
            self._writer.write(self._tf_static_channel, self._tf.static_tf(stamp), log_time,
                               publish_time)
            self.counts[TF_STATIC_TOPIC] += 1
        self._writer.write(self._tf_channel, tf, log_time, publish_time)
        self.counts[TF_TOPIC] += 1

    def close(self) -> str:
        """Stop recording and finish the file (summary, metadata, ``metadata.yaml``); idempotent.

        Returns:
            The path of the MCAP file (in the bag folder, if it is one).
        """
        with self._record_lock:
            if self._writer.closed:
                return self.output
            log_start, log_end = self._log_span or (0, 0)
            self._writer.close({'hqp_dmp': {
                'wall_start_ns': self._wall_start, 'wall_end_ns': time.time_ns(),
                'log_start_ns': log_start, 'log_end_ns': log_end,
                'use_sim_time': self.get_parameter('use_sim_time').value,
                'topics': ','.join(self._wanted)} | self._run_metadata},
                custom_data=self._run_metadata)
        for timer in (self._discovery_timer, self._flush_timer):
            if timer is not None:
                self.destroy_timer(timer)
        for subscription in self._record_subs.values():
            self.destroy_subscription(subscription)
        self._record_subs.clear()
        return self.output

    def destroy_node(self) -> None:
        """Finish the file, then destroy the node."""
        self.close()
        super().destroy_node()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='hqp-dmp record', description='Record topics of a running graph to MCAP '
        '(ROS parameters after --ros-args work too: -p output:=run.mcap).')
    parser.add_argument('-o', '--output', help='bag folder (default run_<UTC time>), or a '
                        'single MCAP file if the name ends in .mcap')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='topics to record (default: every topic of the graph)')
    parser.add_argument('--compression', choices=sorted(COMPRESSIONS))
    parser.add_argument('--chunk-size', type=int, metavar='BYTES')
    parser.add_argument('--flush-period', type=float, metavar='SECONDS')
    parser.add_argument('--no-tf', action='store_true', help='do not write /tf')
    parser.add_argument('--use-sim-time', action='store_true', help='log times on /clock')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Record until SIGINT or SIGTERM, then finish the file; returns the exit code."""
    args = sys.argv[1:] if argv is None else list(argv)
    plain = plain_arguments('hqp-dmp record', args)
    if plain is None:
        return 2
    options = _parser().parse_args(plain)
    overrides = []
    for name, value in (('output', options.output), ('topics', options.topics),
                        ('compression', options.compression),
                        ('chunk_size', options.chunk_size),
                        ('flush_period', options.flush_period)):
        if value is not None:
            overrides.append(Parameter(name, value=value))
    if options.no_tf:
        overrides.append(Parameter('tf', value=False))
    if options.use_sim_time:
        overrides.append(Parameter('use_sim_time', value=True))
    try:
        recorder = spin_node(lambda: Recorder(parameter_overrides=overrides), ['record'] + args,
                             program='hqp-dmp record')
    except STARTUP_ERRORS as error:
        print(f'hqp-dmp record: {error}', file=sys.stderr)
        return 2
    path = recorder.output
    print(f'recorded {sum(recorder.counts.values())} messages to {recorder.bag_folder or path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
