"""``record``: subscribe to topics found on the graph and write their serialized messages to a bag.

Like ``ros2 bag record``: types come from the graph, subscriptions take raw CDR bytes (no
deserialisation) with a QoS compatible with every publisher, topics that appear later are picked
up, and SIGINT/SIGTERM finalise the bag (pending messages drained, metadata written).
"""
from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import QosReliability

from .core import QosOverride, SplitPolicy, select_topics, subscription_qos
from .errors import BagError, UnknownTypeError
from .qos import to_bag_qos, to_rclpy_qos
from .typenames import message_class
from .writer import SplitBagWriter


@dataclass(frozen=True)
class RecordOptions:
    """What to record and how.

    Attributes:
        out: Bag directory to create.
        topics: Topic names, or None for all topics (``--all``).
        exclude_regex: Topics matching it are not recorded.
        include_hidden: Also record hidden topics (a name component starting with ``_``).
        storage: ``mcap`` or ``sqlite3``.
        split: When to start a new storage file.
        discovery_period_s: How often the graph is scanned for new topics [s].
        qos_depth: Depth of the recorder's subscriptions (messages queued per topic).
        compress: zstd-compress MCAP chunks.
        qos_overrides: Per-topic subscription QoS replacing the adaptive choice.
    """

    out: Path
    topics: tuple[str, ...] | None = None
    exclude_regex: str | None = None
    include_hidden: bool = False
    storage: str = 'mcap'
    split: SplitPolicy = field(default_factory=SplitPolicy)
    discovery_period_s: float = 0.1
    qos_depth: int = 100
    compress: bool = False
    qos_overrides: Mapping[str, QosOverride] = field(default_factory=dict)


def _hidden(topic: str) -> bool:
    return any(part.startswith('_') for part in topic.split('/'))


