"""A rosbag2 writer that splits into several storage files, laid out like ``ros2 bag record``.

The bag directory ``out/`` ends up holding ``out_0.mcap``, ``out_1.mcap``, ... (or ``.db3``) and
one ``metadata.yaml`` listing them. Each file is written by a ``rosbags`` Writer in a scratch
sub-directory and moved into place when it is finalised, so a finished file is always complete.
No rclpy here: serialized CDR bytes in, files out.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from .core import SplitPolicy, merge_metadata
from .errors import BagError
from .typedefs import TypeRegistry

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


@dataclass
class _Topic:
    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    qos: list[Qos]
    count: int = 0
    conn: Connection | None = None


@dataclass
class WriteStats:
    """What has been written so far."""

    messages: int = 0
    files: list[str] = field(default_factory=list)


class SplitBagWriter:
    """Writes messages of registered topics into a (possibly split) rosbag2 directory."""

    def __init__(self, out: Path, storage: str = 'mcap', split: SplitPolicy | None = None, *,
                 registry: TypeRegistry | None = None, version: int = 9,
                 compress: bool = False) -> None:
        """Create the bag directory.

        Args:
            out: Bag directory to create.
            storage: ``mcap`` or ``sqlite3``.
            split: When to start a new storage file.
            registry: Message definitions (a fresh Jazzy typestore by default).
            version: rosbag2 metadata version (8 or 9; Jazzy writes 9).
            compress: zstd-compress MCAP chunks (``ros2 bag record --storage-preset-profile
                zstd_fast``); readers decompress transparently, metadata.yaml is unchanged.

        Raises:
            BagError: ``out`` exists already, the storage id is unknown, or compression was asked
                of sqlite3.
        """
        if storage not in STORAGES:
            raise BagError(f'unknown storage {storage!r}: use mcap or sqlite3')
        if compress and storage != 'mcap':
            raise BagError('chunk compression (zstd) is only available with --storage mcap')
        if out.exists():
            raise BagError(f'{out} exists already: choose a new output directory')
        out.mkdir(parents=True)
        self.out = out
        self.storage = storage
        self.split = split or SplitPolicy()
        self.registry = registry or TypeRegistry()
        self.version = version
        self.compress = compress
        self.topics: dict[str, _Topic] = {}
        self.stats = WriteStats()
        self._segments: list[dict[str, object]] = []
        self._writer: Writer | None = None
        self._index = 0
        self._file_bytes = 0
        self._file_start_ns: int | None = None
        self._closed = False

    def add_topic(self, name: str, msgtype: str, offered_qos: list[Qos]) -> None:
        """Register a topic (its type must be known to the registry; raises UnknownTypeError)."""
        if name in self.topics:
            return
        canonical = self.registry.ensure(msgtype)
        text, rihs01 = self.registry.msgdef(canonical)
        topic = _Topic(name, canonical, text, rihs01, list(offered_qos))
        self.topics[name] = topic
        if self._writer is not None:
            self._add_connection(self._writer, topic)

    def _add_connection(self, writer: Writer, topic: _Topic) -> None:
        topic.conn = writer.add_connection(topic.name, topic.msgtype, msgdef=topic.msgdef,
                                           rihs01=topic.rihs01, offered_qos_profiles=topic.qos)

    def _open_file(self) -> Writer:
        scratch = self.out / f'{self.out.name}_{self._index}'
        writer = Writer(scratch, version=self.version,  # type: ignore[arg-type]
                        storage_plugin=STORAGES[self.storage])
        if self.compress:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        for topic in self.topics.values():
            self._add_connection(writer, topic)
        self._file_bytes = 0
        self._file_start_ns = None
        return writer

    def _close_file(self) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        writer.close()
        scratch = writer.path
        meta = yaml.safe_load((scratch / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        for rel in info['relative_file_paths']:
            os.replace(scratch / rel, self.out / rel)
            self.stats.files.append(rel)
        shutil.rmtree(scratch)
        self._segments.append(info)
        self._index += 1

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Write one serialized message of a registered topic, stamped ``stamp_ns`` [ns]."""
        if self._closed:
            raise BagError(f'bag {self.out} is closed')
        if self._writer is not None and self.split.should_split(
                self._file_bytes, self._file_start_ns, stamp_ns):
            self._close_file()
        if self._writer is None:
            self._writer = self._open_file()
        t = self.topics[topic]
        assert t.conn is not None
        self._writer.write(t.conn, stamp_ns, data)
        t.count += 1
        self.stats.messages += 1
        self._file_bytes += len(data)
        if self._file_start_ns is None:
            self._file_start_ns = stamp_ns

    def close(self, ros_distro: str | None = None) -> Path:
        """Finalise the open file and write ``metadata.yaml``; returns the bag directory."""
        if self._closed:
            return self.out
        if self._writer is None and not self._segments:
            self._writer = self._open_file()  # an empty bag is still a valid bag
        self._close_file()
        self._closed = True
        merged = merge_metadata(self._segments,
                                ros_distro or os.environ.get('ROS_DISTRO', 'jazzy'))
        text = yaml.safe_dump({'rosbag2_bagfile_information': merged},
                              default_flow_style=False, sort_keys=False)
        tmp = self.out / 'metadata.yaml.tmp'
        tmp.write_text(text)
        os.replace(tmp, self.out / 'metadata.yaml')
        return self.out
