"""The fields of the first markers of a serialized MarkerArray, read straight from its CDR.

rclpy's deserialisation builds some twenty Python objects per marker, all holding the GIL that
the control loop needs, and the obstacle tracker reads ten of their fields. Reading those
fields from the bytes costs a fraction of it, and the markers beyond the first ones are never
read at all (``input_checks.MAX_MARKERS_PER_MESSAGE``).

The layout is Jazzy's visualization_msgs/Marker in classic CDR (as Fast DDS sends ROS types):
alignment is relative to the 4-byte encapsulation header.
"""

import struct
from typing import Callable

from hqp_dmp_ros.conversions import MarkerRecord

#: Per byte order (little endian?): a count (uint32); id, type, action (int32); pose (7 float64)
#: and scale (3 float64); a time (int32 sec, uint32 nanosec).
_LAYOUTS = {little: (struct.Struct(e + 'I').unpack_from, struct.Struct(e + 'iii').unpack_from,
                     struct.Struct(e + '10d').unpack_from, struct.Struct(e + 'iI').unpack_from)
            for little, e in ((True, '<'), (False, '>'))}
#: The fields after ``frame_locked``, as (bytes per element, alignment) of a sequence or string
#: (a string is a sequence of bytes with its NUL), or (8, 0) for texture.header.stamp: points,
#: colors, texture_resource, texture.header.stamp, texture.header.frame_id, texture.format,
#: texture.data, uv_coordinates, text, mesh_resource, mesh_file.filename, mesh_file.data.
_TAIL = ((24, 8), (16, 4), (1, 1), (8, 0), (1, 1), (1, 1), (1, 1), (8, 4), (1, 1), (1, 1),
         (1, 1), (1, 1))
#: Which of ``_TAIL``'s fields are strings: empty, they hold one byte (their NUL); the byte
#: sequences texture.data and mesh_file.data hold none.
_STRINGS = (False, False, True, False, True, True, False, False, True, True, True, False)


def _empty_tail(offset: int, little: bool) -> tuple[Callable[[bytes, int], tuple], tuple, int]:
    """Return how to recognise a tail with every sequence and string empty.

    The padding is skipped, not compared: Fast DDS leaves it uninitialised.

    Args:
        offset: position of ``frame_locked``'s end modulo 4, relative to the CDR header.
        little: byte order.

    Returns:
        ``(unpack_from of the tail's counts and stamp, the values of an empty tail, its length
        in bytes)``.
    """
    layout, expected, pos = '', [], offset
    for (element, align), string in zip(_TAIL, _STRINGS):
        pad = (-pos) % 4
        layout += f'{pad}x' if pad else ''
        pos += pad
        if align == 0:
            layout += 'iI'
            expected += [0, 0]
            pos += 8
        else:
            layout += 'I' + ('x' if string else '')
            expected.append(1 if string else 0)
            pos += 4 + string
    layout += 'x'  # mesh_use_embedded_materials
    pos += 1
    return (struct.Struct(('<' if little else '>') + layout).unpack_from, tuple(expected),
            pos - offset)


#: Per byte order and offset modulo 4 at the start of the tail: what almost every marker ends
#: with, matched by one unpack instead of read field by field.
_EMPTY_TAILS = {little: [_empty_tail(offset, little) for offset in range(4)]
                for little in (True, False)}


def skip_tail(data: bytes, pos: int, count: Callable[[bytes, int], tuple[int]]) -> int:
    """Return the position after the tail that starts at ``pos`` (after ``frame_locked``)."""
    for element, align in _TAIL:
        pos += (4 - pos) % 4
        if align == 0:
            pos += 8
            continue
        (n,) = count(data, pos)
        pos += 4
        if n:
            if align == 8:
                pos += (4 - pos) % 8
            pos += n * element
    return pos + 1  # mesh_use_embedded_materials


def _text(data: bytes, pos: int, count: Callable[[bytes, int], tuple[int]]
          ) -> tuple[str, int]:
    """Read a CDR string at ``pos`` (aligned); return it and the position after it."""
    (size,) = count(data, pos)
    start = pos + 4
    end = start + size
    if end > len(data):
        raise ValueError('CDR buffer ends inside a marker')
    try:
        return data[start:end - 1 if size else end].decode(), end
    except UnicodeDecodeError as error:
        raise ValueError(f'a marker string is not UTF-8: {error}') from None


def _read(data: bytes, keep: int) -> tuple[list[MarkerRecord], int]:
    little = data[1] == 1
    count, ids, pose, time_ = _LAYOUTS[little]
    tails = _EMPTY_TAILS[little]
    (total,) = count(data, 4)
    pos = 8
    records = []
    for _ in range(min(total, keep)):
        pos += (4 - pos) % 4
        sec, nanosec = time_(data, pos)  # header.stamp
        frame_id, pos = _text(data, pos + 8, count)
        pos += (4 - pos) % 4
        ns, pos = _text(data, pos, count)
        pos += (4 - pos) % 4
        marker_id, marker_type, action = ids(data, pos)
        pos += 12
        pos += (4 - pos) % 8
        geometry = pose(data, pos)
        # color (16 bytes), then lifetime, both 4-aligned after the 8-aligned floats.
        life_sec, life_nanosec = time_(data, pos + 96)
        pos += 105  # past frame_locked
        unpack_tail, empty, length = tails[pos % 4]
        if len(data) >= pos + length and unpack_tail(data, pos) == empty:
            pos += length
        else:
            pos = skip_tail(data, pos, count)
        if pos > len(data):
            raise ValueError('CDR buffer ends inside a marker')
        records.append(MarkerRecord(ns, marker_id, frame_id, sec + nanosec * 1e-9, marker_type,
                                    action, geometry, life_sec + life_nanosec * 1e-9))
    return records, total


def read_marker_array(data: bytes, keep: int) -> tuple[list[MarkerRecord], int]:
    """Read the first ``keep`` markers of a serialized MarkerArray, without deserialising it.

    Args:
        data: the serialized message (classic CDR).
        keep: most markers to read.

    Returns:
        ``(the first markers, at most keep, as conversions.MarkerRecord, markers in data)``.

    Raises:
        ValueError: not classic CDR, the buffer ends inside a marker, or a string of a marker
            read is not UTF-8.
    """
    if len(data) < 8 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError('not a classic CDR buffer')
    try:
        return _read(data, keep)
    except struct.error:
        raise ValueError('CDR buffer ends inside a marker') from None
