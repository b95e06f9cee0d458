"""Test bags laid out as the real ``ros2 bag record`` writes them, distro by distro.

Nothing here uses apf_bag's writer. Each builder follows rosbag2's own format definitions
(``ros2/rosbag2``: ``rosbag2_storage/yaml.hpp`` and ``qos.cpp`` for metadata.yaml,
``rosbag2_storage_sqlite3/sqlite_storage.cpp`` for the ``.db3`` schema versions,
``rosbag2_storage_mcap/mcap_storage.cpp`` for MCAP, ``rosbag2_compression`` for zstd) and the
bags in rosbag2's test resources (``rosbag2_py/test/resources/{mcap,sqlite3}/talker``,
``.../mcap/wbag``, ``rosbag2_tests/resources/cdr_test``, ``.../bag_with_topics_and_service_events``,
``.../compressed_bag``): same topics, types, counts, QoS strings and metadata versions. MCAP files
are written with Foxglove's ``mcap`` writer, which produces the records the C++ ``mcap`` library
under ``rosbag2_storage_mcap`` does; message payloads are real CDR from rclpy's serializer.
"""
from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml
import zstandard
from mcap.writer import CompressionType, Writer
from rcl_interfaces.msg import Log
from rclpy.serialization import serialize_message
from std_msgs.msg import String

STRING_MSGDEF = 'string data\n'

# offered_qos_profiles as yaml-cpp wrote them up to metadata version 8 (a YAML *string*, integer
# policies), e.g. the talker bag's /topic: history 3 (unknown), reliable, volatile, Foxy-era zero
# durations.
QOS_V4_TOPIC = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n'
                '    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n'
                '  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
                '  avoid_ros_namespace_conventions: false')
QOS_V4_ROSOUT = QOS_V4_TOPIC.replace('durability: 2', 'durability: 1').replace(
    'lifespan:\n    sec: 0', 'lifespan:\n    sec: 10')
# Iron (version 8): rmw's infinite durations spelled out.
QOS_V8_RELIABLE_LATCHED = (
    '- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n'
    '    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n'
    '    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n'
    '    nsec: 854775807\n  avoid_ros_namespace_conventions: false')
QOS_V8_RELIABLE = QOS_V8_RELIABLE_LATCHED.replace('durability: 1', 'durability: 2')
# Foxy's Fast DDS "infinite" (0x7FFFFFFF, 0xFFFFFFFF), as in rosbag2_tests/resources/compressed_bag.
QOS_FOXY_FASTDDS = QOS_V4_TOPIC.replace('sec: 0\n    nsec: 0',
                                        'sec: 2147483647\n    nsec: 4294967295')


def qos_v9(reliability: str = 'reliable', durability: str = 'volatile') -> list[dict[str, object]]:
    """offered_qos_profiles as Jazzy (metadata version 9) writes them: a list, policy names."""
    def inf() -> dict[str, int]:
        return {'sec': 9223372036, 'nsec': 854775807}

    return [{'history': 'unknown', 'depth': 0, 'reliability': reliability,
             'durability': durability, 'deadline': inf(), 'lifespan': inf(),
             'liveliness': 'automatic', 'liveliness_lease_duration': inf(),
             'avoid_ros_namespace_conventions': False}]


@dataclass
class Topic:
    """A topic of a test bag: its metadata and the messages recorded on it."""

    name: str
    msgtype: str
    qos: object = ''  # the offered_qos_profiles value as the writer's version stores it
    type_hash: str = ''
    msgdef: str = STRING_MSGDEF
    messages: list[tuple[int, bytes]] = field(default_factory=list)  # (receive time [ns], CDR)


def string_cdr(text: str) -> bytes:
    """A std_msgs/msg/String serialized as rmw writes it."""
    return bytes(serialize_message(String(data=text)))


def log_cdr(i: int) -> bytes:
    """An rcl_interfaces/msg/Log like the talker's /rosout messages."""
    msg = Log(level=20, name='talker', msg=f'Publishing: "Hello, world! {i}"', file='talker.cpp',
              function='operator()', line=42)
    msg.stamp.sec = 1585866235 + i
    return bytes(serialize_message(msg))


