"""Reading one MCAP storage file as rosbag2's ``rosbag2_storage_mcap`` writes it, never trusting it.

Layout (MCAP spec, profile ``ros2``): magic, Header, data section (Schema, Channel, Chunk, Message,
Metadata, ... records; rosbag2 puts Schema and Channel records before the first message of a
channel, zstd/lz4 or uncompressed chunks), DataEnd, an optional summary section (Schema, Channel,
Statistics, ChunkIndex, MetadataIndex, ...), Footer, magic. A Schema's name is the ROS type
(``pkg/msg/Name``, encoding ``ros2msg``/``ros2idl``), a Channel's ``message_encoding`` is ``cdr``
and its metadata holds ``offered_qos_profiles`` (YAML) and ``topic_type_hash``; the ``rosbag2``
Metadata record holds ``serialized_metadata`` (Iron+) and ``ROS_DISTRO``.

Records are parsed with Foxglove's ``mcap`` library (the reference reader); the framing around
them is checked here first, so that a damaged file is one error naming the offset, never an
allocation of a size the file merely claims: every length is checked against the bytes that are
really there and against :class:`~apf_bag.storage.Limits`, and chunks are decompressed with their
declared size as the bound.
"""
from __future__ import annotations

import heapq
import io
import os
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lz4.frame
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Header, Metadata, Schema, Statistics

from .errors import BadMetadataError, BagError, UnknownTypeError
from .metadata import (
    BagMetadata,
    TopicMetadata,
    load_metadata_text,
    parse_qos_profiles,
    topics_by_name,
)
from .storage import Limits, StorageContents, corrupt, zstd_decompress
from .typenames import normalize_type

MAGIC = b'\x89MCAP0\r\n'
_FOOTER_SIZE = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_STATISTICS, _METADATA, _DATA_END = 0x0B, 0x0C, 0x0F
_KNOWN = set(range(0x01, 0x10))  # 0x80-0xFF are user opcodes (skipped); the rest is reserved
_MSG_HEAD = struct.Struct('<HIQQ')  # channel_id, sequence, log_time, publish_time
_CHUNK_HEAD = struct.Struct('<QQQII')  # start, end, uncompressed size, crc, compression length
_RECORD_HEAD = struct.Struct('<BQ')


@dataclass(frozen=True)
class _Chunk:
    pos: int  # file offset of the record
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data_pos: int
    data_len: int


