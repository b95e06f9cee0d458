"""Opening and reading bags with ``rosbags``, with its many failure modes turned into BagErrors.

Reads rosbag2 directories (metadata versions 1-9, as written by ``ros2 bag record`` on Jazzy and by
``record``) with sqlite3 or MCAP storage, and bare ``.mcap`` / ``.db3`` files.
"""
from __future__ import annotations

import sqlite3
import struct
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from pathlib import Path

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader, ReaderError

from .errors import BagError, MissingMetadataError, TruncatedBagError

_TRUNCATION_HINTS = ('magic', 'footer', 'summary', 'unexpected', 'seems to be empty', 'not enough',
                     'malformed', 'not a database', 'truncated', 'could not read')


def _translate(path: Path, exc: BaseException) -> BagError:
    text = str(exc).strip() or type(exc).__name__
    lower = text.lower()
    if isinstance(exc, (sqlite3.DatabaseError, struct.error, EOFError)) or any(
            h in lower for h in _TRUNCATION_HINTS):
        return TruncatedBagError(
            f'bag {path} is truncated or corrupt ({text.rstrip(".")}): was the recorder killed '
            'before it finished? Re-record, or reindex it with `ros2 bag reindex`')
    return BagError(f'cannot read bag {path}: {text}')


@contextmanager
def open_bag(path: Path) -> Iterator[Reader]:
    """Open the bag at ``path`` for reading.

    Raises:
        MissingMetadataError: ``path`` is a directory without ``metadata.yaml``.
        TruncatedBagError: A storage file is cut short or corrupt.
        BagError: Anything else ``rosbags`` rejects (the message says what).
    """
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
        hint = (f'; it holds {", ".join(storage)}: pass one of those files, or run '
                '`ros2 bag reindex` to rebuild metadata.yaml') if storage else ''
        raise MissingMetadataError(f'bag {path} has no metadata.yaml{hint}')
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, sqlite3.Error, struct.error, EOFError, AssertionError,
            KeyError, ValueError) as exc:
        raise _translate(path, exc) from None
    try:
        yield reader
    finally:
        try:
            reader.close()
        except (ReaderError, sqlite3.Error, OSError):
            pass


def messages(reader: Reader, connections: Collection[Connection] = (),
             start_ns: int | None = None) -> Iterator[tuple[Connection, int, bytes]]:
    """``reader.messages`` in time order; storage errors raised as TruncatedBagError/BagError."""
    it = reader.messages(connections, start=start_ns)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except (ReaderError, OSError, sqlite3.Error, struct.error, EOFError, AssertionError,
                KeyError, ValueError) as exc:
            raise _translate(Path(str(reader.path)), exc) from None
        yield item