def talker_topics(start_ns: int = 1585866235112411371) -> list[Topic]:
    """rosbag2_py/test/resources/*/talker: 10 Strings on /topic, 10 Logs on /rosout, no
    /parameter_events, over ~4.5 s (version 4 metadata, QoS strings as Foxy wrote them)."""
    topic = Topic('/topic', 'std_msgs/msg/String', QOS_V4_TOPIC)
    rosout = Topic('/rosout', 'rcl_interfaces/msg/Log', QOS_V4_ROSOUT, msgdef='')
    params = Topic('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', QOS_V4_TOPIC,
                   msgdef='')
    for i in range(10):
        t = start_ns + i * 503_455_196
        rosout.messages.append((t + 1000, log_cdr(i)))
        topic.messages.append((t + 2000, string_cdr(f'Hello, world! {i}')))
    return [topic, rosout, params]


def wbag_topics(start_ns: int = 2623) -> list[Topic]:
    """rosbag2_py/test/resources/mcap/wbag: 8 relative topic names (``AAA`` ... ``HHH``, no
    leading slash), std_msgs/msg/String, 6074 messages over 411 ns of synthetic time, QoS ''."""
    counts = {'AAA': 804, 'BBB': 742, 'CCC': 742, 'DDD': 753, 'EEE': 804, 'FFF': 772, 'GGG': 731,
              'HHH': 726}
    topics = {n: Topic(n, 'std_msgs/msg/String', '') for n in counts}
    total = sum(counts.values())
    left = dict(counts)
    names = sorted(counts)
    for k in range(total):  # deterministic interleaving, stamps rising over 411 ns
        name = max(names, key=lambda n: (left[n] / counts[n], n))
        left[name] -= 1
        stamp = start_ns + (k * 411) // (total - 1)
        topics[name].messages.append((stamp, string_cdr(f'{name} {counts[name] - left[name]}')))
    return [topics[n] for n in ('HHH', 'GGG', 'FFF', 'EEE', 'CCC', 'DDD', 'BBB', 'AAA')]


# -- metadata.yaml ---------------------------------------------------------------------------

def metadata_doc(version: int, storage: str, files: Sequence[str], topics: Sequence[Topic], *,
                 per_file: Sequence[Sequence[Topic]] | None = None, compression_mode: str = '',
                 ros_distro: str = '') -> dict[str, object]:
    """``rosbag2_bagfile_information`` as ``convert<BagMetadata>::encode`` of that version wrote it.

    Versions 1-2 have no compression fields, 4+ ``offered_qos_profiles``, 5+ ``files``,
    6+ ``custom_data``, 7+ ``type_description_hash``, 8+ ``ros_distro``.
    """
    stamps = [t for tp in topics for t, _ in tp.messages]
    count = len(stamps)
    start = min(stamps) if stamps else 9223372036854775807
    info: dict[str, object] = {
        'version': version, 'storage_identifier': storage,
        'duration': {'nanoseconds': max(stamps) - start if stamps else 0},
        'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
    }
    entries = []
    for tp in topics:
        meta: dict[str, object] = {'name': tp.name, 'type': tp.msgtype,
                                   'serialization_format': 'cdr'}
        if version >= 4:
            meta['offered_qos_profiles'] = tp.qos
        if version >= 7:
            meta['type_description_hash'] = tp.type_hash
        entries.append({'topic_metadata': meta, 'message_count': len(tp.messages)})
    info['topics_with_message_count'] = entries
    if version >= 3:
        info['compression_format'] = 'zstd' if compression_mode else ''
        info['compression_mode'] = compression_mode
    info['relative_file_paths'] = list(files)
    if version >= 5:
        groups = per_file if per_file is not None else [topics]
        flist = []
        for name, group in zip(files, groups, strict=True):
            s = [t for tp in group for t, _ in tp.messages]
            flist.append({'path': name,
                          'starting_time': {'nanoseconds_since_epoch': min(s) if s else 0},
                          'duration': {'nanoseconds': max(s) - min(s) if s else 0},
                          'message_count': len(s)})
        info['files'] = flist
    if version >= 6:
        info['custom_data'] = None
    if version >= 8:
        info['ros_distro'] = ros_distro
    return {'rosbag2_bagfile_information': info}


def write_metadata(bag: Path, doc: dict[str, object]) -> None:
    """metadata.yaml, block style like yaml-cpp's emitter."""
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(doc, sort_keys=False,
                                                      default_flow_style=False))


