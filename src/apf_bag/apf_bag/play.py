"""``play``: publish a bag's messages with their recorded timing (or as fast as possible).

The serialized bytes are published as they are (no deserialisation), each topic with a QoS derived
from the profiles recorded in the bag; optional ``/clock`` (``rosgraph_msgs/Clock``) carries the bag
time, so nodes started with ``use_sim_time:=true`` run on it.
"""
from __future__ import annotations

import queue
import signal
import statistics
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TypeVar

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from .core import (
    NS_PER_S,
    PlaybackTiming,
    PlayCount,
    QosOverride,
    match_topics,
    playback_qos,
)
from .errors import BagError, UnknownTypeError
from .metadata import TopicMetadata
from .qos import to_rclpy_qos
from .reader import Bag, open_bag
from .typenames import message_class

READ_AHEAD = 64  # messages read ahead of playback
ACK_TIMEOUT_S = 2.0  # longest wait for reliable subscribers to acknowledge [s]
FAST_DEPTH = 1000  # publisher history at rate 0 (writer side) [messages]
FAST_WINDOW_BYTES = 32 << 20  # unacknowledged bytes per topic before waiting, at rate 0

T = TypeVar('T')

# /clock like rclcpp::ClockQoS, which is what ros2 bag play and the time sources use.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class PlayOptions:
    """How to play a bag.

    Attributes:
        bag: Bag directory (or a single .mcap/.db3 file).
        rate: Playback rate (1.0 = recorded timing); 0 = as fast as possible.
        loop: Start again at the end, until interrupted.
        topics: Only these topics (None = all).
        remaps: Recorded topic -> published topic.
        start_offset_s: Skip this much bag time at the start [s].
        clock_hz: Publish /clock at this rate [Hz]; 0 = no /clock.
        delay_s: Wait this long after creating the publishers, before the first message [s].
        wait_for_subscribers_s: Wait up to this long until every publisher has a subscriber [s].
        qos_overrides: Per-topic (recorded name) publisher QoS replacing the recorded one.
    """

    bag: Path
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    remaps: Mapping[str, str] = field(default_factory=dict)
    start_offset_s: float = 0.0
    clock_hz: float = 0.0
    delay_s: float = 0.0
    wait_for_subscribers_s: float = 0.0
    qos_overrides: Mapping[str, QosOverride] = field(default_factory=dict)


@dataclass
class PlayStats:
    """What a run of ``play`` did; lateness = publish time minus due time [s].

    Attributes:
        published: Messages published, over all loops.
        count: What the last pass published, per topic, against what the selection holds.
        interrupted: Stopped by SIGINT/SIGTERM before the end.
    """

    published: int = 0
    count: PlayCount = field(default_factory=lambda: PlayCount({}))
    interrupted: bool = False
    lateness_s: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))  # latest

    def line(self) -> str:
        """One-line summary for the log."""
        if not self.lateness_s:
            return f'played {self.published} messages'
        ms = sorted(x * 1e3 for x in self.lateness_s)
        return (f'played {self.published} messages; publish lateness median '
                f'{statistics.median(ms):.2f} ms, p99 {ms[int(0.99 * (len(ms) - 1))]:.2f} ms, '
                f'max {ms[-1]:.2f} ms')


_END = object()


def prefetch(items: Iterator[T], maxsize: int, stop: threading.Event) -> Iterator[T]:
    """Iterate ``items`` in a background thread, up to ``maxsize`` ahead of the consumer.

    Reading a bag is bursty (a 1 MB MCAP chunk is decompressed and parsed at once: up to ~10 ms
    here); read ahead, those bursts do not delay a message that is due. Exceptions of the reader
    are re-raised in the consumer.
    """
    q: queue.Queue[object] = queue.Queue(maxsize)
    done = threading.Event()

    def put(item: object) -> bool:
        while not (stop.is_set() or done.is_set()):
            try:
                q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def run() -> None:
        try:
            for item in items:
                if not put(item):
                    return
            put(_END)
        except BaseException as exc:  # re-raised in the consumer
            put(exc)

    thread = threading.Thread(target=run, name='bag_read_ahead', daemon=True)
    thread.start()
    try:
        while True:
            try:
                item = q.get(timeout=0.1)
            except queue.Empty:
                if stop.is_set():
                    return
                continue
            if item is _END:
                return
            if isinstance(item, BaseException):
                raise item
            yield item  # type: ignore[misc]
    finally:
        # The reader must be idle before the bag is read again (next loop) or closed.
        done.set()
        thread.join()


