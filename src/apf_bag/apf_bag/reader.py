"""A bag opened for reading: a rosbag2 directory (any metadata version, split, compressed) or file.

- A directory with ``metadata.yaml``: the metadata says which storage files, in which order, and
  what the bag holds (counts, topics, duration: what ``info`` prints and ``play`` checks against).
- A directory without it: the storage files found there (``name_0.mcap``, ``name_1.mcap``, ... in
  split order), summarised from their own indexes as ``ros2 bag reindex`` would.
- A single ``.mcap`` / ``.db3`` (or ``.mcap.zstd`` / ``.db3.zstd``) file.

zstd compression (rosbag2_compression): in ``file`` mode each storage file is one zstd stream
(``x_0.db3.zstd``), decompressed here into a temporary directory; in ``message`` mode each
message's data is a zstd frame, decompressed as it is read.
"""
from __future__ import annotations

import heapq
import re
import shutil
import tempfile
from collections.abc import Collection, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import zstandard

from .errors import BagError, MissingMetadataError
from .mcap_storage import McapStorage
from .metadata import BagMetadata, FileInfo, TopicMetadata, read_metadata, topics_by_name
from .sqlite_storage import Sqlite3Storage
from .storage import Limits, StorageContents, StorageReader, corrupt, zstd_decompress

_ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'
_SUFFIXES = ('.mcap', '.db3', '.mcap.zstd', '.db3.zstd')
_SPLIT_INDEX = re.compile(r'_(\d+)\.(?:mcap|db3)(?:\.zstd)?$')


def _storage_id(name: str) -> str:
    return 'mcap' if '.mcap' in name else 'sqlite3'


def _is_storage(p: Path) -> bool:
    return p.is_file() and any(p.name.endswith(s) for s in _SUFFIXES)


def _split_order(p: Path) -> tuple[int, str]:
    m = _SPLIT_INDEX.search(p.name)
    return (int(m.group(1)) if m else -1, p.name)


class Bag:
    """An open bag; use :func:`open_bag`."""

    def __init__(self, path: Path, metadata: BagMetadata, files: list[Path],
                 storages: list[StorageReader], from_metadata_file: bool) -> None:
        self.path = path
        self.metadata = metadata
        self.files = files
        self.storages = storages
        self.from_metadata_file = from_metadata_file

    @property
    def topics(self) -> dict[str, TopicMetadata]:
        """Topics by name, with the counts the bag's metadata gives."""
        return topics_by_name(self.metadata.topics)

    def contents(self) -> list[StorageContents]:
        """What each storage file holds by its own index (reads chunks if it has none)."""
        return [s.contents() for s in self.storages]

    def messages(self, topics: Collection[str] | None = None) -> Iterator[tuple[str, int, bytes]]:
        """``(topic, receive time [ns], CDR bytes)`` over every file, in receive-time order.

        Raises:
            TruncatedBagError: a storage file turns out damaged where it is read.
        """
        streams = [s.messages(topics) for s in self.storages]
        merged = heapq.merge(*streams, key=lambda m: m[1]) if len(streams) > 1 else (
            streams[0] if streams else iter(()))
        mode = self.metadata.compression_mode
        limit = Limits().max_message_bytes
        for topic, stamp, raw in merged:
            if mode == 'message' or (not self.from_metadata_file and raw[:4] == _ZSTD_MAGIC):
                yield topic, stamp, zstd_decompress(raw, None, limit, self.path,
                                                    f'the message of {topic} at {stamp} ns')
            else:
                yield topic, stamp, raw

    def check_storage(self) -> list[str]:
        """Differences between the metadata and the storage files' own indexes, one line each."""
        if not self.from_metadata_file:
            return []
        held: dict[str, int] = {}
        for c in self.contents():
            for t in c.topics:
                held[t.name] = held.get(t.name, 0) + t.message_count
        notes = []
        for name, t in sorted(self.topics.items()):
            got = held.get(name, 0)
            if got < t.message_count:
                notes.append(f'{name}: metadata.yaml counts {t.message_count} messages, the '
                             f'storage files hold {got}')
        return notes


def _open_storage(path: Path, storage_id: str, limits: Limits) -> StorageReader:
    if storage_id == 'mcap':
        return McapStorage(path, limits)
    return Sqlite3Storage(path, limits)


