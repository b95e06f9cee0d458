"""What every storage reader (MCAP, sqlite3) gives the bag layer, and the bounds they keep."""
from __future__ import annotations

import io
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import zstandard

from .errors import TruncatedBagError
from .metadata import BagMetadata, TopicMetadata


@dataclass(frozen=True)
class Limits:
    """Bounds on what a (possibly hostile) file may make a reader allocate.

    Attributes:
        max_chunk_bytes: Largest MCAP chunk, compressed or not [bytes].
        max_record_bytes: Largest schema, channel or metadata record [bytes].
        max_message_bytes: Largest single message, after decompression [bytes].
    """

    max_chunk_bytes: int = 1 << 30
    max_record_bytes: int = 64 << 20
    max_message_bytes: int = 1 << 30


@dataclass(frozen=True)
class StorageContents:
    """What one storage file holds, read from the file itself (not from metadata.yaml).

    Attributes:
        path: The file.
        topics: Its topics with their message counts in this file.
        message_count: Messages in the file.
        start_ns: Receive time of its first message [ns]; 0 if it has none.
        end_ns: Receive time of its last message [ns]; 0 if it has none.
        ros_distro: Distro recorded in the file, if any.
        embedded: The rosbag2 metadata the file carries (MCAP ``rosbag2`` record, sqlite3
            ``metadata`` table), if any.
    """

    path: Path
    topics: tuple[TopicMetadata, ...]
    message_count: int
    start_ns: int
    end_ns: int
    ros_distro: str = ''
    embedded: BagMetadata | None = None


class StorageReader(Protocol):
    """A storage file opened for reading (MCAP or sqlite3)."""

    path: Path

    def contents(self) -> StorageContents:
        """Topics, counts and times, from the file's own index (or a scan)."""
        ...

    def messages(self, topics: Collection[str] | None = None) -> Iterator[tuple[str, int, bytes]]:
        """``(topic, receive time [ns], serialized data)`` in receive-time order."""
        ...

    def close(self) -> None:
        """Release the file."""
        ...


def corrupt(path: Path, what: str) -> TruncatedBagError:
    """The one-line error for a storage file that is cut short or damaged."""
    what = ' '.join(what.split())
    if len(what) > 300:
        what = what[:297] + '...'
    return TruncatedBagError(
        f'bag file {path} is truncated or corrupt: {what}. Was the recorder killed or the copy '
        'interrupted? Re-record or re-copy it')


def zstd_decompress(data: bytes, declared: int | None, limit: int, path: Path, what: str) -> bytes:
    """Decompress one zstd frame without trusting its sizes beyond ``limit`` bytes.

    Args:
        data: The compressed frame.
        declared: Uncompressed size the container states (MCAP chunk), or None.
        limit: Most bytes the output may have.
        path: File, for the error.
        what: Which record, for the error (``chunk at offset 1234``).

    Raises:
        TruncatedBagError: bad frame, sizes that disagree or exceed ``limit``.
    """
    try:
        frame_size = zstandard.frame_content_size(data)
    except zstandard.ZstdError as exc:
        raise corrupt(path, f'{what}: not a zstd frame ({exc})') from None
    if declared is not None and frame_size not in (-1, declared):
        raise corrupt(path, f'{what}: zstd frame holds {frame_size} bytes, the record says '
                      f'{declared}')
    size = declared if declared is not None else frame_size
    if size > limit:
        raise corrupt(path, f'{what}: {size} bytes uncompressed, more than the limit of {limit}')
    try:
        if size < 0:  # the size is unknown: decompress incrementally, at most limit + 1 bytes
            out = _read_bounded(data, limit + 1)
        else:
            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    except zstandard.ZstdError as exc:
        raise corrupt(path, f'{what}: zstd data damaged ({exc})') from None
    if len(out) > limit or (declared is not None and len(out) != declared):
        raise corrupt(path, f'{what}: decompressed to {len(out)} bytes, expected '
                      f'{declared if declared is not None else f"at most {limit}"}')
    return out


def _read_bounded(data: bytes, most: int) -> bytes:
    parts: list[bytes] = []
    got = 0
    with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as reader:
        while got < most:
            part = reader.read(min(1 << 20, most - got))
            if not part:
                break
            parts.append(part)
            got += len(part)
    return b''.join(parts)