def in_time_order(topics: Sequence[Topic]) -> list[tuple[int, str, bytes]]:
    """``(time, topic, data)`` in the order a recorder writes them: by time, ties by topic."""
    return sorted(((t, tp.name, d) for tp in topics for t, d in tp.messages),
                  key=lambda m: (m[0], m[1]))


# -- storage files -----------------------------------------------------------------------------

def write_mcap(path: Path, topics: Sequence[Topic], *, compression: str = 'zstd',
               chunk_size: int = 768 * 1024, rosbag2_metadata: dict[str, str] | None = None,
               channel_qos_version: int = 8, message_filter: object = None,
               use_chunking: bool = True, compress_messages: bool = False) -> None:
    """One MCAP storage file as ``rosbag2_storage_mcap`` writes it (profile ``ros2``).

    Schemas: name = the topic type, encoding ``ros2msg``; channels: ``cdr``, metadata
    ``offered_qos_profiles`` (YAML string; integer policies before version 9) and
    ``topic_type_hash``; Iron+ adds the ``rosbag2`` metadata record.
    ``compress_messages``: rosbag2_compression's message mode, which compresses each message's
    data (one zstd frame) before any storage plugin writes it, MCAP as sqlite3.
    """
    cctx = zstandard.ZstdCompressor()
    kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, '': CompressionType.NONE}
    with path.open('wb') as f:
        w = Writer(f, chunk_size=chunk_size, compression=kinds[compression],
                   use_chunking=use_chunking)
        w.start(profile='ros2', library='rosbag2 (test resource)')
        channels = {}
        schemas: dict[str, int] = {}
        for tp in topics:
            if tp.msgtype not in schemas:
                schemas[tp.msgtype] = w.register_schema(tp.msgtype, 'ros2msg',
                                                        tp.msgdef.encode())
            qos = tp.qos if isinstance(tp.qos, str) else yaml.safe_dump(tp.qos)
            meta = {'offered_qos_profiles': qos}
            if tp.type_hash:
                meta['topic_type_hash'] = tp.type_hash
            channels[tp.name] = w.register_channel(tp.name, 'cdr', schemas[tp.msgtype], meta)
        msgs = in_time_order(topics)
        for seq, (t, name, data) in enumerate(msgs):
            w.add_message(channels[name], log_time=t, publish_time=t, sequence=seq,
                          data=cctx.compress(data) if compress_messages else data)
        if rosbag2_metadata:
            w.add_metadata('rosbag2', rosbag2_metadata)
        w.finish()


SQLITE_SCHEMAS = {
    # Dashing/Eloquent: no schema table, no QoS.
    1: ['CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, '
        'serialization_format TEXT NOT NULL);'],
    # Foxy/Galactic: QoS per topic.
    2: ['CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, '
        'serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);'],
    # Humble: schema and metadata tables.
    3: ['CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);',
        'CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,'
        'metadata TEXT NOT NULL);',
        'CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, '
        'serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);'],
    # Iron/Jazzy: type hashes and message definitions.
    4: ['CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);',
        'CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,'
        'metadata TEXT NOT NULL);',
        'CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,'
        'serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL,'
        'type_description_hash TEXT NOT NULL);',
        'CREATE TABLE message_definitions(id INTEGER PRIMARY KEY,topic_type TEXT NOT NULL,'
        'encoding TEXT NOT NULL,encoded_message_definition TEXT NOT NULL,'
        'type_description_hash TEXT NOT NULL);'],
}
_MESSAGES = ['CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, '
             'timestamp INTEGER NOT NULL, data BLOB NOT NULL);',
             'CREATE INDEX timestamp_idx ON messages (timestamp ASC);']


