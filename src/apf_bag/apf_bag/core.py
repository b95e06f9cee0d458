"""Pure logic of the bag tools: playback timing, topic selection, QoS choice, splitting, metadata.

No rclpy here: timestamps are integers in nanoseconds, QoS profiles are ``rosbags`` ``Qos`` tuples,
metadata is the plain dict of a rosbag2 ``metadata.yaml``. Tested without a ROS graph.
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from .errors import BagError, IncompletePlaybackError, InvalidArgumentError

NS_PER_S = 1_000_000_000
# rmw's "infinite" duration, as rosbag2 on Jazzy writes it into metadata.yaml.
INFINITE_QOS_TIME = QosTime(9223372036, 854775807)


def parse_remap(text: str) -> tuple[str, str]:
    """Parse one ``--remap from:=to`` argument into absolute topic names.

    Raises:
        InvalidArgumentError: ``text`` is not of the form ``a:=b`` with two topic names.
    """
    src, sep, dst = text.partition(':=')
    if not sep or not src.strip() or not dst.strip() or ':=' in dst:
        raise InvalidArgumentError(f'bad remap {text!r}: write it as /from_topic:=/to_topic')
    return _absolute(src.strip()), _absolute(dst.strip())


def _absolute(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


def select_topics(available: Iterable[str], requested: Sequence[str] | None,
                  exclude_regex: str | None = None) -> list[str]:
    """Topics to record or play, in sorted order.

    Args:
        available: Topic names known (graph or bag).
        requested: Explicit topic names (relative names are made absolute), or None for all.
        exclude_regex: Topics matching this regular expression (``re.search``) are left out.

    Raises:
        InvalidArgumentError: ``exclude_regex`` does not compile.
    """
    try:
        excl = re.compile(exclude_regex) if exclude_regex else None
    except re.error as exc:
        raise InvalidArgumentError(f'bad --exclude regex {exclude_regex!r}: {exc}') from None
    names = set(available)
    if requested is not None:
        names &= {_absolute(t) for t in requested}
    return sorted(t for t in names if not (excl and excl.search(t)))


def match_topics(available: Iterable[str], requested: Sequence[str] | None,
                 source: str) -> list[str]:
    """The bag's topic names that ``requested`` names (all if None), sorted.

    A bag keeps names as they were recorded, and rosbag2 records relative names (``AAA``) as they
    are; ``AAA`` and ``/AAA`` name the same topic, so they are compared without the leading slash.

    Raises:
        BagError: a requested topic is not in the bag (naming it and what the bag has).
    """
    names = sorted(set(available))
    if requested is None:
        return names
    by_abs: dict[str, list[str]] = {}
    for n in names:
        by_abs.setdefault(_absolute(n), []).append(n)
    chosen: set[str] = set()
    absent = []
    for r in requested:
        hits = [r] if r in names else by_abs.get(_absolute(r.strip()), [])
        if not hits:
            absent.append(r)
        chosen.update(hits)
    if absent:
        raise BagError(f'bag {source} has no topic {", ".join(absent)} (it has '
                       f'{", ".join(names) or "no topics"})')
    return sorted(chosen)


@dataclass
class PlayCount:
    """What one pass of ``play`` published per topic, against what the selection holds.

    Attributes:
        expected: Messages per topic the bag's metadata says the selection holds.
        sent: Messages published per topic.
        held: Messages read but not published because they lie before ``--start-offset``.
    """

    expected: Mapping[str, int]
    sent: dict[str, int] = field(default_factory=dict)
    held: dict[str, int] = field(default_factory=dict)

    def published(self, topic: str) -> None:
        """Count one published message."""
        self.sent[topic] = self.sent.get(topic, 0) + 1

    def skipped(self, topic: str) -> None:
        """Count one message before the start offset."""
        self.held[topic] = self.held.get(topic, 0) + 1

    def shortfall(self) -> dict[str, tuple[int, int]]:
        """Topics that got fewer messages than expected: ``(read, expected)``."""
        return {t: (self.sent.get(t, 0) + self.held.get(t, 0), n)
                for t, n in sorted(self.expected.items())
                if self.sent.get(t, 0) + self.held.get(t, 0) < n}

    def summary(self) -> str:
        """``played X of Y messages`` of the selection."""
        want = sum(self.expected.values()) - sum(self.held.values())
        return f'played {sum(self.sent.values())} of {max(0, want)} messages'

    def check(self, source: str) -> None:
        """Fail unless every topic got all its messages.

        Raises:
            IncompletePlaybackError: naming each short topic.
        """
        short = self.shortfall()
        if short:
            detail = ', '.join(f'{t} {got} of {n}' for t, n_got in short.items()
                               for got, n in [n_got])
            raise IncompletePlaybackError(
                f'bag {source}: {self.summary()} the selection holds; the storage files hold '
                f'fewer than the metadata lists ({detail}): the bag is incomplete or its '
                'metadata.yaml does not belong to it')


@dataclass(frozen=True)
class PlaybackTiming:
    """Maps bag time to playback time: ``rate`` times faster, starting ``start_offset_ns`` in.

    Attributes:
        first_ns: Bag timestamp of the first message of the bag [ns].
        rate: Playback rate; 1.0 is recorded speed, 0 (or less) means as fast as possible.
        start_offset_ns: Bag time skipped at the start [ns].
    """

    first_ns: int
    rate: float = 1.0
    start_offset_ns: int = 0

    @property
    def start_ns(self) -> int:
        """Bag timestamp where playback begins [ns]."""
        return self.first_ns + self.start_offset_ns

    def due_s(self, stamp_ns: int) -> float:
        """Seconds after the start of playback at which a message stamped ``stamp_ns`` is due."""
        if self.rate <= 0.0:
            return 0.0
        return max(0, stamp_ns - self.start_ns) / NS_PER_S / self.rate

    def bag_time_ns(self, elapsed_s: float) -> int:
        """Bag time [ns] reached ``elapsed_s`` seconds after the start of playback (for /clock)."""
        rate = self.rate if self.rate > 0.0 else 1.0
        return self.start_ns + round(elapsed_s * rate * NS_PER_S)


@dataclass(frozen=True)
class SplitPolicy:
    """When the recorder starts a new storage file (like ``ros2 bag record`` -b / -d).

    Attributes:
        max_bytes: Split once a file holds this many bytes of messages; 0 = never.
        max_duration_ns: Split once a file spans this much receive time [ns]; 0 = never.
    """

    max_bytes: int = 0
    max_duration_ns: int = 0

    def should_split(self, bytes_in_file: int, file_start_ns: int | None, now_ns: int) -> bool:
        """True if the next message must go into a new file."""
        if file_start_ns is None:  # nothing written into the current file yet
            return False
        if self.max_bytes and bytes_in_file >= self.max_bytes:
            return True
        return bool(self.max_duration_ns and now_ns - file_start_ns >= self.max_duration_ns)


def subscription_qos(offered: Sequence[Qos], depth: int = 100) -> Qos:
    """QoS that receives from all ``offered`` publisher profiles (rosbag2's adaptive rule).

    Reliable only if every publisher is reliable (a reliable reader gets nothing from a
    best-effort writer); transient-local only if every publisher is, so latched state is recorded.
    """
    reliable = bool(offered) and all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               INFINITE_QOS_TIME, INFINITE_QOS_TIME, QosLiveliness.AUTOMATIC, INFINITE_QOS_TIME,
               False)


def playback_qos(recorded: Sequence[Qos], default_depth: int = 10) -> Qos:
    """QoS for a player's publisher from the profiles recorded in the bag.

    Reliability and durability are taken when all recorded publishers agree (else reliable,
    volatile: what ``ros2 bag play`` does); the depth is the largest recorded KEEP_LAST depth.
    Deadline, lifespan and liveliness are left at their defaults: a replayed stream is not held to
    the live publisher's contracts.
    """
    rel = {q.reliability for q in recorded}
    dur = {q.durability for q in recorded}
    depths = [q.depth for q in recorded if q.history == QosHistory.KEEP_LAST and q.depth > 0]
    reliability = rel.pop() if len(rel) == 1 else QosReliability.RELIABLE
    durability = dur.pop() if len(dur) == 1 else QosDurability.VOLATILE
    if reliability not in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT):
        reliability = QosReliability.RELIABLE
    if durability not in (QosDurability.VOLATILE, QosDurability.TRANSIENT_LOCAL):
        durability = QosDurability.VOLATILE
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, max(depths, default=default_depth), reliability, durability,
               zero, zero, QosLiveliness.SYSTEM_DEFAULT, zero, False)


def qos_time_from_ns(ns: int) -> QosTime:
    """QoS duration from nanoseconds (rmw's infinite stays infinite)."""
    if ns >= 9223372036854775807 or ns < 0:
        return INFINITE_QOS_TIME
    return QosTime(ns // NS_PER_S, ns % NS_PER_S)


def merge_metadata(segments: Sequence[Mapping[str, object]], ros_distro: str) -> dict[str, object]:
    """One rosbag2 ``metadata.yaml`` body for a bag split into several storage files.

    Args:
        segments: The ``rosbag2_bagfile_information`` dicts of each file, in recording order, as
            ``rosbags`` wrote them (one file each).
        ros_distro: Value for the ``ros_distro`` key (Jazzy's ``ros2 bag`` shows it).

    Returns:
        The merged ``rosbag2_bagfile_information`` dict.
    """
    if not segments:
        raise ValueError('no segments to merge')
    files: list[dict[str, object]] = []
    topics: dict[str, dict[str, object]] = {}
    starts: list[int] = []
    ends: list[int] = []
    total = 0
    for seg in segments:
        count = int(seg['message_count'])  # type: ignore[call-overload]
        total += count
        for f in seg['files']:  # type: ignore[attr-defined]
            files.append(dict(f))
        if count:
            start = int(seg['starting_time']['nanoseconds_since_epoch'])  # type: ignore[index]
            starts.append(start)
            ends.append(start + int(seg['duration']['nanoseconds']))  # type: ignore[index]
        for t in seg['topics_with_message_count']:  # type: ignore[attr-defined]
            key = t['topic_metadata']['name'] + '\0' + t['topic_metadata']['type']
            if key in topics:
                topics[key]['message_count'] = (int(topics[key]['message_count'])  # type: ignore[call-overload]
                                                + int(t['message_count']))
            else:
                topics[key] = {'topic_metadata': dict(t['topic_metadata']),
                               'message_count': int(t['message_count'])}
    first = segments[0]
    start = min(starts) if starts else 0
    return {
        'version': first['version'],
        'storage_identifier': first['storage_identifier'],
        'relative_file_paths': [f['path'] for f in files],
        'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': list(topics.values()),
        'compression_format': first.get('compression_format', ''),
        'compression_mode': first.get('compression_mode', ''),
        'files': files,
        'custom_data': first.get('custom_data'),
        'ros_distro': ros_distro,
    }


@dataclass(frozen=True)
class QosOverride:
    """Per-topic QoS fields set by a ``--qos-profile-overrides-path`` file (None = keep)."""

    history: QosHistory | None = None
    depth: int | None = None
    reliability: QosReliability | None = None
    durability: QosDurability | None = None

    def apply(self, qos: Qos) -> Qos:
        """``qos`` with the overridden fields replaced."""
        return qos._replace(
            history=qos.history if self.history is None else self.history,
            depth=qos.depth if self.depth is None else self.depth,
            reliability=qos.reliability if self.reliability is None else self.reliability,
            durability=qos.durability if self.durability is None else self.durability)


_OVERRIDE_ENUMS = {'history': (QosHistory, ('keep_last', 'keep_all', 'system_default')),
                   'reliability': (QosReliability, ('reliable', 'best_effort', 'system_default')),
                   'durability': (QosDurability, ('volatile', 'transient_local',
                                                  'system_default'))}


def parse_qos_overrides(doc: object, source: str = 'QoS overrides') -> dict[str, QosOverride]:
    """Parse the loaded YAML of a ``ros2 bag``-style QoS overrides file.

    The file maps topic names to ``history``, ``depth``, ``reliability`` and ``durability``
    (rosbag2's keys and value names, e.g. ``/camera/image_raw: {reliability: best_effort}``).

    Raises:
        InvalidArgumentError: naming the topic and key that is wrong.
    """
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise InvalidArgumentError(f'{source}: expected a mapping of topic names to QoS fields')
    out: dict[str, QosOverride] = {}
    for topic, fields_ in doc.items():
        if not isinstance(fields_, dict):
            raise InvalidArgumentError(f'{source}: {topic}: expected a mapping of QoS fields')
        values: dict[str, object] = {}
        for key, value in fields_.items():
            if key == 'depth':
                if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                    raise InvalidArgumentError(f'{source}: {topic}: depth must be an integer >= 1,'
                                               f' got {value!r}')
                values['depth'] = value
            elif key in _OVERRIDE_ENUMS:
                enum, allowed = _OVERRIDE_ENUMS[key]
                if str(value).lower() not in allowed:
                    raise InvalidArgumentError(f'{source}: {topic}: {key} must be one of '
                                               f'{", ".join(allowed)}, got {value!r}')
                values[key] = enum[str(value).upper()]
            else:
                raise InvalidArgumentError(f'{source}: {topic}: unknown QoS key {key!r} (use '
                                           'history, depth, reliability, durability)')
        out[_absolute(str(topic))] = QosOverride(**values)  # type: ignore[arg-type]
    return out
