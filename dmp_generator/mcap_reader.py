"""Reading recorded runs back: raw messages, channels and metadata, also from cut-off files.

The one MCAP reading module of the package: demonstrations (``dmp_generator.demos``), replay and
report all read through it. It needs no rclpy: :func:`iter_decoded` decodes with the recorded
schemas (mcap-ros2-support).

A recording is an MCAP file or a rosbag2 bag folder (``metadata.yaml`` and its ``.mcap``
file): :func:`resolve` turns either into the file to read. A complete file (with summary) is
read through its index in log-time order. A file whose writer was killed has no summary; it is
then read from the start, record by record, up to the last complete record before the cut, so
every chunk that was fully written is recovered. :func:`coverage` says which case a file is and
what time span it covers; :func:`incomplete_warning` is the one line the commands print then.
"""

from dataclasses import dataclass
import os
import struct
from typing import Any, Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel
from mcap.records import Message
from mcap.records import Metadata
from mcap.records import Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
import yaml
import zstandard

MAGIC = b'\x89MCAP0\r\n'
_TRUNCATION = (EOFError, McapError, struct.error, zstandard.ZstdError, ValueError, RuntimeError)


@dataclass(frozen=True)
class ChannelInfo:
    """One recorded topic."""

    channel_id: int
    topic: str
    type_name: str
    metadata: dict
    schema_text: str