class Recorder(Node):
    """Subscribes to the selected topics as they appear and writes every message to the bag."""

    def __init__(self, opts: RecordOptions, writer: SplitBagWriter) -> None:
        super().__init__('apf_bag_recorder')
        self.opts = opts
        self.writer = writer
        self.received = 0
        self._subs: dict[str, object] = {}
        self._skipped: set[str] = set()
        self._waiting_logged = False
        self._reliable: set[str] = set()
        self._warned: set[tuple[str, str]] = set()
        self._scans = 0
        self.discover()
        # Steady clock: with use_sim_time the ROS clock stands still until /clock arrives, and
        # the topics to record must be found before that.
        self.create_timer(opts.discovery_period_s, self.discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _all_found(self) -> bool:
        """Every topic named on the command line is subscribed (or refused): nothing to find."""
        if self.opts.topics is None:
            return False
        named = {t if t.startswith('/') else '/' + t for t in self.opts.topics}
        return named <= set(self._subs) | self._skipped

    def discover(self) -> None:
        """Subscribe to selected topics that are new on the graph and have a publisher.

        Once every named topic is subscribed the graph is no longer scanned (it costs CPU at every
        poll); only the late-publisher check still runs, every 10th poll.
        """
        if self._all_found():
            self._scans += 1
            if self._scans % 10 == 0:
                self._check_late_publishers()
            return
        graph = dict(self.get_topic_names_and_types())
        wanted = select_topics(
            (t for t in graph if self.opts.include_hidden or not _hidden(t)),
            self.opts.topics, self.opts.exclude_regex)
        for topic in wanted:
            if topic in self._subs or topic in self._skipped:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # only subscribers so far: no QoS to match, nothing to record yet
            msgtype = graph[topic][0]
            if len(graph[topic]) > 1:
                self.get_logger().warning(f'{topic} has several types {graph[topic]}; '
                                          f'recording {msgtype}')
            try:
                cls = message_class(msgtype)
                offered = [to_bag_qos(p.qos_profile) for p in pubs if p.topic_type == msgtype]
                self.writer.add_topic(topic, msgtype, offered)
            except UnknownTypeError as exc:
                self.get_logger().error(f'not recording {topic}: {exc}')
                self._skipped.add(topic)
                continue
            qos = subscription_qos(offered, self.opts.qos_depth)
            if topic in self.opts.qos_overrides:
                qos = self.opts.qos_overrides[topic].apply(qos)
            self._subs[topic] = self.create_subscription(
                cls, topic, self._make_callback(topic), to_rclpy_qos(qos), raw=True)
            if qos.reliability == QosReliability.RELIABLE:
                self._reliable.add(topic)
            self.get_logger().info(
                f'recording {topic} [{msgtype}] ({qos.reliability.name.lower()}, '
                f'{qos.durability.name.lower()})')
        self._scans += 1
        if self._scans % 10 == 0:
            self._check_late_publishers()
        for warning in self.writer.registry.warnings:
            self.get_logger().warning(warning)
        self.writer.registry.warnings.clear()
        if self.opts.topics and not self._waiting_logged:
            missing = sorted({t if t.startswith('/') else '/' + t for t in self.opts.topics}
                             - set(self._subs) - self._skipped)
            if missing:
                self.get_logger().info(f'waiting for {", ".join(missing)} to be published')
            self._waiting_logged = True

    def _check_late_publishers(self) -> None:
        """Warn once per publisher that a reliable recording subscription cannot hear."""
        for topic in sorted(self._reliable):
            for p in self.get_publishers_info_by_topic(topic):
                if p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT:
                    key = (topic, f'{p.node_namespace.rstrip("/")}/{p.node_name}')
                    if key not in self._warned:
                        self._warned.add(key)
                        self.get_logger().warning(
                            f'{key[1]} publishes {topic} best effort, but it is recorded as '
                            'reliable: its messages are not recorded (record it with '
                            f'--qos-profile-overrides-path "{topic}: {{reliability: '
                            'best_effort}" or restart the recorder)')

    def _make_callback(self, topic: str) -> Callable[[bytes], None]:
        clock = self.get_clock()

        def on_message(data: bytes) -> None:
            self.writer.write(topic, clock.now().nanoseconds, data)
            self.received += 1

        return on_message


def run_record(opts: RecordOptions, args: list[str] | None = None) -> int:
    """Record until SIGINT or SIGTERM; returns the exit status.

    rclpy's EventsExecutor (C++ event queue) runs the subscriptions: the Python executor rebuilds
    its wait set (every subscription, timer and QoS event handler) for each message, which made
    that loop, not the writing, most of the recorder's CPU time (src/apf_bag/README.md, CPU).
    """
    writer = SplitBagWriter(opts.out, opts.storage, opts.split, compress=opts.compress)
    stop: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.append(signum)

    # Our own handlers, not rclpy's: rclpy's would shut the context down at once, and the messages
    # already delivered to the subscriptions' queues could no longer be taken and written.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = Recorder(opts, writer)
    executor = EventsExecutor()
    executor.add_node(node)
    failure: OSError | None = None
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.05)
        # Drain what arrived up to the signal: spin until three passes in a row take nothing
        # (a pass may run the discovery timer instead of a subscription), bounded in time.
        deadline = time.monotonic() + 0.5
        idle = 0
        while idle < 3 and time.monotonic() < deadline:
            before = node.received
            executor.spin_once(timeout_sec=0.02)
            idle = idle + 1 if node.received == before else 0
    except OSError as exc:  # disk full, directory removed, ...: finalise what was written
        failure = exc
    finally:
        path = writer.close()
        received = node.received
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    if failure is not None:
        raise BagError(f'writing {opts.out} failed after {received} messages ({failure}); '
                       'what was written before is in the bag')
    print(f'recorded {received} messages on {len(writer.topics)} topics into {path} '
          f'({", ".join(writer.stats.files)})', file=sys.stderr, flush=True)
    return 0
