"""``info``: what a bag holds (files, size, storage, duration, topics with types and counts)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .bagio import open_bag
from .core import NS_PER_S


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    serialization_format: str
    qos_reliability: str  # of the first recorded publisher, '' if unknown


@dataclass(frozen=True)
class BagSummary:
    """Everything ``info`` prints."""

    path: Path
    files: tuple[str, ...]
    size_bytes: int
    storage: str
    ros_distro: str
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...]


def summarize(path: Path) -> BagSummary:
    """Read the summary of the bag at ``path`` (raises BagError subclasses, see ``open_bag``)."""
    with open_bag(path) as reader:
        files = ([p for p in sorted(path.iterdir()) if p.suffix in ('.mcap', '.db3')]
                 if path.is_dir() else [path])
        storage = {'.mcap': 'mcap', '.db3': 'sqlite3'}.get(files[0].suffix, '?') if files else '?'
        topics = []
        for name, info in sorted(reader.topics.items()):
            conn = info.connections[0]
            qos = getattr(conn.ext, 'offered_qos_profiles', [])
            topics.append(TopicSummary(
                name, info.msgtype or '?', info.msgcount,
                getattr(conn.ext, 'serialization_format', 'cdr'),
                qos[0].reliability.name.lower() if qos else ''))
        count = reader.message_count
        return BagSummary(
            path, tuple(f.name for f in files), sum(f.stat().st_size for f in files), storage,
            reader.ros_distro or '', reader.start_time if count else 0,
            max(0, reader.end_time - reader.start_time - 1) if count else 0, count, tuple(topics))


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024  # type: ignore[assignment]
    return f'{n} B'


def _stamp(ns: int) -> str:
    return (time.strftime('%b %d %Y %H:%M:%S', time.gmtime(ns // NS_PER_S))
            + f'.{(ns % NS_PER_S) // 1_000_000:03d} UTC ({ns // NS_PER_S}.{ns % NS_PER_S:09d})')


def format_summary(s: BagSummary) -> str:
    """The summary as ``ros2 bag info`` lays it out."""
    lines = [
        f'Files:             {", ".join(s.files)}',
        f'Bag size:          {_size(s.size_bytes)}',
        f'Storage id:        {s.storage}',
        f'ROS Distro:        {s.ros_distro or "unknown"}',
        f'Duration:          {s.duration_ns / NS_PER_S:.3f}s',
    ]
    if s.message_count:
        lines += [f'Start:             {_stamp(s.start_ns)}',
                  f'End:               {_stamp(s.start_ns + s.duration_ns)}']
    lines.append(f'Messages:          {s.message_count}')
    width_n = max((len(t.name) for t in s.topics), default=0)
    width_t = max((len(t.msgtype) for t in s.topics), default=0)
    for i, t in enumerate(s.topics):
        head = 'Topic information: ' if i == 0 else ' ' * 19
        qos = f' | QoS: {t.qos_reliability}' if t.qos_reliability else ''
        lines.append(f'{head}Topic: {t.name:<{width_n}} | Type: {t.msgtype:<{width_t}} | '
                     f'Count: {t.count} | Serialization Format: {t.serialization_format}{qos}')
    if not s.topics:
        lines.append('Topic information: (none)')
    return '\n'.join(lines)
