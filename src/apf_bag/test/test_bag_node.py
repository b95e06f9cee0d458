"""Recorder and Player nodes in one process, on a real rclpy graph (this test process's domain)."""
from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from apf_bag.core import parse_qos_overrides
from apf_bag.errors import TruncatedBagError
from apf_bag.play import Player, PlayOptions, prefetch
from apf_bag.record import Recorder, RecordOptions
from apf_bag.writer import SplitBagWriter
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from std_msgs.msg import String

from apf_msgs.msg import Detections


@pytest.fixture
def ros() -> Iterator[SingleThreadedExecutor]:
    rclpy.init()
    executor = SingleThreadedExecutor()
    try:
        yield executor
    finally:
        executor.shutdown()
        rclpy.try_shutdown()


def spin_until(executor: SingleThreadedExecutor, cond, timeout_s: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        executor.spin_once(timeout_sec=0.02)
    raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')


def test_recorder_matches_qos_picks_up_late_topics_and_writes_bytes(
        ros: SingleThreadedExecutor, tmp_path: Path) -> None:
    talker = Node('talker')
    latched = talker.create_publisher(String, '/state', QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(String(data='latched before the recorder existed'))
    sensor = talker.create_publisher(String, '/sensor', qos_profile_sensor_data)
    writer = SplitBagWriter(tmp_path / 'bag', 'mcap')
    rec = Recorder(RecordOptions(tmp_path / 'bag', topics=('/state', '/sensor', '/apf/detections'),
                                 discovery_period_s=0.05), writer)
    ros.add_node(talker)
    ros.add_node(rec)
    spin_until(ros, lambda: {'/state', '/sensor'} <= set(writer.topics), 10, 'subscriptions')
    late = talker.create_publisher(Detections, '/apf/detections', 10)  # appears later
    spin_until(ros, lambda: '/apf/detections' in writer.topics and
               late.get_subscription_count() > 0 and sensor.get_subscription_count() > 0, 10,
               'the late topic')
    for i in range(5):
        msg = Detections()
        msg.header.stamp.sec = i
        late.publish(msg)
        sensor.publish(String(data=f's{i}'))
    spin_until(ros, lambda: rec.received >= 11, 10, '1 latched + 10 messages')
    writer.close()
    with Reader(tmp_path / 'bag') as r:
        got: dict[str, list[bytes]] = {}
        for c, _, d in r.messages():
            got.setdefault(c.topic, []).append(bytes(d))
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in r.connections}  # type: ignore[union-attr]
    assert deserialize_message(got['/state'][0], String).data.startswith('latched')
    assert [deserialize_message(d, Detections).header.stamp.sec
            for d in got['/apf/detections']] == list(range(5))
    assert [deserialize_message(d, String).data for d in got['/sensor']] == \
        [f's{i}' for i in range(5)]
    assert qos['/sensor'].reliability.name == 'BEST_EFFORT'
    assert qos['/state'].durability.name == 'TRANSIENT_LOCAL'


def test_player_publishes_with_recorded_qos_and_stops_on_request(
        ros: SingleThreadedExecutor, tmp_path: Path) -> None:
    talker = Node('talker')
    pub = talker.create_publisher(String, '/sensor', qos_profile_sensor_data)
    writer = SplitBagWriter(tmp_path / 'bag', 'mcap')
    rec = Recorder(RecordOptions(tmp_path / 'bag', topics=('/sensor',)), writer)
    ros.add_node(talker)
    ros.add_node(rec)
    spin_until(ros, lambda: pub.get_subscription_count() > 0, 10, 'the recorder')
    for i in range(20):
        pub.publish(String(data=f'm{i}'))
        ros.spin_once(timeout_sec=0.005)
    spin_until(ros, lambda: rec.received >= 15, 10, 'most best-effort messages')
    writer.close()
    ros.remove_node(rec)
    rec.destroy_node()

    listener = Node('listener')
    got: list[str] = []
    listener.create_subscription(String, '/replayed', lambda m: got.append(m.data),
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    ros.add_node(listener)
    player_node = Node('player')
    stop = threading.Event()
    player = Player(player_node, PlayOptions(
        tmp_path / 'bag', rate=0.0, loop=True, remaps={'/sensor': '/replayed'},
        wait_for_subscribers_s=10, delay_s=0.3,
        qos_overrides=parse_qos_overrides({'/sensor': {'depth': 7}})), stop)
    thread = threading.Thread(target=player.run)
    thread.start()
    try:
        spin_until(ros, lambda: len(got) >= 3 * rec.received, 20, 'three loops')
    finally:
        stop.set()
        thread.join(10)
    assert not thread.is_alive(), 'the player did not stop when asked'
    profile = player.publishers['/sensor'].qos_profile
    assert profile.reliability == ReliabilityPolicy.BEST_EFFORT  # as recorded
    assert profile.depth == 7  # from the override
    # Best effort, as fast as possible: a sample may drop, but each loop is in recorded order.
    idx = [int(m[1:]) for m in got]
    wraps = [k for k in range(1, len(idx)) if idx[k] <= idx[k - 1]]
    assert len(wraps) >= 2, idx
    for a, b in zip([0, *wraps], [*wraps, len(idx)], strict=True):
        assert idx[a:b] == sorted(set(idx[a:b])), idx[a:b]
    player_node.destroy_node()


def test_prefetch_keeps_order_reraises_and_stops() -> None:
    stop = threading.Event()
    assert list(prefetch(iter(range(500)), 8, stop)) == list(range(500))

    def failing() -> Iterator[int]:
        yield 1
        raise TruncatedBagError('cut short')

    it = prefetch(failing(), 8, stop)
    assert next(it) == 1
    with pytest.raises(TruncatedBagError, match='cut short'):
        next(it)
    endless = prefetch(iter(lambda: 0, 1), 4, stop)  # never ends by itself
    assert next(endless) == 0
    stop.set()
    t0 = time.monotonic()
    rest = list(endless)  # returns once stopped (after what was already queued, at most 4)
    assert len(rest) <= 5 and time.monotonic() - t0 < 2.0


def test_recorder_warns_about_a_late_best_effort_publisher(
        ros: SingleThreadedExecutor, tmp_path: Path) -> None:
    talker = Node('reliable_talker')
    talker.create_publisher(String, '/mixed', 10)
    writer = SplitBagWriter(tmp_path / 'bag', 'mcap')
    rec = Recorder(RecordOptions(tmp_path / 'bag', topics=('/mixed',),
                                 discovery_period_s=0.02), writer)
    ros.add_node(talker)
    ros.add_node(rec)
    spin_until(ros, lambda: '/mixed' in writer.topics, 10, 'the reliable subscription')
    late = Node('late_sensor')
    late.create_publisher(String, '/mixed', qos_profile_sensor_data)
    ros.add_node(late)
    spin_until(ros, lambda: ('/mixed', '/late_sensor') in rec._warned, 10,
               'the warning about the best-effort publisher')
    writer.close()