class McapStorage:
    """One ``.mcap`` file, opened and its framing checked (see the module docstring)."""

    def __init__(self, path: Path, limits: Limits | None = None) -> None:
        """Open ``path`` and check its structure (no message is decompressed yet).

        Raises:
            TruncatedBagError: cut short, bytes missing or damaged (naming the offset).
            BagError: not an MCAP file.
        """
        self.path = path
        self.limits = limits or Limits()
        self.profile = ''
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._summary_channels: dict[int, Channel] = {}
        self._summary_schemas: dict[int, Schema] = {}
        self._statistics: Statistics | None = None
        self._rosbag2: dict[str, str] = {}
        self._chunks: list[_Chunk] = []
        self._loose: list[tuple[int, int, int, int]] = []  # (log_time, pos, data_len, channel)
        self._contents: StorageContents | None = None
        try:
            self._file = path.open('rb')
        except OSError as exc:
            raise BagError(f'cannot open bag file {path}: {exc.strerror}') from None
        try:
            self._size = os.fstat(self._file.fileno()).st_size
            self._scan()
        except BaseException:
            self._file.close()
            raise

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    # -- framing ---------------------------------------------------------------------------

    def _read_at(self, pos: int, n: int) -> bytes:
        self._file.seek(pos)
        data = self._file.read(n)
        if len(data) != n:
            raise corrupt(self.path, f'{n} bytes expected at offset {pos}, the file ends first')
        return data

    def _scan(self) -> None:
        size = self._size
        if size < len(MAGIC):
            raise corrupt(self.path, f'only {size} bytes, not even the MCAP magic')
        head = self._read_at(0, len(MAGIC))
        if head != MAGIC:
            if head[:5] == MAGIC[:5]:
                raise BagError(f'bag file {self.path} is MCAP version {head[5:6]!r}, not the '
                               'version 0 this tool reads')
            raise BagError(f'bag file {self.path} is not an MCAP file (it starts with '
                           f'{head!r}); pass a .mcap or .db3 file or a bag directory')
        footer_pos = size - len(MAGIC) - _FOOTER_SIZE
        if footer_pos < len(MAGIC) or self._read_at(size - len(MAGIC), len(MAGIC)) != MAGIC:
            raise corrupt(self.path, f'the end magic is missing ({size} bytes): the file was cut '
                          'short')
        op, length, summary_start, _, summary_crc = struct.unpack(
            '<BQQQI', self._read_at(footer_pos, _FOOTER_SIZE))
        if op != _FOOTER or length != 20:
            raise corrupt(self.path, f'no Footer record at offset {footer_pos}')
        pos = self._records(len(MAGIC), summary_start or footer_pos, summary=False)
        if summary_start:
            if summary_start != pos:
                raise corrupt(self.path, f'the footer puts the summary at offset {summary_start}'
                              f' but the data section ends at {pos} (bytes missing or inserted)')
            if summary_crc:
                body = self._read_at(summary_start, footer_pos + 1 + 8 + 16 - summary_start)
                if zlib.crc32(body) != summary_crc:
                    raise corrupt(self.path, 'the summary section fails its CRC check')
            pos = self._records(pos, footer_pos, summary=True)
        if pos != footer_pos:
            raise corrupt(self.path, f'records end at offset {pos}, the footer is at '
                          f'{footer_pos} (bytes missing or inserted)')

    def _records(self, pos: int, end: int, summary: bool) -> int:
        """Walk records from ``pos``; stop after DataEnd (data section) or at ``end``.

        ``end`` is where the footer puts the summary (or the footer itself): early MCAP writers
        ended the data section there without a DataEnd record.
        """
        while pos < end:
            if pos + 9 > end:
                raise corrupt(self.path, f'a record header at offset {pos} runs into the footer')
            op, length = _RECORD_HEAD.unpack(self._read_at(pos, 9))
            body = pos + 9
            if length > end - body:
                raise corrupt(self.path, f'the record at offset {pos} (opcode {op:#04x}) claims '
                              f'{length} bytes, past the end of its section ({end - body} left)')
            if op not in _KNOWN and op < 0x80:
                raise corrupt(self.path, f'unknown record opcode {op:#04x} at offset {pos}')
            if op == _FOOTER:
                raise corrupt(self.path, f'a Footer record at offset {pos}, before the end')
            self._record(op, pos, body, length, summary)
            pos = body + length
            if op == _DATA_END and not summary:
                return pos
        return pos

    def _body(self, pos: int, body: int, length: int, what: str) -> ReadDataStream:
        if length > self.limits.max_record_bytes:
            raise corrupt(self.path, f'the {what} record at offset {pos} has {length} bytes, '
                          f'more than the limit of {self.limits.max_record_bytes}')
        return ReadDataStream(io.BytesIO(self._read_at(body, length)))

    def _record(self, op: int, pos: int, body: int, length: int, summary: bool) -> None:
        if op == _CHUNK:
            if summary:
                raise corrupt(self.path, f'a Chunk record in the summary section at offset {pos}')
            self._chunks.append(self._chunk_header(pos, body, length))
        elif op == _MESSAGE:
            if length < _MSG_HEAD.size:
                raise corrupt(self.path, f'the Message record at offset {pos} is too short')
            cid, _, log_time, _ = _MSG_HEAD.unpack(self._read_at(body, _MSG_HEAD.size))
            self._loose.append((log_time, body + _MSG_HEAD.size, length - _MSG_HEAD.size, cid))
        elif op in (_HEADER, _SCHEMA, _CHANNEL, _STATISTICS, _METADATA):
            stream = self._body(pos, body, length, _NAMES[op])
            record = _parse(self.path, pos, op, stream)
            if isinstance(record, Header):
                self.profile = record.profile
            elif isinstance(record, Schema):
                (self._summary_schemas if summary else self._schemas)[record.id] = record
            elif isinstance(record, Channel):
                (self._summary_channels if summary else self._channels)[record.id] = record
            elif isinstance(record, Statistics):
                self._statistics = record
            elif isinstance(record, Metadata) and record.name == 'rosbag2':
                self._rosbag2 = dict(record.metadata)

    def _chunk_header(self, pos: int, body: int, length: int) -> _Chunk:
        fixed = _CHUNK_HEAD.size
        if length < fixed + 8:
            raise corrupt(self.path, f'the Chunk record at offset {pos} is too short')
        start, end, usize, crc, clen = _CHUNK_HEAD.unpack(self._read_at(body, fixed))
        if clen > 16 or fixed + clen + 8 > length:
            raise corrupt(self.path, f'the Chunk record at offset {pos} has a bad compression '
                          f'name length {clen}')
        raw = self._read_at(body + fixed, clen + 8)
        (data_len,) = struct.unpack('<Q', raw[clen:])
        data_pos = body + fixed + clen + 8
        if data_len > length - (fixed + clen + 8):
            raise corrupt(self.path, f'the Chunk at offset {pos} claims {data_len} bytes of '
                          'records, more than its record holds')
        if max(usize, data_len) > self.limits.max_chunk_bytes:
            raise corrupt(self.path, f'the Chunk at offset {pos} claims {max(usize, data_len)} '
                          f'bytes, more than the limit of {self.limits.max_chunk_bytes}')
        try:
            compression = raw[:clen].decode('ascii')
        except UnicodeDecodeError:
            raise corrupt(self.path, f'the Chunk at offset {pos} has a garbled compression '
                          'name') from None
        if compression not in ('', 'zstd', 'lz4'):
            raise BagError(f'bag file {self.path}: chunk compression {compression!r} is not '
                           'supported (zstd, lz4 or none)')
        return _Chunk(pos, start, end, usize, crc, compression, data_pos, data_len)

    # -- chunks ----------------------------------------------------------------------------

    def _decompress(self, c: _Chunk) -> bytes:
        data = self._read_at(c.data_pos, c.data_len)
        what = f'the chunk at offset {c.pos}'
        if c.compression == 'zstd':
            out = zstd_decompress(data, c.uncompressed_size, self.limits.max_chunk_bytes,
                                  self.path, what)
        elif c.compression == 'lz4':
            out = _lz4(data, c.uncompressed_size, self.path, what)
        else:
            out = data
            if len(out) != c.uncompressed_size:
                raise corrupt(self.path, f'{what} holds {len(out)} bytes, its header says '
                              f'{c.uncompressed_size}')
        if c.crc and zlib.crc32(out) != c.crc:
            raise corrupt(self.path, f'{what} fails its CRC check (damaged bytes)')
        return out

    def _chunk_messages(self, c: _Chunk) -> list[tuple[int, int, int, int, bytes]]:
        """``(log_time, chunk offset, index, channel id, data)`` of one chunk, in time order."""
        buf = memoryview(self._decompress(c))
        out: list[tuple[int, int, int, int, bytes]] = []
        p, n = 0, len(buf)
        while p < n:
            if p + 9 > n:
                raise corrupt(self.path, f'the chunk at offset {c.pos} ends inside a record')
            op, length = _RECORD_HEAD.unpack_from(buf, p)
            body = p + 9
            if length > n - body:
                raise corrupt(self.path, f'a record in the chunk at offset {c.pos} claims '
                              f'{length} bytes, {n - body} are left')
            if op == _MESSAGE:
                if length < _MSG_HEAD.size:
                    raise corrupt(self.path, f'a Message in the chunk at offset {c.pos} is too '
                                  'short')
                cid, _, log_time, _ = _MSG_HEAD.unpack_from(buf, body)
                out.append((log_time, c.pos, p, cid,
                            bytes(buf[body + _MSG_HEAD.size:body + length])))
            elif op in (_SCHEMA, _CHANNEL):
                stream = ReadDataStream(io.BytesIO(bytes(buf[body:body + length])))
                record = _parse(self.path, c.pos, op, stream)
                if isinstance(record, Schema):
                    self._schemas[record.id] = record
                elif isinstance(record, Channel):
                    self._channels[record.id] = record
            elif op not in _KNOWN and op < 0x80:
                raise corrupt(self.path, f'unknown record opcode {op:#04x} in the chunk at '
                              f'offset {c.pos}')
            p = body + length
        out.sort(key=lambda m: (m[0], m[2]))
        return out

    def _channel(self, cid: int) -> Channel:
        ch = self._channels.get(cid) or self._summary_channels.get(cid)
        if ch is None:
            raise corrupt(self.path, f'a message on channel {cid}, which no Channel record '
                          'defines')
        return ch

    def _all_messages(self) -> Iterator[tuple[int, int, int, int, bytes]]:
        chunks = sorted(self._chunks, key=lambda c: (c.start_ns, c.pos))
        heap: list[tuple[int, int, int, int, bytes]] = []
        for c in chunks:
            while heap and heap[0][0] < c.start_ns:
                yield heapq.heappop(heap)
            for m in self._chunk_messages(c):
                heapq.heappush(heap, m)
        while heap:
            yield heapq.heappop(heap)

    def _loose_messages(self) -> Iterator[tuple[int, int, int, int, bytes]]:
        for log_time, pos, n, cid in sorted(self._loose):
            if n > self.limits.max_message_bytes:
                raise corrupt(self.path, f'the message at offset {pos} has {n} bytes, more than '
                              f'the limit of {self.limits.max_message_bytes}')
            yield log_time, pos, 0, cid, self._read_at(pos, n)

    def messages(self, topics: Collection[str] | None = None) -> Iterator[tuple[str, int, bytes]]:
        """``(topic, log time [ns], CDR bytes)`` of ``topics`` (None: all) in log-time order.

        Raises:
            TruncatedBagError: a chunk or record is damaged (found when it is reached).
        """
        wanted = None if topics is None else set(topics)
        stream = heapq.merge(self._all_messages(), self._loose_messages(),
                             key=lambda m: (m[0], m[1], m[2]))
        for log_time, _, _, cid, data in stream:
            topic = self._channel(cid).topic
            if wanted is None or topic in wanted:
                yield topic, log_time, data

    # -- summary ---------------------------------------------------------------------------

    def contents(self) -> StorageContents:
        """Topics, counts and times: from the Statistics record, else by reading every chunk.

        Raises:
            TruncatedBagError, BadMetadataError, UnknownTypeError: a damaged file.
        """
        if self._contents is None:
            self._contents = self._summarise()
        return self._contents

    def _summarise(self) -> StorageContents:
        stats = self._statistics
        counts: dict[int, int] = {}
        if stats is not None:
            counts = dict(stats.channel_message_counts)
            total, start, end = stats.message_count, stats.message_start_time, \
                stats.message_end_time
        else:  # no summary (recorder killed and reindexed, or written without one): count
            total, start, end = 0, 2**64, 0
            for log_time, _, _, cid, _ in heapq.merge(self._all_messages(), self._loose_messages()):
                counts[cid] = counts.get(cid, 0) + 1
                total += 1
                start, end = min(start, log_time), max(end, log_time)
            for cid in counts:
                self._channel(cid)
        if not total:
            start = end = 0
        embedded = self._embedded()
        channels = {**self._channels, **self._summary_channels}
        schemas = {**self._schemas, **self._summary_schemas}
        topics = [self._topic(ch, schemas, counts.get(cid, 0)) for cid, ch in
                  sorted(channels.items())]
        distro = self._rosbag2.get('ROS_DISTRO', '') or (embedded.ros_distro if embedded else '')
        return StorageContents(self.path, tuple(topics_by_name(topics).values()), total, start,
                               end, distro, embedded)

    def _topic(self, ch: Channel, schemas: dict[int, Any], count: int) -> TopicMetadata:
        schema = schemas.get(ch.schema_id)
        where = f'bag file {self.path}: channel {ch.topic}'
        if schema is None:  # schema 0: "no schema"; the type is then only in metadata.yaml
            msgtype = ''
        else:
            try:
                msgtype = normalize_type(schema.name, where=where)
            except UnknownTypeError as exc:
                raise BadMetadataError(str(exc)) from None
        return TopicMetadata(
            ch.topic, msgtype, ch.message_encoding or 'cdr',
            parse_qos_profiles(ch.metadata.get('offered_qos_profiles', ''), str(self.path),
                               f'channel {ch.topic} offered_qos_profiles'),
            ch.metadata.get('topic_type_hash', ''), count)

    def _embedded(self) -> BagMetadata | None:
        text = self._rosbag2.get('serialized_metadata', '')
        if not text:
            return None
        if len(text) > self.limits.max_record_bytes:
            raise corrupt(self.path, 'the rosbag2 metadata record is too large')
        # Only a copy: metadata.yaml (or the file's own index) is what counts; a copy this reader
        # cannot use (another writer's dialect, damage) is left aside rather than fail the bag.
        try:
            return load_metadata_text(text, f'{self.path} (rosbag2 metadata record)', embedded=True)
        except BadMetadataError:
            return None


_NAMES = {_HEADER: 'Header', _SCHEMA: 'Schema', _CHANNEL: 'Channel', _STATISTICS: 'Statistics',
          _METADATA: 'Metadata'}
_PARSERS: dict[int, Any] = {_HEADER: Header, _SCHEMA: Schema, _CHANNEL: Channel,
                            _STATISTICS: Statistics, _METADATA: Metadata}


def _parse(path: Path, pos: int, op: int, stream: ReadDataStream) -> object:
    try:
        return _PARSERS[op].read(stream)
    except (struct.error, UnicodeDecodeError, EndOfFile, ValueError, KeyError) as exc:
        raise corrupt(path, f'the {_NAMES[op]} record at offset {pos} is malformed '
                      f'({type(exc).__name__})') from None


def _lz4(data: bytes, size: int, path: Path, what: str) -> bytes:
    try:
        d = lz4.frame.LZ4FrameDecompressor()
        out: bytes = d.decompress(data, max_length=size)
    except RuntimeError as exc:
        raise corrupt(path, f'{what}: lz4 data damaged ({exc})') from None
    if len(out) != size:
        raise corrupt(path, f'{what}: lz4 data decompressed to {len(out)} bytes, its header '
                      f'says {size}')
    return out
