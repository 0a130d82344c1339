"""Message definitions in rosbag2's ``ros2msg`` format, read from the installed ``.msg`` files.

rosbag2 (``rosbag2_cpp::LocalMessageDefinitionSource``) stores, as an MCAP schema, the text of
the type's ``.msg`` file followed by every type it depends on, depth first, each dependency
once. A dependency is written as a newline, a line of 80 ``=``, a line ``MSG: <name>`` (the name
as it is spelt in the field that refers to it, e.g. ``std_msgs/Header``) and that type's file.
The dependencies of one file are visited in sorted order. This module reproduces that text
byte for byte, so tools that compare or parse schemas (``ros2 bag``, Foxglove, ``rosbags``,
``mcap-ros2-support``) see what rosbag2 itself would have written.

``tf2_msgs/msg/TFMessage`` has no ``.msg`` file here (rclpy's wheels lack tf2_msgs), so its one
line is written in this module; its dependencies still come from the installed files. Its type
hash (``RIHS01_``) is computed as rosidl does (:func:`compute_type_hash`: SHA-256 of the type
description and its referenced descriptions, as compact JSON without default values), from the
installed description of ``geometry_msgs/msg/TransformStamped``.
"""

import copy
import hashlib
import json
import os
import re
import sys
from typing import Iterable

DELIMITER = '=' * 80 + '\n'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'

# The .msg text of types whose package is not installed (identical to the upstream file).
HAND_WRITTEN = {
    TF_MESSAGE: 'geometry_msgs/TransformStamped[] transforms\n',
}
# rosidl's FieldType ids: a nested type, as an unbounded sequence (1 + 144).
_NESTED_UNBOUNDED_SEQUENCE = 145
# The type descriptions of HAND_WRITTEN types: (fields, the nested types they refer to).
HAND_WRITTEN_FIELDS = {
    TF_MESSAGE: ([('transforms', _NESTED_UNBOUNDED_SEQUENCE,
                   'geometry_msgs/msg/TransformStamped')], ['geometry_msgs/msg/TransformStamped']),
}

# rosbag2's field-type pattern: the first word of a line, optionally followed by an array suffix.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'))
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')


