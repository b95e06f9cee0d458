"""Framed serial protocol between the host and the stepper microcontroller (PROTOCOL.md, version 1).

Pure bytes in, frozen dataclasses out: no serial port, no clock, no ROS. A frame is::

    0xA5 | LEN | SEQ | TYPE | PAYLOAD (LEN bytes) | CRC-16/CCITT-FALSE (little-endian)

with the CRC over LEN, SEQ, TYPE and PAYLOAD. :class:`Decoder` turns an arbitrary byte stream
(garbage, split reads, corrupted frames) into the valid frames it contains.
"""
from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, fields
from typing import Any, ClassVar

START = 0xA5
MAX_PAYLOAD = 64
PROTOCOL_VERSION = 1
WHEEL_COUNT = 4
HEADER_SIZE = 4  # START, LEN, SEQ, TYPE
CRC_SIZE = 2
OVERHEAD = HEADER_SIZE + CRC_SIZE  # frame size = LEN + OVERHEAD [bytes]


class ProtocolError(ValueError):
    """A message cannot be encoded or a payload cannot be decoded."""


class MsgType(enum.IntEnum):
    """Frame TYPE byte."""

    HELLO = 0x01
    SET_RATES = 0x02
    HEARTBEAT = 0x03
    ESTOP = 0x04
    CLEAR_ESTOP = 0x05
    ENABLE = 0x06
    GET_STATUS = 0x07
    HELLO_REPLY = 0x81
    STATUS = 0x82
    ACK = 0x90
    NAK = 0x91


class StatusFlag(enum.IntFlag):
    """Bits of ``STATUS.flags``."""

    ENABLED = 1 << 0
    ESTOP = 1 << 1
    WATCHDOG_TRIPPED = 1 << 2
    RATE_CLAMPED = 1 << 3


class NakError(enum.IntEnum):
    """``NAK.error`` codes."""

    ESTOP_ACTIVE = 1
    NOT_ENABLED = 2
    BAD_PAYLOAD = 3


