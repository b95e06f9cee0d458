"""Reading one ``.db3`` storage file of every schema version ``rosbag2_storage_sqlite3`` wrote.

Schema versions (``sqlite_storage.cpp``): 1 (Dashing/Eloquent) ``topics(id, name, type,
serialization_format)`` and ``messages(id, topic_id, timestamp, data)``, no ``schema`` table;
2 (Foxy/Galactic) adds ``topics.offered_qos_profiles``; 3 (Humble) adds the ``schema``
(``schema_version``, ``ros_distro``) and ``metadata`` (``metadata_version``, ``metadata``) tables;
4 (Iron/Jazzy) adds ``topics.type_description_hash`` and ``message_definitions``. Messages are read
joined to their topic, ordered by timestamp then id, as rosbag2 does.

The file is opened read-only; sqlite reports damaged pages as ``DatabaseError``, turned into one
line naming the file.
"""
from __future__ import annotations

import sqlite3
import urllib.parse
from collections.abc import Collection, Iterator
from pathlib import Path

from .errors import BadMetadataError, BagError, UnknownTypeError
from .metadata import BagMetadata, TopicMetadata, load_metadata_text, parse_qos_profiles
from .storage import Limits, StorageContents, corrupt
from .typenames import normalize_type

SQLITE_MAGIC = b'SQLite format 3\x00'
# sqlite reports a damaged schema with an error text Python may fail to decode.
_SQL_ERRORS = (sqlite3.Error, UnicodeDecodeError)


