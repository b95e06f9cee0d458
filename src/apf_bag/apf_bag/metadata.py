"""rosbag2 ``metadata.yaml``, every version from 1 (Dashing) to 9 (Jazzy), read strictly.

Field by version, as ``rosbag2_storage/yaml.hpp`` decodes them: ``version``, ``storage_identifier``,
``relative_file_paths``, ``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``,
``message_count`` and ``topics_with_message_count`` (``topic_metadata``: ``name``, ``type``,
``serialization_format``) always; ``compression_format`` and ``compression_mode`` from 3;
``offered_qos_profiles`` from 4 (a YAML *string* up to 8, a list in 9); ``files`` from 5;
``custom_data`` from 6; ``type_description_hash`` from 7; ``ros_distro`` from 8. QoS policies are
integers up to version 8 (rmw's enum values) and names in 9. Keys a version does not know are
tolerated when present (writers add them early), keys it requires are checked.

Pure: no ROS imports. A bad document raises :class:`BadMetadataError` naming the file and field.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from apf_common import yamlio

from .errors import BadMetadataError
from .typenames import normalize_type

NEWEST_VERSION = 9
METADATA_MAX_BYTES = 64 * 1024 * 1024  # a metadata.yaml larger than this is not a real one
_INT64_MAX = 2**63 - 1
# Durations rmw implementations returned as "infinite" in Foxy (rosbag2_storage/qos.cpp).
_FOXY_INFINITE = {(0x7FFFFFFFFFFFFFFF // 1_000_000_000, 0x7FFFFFFFFFFFFFFF % 1_000_000_000),
                  (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}
INFINITE = QosTime(9223372036, 854775807)


@dataclass(frozen=True)
class TopicMetadata:
    """One topic of a bag, as ``metadata.yaml`` (or a storage file) describes it.

    Attributes:
        name: Topic name as recorded (rosbag2 keeps relative names such as ``AAA`` as they are).
        msgtype: Type in ``pkg/msg/Name`` form (Dashing's ``pkg/Name`` normalised).
        serialization_format: ``cdr`` for every ROS 2 bag.
        offered_qos: The recorded publishers' QoS profiles (empty before version 4).
        type_hash: ``RIHS01_...`` (version 7+), else empty.
        message_count: Messages of this topic in the bag.
    """

    name: str
    msgtype: str
    serialization_format: str = 'cdr'
    offered_qos: tuple[Qos, ...] = ()
    type_hash: str = ''
    message_count: int = 0


@dataclass(frozen=True)
class FileInfo:
    """One storage file of the bag (``files``, version 5+)."""

    path: str
    start_ns: int
    duration_ns: int
    message_count: int


@dataclass(frozen=True)
class BagMetadata:
    """A bag's ``rosbag2_bagfile_information``.

    Attributes:
        version: Metadata version (1-9).
        storage_identifier: ``sqlite3`` or ``mcap``.
        relative_file_paths: Storage file names, in recording order (basenames only).
        start_ns: Receive time of the first message [ns since the epoch]; 0 for an empty bag.
        duration_ns: Last minus first receive time [ns].
        message_count: Messages in the bag.
        topics: Every topic, including those with no message.
        compression_format: ``zstd`` or empty.
        compression_mode: ``file``, ``message`` or empty (lower case).
        files: Per-file information (version 5+), else empty.
        ros_distro: Distro that wrote the bag (version 8+), else empty.
        custom_data: User key/values (version 6+).
    """

    version: int
    storage_identifier: str
    relative_file_paths: tuple[str, ...]
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicMetadata, ...]
    compression_format: str = ''
    compression_mode: str = ''
    files: tuple[FileInfo, ...] = ()
    ros_distro: str = ''
    custom_data: Mapping[str, str] = field(default_factory=dict)


class _Fields:
    """Typed access to a mapping, raising BadMetadataError with the field's path."""

    def __init__(self, source: str, doc: object, where: str) -> None:
        if not isinstance(doc, dict):
            raise BadMetadataError(f'{source}: {where or "document"} must be a mapping, '
                                   f'got {_kind(doc)}')
        self.source, self.doc, self.where = source, doc, where

    def _path(self, key: str) -> str:
        return f'{self.where}.{key}' if self.where else key

    def has(self, key: str) -> bool:
        return key in self.doc

    def raw(self, key: str) -> Any:
        if key not in self.doc:
            raise BadMetadataError(f'{self.source}: {self._path(key)} is missing')
        return self.doc[key]

    def integer(self, key: str, lo: int = 0, hi: int = 2**64 - 1) -> int:
        value = self.raw(key)
        if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
            raise BadMetadataError(f'{self.source}: {self._path(key)} must be an integer in '
                                   f'[{lo}, {hi}], got {_short(value)}')
        return value

    def text(self, key: str, default: str | None = None) -> str:
        if default is not None and self.doc.get(key) is None:
            return default
        value = self.raw(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return str(value)  # yaml-cpp writes some strings unquoted
        if not isinstance(value, str):
            raise BadMetadataError(f'{self.source}: {self._path(key)} must be a string, got '
                                   f'{_short(value)}')
        return value

    def items(self, key: str, default: list[Any] | None = None) -> list[Any]:
        if default is not None and self.doc.get(key) is None:
            return default
        value = self.raw(key)
        if not isinstance(value, list):
            raise BadMetadataError(f'{self.source}: {self._path(key)} must be a list, got '
                                   f'{_short(value)}')
        return value

    def sub(self, key: str) -> _Fields:
        return _Fields(self.source, self.raw(key), self._path(key))


def _kind(value: object) -> str:
    return type(value).__name__ if value is not None else 'nothing'


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def parse_metadata(doc: object, source: str, embedded: bool = False) -> BagMetadata:
    """Validate and convert a loaded ``metadata.yaml`` document.

    Args:
        doc: The loaded YAML (``{'rosbag2_bagfile_information': {...}}``).
        source: What to name in errors (the file).
        embedded: ``doc`` is the copy a storage file holds (the MCAP ``rosbag2`` record, the
            sqlite3 ``metadata`` table): the information itself, without the outer key.

    Raises:
        BadMetadataError: naming the field that is missing or wrong.
    """
    top = _Fields(source, doc, '')
    info = top if embedded else top.sub('rosbag2_bagfile_information')
    version = info.integer('version', 1, 1000)
    if version > NEWEST_VERSION:
        raise BadMetadataError(f'{source}: metadata version {version} is newer than this tool '
                               f'reads (1 to {NEWEST_VERSION}): update apf_bag')
    storage = info.text('storage_identifier')
    if storage not in ('sqlite3', 'mcap'):
        raise BadMetadataError(f'{source}: storage_identifier {storage!r} is not supported '
                               '(sqlite3 or mcap)')
    paths = tuple(_file_name(source, i, p)
                  for i, p in enumerate(info.items('relative_file_paths')))
    count = info.integer('message_count')
    # Signed: some writers put negative values into an empty bag's times (clamped to 0 below).
    start = max(0, info.sub('starting_time').integer('nanoseconds_since_epoch', -2**63))
    duration = max(0, info.sub('duration').integer('nanoseconds', -2**63))
    topics = tuple(_topic(source, version, i, t)
                   for i, t in enumerate(info.items('topics_with_message_count', [])))
    fmt = info.text('compression_format', '') if version >= 3 or info.has('compression_format') \
        else ''
    mode = info.text('compression_mode', '').lower() if version >= 3 or info.has(
        'compression_mode') else ''
    if mode == 'none':
        mode = ''
    if mode not in ('', 'file', 'message'):
        raise BadMetadataError(f'{source}: compression_mode {mode!r} is not FILE, MESSAGE or '
                               'empty')
    if mode and fmt != 'zstd':
        raise BadMetadataError(f'{source}: compression_format {fmt!r} is not supported (zstd)')
    files = tuple(_file_info(source, i, f) for i, f in enumerate(info.items('files', [])))
    custom = info.raw('custom_data') if info.has('custom_data') else None
    if custom is not None and not isinstance(custom, dict):
        raise BadMetadataError(f'{source}: custom_data must be a mapping, got {_short(custom)}')
    if count == 0:
        start = duration = 0  # rosbag2 writes INT64_MAX as the start of an empty bag
    return BagMetadata(
        version=version, storage_identifier=storage, relative_file_paths=paths,
        start_ns=min(start, _INT64_MAX), duration_ns=min(duration, _INT64_MAX),
        message_count=count, topics=topics, compression_format=fmt if mode else '',
        compression_mode=mode, files=files, ros_distro=info.text('ros_distro', ''),
        custom_data={str(k): str(v) for k, v in (custom or {}).items()})


def _file_name(source: str, i: int, value: object) -> str:
    if not isinstance(value, str) or not value.strip():
        raise BadMetadataError(f'{source}: relative_file_paths[{i}] must be a file name, got '
                               f'{_short(value)}')
    # Before version 4 the paths included the bag directory; a name never leaves the bag.
    name = PureWindowsPath(value).name if '\\' in value else PurePosixPath(value).name
    if name in ('', '.', '..'):
        raise BadMetadataError(f'{source}: relative_file_paths[{i}] {value!r} names no file')
    return name


def _topic(source: str, version: int, i: int, doc: object) -> TopicMetadata:
    t = _Fields(source, doc, f'topics_with_message_count[{i}]')
    meta = t.sub('topic_metadata')
    qos_value = meta.raw('offered_qos_profiles') if meta.has('offered_qos_profiles') else ''
    return TopicMetadata(
        name=_topic_name(source, meta),
        msgtype=normalize_type(meta.text('type'), where=f'{source}: {meta.where}.type'),
        serialization_format=meta.text('serialization_format', 'cdr') or 'cdr',
        offered_qos=parse_qos_profiles(qos_value, source, f'{meta.where}.offered_qos_profiles'),
        type_hash=meta.text('type_description_hash', ''),
        message_count=t.integer('message_count'))


def _topic_name(source: str, meta: _Fields) -> str:
    name = meta.text('name')
    if not name or len(name) > 1024 or any(c.isspace() or ord(c) < 32 for c in name):
        raise BadMetadataError(f'{source}: {meta.where}.name {_short(name)} is not a topic name')
    return name


def _file_info(source: str, i: int, doc: object) -> FileInfo:
    f = _Fields(source, doc, f'files[{i}]')
    return FileInfo(_file_name(source, i, f.raw('path')),
                    max(0, f.sub('starting_time').integer('nanoseconds_since_epoch', -2**63)),
                    max(0, f.sub('duration').integer('nanoseconds', -2**63)),
                    f.integer('message_count'))


def parse_qos_profiles(value: object, source: str, where: str) -> tuple[Qos, ...]:
    """The QoS profiles of one topic: a YAML string (versions 4-8) or a list (9).

    Integer policies are rmw's enum values (the same numbers in every distro: ``UNKNOWN`` stayed 3
    when Iron appended ``BEST_AVAILABLE``), names are rmw's strings (``reliable``, ``best_effort``,
    ``keep_last``, ...); Foxy's "infinite" durations become infinite.

    Raises:
        BadMetadataError: naming ``source`` and ``where``.
    """
    if value is None or value in ('', []):
        return ()
    if isinstance(value, str):
        try:
            value = yamlio.loads(value, f'{source}: {where}')
        except yamlio.YamlError as exc:
            raise BadMetadataError(str(exc)) from None
        if value is None:
            return ()
    if not isinstance(value, list):
        raise BadMetadataError(f'{source}: {where}: expected a list of QoS profiles, got '
                               f'{_short(value)}')
    return tuple(_qos(source, f'{where}[{i}]', item) for i, item in enumerate(value))


def _policy(enum: Any, value: object, where: str) -> Any:
    if isinstance(value, bool):
        raise BadMetadataError(f'{where}: expected a policy name or number, got {value!r}')
    if isinstance(value, int):
        try:
            return enum(value)
        except ValueError:
            return enum.UNKNOWN
    if isinstance(value, str):
        return enum.__members__.get(value.strip().upper(), enum.UNKNOWN)
    raise BadMetadataError(f'{where}: expected a policy name or number, got {_short(value)}')


def _time(q: _Fields, key: str) -> QosTime:
    if not q.has(key):
        return INFINITE
    t = q.sub(key)
    sec, nsec = t.integer('sec'), t.integer('nsec')
    if (sec, nsec) in _FOXY_INFINITE or sec >= 9223372036:
        return INFINITE
    return QosTime(sec, nsec)


def _qos(source: str, where: str, doc: object) -> Qos:
    q = _Fields(source, doc, where)
    at = f'{source}: {where}'
    return Qos(_policy(QosHistory, q.raw('history'), at) if q.has('history')
               else QosHistory.SYSTEM_DEFAULT,
               q.integer('depth', 0, 2**31 - 1) if q.has('depth') else 0,
               _policy(QosReliability, q.raw('reliability'), at) if q.has('reliability')
               else QosReliability.SYSTEM_DEFAULT,
               _policy(QosDurability, q.raw('durability'), at) if q.has('durability')
               else QosDurability.SYSTEM_DEFAULT,
               _time(q, 'deadline'), _time(q, 'lifespan'),
               _policy(QosLiveliness, q.raw('liveliness'), at) if q.has('liveliness')
               else QosLiveliness.SYSTEM_DEFAULT,
               _time(q, 'liveliness_lease_duration'),
               bool(q.raw('avoid_ros_namespace_conventions'))
               if q.has('avoid_ros_namespace_conventions') else False)


def load_metadata_text(text: str, source: str, embedded: bool = False) -> BagMetadata:
    """Parse ``metadata.yaml`` text (also the copy MCAP/sqlite3 files embed).

    Raises:
        BadMetadataError: not YAML, or not a valid rosbag2 metadata document.
    """
    try:
        doc = yamlio.loads(text, source)
    except yamlio.YamlError as exc:
        raise BadMetadataError(str(exc)) from None
    return parse_metadata(doc, source, embedded)


def read_metadata(path: Path) -> BagMetadata:
    """Read and validate a bag's ``metadata.yaml`` (bounded in size, binary refused).

    Raises:
        BadMetadataError: naming the file and what is wrong with it.
    """
    try:
        text = yamlio.read_text(path, METADATA_MAX_BYTES, 'bag metadata')
    except yamlio.YamlError as exc:
        raise BadMetadataError(str(exc)) from None
    return load_metadata_text(text, str(path))


def topics_by_name(topics: Sequence[TopicMetadata]) -> dict[str, TopicMetadata]:
    """Topics keyed by name; the same topic listed twice (e.g. per split file) is summed."""
    out: dict[str, TopicMetadata] = {}
    for t in topics:
        if t.name in out:
            prev = out[t.name]
            out[t.name] = TopicMetadata(prev.name, prev.msgtype, prev.serialization_format,
                                        prev.offered_qos + t.offered_qos,
                                        prev.type_hash or t.type_hash,
                                        prev.message_count + t.message_count)
        else:
            out[t.name] = t
    return out
