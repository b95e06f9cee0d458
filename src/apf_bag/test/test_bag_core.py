"""Pure logic of the bag tools: playback timing, selection, remaps, QoS, splitting, metadata."""
from __future__ import annotations

import pytest
from apf_bag.core import (
    INFINITE_QOS_TIME,
    NS_PER_S,
    PlaybackTiming,
    SplitPolicy,
    merge_metadata,
    parse_qos_overrides,
    parse_remap,
    playback_qos,
    qos_time_from_ns,
    select_topics,
    subscription_qos,
)
from apf_bag.errors import InvalidArgumentError
from hypothesis import given
from hypothesis import strategies as st
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)


def qos(rel: QosReliability, dur: QosDurability = QosDurability.VOLATILE, depth: int = 0,
        history: QosHistory = QosHistory.UNKNOWN) -> Qos:
    t = INFINITE_QOS_TIME
    return Qos(history, depth, rel, dur, t, t, QosLiveliness.AUTOMATIC, t, False)


def test_remap_parses_and_makes_names_absolute() -> None:
    assert parse_remap('/camera/image_raw:=/cam2/image') == ('/camera/image_raw', '/cam2/image')
    assert parse_remap('odom:=odom_bag') == ('/odom', '/odom_bag')


@pytest.mark.parametrize('bad', ['/a', '/a:=', ':=/b', '/a:=/b:=/c', '/a=/b'])
def test_bad_remap_is_rejected_with_the_expected_form(bad: str) -> None:
    with pytest.raises(InvalidArgumentError, match='from_topic:=/to_topic'):
        parse_remap(bad)


def test_select_topics_filters_requested_and_excluded() -> None:
    graph = ['/odom', '/cmd_vel', '/rosout', '/camera/image_raw']
    assert select_topics(graph, None) == sorted(graph)
    assert select_topics(graph, ['odom', '/cmd_vel', '/absent']) == ['/cmd_vel', '/odom']
    assert select_topics(graph, None, r'^/(rosout|camera)') == ['/cmd_vel', '/odom']
    with pytest.raises(InvalidArgumentError, match='bad --exclude regex'):
        select_topics(graph, None, '(')


def test_timing_at_rate_one_reproduces_recorded_offsets() -> None:
    t = PlaybackTiming(first_ns=5 * NS_PER_S)
    assert t.due_s(5 * NS_PER_S) == 0.0
    assert t.due_s(5 * NS_PER_S + 250_000_000) == pytest.approx(0.25)
    assert t.bag_time_ns(0.25) == 5 * NS_PER_S + 250_000_000


def test_timing_rate_and_start_offset() -> None:
    t = PlaybackTiming(first_ns=0, rate=2.0, start_offset_ns=NS_PER_S)
    assert t.start_ns == NS_PER_S
    assert t.due_s(3 * NS_PER_S) == pytest.approx(1.0)  # 2 s of bag time at twice the speed
    assert t.due_s(0) == 0.0  # before the offset: never negative (not played anyway)
    assert t.bag_time_ns(1.0) == 3 * NS_PER_S


def test_rate_zero_means_as_fast_as_possible() -> None:
    t = PlaybackTiming(first_ns=0, rate=0.0)
    assert t.due_s(10 * NS_PER_S) == 0.0


@given(st.lists(st.integers(0, 10**12), min_size=2, max_size=50),
       st.floats(0.1, 10.0, allow_nan=False))
def test_playback_preserves_order_and_scales_gaps(stamps: list[int], rate: float) -> None:
    stamps.sort()
    t = PlaybackTiming(first_ns=stamps[0], rate=rate)
    dues = [t.due_s(s) for s in stamps]
    assert dues == sorted(dues)
    for a, b, da, db in zip(stamps, stamps[1:], dues, dues[1:], strict=False):
        assert db - da == pytest.approx((b - a) / NS_PER_S / rate, abs=1e-6)


def test_split_policy_size_and_duration() -> None:
    never = SplitPolicy()
    assert not never.should_split(10**12, 0, 10**15)
    by_size = SplitPolicy(max_bytes=1000)
    assert not by_size.should_split(999, 0, 0)
    assert by_size.should_split(1000, 0, 0)
    assert not by_size.should_split(5000, None, 0)  # empty file: never split before writing
    by_time = SplitPolicy(max_duration_ns=2 * NS_PER_S)
    assert not by_time.should_split(0, NS_PER_S, 2 * NS_PER_S)
    assert by_time.should_split(0, NS_PER_S, 3 * NS_PER_S)


