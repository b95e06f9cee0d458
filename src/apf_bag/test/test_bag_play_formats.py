"""``play`` of bags the real ``ros2 bag record`` writes, on a real rclpy graph in this process.

Every message must arrive at a subscriber, in order, with its content; a bag whose storage holds
fewer messages than its metadata lists must fail, never report success.
"""
from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import rclpy
import yaml
from apf_bag.errors import IncompletePlaybackError
from apf_bag.play import Player, PlayOptions
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rosbag2_formats as F  # noqa: N812


@pytest.fixture
def ros() -> Iterator[SingleThreadedExecutor]:
    rclpy.init()
    executor = SingleThreadedExecutor()
    try:
        yield executor
    finally:
        executor.shutdown()
        rclpy.try_shutdown()


def play(ros: SingleThreadedExecutor, opts: PlayOptions, done: Callable[[], bool],
         what: str) -> Player:
    """Run a Player in a thread, spin ``ros`` until ``done()``; re-raise the player's error."""
    node = Node('player')
    player = Player(node, opts, threading.Event())
    errors: list[BaseException] = []

    def run() -> None:
        try:
            player.run()
        except BaseException as exc:  # handed to the test thread
            errors.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (done() and not thread.is_alive()) and not errors:
        ros.spin_once(timeout_sec=0.02)
    player.stop.set()
    thread.join(10)
    node.destroy_node()
    if errors:
        raise errors[0]
    assert done(), f'timed out waiting for {what}'
    return player


def listen(ros: SingleThreadedExecutor, topic: str) -> list[str]:
    node = Node('listener')
    got: list[str] = []
    node.create_subscription(String, topic, lambda m: got.append(m.data),
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    ros.add_node(node)
    return got


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_talker_bag_reaches_a_listener(ros: SingleThreadedExecutor, tmp_path: Path,
                                       storage: str) -> None:
    # rosbag2_py's talker bag (Foxy, metadata v4), its storage recording no QoS: the case that
    # "played 0 messages" and exited 0.
    bag, _ = F.make_talker(tmp_path, storage, 'storage-without-qos')
    got = listen(ros, '/topic')
    player = play(ros, PlayOptions(bag, rate=0.0, topics=('/topic',), wait_for_subscribers_s=10,
                                   delay_s=0.2), lambda: len(got) >= 10, '10 messages')
    assert got == [f'Hello, world! {i}' for i in range(10)]
    assert player.stats.published == 10 and not player.stats.count.shortfall()


def test_split_bag_relative_topic(ros: SingleThreadedExecutor, tmp_path: Path) -> None:
    # rosbag2_py's wbag: `play --rate 0 --topics AAA` over five files publishes all 804.
    bag, topics = F.make_wbag(tmp_path)
    want = [d for t, name, d in F.in_time_order(topics) if name == 'AAA']
    got = listen(ros, '/AAA')
    play(ros, PlayOptions(bag, rate=0.0, topics=('AAA',), wait_for_subscribers_s=10,
                          delay_s=0.2), lambda: len(got) >= 804, '804 messages')
    assert got == [f'AAA {i}' for i in range(1, 805)] and len(want) == 804


def test_fewer_messages_than_the_metadata_lists_fails(ros: SingleThreadedExecutor,
                                                      tmp_path: Path) -> None:
    bag, _ = F.make_talker(tmp_path, 'mcap')
    doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = doc['rosbag2_bagfile_information']
    info['topics_with_message_count'][0]['message_count'] = 12  # /topic: 10 stored
    info['message_count'] = 22
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(doc))
    listen(ros, '/topic')
    with pytest.raises(IncompletePlaybackError, match=r'played 10 of 12 .*/topic 10 of 12'):
        play(ros, PlayOptions(bag, rate=0.0, topics=('/topic',), wait_for_subscribers_s=10),
             lambda: False, 'the error')
    proc = subprocess.run([sys.executable, '-m', 'apf_bag', 'play', str(bag), '--rate', '0'],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 1, proc
    err = [ln for ln in proc.stderr.splitlines() if 'error' in ln]
    assert len(err) == 1 and '/topic 10 of 12' in err[0] and 'Traceback' not in proc.stderr


def test_unknown_type_is_one_line_naming_it(tmp_path: Path) -> None:
    # rosbag2_tests' cdr_test bag: test_msgs is not installed here.
    bag = tmp_path / 'cdr_test'
    bag.mkdir()
    topics = [F.Topic('/array_topic', 'test_msgs/Arrays', messages=[(1537282604300000000, b'')])]
    F.write_db3(bag / 'cdr_test.db3', topics, schema=1)
    F.write_metadata(bag, F.metadata_doc(3, 'sqlite3', ['cdr_test.db3'], topics))
    proc = subprocess.run([sys.executable, '-m', 'apf_bag', 'play', str(bag)],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 1 and 'Traceback' not in proc.stderr, proc
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'test_msgs/msg/Arrays' in lines[0] and '/array_topic' in lines[0]