def write_db3(path: Path, topics: Sequence[Topic], schema: int = 4, *, ros_distro: str = 'jazzy',
              metadata_text: str | None = None, compress_messages: bool = False) -> None:
    """One ``.db3`` of sqlite schema version ``schema`` as ``SqliteStorage`` creates it.

    ``compress_messages``: rosbag2_compression's message mode (each blob one zstd frame).
    """
    db = sqlite3.connect(path)
    for stmt in SQLITE_SCHEMAS[schema] + _MESSAGES:
        db.execute(stmt)
    if schema >= 3:
        db.execute('INSERT INTO schema (schema_version, ros_distro) VALUES (?, ?)',
                   (schema, ros_distro))
        if metadata_text is not None:
            db.execute('INSERT INTO metadata (metadata_version, metadata) VALUES (?, ?)',
                       (9 if schema >= 4 else 6, metadata_text))
    ids = {}
    for tp in topics:
        qos = tp.qos if isinstance(tp.qos, str) else yaml.safe_dump(tp.qos)
        cols = [tp.name, tp.msgtype, 'cdr'] + ([qos] if schema >= 2 else []) + (
            [tp.type_hash] if schema >= 4 else [])
        cur = db.execute(f'INSERT INTO topics VALUES (NULL, {", ".join("?" * len(cols))})', cols)
        ids[tp.name] = cur.lastrowid
        if schema >= 4 and tp.msgdef:
            db.execute('INSERT INTO message_definitions VALUES (NULL, ?, ?, ?, ?)',
                       (tp.msgtype, 'ros2msg', tp.msgdef, tp.type_hash))
    cctx = zstandard.ZstdCompressor()
    for t, name, data in in_time_order(topics):
        blob = cctx.compress(data) if compress_messages else data
        db.execute('INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)',
                   (ids[name], t, blob))
    db.commit()
    db.close()


def zstd_file(path: Path) -> Path:
    """rosbag2_compression's file mode: ``x_0.db3`` -> ``x_0.db3.zstd`` (the original removed)."""
    out = path.with_name(path.name + '.zstd')
    out.write_bytes(zstandard.ZstdCompressor().compress(path.read_bytes()))
    path.unlink()
    return out


def copy(topics: Sequence[Topic]) -> list[Topic]:
    """The same topics and payloads, to be stored with other metadata (rclpy's serializer leaves
    alignment padding unset, so serializing again would give other bytes)."""
    return [Topic(tp.name, tp.msgtype, tp.qos, tp.type_hash, tp.msgdef, list(tp.messages))
            for tp in topics]


def split(topics: Sequence[Topic], parts: int) -> list[list[Topic]]:
    """The topics' messages cut into ``parts`` consecutive time slices (a split recording);
    every file declares every topic, as rosbag2 creates each topic in each new file."""
    stamps = sorted(t for tp in topics for t, _ in tp.messages)
    bounds = [stamps[len(stamps) * k // parts] for k in range(1, parts)] + [2**63]
    out: list[list[Topic]] = []
    lo = -1
    for hi in bounds:
        out.append([Topic(tp.name, tp.msgtype, tp.qos, tp.type_hash, tp.msgdef,
                          [(t, d) for t, d in tp.messages if lo <= t < hi]) for tp in topics])
        lo = hi
    return out


# -- whole bags, as in rosbag2's test resources ------------------------------------------

def make_talker(tmp_path: Path, storage: str,
                variant: str = 'same-qos') -> tuple[Path, list[Topic]]:
    """rosbag2_py/test/resources/{mcap,sqlite3}/talker: metadata version 4 (Foxy)."""
    bag = tmp_path / 'talker'
    bag.mkdir()
    topics = talker_topics()
    stored = copy(topics)
    if variant == 'storage-without-qos':  # MCAP converted from a db3 / Eloquent-era db3 schema
        for t in stored:
            t.qos = ''
    elif variant == 'jazzy-channel-qos':  # re-written by a newer recorder: v9 QoS in the file
        for t in stored:
            t.qos = qos_v9()
    if storage == 'mcap':
        name = 'talker.mcap'
        write_mcap(bag / name, stored)
    else:
        name = 'talker.db3'
        write_db3(bag / name, stored, schema=1 if variant == 'storage-without-qos' else 2)
    write_metadata(bag, metadata_doc(4, storage, [name], topics))
    return bag, topics


def make_wbag(tmp_path: Path) -> tuple[Path, list[Topic]]:
    """rosbag2_py/test/resources/mcap/wbag: 5 split MCAP files, relative topic names, v4."""
    bag = tmp_path / 'wbag'
    bag.mkdir()
    topics = wbag_topics()
    names = [f'wbag_{i}.mcap' for i in range(5)]
    for name, part in zip(names, split(topics, 5), strict=True):
        for t in part:
            t.qos = QOS_V8_RELIABLE  # the files carry QoS, metadata.yaml has ''
        write_mcap(bag / name, part, chunk_size=4096)
    write_metadata(bag, metadata_doc(4, 'mcap', names, topics))
    return bag, topics