class Sqlite3Storage:
    """One ``.db3`` file opened read-only (see the module docstring)."""

    def __init__(self, path: Path, limits: Limits | None = None) -> None:
        """Open ``path`` and read its tables' layout.

        Raises:
            TruncatedBagError: damaged or cut short.
            BagError: not an SQLite database or not a rosbag2 one.
        """
        self.path = path
        self.limits = limits or Limits()
        self._contents: StorageContents | None = None
        try:
            with path.open('rb') as f:
                head = f.read(len(SQLITE_MAGIC))
        except OSError as exc:
            raise BagError(f'cannot open bag file {path}: {exc.strerror}') from None
        if head != SQLITE_MAGIC:
            raise BagError(f'bag file {path} is not an SQLite database (it starts with '
                           f'{head!r}); pass a .db3 or .mcap file or a bag directory')
        uri = f'file:{urllib.parse.quote(str(path.resolve()))}?mode=ro'
        try:
            self._db = sqlite3.connect(uri, uri=True, check_same_thread=False)
        except sqlite3.Error as exc:
            raise corrupt(path, f'sqlite cannot open it ({exc})') from None
        # Damaged text must not raise UnicodeDecodeError in the middle of a query.
        self._db.text_factory = lambda b: b.decode('utf-8', 'replace')
        try:
            self._layout()
        except _SQL_ERRORS as exc:
            self._db.close()
            raise corrupt(path, f'sqlite: {exc}') from None
        except BaseException:
            self._db.close()
            raise

    def close(self) -> None:
        """Close the database."""
        self._db.close()

    def _layout(self) -> None:
        tables = {r[0] for r in self._db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not {'topics', 'messages'} <= tables:
            raise BagError(f'bag file {self.path} is an SQLite database but not a rosbag2 one '
                           '(no topics and messages tables)')
        self._topic_cols = {r[1] for r in self._db.execute('PRAGMA table_info(topics)')}
        missing = {'id', 'name', 'type', 'serialization_format'} - self._topic_cols
        if missing:
            raise BagError(f'bag file {self.path}: its topics table lacks '
                           f'{", ".join(sorted(missing))}')
        self.ros_distro = ''
        if 'schema' in tables:
            row = self._db.execute('SELECT schema_version, ros_distro FROM schema').fetchone()
            self.schema_version = int(row[0]) if row and isinstance(row[0], int) else 3
            self.ros_distro = str(row[1]) if row and row[1] is not None else ''
        else:
            self.schema_version = 2 if 'offered_qos_profiles' in self._topic_cols else 1
        self._has_metadata = 'metadata' in tables

    def _embedded(self) -> BagMetadata | None:
        if not self._has_metadata:
            return None
        row = self._db.execute('SELECT length(metadata) FROM metadata ORDER BY id DESC LIMIT 1'
                               ).fetchone()
        if row is None or row[0] is None:
            return None
        if row[0] > self.limits.max_record_bytes:
            raise corrupt(self.path, f'its metadata table holds {row[0]} bytes, more than the '
                          f'limit of {self.limits.max_record_bytes}')
        (text,) = self._db.execute('SELECT metadata FROM metadata ORDER BY id DESC LIMIT 1'
                                   ).fetchone()
        if isinstance(text, bytes):
            raise BadMetadataError(f'{self.path}: its metadata table holds binary data, not YAML')
        # Only a copy: metadata.yaml (or the file's own index) is what counts; a copy this reader
        # cannot use (another writer's dialect, damage) is left aside rather than fail the bag.
        try:
            return load_metadata_text(str(text), f'{self.path} (metadata table)', embedded=True)
        except BadMetadataError:
            return None

    def contents(self) -> StorageContents:
        """Topics with counts and times from the tables (as ``ros2 bag reindex`` rebuilds them).

        Raises:
            TruncatedBagError: damaged pages.
        """
        if self._contents is None:
            try:
                self._contents = self._summarise()
            except _SQL_ERRORS as exc:
                raise corrupt(self.path, f'sqlite: {exc}') from None
        return self._contents

    def _summarise(self) -> StorageContents:
        embedded = self._embedded()
        cols = ['id', 'name', 'type', 'serialization_format']
        if 'offered_qos_profiles' in self._topic_cols:
            cols.append('offered_qos_profiles')
        if 'type_description_hash' in self._topic_cols:
            cols.append('type_description_hash')
        stats = {r[0]: (r[1], r[2], r[3]) for r in self._db.execute(
            'SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages '
            'GROUP BY topic_id')}
        topics = []
        self._ids: dict[str, int] = {}
        total, start, end = 0, 2**63, 0
        for row in self._db.execute(f'SELECT {", ".join(cols)} FROM topics ORDER BY id'):
            values = dict(zip(cols, row, strict=True))
            tid, name = values['id'], values['name']
            if not isinstance(name, str) or not isinstance(values['type'], str):
                raise corrupt(self.path, f'topics row {tid} has no text name or type')
            where = f'bag file {self.path}: topic {name}'
            try:
                msgtype = normalize_type(values['type'], where=where)
            except UnknownTypeError as exc:
                raise BadMetadataError(str(exc)) from None
            count, lo, hi = stats.get(tid, (0, 0, 0))
            qos = values.get('offered_qos_profiles') or ''
            topics.append(TopicMetadata(
                name, msgtype, str(values['serialization_format'] or 'cdr'),
                parse_qos_profiles(qos if isinstance(qos, str) else '', str(self.path),
                                   f'topic {name} offered_qos_profiles'),
                str(values.get('type_description_hash') or ''), count))
            self._ids[name] = tid
            if count:
                total += count
                start, end = min(start, lo), max(end, hi)
        if not total:
            start = end = 0
        return StorageContents(self.path, tuple(topics), total, start, end,
                               self.ros_distro or (embedded.ros_distro if embedded else ''),
                               embedded)

    def messages(self, topics: Collection[str] | None = None) -> Iterator[tuple[str, int, bytes]]:
        """``(topic, receive time [ns], CDR bytes)`` ordered by time, then insertion.

        Raises:
            TruncatedBagError: a damaged page is reached.
        """
        self.contents()
        names = {tid: name for name, tid in self._ids.items()
                 if topics is None or name in topics}
        if not names:
            return
        query = ('SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN '
                 f'({", ".join("?" * len(names))}) ORDER BY timestamp, id')
        try:
            cursor = self._db.execute(query, list(names))
            while True:
                rows = cursor.fetchmany(256)
                if not rows:
                    return
                for tid, stamp, data in rows:
                    if not isinstance(data, bytes) or not isinstance(stamp, int):
                        raise corrupt(self.path, f'a message of {names[tid]} at {stamp!r} has '
                                      'no binary data')
                    yield names[tid], stamp, data
        except _SQL_ERRORS as exc:
            raise corrupt(self.path, f'sqlite: {exc}') from None