class Player:
    """Owns the publishers and the timing loop (runs in the calling thread)."""

    def __init__(self, node: Node, opts: PlayOptions, stop: threading.Event) -> None:
        self.node = node
        self.opts = opts
        self.stop = stop
        self.stats = PlayStats()
        self.publishers: dict[str, Publisher] = {}
        self._unacked: dict[str, tuple[int, int]] = {}  # since the last wait: messages, bytes
        self.clock_pub = (node.create_publisher(Clock, '/clock', CLOCK_QOS)
                          if opts.clock_hz > 0 else None)

    def run(self) -> PlayStats:
        """Play until the end of the bag (every loop, with ``loop``) or until ``stop`` is set.

        Raises:
            IncompletePlaybackError: a pass published fewer messages than the selection holds.
        """
        with open_bag(self.opts.bag) as bag:
            topics = bag.topics
            chosen = match_topics(topics, self.opts.topics, str(self.opts.bag))
            for name in chosen:
                types = sorted({t.msgtype for t in bag.metadata.topics if t.name == name})
                if len(types) > 1:
                    raise BagError(f'topic {name} has several types in the bag ({", ".join(types)})'
                                   ': leave it out with --topics')
            self._create_publishers([topics[name] for name in chosen])
            # Only topics with something to play are waited for (a bag lists /parameter_events
            # and the like with no message).
            self._wait_for_subscribers([name for name in chosen if topics[name].message_count])
            if self.opts.delay_s > 0 and self.stop.wait(self.opts.delay_s):
                self.stats.interrupted = True
                return self.stats
            expected = {name: topics[name].message_count for name in chosen}
            start = bag.metadata.start_ns
            timing = PlaybackTiming(start, self.opts.rate,
                                    round(self.opts.start_offset_s * NS_PER_S))
            while not self.stop.is_set():
                self.stats.count = PlayCount(expected)
                if chosen:
                    self._play_once(bag, chosen, timing)
                if self.stop.is_set():
                    self.stats.interrupted = True
                    break
                self.stats.count.check(str(self.opts.bag))
                if not self.opts.loop:
                    break
        # Reliable messages still in flight would be lost when the process exits right away.
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for pub in self.publishers.values():
            pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
        return self.stats

    def _create_publishers(self, topics: list[TopicMetadata]) -> None:
        for t in topics:
            try:
                cls = message_class(t.msgtype)
            except UnknownTypeError as exc:
                raise UnknownTypeError(f'cannot play {t.name}: {exc} (or leave the topic out '
                                       'with --topics)') from None
            bag_qos = playback_qos(list(t.offered_qos))
            if self.opts.rate <= 0 and bag_qos.depth < FAST_DEPTH:
                bag_qos = bag_qos._replace(depth=FAST_DEPTH)
            if t.name in self.opts.qos_overrides:  # the user's choice, depth included, wins
                bag_qos = self.opts.qos_overrides[t.name].apply(bag_qos)
            elif '/' + t.name in self.opts.qos_overrides:
                bag_qos = self.opts.qos_overrides['/' + t.name].apply(bag_qos)
            out = self.opts.remaps.get(t.name) or self.opts.remaps.get('/' + t.name.lstrip('/'),
                                                                       t.name)
            self.publishers[t.name] = self.node.create_publisher(cls, out, to_rclpy_qos(bag_qos))

    def _wait_for_subscribers(self, names: list[str]) -> None:
        if self.opts.wait_for_subscribers_s <= 0 or not names:
            return
        pubs = [self.publishers[n] for n in names]
        deadline = time.monotonic() + self.opts.wait_for_subscribers_s
        while time.monotonic() < deadline and not self.stop.is_set():
            if all(p.get_subscription_count() > 0 for p in pubs):
                return
            self.stop.wait(0.02)
        lonely = [p.topic_name for p in pubs if p.get_subscription_count() == 0]
        if lonely:
            self.node.get_logger().warning(f'no subscriber on {", ".join(lonely)}; playing anyway')

    def _play_once(self, bag: Bag, chosen: list[str], timing: PlaybackTiming) -> None:
        clock_period_s = 1.0 / self.opts.clock_hz if self.opts.clock_hz > 0 else 0.0
        t0 = time.monotonic()
        next_clock_s = 0.0
        fast = timing.rate <= 0.0
        count = self.stats.count
        for topic, stamp_ns, data in prefetch(bag.messages(chosen), READ_AHEAD, self.stop):
            if stamp_ns < timing.start_ns:  # before --start-offset: held, not played
                count.skipped(topic)
                continue
            due_s = timing.due_s(stamp_ns)
            if not fast:
                while True:
                    now_s = time.monotonic() - t0
                    if self.clock_pub is not None and next_clock_s <= now_s:
                        self._publish_clock(timing.bag_time_ns(now_s))
                        next_clock_s += clock_period_s
                        if next_clock_s < now_s:  # fell behind (loaded machine): skip ticks
                            next_clock_s = now_s + clock_period_s
                    if due_s <= now_s:
                        break
                    wake_s = min(due_s, next_clock_s) if self.clock_pub is not None else due_s
                    if self.stop.wait(wake_s - now_s):
                        return
            elif self.stop.is_set():
                return
            elif self.clock_pub is not None:
                self._publish_clock(stamp_ns)
            pub = self.publishers[topic]
            pub.publish(data)
            count.published(topic)
            self.stats.published += 1
            if fast:
                self._flow_control(pub, len(data))
            if not fast:
                self.stats.lateness_s.append(time.monotonic() - t0 - due_s)

    def _flow_control(self, pub: Publisher, size: int) -> None:
        """As fast as possible, but not faster than reliable subscribers take the messages.

        A KEEP_LAST writer overwrites what its readers have not acknowledged yet, so after half
        the history depth (or FAST_WINDOW_BYTES) the player waits for the acknowledgements
        (bounded; a subscriber that stays stuck gets the usual KEEP_LAST behaviour). Fast DDS
        acknowledges on its heartbeat, up to its 3 s period later, so the waits are kept few: at
        rate 0 the publishers get a deep history (FAST_DEPTH, writer side only: it does not change
        QoS compatibility).
        """
        if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            return
        n, b = self._unacked.get(pub.topic_name, (0, 0))
        n, b = n + 1, b + size
        if n >= max(1, pub.qos_profile.depth // 2) or b >= FAST_WINDOW_BYTES:
            if not pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.node.get_logger().warning(
                    f'{pub.topic_name}: a subscriber did not acknowledge within '
                    f'{ACK_TIMEOUT_S} s; it may miss messages', throttle_duration_sec=5.0)
            n = b = 0
        self._unacked[pub.topic_name] = (n, b)

    def _publish_clock(self, bag_ns: int) -> None:
        assert self.clock_pub is not None
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, NS_PER_S)
        self.clock_pub.publish(msg)


def run_play(opts: PlayOptions, args: list[str] | None = None) -> int:
    """Play the bag; returns the exit status (BagErrors propagate to the command line)."""
    stop = threading.Event()

    def on_signal(_signum: int, _frame: FrameType | None) -> None:
        stop.set()

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    # The read-ahead thread holds the GIL while it parses a chunk; a due message must not wait
    # the default 5 ms switch interval for it.
    sys.setswitchinterval(0.0005)
    node = rclpy.create_node('apf_bag_player')
    try:
        stats = Player(node, opts, stop).run()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(stats.line(), file=sys.stderr, flush=True)
    if stats.interrupted:
        print(f'interrupted by the user: {stats.count.summary()}', file=sys.stderr, flush=True)
    return 0