def test_subscription_qos_is_compatible_with_every_publisher() -> None:
    r, be = QosReliability.RELIABLE, QosReliability.BEST_EFFORT
    tl, vol = QosDurability.TRANSIENT_LOCAL, QosDurability.VOLATILE
    assert subscription_qos([qos(r), qos(r)]).reliability == r
    assert subscription_qos([qos(r), qos(be)]).reliability == be  # sensor data mixed in
    assert subscription_qos([qos(be)]).reliability == be
    assert subscription_qos([qos(r, tl)]).durability == tl  # latched state gets recorded
    assert subscription_qos([qos(r, tl), qos(r, vol)]).durability == vol
    assert subscription_qos([qos(r)], depth=7).depth == 7


def test_playback_qos_follows_the_recorded_publishers() -> None:
    r, be = QosReliability.RELIABLE, QosReliability.BEST_EFFORT
    q = playback_qos([qos(be, depth=5, history=QosHistory.KEEP_LAST)])
    assert (q.reliability, q.depth, q.history) == (be, 5, QosHistory.KEEP_LAST)
    assert playback_qos([qos(r, QosDurability.TRANSIENT_LOCAL)]).durability == \
        QosDurability.TRANSIENT_LOCAL
    assert playback_qos([qos(r), qos(be)]).reliability == r  # disagreement: ros2 bag's default
    empty = playback_qos([])
    assert (empty.reliability, empty.durability, empty.depth) == (r, QosDurability.VOLATILE, 10)
    # graph-reported profiles have history unknown, depth 0: default depth
    assert playback_qos([qos(r)]).depth == 10


def test_qos_time_keeps_infinite_infinite() -> None:
    assert qos_time_from_ns(9223372036854775807) == INFINITE_QOS_TIME
    assert qos_time_from_ns(1_500_000_000) == QosTime(1, 500_000_000)


def _segment(path: str, start: int, duration: int, counts: dict[str, int]) -> dict[str, object]:
    return {
        'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': [path],
        'duration': {'nanoseconds': duration}, 'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(counts.values()),
        'topics_with_message_count': [
            {'topic_metadata': {'name': t, 'type': 'std_msgs/msg/String'}, 'message_count': n}
            for t, n in counts.items()],
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': path, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': sum(counts.values())}],
        'custom_data': None, 'ros_distro': 'rosbags'}


def test_merge_metadata_sums_counts_and_spans_all_files() -> None:
    merged = merge_metadata([_segment('b_0.mcap', 100, 50, {'/a': 3, '/b': 1}),
                             _segment('b_1.mcap', 160, 40, {'/a': 2, '/c': 4})], 'jazzy')
    assert merged['relative_file_paths'] == ['b_0.mcap', 'b_1.mcap']
    assert merged['message_count'] == 10
    assert merged['starting_time'] == {'nanoseconds_since_epoch': 100}
    assert merged['duration'] == {'nanoseconds': 100}
    counts = {t['topic_metadata']['name']: t['message_count']  # type: ignore[index]
              for t in merged['topics_with_message_count']}  # type: ignore[attr-defined]
    assert counts == {'/a': 5, '/b': 1, '/c': 4}
    assert merged['ros_distro'] == 'jazzy'
    assert len(merged['files']) == 2  # type: ignore[arg-type]


def test_merge_metadata_of_an_empty_recording() -> None:
    merged = merge_metadata([_segment('b_0.mcap', 0, 0, {'/a': 0})], 'jazzy')
    assert merged['message_count'] == 0
    assert merged['duration'] == {'nanoseconds': 0}


def test_qos_overrides_parse_and_apply() -> None:
    ov = parse_qos_overrides({'camera/image_raw': {'reliability': 'best_effort', 'depth': 3},
                              '/state': {'durability': 'TRANSIENT_LOCAL',
                                         'history': 'keep_last'}})
    base = qos(QosReliability.RELIABLE, depth=10, history=QosHistory.KEEP_LAST)
    img = ov['/camera/image_raw'].apply(base)
    assert (img.reliability, img.depth, img.durability) == (QosReliability.BEST_EFFORT, 3,
                                                            QosDurability.VOLATILE)
    assert ov['/state'].apply(base).durability == QosDurability.TRANSIENT_LOCAL
    assert ov['/state'].apply(base).depth == 10  # not overridden: kept
    assert parse_qos_overrides(None) == {}


@pytest.mark.parametrize(('doc', 'match'), [
    ([1, 2], 'expected a mapping of topic names'),
    ({'/a': 'reliable'}, r'/a: expected a mapping of QoS fields'),
    ({'/a': {'reliability': 'sometimes'}}, 'reliability must be one of reliable, best_effort'),
    ({'/a': {'depth': 0}}, 'depth must be an integer >= 1'),
    ({'/a': {'deadline': 1}}, "unknown QoS key 'deadline'"),
])
def test_bad_qos_overrides_name_topic_and_key(doc: object, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        parse_qos_overrides(doc, 'o.yaml')