class DefinitionNotFoundError(LookupError):
    """No ``.msg`` file (and no hand-written text) exists for a type."""


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """Split ``pkg/msg/Type`` or ``pkg/Type`` into package, namespace and type.

    Args:
        type_name: A ROS interface name.

    Returns:
        ``(package, namespace, type)``; the namespace defaults to ``msg``.

    Raises:
        ValueError: The name is not of either form.
    """
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise ValueError(f'not a ROS message type name: {type_name!r} (expected pkg/msg/Type)')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def canonical_type_name(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``."""
    return '/'.join(split_type_name(type_name))


def default_prefixes() -> list[str]:
    """Install prefixes to search, in order: ``AMENT_PREFIX_PATH``, then this interpreter's."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    return prefixes


def parse_dependencies(text: str, package: str) -> list[str]:
    """Return the non-primitive field types of a ``.msg`` text, sorted, as rosbag2 finds them.

    Args:
        text: The ``.msg`` file contents.
        package: The package of the message, for types written without one.

    Returns:
        Sorted unique type names as written (``pkg/Type``), relative names made absolute.
    """
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


class MessageDefinitions:
    """Resolves and caches full ``ros2msg`` definitions.

    Args:
        prefixes: Install prefixes whose ``share/<pkg>/msg/<Type>.msg`` are read; default
            :func:`default_prefixes`.
        hand_written: ``pkg/msg/Type`` to ``.msg`` text for types that are not installed.
    """

    def __init__(self, prefixes: Iterable[str] | None = None,
                 hand_written: dict[str, str] | None = None) -> None:
        self._prefixes = list(default_prefixes() if prefixes is None else prefixes)
        self._hand_written = dict(HAND_WRITTEN if hand_written is None else hand_written)
        self._texts: dict[str, str] = {}
        self._full: dict[str, str] = {}

    def msg_text(self, type_name: str) -> str:
        """Return the ``.msg`` file text of one type (no dependencies).

        Raises:
            DefinitionNotFoundError: No installed file and no hand-written text.
        """
        package, namespace, name = split_type_name(type_name)
        key = f'{package}/{namespace}/{name}'
        if key in self._texts:
            return self._texts[key]
        if key in self._hand_written:
            text = self._hand_written[key]
        else:
            for prefix in self._prefixes:
                path = os.path.join(prefix, 'share', package, namespace, name + '.msg')
                if os.path.isfile(path):
                    with open(path, 'rb') as stream:
                        text = stream.read().decode('utf-8')
                    break
            else:
                raise DefinitionNotFoundError(
                    f'no {package}/{namespace}/{name}.msg under share/ of {self._prefixes}')
        self._texts[key] = text
        return text

    def full_text(self, type_name: str) -> str:
        """Return the complete rosbag2 ``ros2msg`` definition of a type.

        Args:
            type_name: ``pkg/msg/Type`` (or ``pkg/Type``).

        Returns:
            The definition followed by its dependencies, in rosbag2's format.
        """
        if type_name not in self._full:
            seen: set[str] = set()
            self._full[type_name] = self._append(type_name, seen, depth=50)
        return self._full[type_name]

    def _append(self, type_name: str, seen: set[str], depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f'message definitions nest too deeply at {type_name}')
        text = self.msg_text(type_name)
        result = [text]
        for dependency in parse_dependencies(text, split_type_name(type_name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += ['\n', DELIMITER, f'MSG: {dependency}\n',
                           self._append(dependency, seen, depth - 1)]
        return ''.join(result)


_DEFAULT = MessageDefinitions()


def full_text(type_name: str) -> str:
    """Return the rosbag2 ``ros2msg`` definition of a type from the default install prefixes."""
    return _DEFAULT.full_text(type_name)


def _description_file(type_name: str, prefixes: Iterable[str] | None) -> dict | None:
    package, namespace, name = split_type_name(type_name)
    for prefix in default_prefixes() if prefixes is None else prefixes:
        path = os.path.join(prefix, 'share', package, namespace, name + '.json')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as stream:
                return json.load(stream)
    return None


def compute_type_hash(description: dict) -> str:
    """Return the ``RIHS01_`` hash of a type description as rosidl computes it.

    Args:
        description: ``{'type_description': ..., 'referenced_type_descriptions': [...]}``, the
            ``type_description_msg`` of a rosidl ``<Type>.json``.
    """
    hashable = copy.deepcopy(description)
    for entry in [hashable['type_description']] + hashable['referenced_type_descriptions']:
        for field in entry['fields']:
            field.pop('default_value', None)
    text = json.dumps(hashable, ensure_ascii=True, allow_nan=False, indent=None,
                      separators=(', ', ': '), sort_keys=False)
    return 'RIHS01_' + hashlib.sha256(text.encode('utf-8')).hexdigest()


def hand_written_description(type_name: str, prefixes: Iterable[str] | None = None) -> dict:
    """Return the rosidl type description of a :data:`HAND_WRITTEN` type.

    Raises:
        DefinitionNotFoundError: A nested type's description is not installed.
    """
    fields, nested = HAND_WRITTEN_FIELDS[canonical_type_name(type_name)]
    referenced: dict[str, dict] = {}
    for dependency in nested:
        found = _description_file(dependency, prefixes)
        if found is None:
            raise DefinitionNotFoundError(f'no {dependency}.json under share/')
        own = found['type_description_msg']
        for entry in [own['type_description']] + own['referenced_type_descriptions']:
            referenced[entry['type_name']] = entry
    return {
        'type_description': {'type_name': canonical_type_name(type_name), 'fields': [
            {'name': name, 'type': {'type_id': type_id, 'capacity': 0, 'string_capacity': 0,
                                    'nested_type_name': nested_name}, 'default_value': ''}
            for name, type_id, nested_name in fields]},
        'referenced_type_descriptions': [referenced[k] for k in sorted(referenced)],
    }


def type_hash(type_name: str, prefixes: Iterable[str] | None = None) -> str:
    """Return the ``RIHS01_...`` type hash of a type, or ``''`` if unknown.

    rosbag2 (Jazzy) stores it as the channel metadata ``topic_type_hash``; the hash comes from the
    ``<Type>.json`` that rosidl installs next to the ``.msg`` file, or for a
    :data:`HAND_WRITTEN` type is computed from its description.
    """
    canonical = canonical_type_name(type_name)
    found = _description_file(canonical, prefixes)
    if found is not None:
        for entry in found.get('type_hashes', []):
            if entry.get('type_name') == canonical:
                return str(entry.get('hash_string', ''))
        return ''
    if canonical in HAND_WRITTEN_FIELDS:
        try:
            return compute_type_hash(hand_written_description(canonical, prefixes))
        except DefinitionNotFoundError:
            return ''
    return ''
