"""Framed serial protocol between the host and the stepper microcontroller (PROTOCOL.md, version 2).

Pure bytes in, frozen dataclasses out: no serial port, no clock, no ROS. A frame is::

    0xA5 | LEN | SEQ | TYPE | PAYLOAD (LEN bytes) | CRC-16/CCITT-FALSE (little-endian)

with the CRC over LEN, SEQ, TYPE and PAYLOAD. :class:`Decoder` turns an arbitrary byte stream
(garbage, split reads, corrupted frames) into the valid frames it contains; with an inter-byte
timeout it also drops a frame that stopped arriving, so the frames behind its start are read.
"""
from __future__ import annotations

import enum
import struct
import typing
from dataclasses import dataclass, fields
from typing import Any, ClassVar

START = 0xA5
# The line: 8N1 at this speed (PROTOCOL.md; firmware config.h UART_BAUD) [bit/s]. 500000 is
# exact from 16 and 8 MHz AVR clocks (115200 is +2.1 % off at 16 MHz) and puts a 22-byte
# SET_RATES on the wire in 0.44 ms instead of 1.91 ms.
BAUD = 500_000
MAX_PAYLOAD = 64
PROTOCOL_VERSION = 2
WHEEL_COUNT = 4
HEADER_SIZE = 4  # START, LEN, SEQ, TYPE
CRC_SIZE = 2
OVERHEAD = HEADER_SIZE + CRC_SIZE  # frame size = LEN + OVERHEAD [bytes]
# A frame whose next byte does not come for this long is dropped by the microcontroller (its
# start byte is skipped and the bytes behind it are scanned again) [s]. 500 byte times at 500000
# baud: far above any gap inside one frame written at once, far below the 300 ms watchdog.
MCU_INTERBYTE_TIMEOUT_S = 0.010
# The host reads in ticks and through USB-serial adapters that hold bytes up to 16 ms, so it
# drops an unfinished frame only after a longer silence [s].
HOST_INTERBYTE_TIMEOUT_S = 0.050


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


KNOWN_FLAGS = StatusFlag(sum(StatusFlag))  # every bit this driver knows


class NakError(enum.IntEnum):
    """``NAK.error`` codes."""

    ESTOP_ACTIVE = 1
    NOT_ENABLED = 2
    BAD_PAYLOAD = 3
    STALE_SEQ = 4  # SET_RATES/ENABLE/CLEAR_ESTOP whose SEQ repeats or is older than the last one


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
        return StatusFlag(self.flags) & KNOWN_FLAGS  # bits a newer firmware may add are ignored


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


def _field_arity(cls: type[Any]) -> tuple[tuple[str, int | None], ...]:
    """(name, element count) per payload field, from the declared types.

    ``tuple[int, int, int, int]`` is 4 wire values; a scalar ``int`` is one (count None).
    """
    hints = typing.get_type_hints(cls)
    out: list[tuple[str, int | None]] = []
    for f in fields(cls):
        hint = hints[f.name]
        if typing.get_origin(hint) is tuple:
            out.append((f.name, len(typing.get_args(hint))))
        elif hint is int:
            out.append((f.name, None))
        else:
            raise TypeError(f'{cls.__name__}.{f.name}: wire fields are int or tuple[int, ...], '
                            f'not {hint}')
    return tuple(out)


FIELD_ARITY: dict[type[Any], tuple[tuple[str, int | None], ...]] = {
    cls: _field_arity(cls) for cls in MESSAGE_CLASSES.values()}


def _flatten(msg: Message) -> list[int]:
    values: list[int] = []
    for name, count in FIELD_ARITY[type(msg)]:
        v = getattr(msg, name)
        if count is None:
            values.append(int(v))
            continue
        if len(v) != count:
            raise ProtocolError(f'{type(msg).__name__}.{name} needs {count} values, got {len(v)}')
        values.extend(int(x) for x in v)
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
    values = struct.unpack(cls.FORMAT, payload)
    kwargs: dict[str, Any] = {}
    i = 0
    for name, count in FIELD_ARITY[cls]:
        if count is None:
            kwargs[name] = values[i]
            i += 1
        else:
            kwargs[name] = values[i:i + count]
            i += count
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
    """Streaming frame decoder that resynchronises after garbage, corrupted and unfinished frames.

    Feed it whatever bytes arrive; it returns the complete valid frames and keeps the remainder.
    Follows PROTOCOL.md's receive rules: an implausible header (LEN > 64, unknown TYPE, LEN not
    the TYPE's size) drops the start byte; a CRC mismatch counts an error and drops only the
    start byte, so a real frame hidden inside a corrupted one is still found.

    Inter-byte timeout (``interbyte_timeout_s``, None = none): a frame whose next byte has not
    arrived ``interbyte_timeout_s`` after the last one is unfinished for good (a cut cable, a
    SET_RATES cut to its header): :meth:`expire` drops its start byte, counts it in
    ``timeouts``, and scans the bytes behind it again, so an ESTOP that followed the cut frame is
    acted on at once instead of waiting inside it for bytes that never come. Call :meth:`expire`
    when a read brought nothing (a read that brings bytes only proves the line is alive).

    Args:
        interbyte_timeout_s: the gap after which an unfinished frame is dropped [s], or None.
    """

    def __init__(self, interbyte_timeout_s: float | None = None) -> None:
        self._buf = bytearray()
        self.interbyte_timeout_s = interbyte_timeout_s
        self._last_byte_s: float | None = None  # when the last byte was fed [s]
        self.crc_errors = 0  # frames whose CRC failed
        self.bytes_skipped = 0  # bytes discarded while hunting for a start byte
        self.frames = 0  # valid frames decoded
        self.timeouts = 0  # unfinished frames dropped by the inter-byte timeout

    def reset(self) -> None:
        """Forget buffered bytes (after a reconnect); counters are kept."""
        self._buf.clear()

    @property
    def pending(self) -> int:
        """Bytes buffered waiting for the rest of a frame."""
        return len(self._buf)

    @property
    def expire_at_s(self) -> float | None:
        """When the buffered unfinished frame is dropped if no byte comes [s], or None."""
        if not self._buf or self._last_byte_s is None or self.interbyte_timeout_s is None:
            return None
        # 1 ns of slack: the firmware compares whole milliseconds, tests give ms as floats.
        return self._last_byte_s + self.interbyte_timeout_s - 1e-9

    def feed(self, data: bytes | bytearray | memoryview,
             now_s: float | None = None) -> list[Frame]:
        """Add ``data`` (received at ``now_s`` [s]); return the frames it completes."""
        if data and now_s is not None:
            self._last_byte_s = now_s
        self._buf.extend(data)
        return self._scan()

    def expire(self, now_s: float) -> list[Frame]:
        """No byte since the last feed: drop an unfinished frame older than the timeout.

        Returns the frames found behind it (their bytes were already received).
        """
        out: list[Frame] = []
        due = self.expire_at_s
        while due is not None and now_s >= due and self._buf:
            # The buffer starts with the unfinished frame's start byte (the scan invariant).
            del self._buf[0]
            self.timeouts += 1
            self.bytes_skipped += 1
            out += self._scan()
        return out

    def _scan(self) -> list[Frame]:
        buf = self._buf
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
