"""MCAP files in the layout ``ros2 bag`` (Jazzy) and Foxglove expect from a rosbag2 recording.

Profile ``ros2``; one schema per type, encoding ``ros2msg`` with rosbag2's definition text
(:mod:`hqp_dmp_ros.msgdefs`); one channel per topic, message encoding ``cdr``, metadata
``offered_qos_profiles`` (:mod:`hqp_dmp_ros.bag_qos`) and ``topic_type_hash``. Messages are grouped
in compressed chunks (zstd or lz4) with message indexes, and :meth:`RosMcapWriter.close` writes
the summary: schemas, channels, Statistics, chunk and metadata indexes.

Like rosbag2's MCAP plugin, the writer starts the file with a metadata record ``rosbag2``
holding ``ROS_DISTRO``, and ends it with another that adds ``serialized_metadata`` (the bag's
metadata, version 9); chunks hold 768 KiB (uncompressed) by default, rosbag2's chunk size.

With ``bag_folder=True`` the path is a rosbag2 bag folder: the file is
``<folder>/<folder name>_0.mcap`` and :meth:`RosMcapWriter.close` writes ``metadata.yaml``
next to it, so ``ros2 bag info``/``play`` and rosbag2 readers (``rosbags``) open the folder.

A chunk is closed, and written through to the operating system, once it holds ``chunk_size``
bytes or when :meth:`RosMcapWriter.flush` is called (the recorder can do so periodically). A
process killed without warning therefore leaves a file whose complete chunks are all readable
(:func:`dmp_generator.mcap_reader.iter_messages` reads such a file).
"""

import importlib.metadata
import os
import threading
from typing import Iterable, Mapping

from hqp_dmp_ros import bag_qos
from hqp_dmp_ros import msgdefs
from mcap.writer import CompressionType
from mcap.writer import Writer
from rclpy.qos import QoSProfile
import yaml

COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
ROS_DISTRO = 'jazzy'
BAG_VERSION = 9
#: rosbag2's MCAP chunk size (mcap::McapWriterOptions default), uncompressed bytes.
DEFAULT_CHUNK_SIZE = 768 * 1024
METADATA_FILE = 'metadata.yaml'
# Per-message bytes a chunk holds besides the payload (record header, times, index entry).
_MESSAGE_OVERHEAD = 47


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return 'unknown'


def library() -> str:
    """Return the header's library string, ``name version`` as libmcap (rosbag2) writes it."""
    return f'hqp_dmp {_version("hqp_dmp")} (mcap {_version("mcap")})'