def _decompress_file(src: Path, tmpdir: Path) -> Path:
    """The storage file inside a file-mode ``.zstd``, written to ``tmpdir`` (bounded by disk)."""
    dst = tmpdir / src.name.removesuffix('.zstd')
    free = shutil.disk_usage(tmpdir).free - (64 << 20)
    try:
        with src.open('rb') as fin:
            head = fin.read(18)
            if head[:4] != _ZSTD_MAGIC:
                raise corrupt(src, 'the metadata says zstd file compression, but it is not a zstd '
                              'file')
            size = zstandard.frame_content_size(head)
            if size > free:
                raise BagError(f'decompressing {src} needs {size} bytes, {tmpdir} has {free} free:'
                               ' set TMPDIR to a larger disk')
            fin.seek(0)
            written = 0
            with zstandard.ZstdDecompressor().stream_reader(fin, read_across_frames=True) as r, \
                    dst.open('wb') as fout:
                while part := r.read(1 << 20):
                    written += len(part)
                    if written > free:
                        raise BagError(f'decompressing {src} needs more than the {free} bytes '
                                       f'{tmpdir} has free: set TMPDIR to a larger disk')
                    fout.write(part)
    except zstandard.ZstdError as exc:
        raise corrupt(src, f'zstd data damaged ({exc})') from None
    except OSError as exc:
        raise BagError(f'cannot decompress {src} into {tmpdir}: {exc.strerror}') from None
    return dst


def _rebuilt_metadata(contents: list[StorageContents], storage_id: str) -> BagMetadata:
    """The metadata ``ros2 bag reindex`` would write, from the storage files themselves."""
    topics: dict[str, TopicMetadata] = {}
    for c in contents:
        for t in c.topics:
            prev = topics.get(t.name)
            topics[t.name] = t if prev is None else TopicMetadata(
                t.name, prev.msgtype, prev.serialization_format, prev.offered_qos or t.offered_qos,
                prev.type_hash or t.type_hash, prev.message_count + t.message_count)
    counted = [c for c in contents if c.message_count]
    start = min((c.start_ns for c in counted), default=0)
    end = max((c.end_ns for c in counted), default=0)
    embedded = next((c.embedded for c in contents if c.embedded is not None), None)
    files = tuple(FileInfo(c.path.name, c.start_ns, c.end_ns - c.start_ns, c.message_count)
                  for c in contents)
    return BagMetadata(
        version=embedded.version if embedded else 9, storage_identifier=storage_id,
        relative_file_paths=tuple(c.path.name for c in contents), start_ns=start,
        duration_ns=end - start, message_count=sum(c.message_count for c in contents),
        topics=tuple(topics.values()),
        compression_format=embedded.compression_format if embedded else '',
        compression_mode=embedded.compression_mode if embedded else '', files=files,
        ros_distro=next((c.ros_distro for c in contents if c.ros_distro), ''))


@contextmanager
def open_bag(path: Path, limits: Limits | None = None) -> Iterator[Bag]:
    """Open the bag at ``path`` (directory or storage file) for reading.

    Raises:
        MissingMetadataError: a directory with neither metadata.yaml nor storage files.
        BadMetadataError: metadata.yaml is not a valid rosbag2 document (names the field).
        TruncatedBagError: a storage file is cut short or damaged (names the file and offset).
        BagError: anything else that keeps the bag from being read (the message says what).
    """
    limits = limits or Limits()
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    with ExitStack() as stack:
        tmp: Path | None = None

        def plain(p: Path) -> Path:
            nonlocal tmp
            if not p.name.endswith('.zstd'):
                return p
            if tmp is None:
                tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix='apf_bag_')))
            return _decompress_file(p, tmp)

        def storage(p: Path, storage_id: str) -> StorageReader:
            s = _open_storage(plain(p), storage_id, limits)
            stack.callback(s.close)
            return s

        if path.is_dir() and (path / 'metadata.yaml').exists():
            meta = read_metadata(path / 'metadata.yaml')
            files = [path / name for name in meta.relative_file_paths]
            missing = [f.name for f in files if not f.is_file()]
            if missing:
                have = sorted(p.name for p in path.iterdir() if _is_storage(p))
                raise BagError(f'bag {path}: metadata.yaml lists {", ".join(missing)}, which '
                               f'{"is" if len(missing) == 1 else "are"} missing (the directory '
                               f'holds {", ".join(have) or "no storage file"})')
            storages = [storage(f, meta.storage_identifier) for f in files]
            yield Bag(path, meta, files, storages, True)
            return
        if path.is_dir():
            files = sorted((p for p in path.iterdir() if _is_storage(p)), key=_split_order)
            if not files:
                raise MissingMetadataError(f'bag {path} has no metadata.yaml and no .mcap or .db3'
                                           ' file: it is not a bag directory')
            kinds = {_storage_id(f.name) for f in files}
            if len(kinds) > 1:
                raise BagError(f'bag {path} has no metadata.yaml and holds both MCAP and sqlite3'
                               ' files: pass one file')
        elif _is_storage(path):
            files = [path]
        else:
            raise BagError(f'{path} is not a bag: pass a bag directory or a .mcap/.db3 file')
        storage_id = _storage_id(files[0].name)
        storages = [storage(f, storage_id) for f in files]
        meta = _rebuilt_metadata([s.contents() for s in storages], storage_id)
        yield Bag(path, meta, files, storages, False)
