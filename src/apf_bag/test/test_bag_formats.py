"""Bags as the real ``ros2 bag record`` writes them (Foxy to Jazzy), read by ``apf_bag``.

Every bag here is built by ``rosbag2_formats`` from rosbag2's own format definitions and test
resources, never by apf_bag's writer; each test names the real writer its bag stands for. The
check is always the same: every message arrives, in receive-time order, with its bytes, and
``info`` agrees with metadata.yaml on topics, counts and duration.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest
import yaml
from apf_bag.__main__ import main
from apf_bag.errors import BadMetadataError, UnknownTypeError
from apf_bag.info import summarize
from apf_bag.reader import open_bag
from apf_bag.typenames import message_class, normalize_type
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rosbag2_formats as F  # noqa: N812


def expected(topics: list[F.Topic], only: set[str] | None = None) -> list[tuple[str, int, bytes]]:
    return [(name, t, d) for t, name, d in F.in_time_order(topics)
            if only is None or name in only]


def read_all(bag: Path, topics: set[str] | None = None) -> list[tuple[str, int, bytes]]:
    with open_bag(bag) as b:
        return list(b.messages(topics))


def assert_info_matches_metadata(bag: Path) -> None:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    s = summarize(bag)
    assert s.message_count == info['message_count']
    if info['message_count']:
        assert s.duration_ns == info['duration']['nanoseconds']
        assert s.start_ns == info['starting_time']['nanoseconds_since_epoch']
    want = {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']}
    assert {t.name: t.count for t in s.topics} == want
    assert not s.notes, s.notes


@pytest.mark.parametrize('variant', ['same-qos', 'storage-without-qos', 'jazzy-channel-qos'])
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_talker_bag_every_message_arrives(tmp_path: Path, storage: str, variant: str) -> None:
    # The root cause of "played 0 messages": rosbags matched metadata.yaml's topics to the
    # storage file's channels by equality of their QoS profiles, and a file that records them
    # differently (or not at all) silently yielded nothing. Topics are matched by name now.
    bag, topics = F.make_talker(tmp_path, storage, variant)
    assert_info_matches_metadata(bag)
    got = read_all(bag, {'/topic'})
    assert got == expected(topics, {'/topic'})
    assert [deserialize_message(d, String).data for _, _, d in got] == [
        f'Hello, world! {i}' for i in range(10)]
    assert read_all(bag) == expected(topics)
    s = summarize(bag)
    assert s.message_count == 20 and {t.name: t.count for t in s.topics} == {
        '/topic': 10, '/rosout': 10, '/parameter_events': 0}


def test_split_bag_with_relative_topic_names(tmp_path: Path) -> None:
    bag, topics = F.make_wbag(tmp_path)
    assert_info_matches_metadata(bag)
    assert summarize(bag).message_count == 6074
    assert read_all(bag) == expected(topics)
    got = read_all(bag, {'AAA'})
    assert len(got) == 804 and got == expected(topics, {'AAA'})


@pytest.mark.parametrize('schema', [1, 2, 3, 4])
def test_every_sqlite3_schema_version(tmp_path: Path, schema: int) -> None:
    # 1 Dashing/Eloquent, 2 Foxy/Galactic, 3 Humble, 4 Iron/Jazzy (sqlite_storage.cpp).
    version = {1: 3, 2: 4, 3: 6, 4: 9}[schema]
    bag = tmp_path / f'schema{schema}'
    bag.mkdir()
    topics = F.talker_topics()
    if version >= 9:
        for t in topics:
            t.qos = F.qos_v9()
    meta = F.metadata_doc(version, 'sqlite3', ['schema_0.db3'], topics, ros_distro='jazzy')
    F.write_db3(bag / 'schema_0.db3', topics, schema,
                metadata_text=yaml.safe_dump(meta['rosbag2_bagfile_information']))
    F.write_metadata(bag, meta)
    assert_info_matches_metadata(bag)
    assert read_all(bag) == expected(topics)
    (bag / 'metadata.yaml').unlink()  # as `ros2 bag reindex` would: from the tables alone
    s = summarize(bag)
    assert {t.name: t.count for t in s.topics} == {'/topic': 10, '/rosout': 10,
                                                   '/parameter_events': 0}
    assert read_all(bag) == expected(topics)


@pytest.mark.parametrize('version', [4, 5, 6, 7, 8, 9])
@pytest.mark.parametrize('compression', ['', 'zstd', 'lz4'])
def test_every_metadata_version_with_mcap(tmp_path: Path, version: int, compression: str) -> None:
    # Foxy (4, mcap plugin backport), Galactic (5), Humble (6), Iron dev (7), Iron (8), Jazzy (9);
    # uncompressed, zstd (ros2 bag record --storage-preset-profile zstd_fast) and lz4 chunks.
    bag = tmp_path / f'v{version}'
    bag.mkdir()
    topics = F.talker_topics()
    for t in topics:
        t.qos = F.qos_v9() if version >= 9 else F.QOS_V8_RELIABLE
        t.type_hash = 'RIHS01_' + 'ab' * 32 if version >= 7 else ''
    meta = F.metadata_doc(version, 'mcap', ['v_0.mcap'], topics, ros_distro='iron')
    extra = ({'serialized_metadata': yaml.safe_dump(meta['rosbag2_bagfile_information']),
              'ROS_DISTRO': 'iron'} if version >= 8 else None)
    F.write_mcap(bag / 'v_0.mcap', topics, compression=compression, chunk_size=2048,
                 rosbag2_metadata=extra)
    F.write_metadata(bag, meta)
    assert_info_matches_metadata(bag)
    assert read_all(bag) == expected(topics)
    assert read_all(bag / 'v_0.mcap') == expected(topics)  # the bare file, from its summary


def test_unchunked_mcap_without_summary(tmp_path: Path) -> None:
    # rosbag2_storage_mcap's "fastwrite" preset: no chunks; no metadata.yaml either.
    bag = tmp_path / 'fast'
    bag.mkdir()
    topics = F.talker_topics()
    F.write_mcap(bag / 'fast_0.mcap', topics, use_chunking=False)
    assert read_all(bag) == expected(topics)
    assert summarize(bag).message_count == 20


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_zstd_file_compression(tmp_path: Path, storage: str) -> None:
    # rosbag2_compression, --compression-mode file: every file x_N.<ext>.zstd (compressed_bag).
    bag = tmp_path / 'filez'
    bag.mkdir()
    topics = F.talker_topics()
    parts = F.split(topics, 3)
    ext = 'mcap' if storage == 'mcap' else 'db3'
    names = []
    for i, part in enumerate(parts):
        raw = bag / f'filez_{i}.{ext}'
        if storage == 'mcap':
            F.write_mcap(raw, part, compression='')
        else:
            F.write_db3(raw, part, schema=2)
        names.append(F.zstd_file(raw).name)
    F.write_metadata(bag, F.metadata_doc(5, storage, names, topics, per_file=parts,
                                         compression_mode='FILE'))
    assert_info_matches_metadata(bag)
    assert read_all(bag) == expected(topics)


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_zstd_message_compression(tmp_path: Path, storage: str) -> None:
    # rosbag2_compression, --compression-mode message: each message's data one zstd frame,
    # whatever the storage plugin (MCAP's own chunk compression off then, as ros2 bag does).
    bag = tmp_path / 'msgz'
    bag.mkdir()
    topics = F.talker_topics()
    if storage == 'sqlite3':
        name = 'msgz_0.db3'
        F.write_db3(bag / name, topics, schema=2, compress_messages=True)
    else:
        name = 'msgz_0.mcap'
        F.write_mcap(bag / name, topics, compression='', compress_messages=True)
    F.write_metadata(bag, F.metadata_doc(4, storage, [name], topics,
                                         compression_mode='MESSAGE'))
    assert_info_matches_metadata(bag)
    assert read_all(bag) == expected(topics)


def test_empty_compressed_bag_and_zero_message_topics(tmp_path: Path, capsys:
                                                      pytest.CaptureFixture[str]) -> None:
    # rosbag2_tests/resources/compressed_bag: 0 messages, starting_time INT64_MAX, Foxy's
    # Fast DDS "infinite" durations in the QoS strings.
    bag = tmp_path / 'empty'
    bag.mkdir()
    topics = [F.Topic('/parameter_events', 'rcl_interfaces/msg/ParameterEvent',
                      F.QOS_FOXY_FASTDDS),
              F.Topic('/rosout', 'rcl_interfaces/msg/Log', F.QOS_FOXY_FASTDDS)]
    F.write_db3(bag / 'empty_0.db3', topics, schema=2)
    name = F.zstd_file(bag / 'empty_0.db3').name
    F.write_metadata(bag, F.metadata_doc(4, 'sqlite3', [name], topics, compression_mode='FILE'))
    assert_info_matches_metadata(bag)
    assert read_all(bag) == []
    assert main(['info', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'Messages:          0' in out and 'Count: 0' in out


def test_dashing_type_names_are_normalised(tmp_path: Path) -> None:
    # rosbag2_tests/resources/cdr_test: metadata version 3, types written `test_msgs/BasicTypes`.
    assert normalize_type('test_msgs/BasicTypes') == 'test_msgs/msg/BasicTypes'
    assert normalize_type('test_msgs/srv/BasicTypes_Event') == 'test_msgs/srv/BasicTypes_Event'
    assert message_class('std_msgs/String') is String
    bag = tmp_path / 'cdr_test'
    bag.mkdir()
    stamps = [1537282604241440135 + i for i in range(3)]
    topics = [F.Topic('/test_topic', 'std_msgs/String',
                      messages=[(t, F.string_cdr(f's{t}')) for t in stamps]),
              F.Topic('/array_topic', 'test_msgs/Arrays', messages=[(1537282604300000000, b'')])]
    F.write_db3(bag / 'cdr_test.db3', topics, schema=1)
    F.write_metadata(bag, F.metadata_doc(3, 'sqlite3', ['cdr_test.db3'], topics))
    s = summarize(bag)
    assert {t.name: t.msgtype for t in s.topics} == {'/test_topic': 'std_msgs/msg/String',
                                                     '/array_topic': 'test_msgs/msg/Arrays'}
    assert read_all(bag, {'/test_topic'}) == expected(topics, {'/test_topic'})
    with pytest.raises(UnknownTypeError, match='test_msgs/msg/Arrays is not installed'):
        message_class('test_msgs/Arrays')


def test_service_event_topics(tmp_path: Path) -> None:
    # bag_with_topics_and_service_events (Iron, v8): /<service>/_service_event topics of type
    # pkg/srv/Name_Event next to ordinary topics and a topic with no message.
    from rcl_interfaces.srv import GetParameters
    from rclpy.serialization import serialize_message

    cls = message_class('rcl_interfaces/srv/GetParameters_Event')
    assert cls is GetParameters.Event
    ev = GetParameters.Event()
    ev.info.event_type = 0
    ev.request.append(GetParameters.Request(names=['use_sim_time']))
    data = bytes(serialize_message(ev))
    topics = [F.Topic('/events/write_split', 'rosbag2_interfaces/msg/WriteSplitEvent',
                      F.QOS_V8_RELIABLE),
              F.Topic('/talker/get_parameters/_service_event',
                      'rcl_interfaces/srv/GetParameters_Event', F.QOS_V8_RELIABLE_LATCHED,
                      messages=[(1699345836270074454 + i * 1000, data) for i in range(4)]),
              F.Topic('/test_topic1', 'std_msgs/msg/String', F.QOS_V8_RELIABLE,
                      messages=[(1699345836300000000, F.string_cdr('x'))])]
    bag = tmp_path / 'svc'
    bag.mkdir()
    F.write_mcap(bag / 'svc.mcap', topics)
    F.write_metadata(bag, F.metadata_doc(8, 'mcap', ['svc.mcap'], topics))
    assert_info_matches_metadata(bag)
    got = read_all(bag)
    assert got == expected(topics)
    assert deserialize_message(got[0][2], cls).request[0].names == ['use_sim_time']


def test_bad_metadata_names_the_field(tmp_path: Path) -> None:
    bag, _ = F.make_talker(tmp_path, 'mcap', 'same-qos')
    doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
    doc['rosbag2_bagfile_information']['topics_with_message_count'][1]['message_count'] = 'ten'
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(doc))
    with pytest.raises(BadMetadataError, match=r'topics_with_message_count\[1\]\.message_count'):
        summarize(bag)
    doc['rosbag2_bagfile_information']['version'] = 12
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(doc))
    with pytest.raises(BadMetadataError, match='version 12 is newer'):
        summarize(bag)


def test_metadata_listing_a_missing_file(tmp_path: Path) -> None:
    bag, _ = F.make_wbag(tmp_path)
    (bag / 'wbag_3.mcap').unlink()
    with pytest.raises(Exception, match=r'wbag_3\.mcap, which is missing'):
        summarize(bag)
    shutil.rmtree(bag)


@pytest.mark.parametrize('compression', ['', 'zstd', 'lz4'])
@pytest.mark.parametrize('chunk_size', [256, 4096, 1 << 20])
def test_mcap_reader_agrees_with_foxglove(tmp_path: Path, compression: str,
                                          chunk_size: int) -> None:
    # Foxglove's reader is the reference: same messages, same log-time order, same bytes.
    from mcap.reader import make_reader

    path = tmp_path / 'x.mcap'
    topics = F.wbag_topics()[:3] + F.talker_topics()
    F.write_mcap(path, topics, compression=compression, chunk_size=chunk_size)
    with path.open('rb') as f:
        ref = [(c.topic, m.log_time, m.data) for _, c, m in
               make_reader(f).iter_messages(log_time_order=True)]
    assert read_all(path) == ref
    assert [(t, s) for t, s, _ in ref] == [(n, s) for n, s, _ in expected(topics)]