def crc16_ccitt_false(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0.

    ``crc16_ccitt_false(b'123456789') == 0x29B1`` (the catalogue check value).
    """
    crc = 0xFFFF
    for byte in bytes(data):
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
        table.append(crc)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview) -> int:
    """Table-driven :func:`crc16_ccitt_false` (same result, ~8x faster)."""
    crc = 0xFFFF
    for byte in bytes(data):
        crc = ((crc << 8) & 0xFFFF) ^ _TABLE[((crc >> 8) ^ byte) & 0xFF]
    return crc


# --- messages ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Hello:
    """Host asks for the protocol version and limits; answered by :class:`HelloReply`."""

    TYPE: ClassVar[MsgType] = MsgType.HELLO
    FORMAT: ClassVar[str] = '<'


@dataclass(frozen=True)
class SetRates:
    """Target step rates of the four motors [steps/s], signed; also the heartbeat."""

    rate: tuple[int, int, int, int]
    TYPE: ClassVar[MsgType] = MsgType.SET_RATES
    FORMAT: ClassVar[str] = '<4i'


@dataclass(frozen=True)
class Heartbeat:
    """Keeps the microcontroller's watchdog fed without changing the rates."""

    TYPE: ClassVar[MsgType] = MsgType.HEARTBEAT
    FORMAT: ClassVar[str] = '<'


@dataclass(frozen=True)
class Estop:
    """Stop at once (no ramp), disable the drivers, latch ESTOP."""

    TYPE: ClassVar[MsgType] = MsgType.ESTOP
    FORMAT: ClassVar[str] = '<'


@dataclass(frozen=True)
class ClearEstop:
    """Release the ESTOP latch; the motors stay disabled until ``ENABLE 1``."""

    TYPE: ClassVar[MsgType] = MsgType.CLEAR_ESTOP
    FORMAT: ClassVar[str] = '<'


@dataclass(frozen=True)
class Enable:
    """Energise (1) or release (0) the motor drivers. Other values are NAKed BAD_PAYLOAD."""

    enable: int
    TYPE: ClassVar[MsgType] = MsgType.ENABLE
    FORMAT: ClassVar[str] = '<B'


@dataclass(frozen=True)
class GetStatus:
    """Ask for a :class:`Status` now."""

    TYPE: ClassVar[MsgType] = MsgType.GET_STATUS
    FORMAT: ClassVar[str] = '<'


@dataclass(frozen=True)
class HelloReply:
    """The microcontroller's identity and limits."""

    protocol_version: int
    wheel_count: int
    max_step_rate: int  # [steps/s]
    max_step_accel: int  # [steps/s^2]
    watchdog_ms: int  # [ms]
    TYPE: ClassVar[MsgType] = MsgType.HELLO_REPLY
    FORMAT: ClassVar[str] = '<BBIIH'


@dataclass(frozen=True)
class Status:
    """Counters and state, sent at 50 Hz and on GET_STATUS."""

    position: tuple[int, int, int, int]  # [steps], int32, wraps
    rate: tuple[int, int, int, int]  # current step rates [steps/s]
    flags: int  # StatusFlag bits
    crc_errors: int  # frames with a bad CRC received by the microcontroller (uint16, wraps)
    last_rx_seq: int  # SEQ of the last valid frame received
    uptime_ms: int  # [ms], uint32, wraps
    TYPE: ClassVar[MsgType] = MsgType.STATUS
    FORMAT: ClassVar[str] = '<4i4iBHBI'

    @property
    def status_flags(self) -> StatusFlag:
        """``flags`` as a :class:`StatusFlag`."""
        return StatusFlag(self.flags & 0x0F)


@dataclass(frozen=True)
class Ack:
    """The frame with SEQ ``seq`` and TYPE ``type`` was accepted."""

    seq: int
    type: int
    TYPE: ClassVar[MsgType] = MsgType.ACK
    FORMAT: ClassVar[str] = '<BB'


@dataclass(frozen=True)
class Nak:
    """The frame with SEQ ``seq`` and TYPE ``type`` was refused with ``error`` (NakError)."""

    seq: int
    type: int
    error: int
    TYPE: ClassVar[MsgType] = MsgType.NAK
    FORMAT: ClassVar[str] = '<BBB'


Message = (Hello | SetRates | Heartbeat | Estop | ClearEstop | Enable | GetStatus | HelloReply
           | Status | Ack | Nak)

MESSAGE_CLASSES: dict[MsgType, type[Any]] = {
    cls.TYPE: cls for cls in (Hello, SetRates, Heartbeat, Estop, ClearEstop, Enable, GetStatus,
                              HelloReply, Status, Ack, Nak)
}
PAYLOAD_SIZE: dict[int, int] = {int(t): struct.calcsize(c.FORMAT) for t, c in
                                MESSAGE_CLASSES.items()}


@dataclass(frozen=True)
class Frame:
    """A decoded frame: the sender's sequence number and the message."""

    seq: int
    msg: Message


def _flatten(msg: Message) -> list[int]:
    values: list[int] = []
    for f in fields(msg):
        v = getattr(msg, f.name)
        if isinstance(v, tuple):
            if len(v) != WHEEL_COUNT:
                raise ProtocolError(f'{type(msg).__name__}.{f.name} needs {WHEEL_COUNT} values, '
                                    f'got {len(v)}')
            values.extend(int(x) for x in v)
        else:
            values.append(int(v))
    return values


def encode_payload(msg: Message) -> bytes:
    """Encode the payload bytes of ``msg``.

    Raises:
        ProtocolError: a field does not fit its wire type (e.g. a rate beyond int32).

    """
    try:
        return struct.pack(msg.FORMAT, *_flatten(msg))
    except struct.error as exc:
        raise ProtocolError(f'cannot encode {msg!r}: {exc}; keep every field within its wire '
                            'type (PROTOCOL.md)') from exc


def encode(msg: Message, seq: int) -> bytes:
    """Encode the complete frame carrying ``msg`` with sequence number ``seq`` (0..255).

    Raises:
        ProtocolError: ``seq`` is out of range or a field does not fit its wire type.

    """
    if not 0 <= seq <= 0xFF:
        raise ProtocolError(f'sequence number {seq} out of range 0..255')
    payload = encode_payload(msg)
    body = bytes((len(payload), seq, int(msg.TYPE))) + payload
    return bytes((START,)) + body + struct.pack('<H', crc16(body))


def decode_payload(msg_type: int, payload: bytes) -> Message:
    """Decode the message of TYPE ``msg_type`` in ``payload``.

    Raises:
        ProtocolError: unknown TYPE or a payload of the wrong size.

    """
    try:
        cls = MESSAGE_CLASSES[MsgType(msg_type)]
    except ValueError as exc:
        raise ProtocolError(f'unknown message type {msg_type:#04x}') from exc
    want = PAYLOAD_SIZE[msg_type]
    if len(payload) != want:
        raise ProtocolError(f'{cls.__name__} payload is {want} bytes, got {len(payload)}')
    values = list(struct.unpack(cls.FORMAT, payload))
    kwargs: dict[str, Any] = {}
    for f in fields(cls):
        if str(f.type).startswith('tuple'):
            kwargs[f.name] = tuple(values[:WHEEL_COUNT])
            del values[:WHEEL_COUNT]
        else:
            kwargs[f.name] = values.pop(0)
    msg: Message = cls(**kwargs)
    return msg


def decode_frame(frame: bytes) -> Frame:
    """Decode exactly one complete frame.

    Raises:
        ProtocolError: bad start byte, length, type or CRC.

    """
    if len(frame) < OVERHEAD or frame[0] != START:
        raise ProtocolError(f'not a frame: {frame[:8].hex(" ")}')
    length, seq, msg_type = frame[1], frame[2], frame[3]
    if len(frame) != length + OVERHEAD:
        raise ProtocolError(f'frame is {len(frame)} bytes, LEN says {length + OVERHEAD}')
    got = int.from_bytes(frame[-2:], 'little')
    want = crc16(frame[1:-2])
    if got != want:
        raise ProtocolError(f'frame CRC mismatch: got {got:#06x}, want {want:#06x}')
    return Frame(seq, decode_payload(msg_type, bytes(frame[4:-2])))


def message_fields(msg: Message) -> dict[str, Any]:
    """Return the fields of ``msg`` as JSON-friendly values (tuples become lists)."""
    return {f.name: list(v) if isinstance(v := getattr(msg, f.name), tuple) else v
            for f in fields(msg)}


def message_from_fields(msg_type: MsgType, values: dict[str, Any]) -> Message:
    """Build a message from :func:`message_fields`-style values."""
    cls = MESSAGE_CLASSES[msg_type]
    msg: Message = cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
    return msg


class Decoder:
    """Streaming frame decoder that resynchronises after garbage and corrupted frames.

    Feed it whatever bytes arrive; it returns the complete valid frames and keeps the remainder.
    Follows PROTOCOL.md's receive rules: an implausible header (LEN > 64, unknown TYPE, LEN not
    the TYPE's size) drops the start byte; a CRC mismatch counts an error and drops only the
    start byte, so a real frame hidden inside a corrupted one is still found.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_errors = 0  # frames whose CRC failed
        self.bytes_skipped = 0  # bytes discarded while hunting for a start byte
        self.frames = 0  # valid frames decoded

    def reset(self) -> None:
        """Forget buffered bytes (after a reconnect); counters are kept."""
        self._buf.clear()

    @property
    def pending(self) -> int:
        """Bytes buffered waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Add ``data`` to the stream; return the frames completed by it, in order."""
        buf = self._buf
        buf.extend(data)
        out: list[Frame] = []
        i = 0
        n = len(buf)
        while True:
            j = buf.find(START, i)
            if j < 0:
                self.bytes_skipped += n - i
                i = n
                break
            self.bytes_skipped += j - i
            i = j
            if n - i < HEADER_SIZE:
                break
            length, msg_type = buf[i + 1], buf[i + 3]
            if length > MAX_PAYLOAD or PAYLOAD_SIZE.get(msg_type) != length:
                self.bytes_skipped += 1
                i += 1
                continue
            end = i + length + OVERHEAD
            if end > n:
                break
            got = buf[end - 2] | (buf[end - 1] << 8)
            if got != crc16(buf[i + 1:end - 2]):
                self.crc_errors += 1
                self.bytes_skipped += 1
                i += 1
                continue
            out.append(Frame(buf[i + 2], decode_payload(msg_type, bytes(buf[i + 4:end - 2]))))
            self.frames += 1
            i = end
        del buf[:i]
        return out