class RosMcapWriter:
    """Writes serialized ROS 2 messages to an MCAP file; thread-safe.

    Args:
        path: File to create (parent directories are created), or the bag folder.
        compression: ``zstd``, ``lz4`` or ``none``.
        chunk_size: Uncompressed bytes after which a chunk is closed and written out.
        definitions: Source of schema texts; default the installed ``.msg`` files.
        bag_folder: ``path`` is a rosbag2 bag folder (see the module docstring).
    """

    def __init__(self, path: str, compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 definitions: msgdefs.MessageDefinitions | None = None,
                 bag_folder: bool = False) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                             f'not {compression!r}')
        if chunk_size < 1:
            raise ValueError(f'chunk_size must be positive, not {chunk_size}')
        self.folder = os.path.abspath(path) if bag_folder else None
        if self.folder is not None:
            name = os.path.basename(self.folder.rstrip(os.sep))
            self.path = os.path.join(self.folder, f'{name}_0.mcap')
            os.makedirs(self.folder, exist_ok=True)
            # A metadata.yaml left by an earlier recording would describe another file.
            stale = os.path.join(self.folder, METADATA_FILE)
            if os.path.exists(stale):
                os.remove(stale)
        else:
            self.path = os.path.abspath(path)
            os.makedirs(os.path.dirname(self.path), exist_ok=True)
        self._definitions = definitions or msgdefs.MessageDefinitions()
        self._stream = open(self.path, 'wb')
        # The writer's own size trigger is disabled: chunks are closed here, so that every closed
        # chunk is also flushed out of Python's buffer.
        self._writer = Writer(self._stream, chunk_size=1 << 62,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile='ros2', library=library())
        self._writer.add_metadata('rosbag2', {'ROS_DISTRO': ROS_DISTRO})
        self._chunk_size = chunk_size
        self._pending = 0
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[int, dict] = {}
        self._start = None
        self._end = None
        self._count = 0
        self.closed = False

    def add_channel(self, topic: str, type_name: str,
                    offered_qos: Iterable[QoSProfile] | str = (),
                    type_hash: str | None = None) -> int:
        """Register a topic (once) and return its channel id.

        Args:
            topic: Topic name.
            type_name: ``pkg/msg/Type``.
            offered_qos: The publishers' profiles, or their rosbag2 YAML.
            type_hash: ``RIHS01_...``; looked up from the installed type if ``None``.

        Raises:
            ValueError: The topic is already registered with another type.
        """
        type_name = msgdefs.canonical_type_name(type_name)
        qos_yaml = offered_qos if isinstance(offered_qos, str) else bag_qos.to_yaml(offered_qos)
        type_hash = msgdefs.type_hash(type_name) if type_hash is None else str(type_hash)
        with self._lock:
            self._check_open()
            if topic in self._channels:
                known = self._topics[self._channels[topic]]['type']
                if known != type_name:
                    raise ValueError(f'{topic} is recorded as {known}, not {type_name}')
                return self._channels[topic]
            if type_name not in self._schemas:
                text = self._definitions.full_text(type_name)
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding='ros2msg', data=text.encode('utf-8'))
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
                metadata={'offered_qos_profiles': qos_yaml, 'topic_type_hash': type_hash})
            self._channels[topic] = channel_id
            self._topics[channel_id] = {'name': topic, 'type': type_name, 'qos': qos_yaml,
                                        'hash': type_hash, 'count': 0}
            return channel_id

    def write(self, channel_id: int, data: bytes, log_time: int, publish_time: int) -> None:
        """Append one serialized message.

        Args:
            channel_id: From :meth:`add_channel`.
            data: CDR bytes (with the 4-byte encapsulation header).
            log_time: Receive time, ns.
            publish_time: Send time, ns.
        """
        with self._lock:
            self._check_open()
            if channel_id not in self._topics:
                raise KeyError(f'unknown channel id {channel_id}')
            self._writer.add_message(channel_id=channel_id, log_time=int(log_time),
                                     data=bytes(data), publish_time=int(publish_time),
                                     sequence=self._topics[channel_id]['count'])
            self._topics[channel_id]['count'] += 1
            self._count += 1
            self._start = log_time if self._start is None else min(self._start, log_time)
            self._end = log_time if self._end is None else max(self._end, log_time)
            self._pending += len(data) + _MESSAGE_OVERHEAD
            if self._pending >= self._chunk_size:
                self._flush_locked()

    def flush(self) -> None:
        """Close the chunk in progress and hand everything written so far to the OS."""
        with self._lock:
            if not self.closed:
                self._flush_locked()

    def close(self, metadata: Mapping[str, Mapping[str, str]] | None = None,
              custom_data: Mapping[str, str] | None = None) -> None:
        """Write metadata records, the summary and the footer, and close the file; idempotent.

        Args:
            metadata: Extra metadata records, name to string key/values.
            custom_data: The bag metadata's ``custom_data`` (string key/values).
        """
        with self._lock:
            if self.closed:
                return
            self._writer.flush()
            info = self.bag_information(custom_data)
            self._writer.add_metadata('rosbag2', {
                'serialized_metadata': _dump(info), 'ROS_DISTRO': ROS_DISTRO})
            for name, values in (metadata or {}).items():
                self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})
            self._writer.finish()
            self._stream.close()
            if self.folder is not None:
                with open(os.path.join(self.folder, METADATA_FILE), 'w',
                          encoding='utf-8') as stream:
                    stream.write(_dump({'rosbag2_bagfile_information': info}) + '\n')
            self.closed = True

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    def _flush_locked(self) -> None:
        self._writer.flush()
        self._pending = 0

    def _check_open(self) -> None:
        if self.closed:
            raise ValueError(f'{self.path} is closed')

    def bag_information(self, custom_data: Mapping[str, str] | None = None) -> dict:
        """Return the bag's metadata as rosbag2 (Jazzy, version 9) serializes it.

        Its version tells readers that the QoS policies are names, not integers, and
        ``offered_qos_profiles`` a YAML sequence, not a string.
        """
        start = self._start or 0
        duration = (self._end - self._start) if self._count else 0
        name = os.path.basename(self.path)
        info = {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': t['name'], 'type': t['type'], 'serialization_format': 'cdr',
                    'offered_qos_profiles': yaml.safe_load(t['qos']) or [],
                    'type_description_hash': t['hash']},
                 'message_count': t['count']}
                for t in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': self._count}],
            # yaml-cpp writes an empty map as null.
            'custom_data': {str(k): str(v) for k, v in custom_data.items()} if custom_data
            else None,
            'ros_distro': ROS_DISTRO,
        }
        return info


def _dump(info: dict) -> str:
    return yaml.safe_dump(info, sort_keys=False, default_flow_style=False).strip()
