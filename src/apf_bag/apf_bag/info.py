"""``info``: what a bag holds (files, size, storage, duration, topics with types and counts)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .core import NS_PER_S
from .reader import open_bag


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
    version: int = 9
    compression_mode: str = ''
    notes: tuple[str, ...] = ()
    from_metadata_file: bool = True


def summarize(path: Path) -> BagSummary:
    """What the bag at ``path`` holds (raises BagError subclasses, see ``open_bag``).

    Counts, topics and times are the bag's metadata (``metadata.yaml``, or rebuilt from the storage
    files when it is missing), the same numbers ``play`` checks what it published against. The
    storage files are opened and their structure checked, so a damaged bag is an error here too.
    """
    with open_bag(path) as bag:
        meta = bag.metadata
        topics = []
        for name, t in sorted(bag.topics.items()):
            qos = t.offered_qos
            topics.append(TopicSummary(name, t.msgtype, t.message_count, t.serialization_format,
                                       qos[0].reliability.name.lower() if qos else ''))
        notes = tuple(bag.check_storage())
        return BagSummary(
            path, tuple(f.name for f in bag.files), sum(f.stat().st_size for f in bag.files),
            meta.storage_identifier, meta.ros_distro, meta.start_ns if meta.message_count else 0,
            meta.duration_ns if meta.message_count else 0, meta.message_count, tuple(topics),
            meta.version, meta.compression_mode, notes, bag.from_metadata_file)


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
        (f'Metadata:          version {s.version}' if s.from_metadata_file
         else 'Metadata:          none (no metadata.yaml: rebuilt from the storage files)'),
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
    if s.compression_mode:
        lines.insert(3, f'Compression:       zstd ({s.compression_mode} mode)')
    lines += [f'Warning:           {n}' for n in s.notes]
    return '\n'.join(lines)