@dataclass(frozen=True)
class RawMessage:
    """One recorded message, still serialized."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


def _channel_info(schema: Schema | None, channel: Channel) -> ChannelInfo:
    return ChannelInfo(
        channel_id=channel.id, topic=channel.topic, type_name=schema.name if schema else '',
        metadata=dict(channel.metadata),
        schema_text=schema.data.decode('utf-8') if schema else '')


@dataclass(frozen=True)
class Coverage:
    """Whether a recording is complete, and the log times it covers.

    Attributes:
        complete: The file ends with a footer pointing at a summary.
        start_ns: Earliest log time, ns (``None`` without messages).
        end_ns: Latest readable log time, ns.
        messages: Messages readable.
    """

    complete: bool
    start_ns: int | None
    end_ns: int | None
    messages: int

    @property
    def duration_s(self) -> float:
        """Covered span, s (0 without messages)."""
        if self.start_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9


def resolve(path: str) -> str:
    """Return the MCAP file of a recording given as a file or as a rosbag2 bag folder.

    A folder's file is the first ``relative_file_paths`` entry of its ``metadata.yaml``, or
    else its first ``.mcap`` file by name: like rosbag2, a recorder writes ``metadata.yaml``
    when it closes, so a killed one leaves none.

    Raises:
        FileNotFoundError: No such file or folder, or a folder without an MCAP file.
    """
    if os.path.isfile(path):
        return path
    if not os.path.isdir(path):
        raise FileNotFoundError(f'no recording at {path}')
    metadata_path = os.path.join(path, 'metadata.yaml')
    if os.path.isfile(metadata_path):
        with open(metadata_path, encoding='utf-8') as stream:
            try:
                info = yaml.safe_load(stream) or {}
            except yaml.YAMLError:
                info = {}
        files = info.get('rosbag2_bagfile_information', {}).get('relative_file_paths') or []
        for name in files:
            candidate = os.path.join(path, name)
            if os.path.isfile(candidate):
                return candidate
    found = sorted(name for name in os.listdir(path) if name.endswith('.mcap'))
    if not found:
        raise FileNotFoundError(f'no .mcap file in the bag folder {path}')
    return os.path.join(path, found[0])


def coverage(path: str) -> Coverage:
    """Return whether the file is complete and the log-time span its messages cover."""
    if has_summary(path):
        with open(path, 'rb') as stream:
            statistics = make_reader(stream).get_summary().statistics
        if statistics is not None:
            count = statistics.message_count
            return Coverage(True, statistics.message_start_time if count else None,
                            statistics.message_end_time if count else None, count)
        complete = True
    else:
        complete = False
    start = end = None
    count = 0
    for message in iter_messages(path, log_time_order=False):
        start = message.log_time if start is None else min(start, message.log_time)
        end = message.log_time if end is None else max(end, message.log_time)
        count += 1
    return Coverage(complete, start, end, count)


def incomplete_warning(covered: Coverage) -> str:
    """Return the warning for an incomplete recording (times from its first message)."""
    return (f'recording ends at t = {covered.duration_s:.3f} s (no footer: killed?); '
            f'`mcap recover` can rebuild its index ({covered.messages} messages readable)')


def check_mcap(path: str) -> None:
    """Refuse a file that does not start like an MCAP file (a cut-off magic is accepted).

    Raises:
        FileNotFoundError: No such file.
        ValueError: Not an MCAP file.
    """
    with open(path, 'rb') as stream:
        start = stream.read(len(MAGIC))
    if not MAGIC.startswith(start):
        raise ValueError(f'{path} is not an MCAP file')


def has_summary(path: str) -> bool:
    """Return whether the file ends with a valid footer that points at a summary.

    A file cut at an arbitrary byte can end in bytes that parse as a footer whose summary
    offset is garbage, so the closing magic must be there too and a bad offset is refused.
    """
    check_mcap(path)
    with open(path, 'rb') as stream:
        size = stream.seek(0, os.SEEK_END)
        if size < 2 * len(MAGIC):
            return False
        stream.seek(size - len(MAGIC))
        if stream.read(len(MAGIC)) != MAGIC:
            return False
        stream.seek(0)
        try:
            summary = make_reader(stream).get_summary()
        except _TRUNCATION + (OSError,):
            return False
    return summary is not None


def _stream_records(path: str) -> Iterator[object]:
    with open(path, 'rb') as stream:
        records = StreamReader(stream).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except _TRUNCATION:
                return
            yield record


def channels(path: str) -> list[ChannelInfo]:
    """Return the channels of a recording, in id order."""
    if has_summary(path):
        with open(path, 'rb') as stream:
            summary = make_reader(stream).get_summary()
        return [_channel_info(summary.schemas.get(c.schema_id), c)
                for _, c in sorted(summary.channels.items())]
    schemas: dict[int, Schema] = {}
    found = []
    for record in _stream_records(path):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            found.append(_channel_info(schemas.get(record.schema_id), record))
    return found


def iter_messages(path: str, topics: Iterable[str] | None = None,
                  log_time_order: bool = True) -> Iterator[RawMessage]:
    """Yield the recorded messages.

    Args:
        path: The MCAP file.
        topics: Only these topics; all if ``None``.
        log_time_order: By log time (complete files only; messages with equal log times come
            in no defined order); else in file order, which for the recorder is the order of
            reception.
    """
    wanted = None if topics is None else set(topics)
    if has_summary(path):
        with open(path, 'rb') as stream:
            for schema, channel, message in make_reader(stream).iter_messages(
                    topics=None if wanted is None else sorted(wanted),
                    log_time_order=log_time_order):
                yield RawMessage(channel.topic, schema.name if schema else '', message.log_time,
                                 message.publish_time, bytes(message.data))
        return
    schemas: dict[int, Schema] = {}
    known: dict[int, Channel] = {}
    for record in _stream_records(path):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            known[record.id] = record
        elif isinstance(record, Message):
            channel = known[record.channel_id]
            if wanted is None or channel.topic in wanted:
                schema = schemas.get(channel.schema_id)
                yield RawMessage(channel.topic, schema.name if schema else '', record.log_time,
                                 record.publish_time, bytes(record.data))


def iter_decoded(path: str, topics: Iterable[str] | None = None
                 ) -> Iterator[tuple[RawMessage, object]]:
    """Yield the recorded messages in log-time order, each with its decoded form.

    Messages are decoded with the schema recorded in the file (mcap-ros2-support's dynamic
    types: attribute access as on a ROS message, no rclpy).

    Args:
        path: The MCAP file.
        topics: Only these topics; all if ``None``.
    """
    schemas = {c.type_name: c.schema_text for c in channels(path)}
    factory = DecoderFactory()
    decoders: dict[str, Any] = {}
    for raw in iter_messages(path, topics):
        decode = decoders.get(raw.type_name)
        if decode is None:
            schema = Schema(id=len(decoders) + 1, name=raw.type_name, encoding='ros2msg',
                            data=schemas.get(raw.type_name, '').encode('utf-8'))
            decode = decoders[raw.type_name] = factory.decoder_for('cdr', schema)
        yield raw, decode(raw.data)


def metadata(path: str) -> dict[str, dict[str, str]]:
    """Return the file's metadata records, by name (the last of a name wins)."""
    found: dict[str, dict[str, str]] = {}
    if has_summary(path):
        with open(path, 'rb') as stream:
            for record in make_reader(stream).iter_metadata():
                found[record.name] = dict(record.metadata)
        return found
    for record in _stream_records(path):
        if isinstance(record, Metadata):
            found[record.name] = dict(record.metadata)
    return found
