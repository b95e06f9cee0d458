"""Serialized CDR of the stack's high-rate messages, written and read without rclpy messages.

Why: on this machine a Python ROS node pays more for building and converting message objects
than for its work. ``Publisher.publish(obj)`` walks every field through Python attribute lookups
(an ``Odometry`` has ~90 values) and fast-cdr serialises them; ``Publisher.publish(bytes)`` sends
a finished buffer as it is. Measured at 50 Hz, one subscriber (``tools/bench_cpu.py`` notes in
the README): 270 us of CPU per ``Odometry`` object publish after a wake, 130 us as bytes. A
``raw=True`` subscription likewise hands over the bytes, of which a reader takes only what it
uses.

Only the encoding ROS 2 uses on the wire here is written and read: plain CDR (XCDR1), little
endian (encapsulation ``00 01 00 00``), alignment relative to the end of the 4-byte header.
Readers return ``None`` for any other encoding or a truncated buffer, and the caller
deserialises such a message the ordinary way, so no result depends on this module guessing.
Every writer is tested byte for byte against ``rclpy.serialization.serialize_message`` and every
reader against ``deserialize_message`` (``test/test_cdr.py``).
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

CDR_LE = b'\x00\x01'
CDR_BE = b'\x00\x00'
_HEADER = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_U32_BE = struct.Struct('>I')
_STAMP = struct.Struct('<iI')
_F64x3 = struct.Struct('<3d')
_F64x6 = struct.Struct('<6d')
_F64x7 = struct.Struct('<7d')
_EMPTY_STRING = _U32.pack(1) + b'\x00'


class Writer:
    """Plain little-endian CDR (XCDR1) into a growing buffer; ``bytes(w.b)`` is the message."""

    def __init__(self) -> None:
        self.b = bytearray(_HEADER)

    def align(self, n: int) -> None:
        """Pad to a multiple of ``n`` bytes from the end of the encapsulation header."""
        pad = -(len(self.b) - 4) % n
        if pad:
            self.b += bytes(pad)

    def pack(self, fmt: struct.Struct, *values: object, align: int = 1) -> int:
        """Append ``values`` packed by ``fmt`` after aligning to ``align``; returns the offset."""
        self.align(align)
        at = len(self.b)
        self.b += fmt.pack(*values)
        return at

    def u32(self, v: int) -> None:
        """A ``uint32`` (also a sequence length)."""
        self.pack(_U32, v, align=4)

    def stamp(self, sec: int, nanosec: int) -> int:
        """``builtin_interfaces/Time``; returns its offset (for a template that refills it)."""
        return self.pack(_STAMP, sec, nanosec, align=4)

    def string(self, s: str) -> None:
        """A ``string``: uint32 length with the NUL, the UTF-8 bytes, the NUL."""
        data = s.encode()
        self.align(4)
        self.b += _U32.pack(len(data) + 1)
        self.b += data
        self.b += b'\x00'

    def empty_string(self) -> None:
        """``''`` (length 1, one NUL)."""
        self.align(4)
        self.b += _EMPTY_STRING

    def raw(self, data: bytes, align: int = 1) -> None:
        """Bytes already in CDR (e.g. a little-endian array), after aligning to ``align``."""
        self.align(align)
        self.b += data


class Reader:
    """Bounds-checked reads of plain CDR; :class:`CdrError` past the end.

    Little endian only, unless ``big_endian_ok`` (then :meth:`u32` and :meth:`string` follow the
    buffer's byte order; :meth:`unpack` stays little endian and refuses a big-endian buffer).
    """

    def __init__(self, buf: bytes | memoryview, big_endian_ok: bool = False) -> None:
        enc = bytes(buf[0:2])
        self.big = enc == CDR_BE and big_endian_ok
        if len(buf) < 4 or (enc != CDR_LE and not self.big):
            raise CdrError('not a CDR message of plain encoding '
                           f'(encapsulation {bytes(buf[:4])!r})')
        self.buf = buf
        self.at = 4
        self._u32 = _U32_BE if self.big else _U32

    def align(self, n: int) -> None:
        """Skip the padding to a multiple of ``n`` bytes."""
        self.at += -(self.at - 4) % n

    def unpack(self, fmt: struct.Struct, align: int = 1) -> tuple[object, ...]:
        """The values ``fmt`` unpacks after aligning to ``align``."""
        if self.big:
            raise CdrError('big-endian CDR: this message is read little endian only')
        self.align(align)
        end = self.at + fmt.size
        if end > len(self.buf):
            raise CdrError('truncated')
        values = fmt.unpack_from(self.buf, self.at)
        self.at = end
        return values

    def u32(self) -> int:
        """A ``uint32``."""
        self.align(4)
        end = self.at + 4
        if end > len(self.buf):
            raise CdrError('truncated')
        (v,) = self._u32.unpack_from(self.buf, self.at)
        self.at = end
        return int(v)

    def u8(self) -> int:
        """A ``uint8`` (also a ``bool``)."""
        if self.at >= len(self.buf):
            raise CdrError('truncated')
        self.at += 1
        return int(self.buf[self.at - 1])

    def raw(self, n: int) -> memoryview:
        """The next ``n`` bytes as a view into the buffer (no copy)."""
        if n < 0 or self.at + n > len(self.buf):
            raise CdrError(f'ends early: {n} bytes wanted at {self.at}, {len(self.buf)} in the '
                           'message')
        self.at += n
        return memoryview(self.buf)[self.at - n:self.at]

    def skip_string(self) -> None:
        """Past a ``string`` without decoding it."""
        n = self.u32()
        if self.at + n > len(self.buf):
            raise CdrError('truncated string')
        self.at += n

    def string(self) -> str:
        """A ``string``, decoded (bytes that are not UTF-8 as U+FFFD)."""
        n = self.u32()
        if n < 1 or self.at + n > len(self.buf):
            raise CdrError('bad string length')
        s = bytes(self.buf[self.at:self.at + n]).rstrip(b'\x00').decode('utf-8', 'replace')
        self.at += n
        return s


class CdrError(ValueError):
    """A buffer that is not plain little-endian CDR of the expected message."""


# ---------------------------------------------------------------------- nav_msgs/Odometry
class OdomPose(NamedTuple):
    """The fields of ``nav_msgs/Odometry`` the planner uses."""

    stamp_s: float
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float


def odometry_pose(buf: bytes) -> OdomPose | None:
    """Stamp and pose of a serialized ``nav_msgs/Odometry``; None if not plain CDR LE.

    Layout: ``int32 sec, uint32 nanosec, string frame_id, string child_frame_id`` (a string is
    a uint32 length including the NUL, then the bytes; aligned to 4), then the pose's 7 float64
    aligned to 8.

    Returns:
        The stamp (``sec + 1e-9 * nanosec``) and the pose, bit-identical to the deserialized
        message's fields; None when the buffer is not plain little-endian CDR or too short.
    """
    try:
        r = Reader(buf)
        sec, nanosec = r.unpack(_STAMP, 4)
        r.skip_string()
        r.skip_string()
        x, y, z, qx, qy, qz, qw = r.unpack(_F64x7, 8)
    except CdrError:
        return None
    return OdomPose(float(sec) + 1e-9 * float(nanosec),  # type: ignore[arg-type]
                    x, y, z, qx, qy, qz, qw)  # type: ignore[arg-type]


class OdometryTemplate:
    """A ``nav_msgs/Odometry`` whose frames and covariances are fixed; only stamp, pose, twist vary.

    The buffer is built once (per parameter change); :meth:`pack` writes 16 numbers into it.
    """

    def __init__(self, frame_id: str, child_frame_id: str,
                 pose_covariance: Sequence[float], twist_covariance: Sequence[float]) -> None:
        if len(pose_covariance) != 36 or len(twist_covariance) != 36:
            raise ValueError('covariances must have 36 values (6x6 row-major)')
        w = Writer()
        self._stamp_at = w.stamp(0, 0)
        w.string(frame_id)
        w.string(child_frame_id)
        self._pose_at = w.pack(_F64x7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, align=8)
        w.raw(struct.pack('<36d', *pose_covariance), align=8)
        self._twist_at = w.pack(_F64x6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, align=8)
        w.raw(struct.pack('<36d', *twist_covariance), align=8)
        self._buf = w.b

    def pack(self, sec: int, nanosec: int, pose: tuple[float, float, float, float, float,
                                                      float, float],
             twist: tuple[float, float, float, float, float, float]) -> bytes:
        """The message: ``pose`` = x, y, z, qx, qy, qz, qw; ``twist`` = linear xyz, angular xyz."""
        b = self._buf
        _STAMP.pack_into(b, self._stamp_at, sec, nanosec)
        _F64x7.pack_into(b, self._pose_at, *pose)
        _F64x6.pack_into(b, self._twist_at, *twist)
        return bytes(b)


# ---------------------------------------------------------------------- geometry_msgs/Twist
def twist_cdr(values: Sequence[float]) -> bytes:
    """A serialized ``geometry_msgs/Twist``: ``values`` = linear xyz, angular xyz."""
    return _HEADER + _F64x6.pack(*values)


def twist_values(buf: bytes) -> tuple[float, float, float, float, float, float] | None:
    """Linear xyz and angular xyz of a serialized ``geometry_msgs/Twist``; None if not CDR LE."""
    if len(buf) < 4 + _F64x6.size or buf[0:2] != CDR_LE:
        return None
    return _F64x6.unpack_from(buf, 4)


# ---------------------------------------------------------------------- apf_msgs/StepperState
_I64x4 = struct.Struct('<4q')
_F32x8 = struct.Struct('<8f')
_FLAGS = struct.Struct('<4?')


def stepper_state_cdr(sec: int, nanosec: int, frame_id: str, *, position_steps: Sequence[int],
                      rate_steps_per_s: Sequence[float], commanded_steps_per_s: Sequence[float],
                      link_up: bool, enabled: bool, estop: bool, watchdog_tripped: bool,
                      crc_errors: int, reconnects: int) -> bytes:
    """A serialized ``apf_msgs/StepperState`` (fixed arrays: no length prefix)."""
    w = Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.pack(_I64x4, *position_steps, align=8)
    w.pack(_F32x8, *rate_steps_per_s, *commanded_steps_per_s, align=4)
    w.pack(_FLAGS, link_up, enabled, estop, watchdog_tripped)
    w.u32(crc_errors)
    w.u32(reconnects)
    return bytes(w.b)


# ---------------------------------------------------------------------- apf_msgs/PlannerStatus
_U8 = struct.Struct('<B')
_F32 = struct.Struct('<f')
_F64x9 = struct.Struct('<9d')


def planner_status_cdr(sec: int, nanosec: int, frame_id: str, *, state: int, method: str,
                       forces: Sequence[float], distance_to_goal: float,
                       obstacles_tracked: int, detail: str) -> bytes:
    """A serialized ``apf_msgs/PlannerStatus``; ``forces`` = attractive, repulsive, total (xyz)."""
    w = Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.pack(_U8, state)
    w.string(method)
    w.pack(_F64x9, *forces, align=8)
    w.pack(_F32, distance_to_goal, align=4)
    w.u32(obstacles_tracked)
    w.string(detail)
    return bytes(w.b)


# ---------------------------------------------------------------------- apf_msgs/Detections
class DetectedObjectFields(NamedTuple):
    """One ``apf_msgs/DetectedObject`` (``pixel`` = u, v, z)."""

    kind: int
    x: float
    y: float
    z: float
    radius: float
    confidence: float
    pixel: tuple[float, float, float]
    area_px: float
    truncated: bool
    fit: int


class DetectionsFields(NamedTuple):
    """An ``apf_msgs/Detections``: header and objects."""

    sec: int
    nanosec: int
    frame_id: str
    objects: tuple[DetectedObjectFields, ...]


_OBJ_HEAD = struct.Struct('<B')
_F32x2 = struct.Struct('<2f')
_OBJ_TAIL = struct.Struct('<f?B')


def detections_cdr(sec: int, nanosec: int, frame_id: str,
                   objects: Sequence[DetectedObjectFields]) -> bytes:
    """A serialized ``apf_msgs/Detections``."""
    w = Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.u32(len(objects))
    for o in objects:
        w.pack(_OBJ_HEAD, o.kind)
        w.pack(_F64x3, o.x, o.y, o.z, align=8)
        w.pack(_F32x2, o.radius, o.confidence, align=4)
        w.pack(_F64x3, *o.pixel, align=8)
        w.pack(_OBJ_TAIL, o.area_px, o.truncated, o.fit, align=4)
    return bytes(w.b)


def detections_fields(buf: bytes) -> DetectionsFields | None:
    """The fields of a serialized ``apf_msgs/Detections``; None if not plain CDR LE or short."""
    try:
        r = Reader(buf)
        sec, nanosec = r.unpack(_STAMP, 4)
        frame_id = r.string()
        n = r.u32()
        if n > (len(buf) - r.at) // 48:      # each object takes at least 48 bytes
            return None
        objs = []
        for _ in range(n):
            (kind,) = r.unpack(_OBJ_HEAD)
            x, y, z = r.unpack(_F64x3, 8)
            radius, confidence = r.unpack(_F32x2, 4)
            pixel = r.unpack(_F64x3, 8)
            area, truncated, fit = r.unpack(_OBJ_TAIL, 4)
            objs.append(DetectedObjectFields(kind, x, y, z, radius, confidence,  # type: ignore
                                             pixel, area, truncated, fit))  # type: ignore
    except CdrError:
        return None
    return DetectionsFields(sec, nanosec, frame_id, tuple(objs))  # type: ignore[arg-type]


# ---------------------------------------------------------------------- sensor_msgs/Image
class ImageFields(NamedTuple):
    """A ``sensor_msgs/Image`` read in place: ``data`` is a view into the serialized buffer."""

    sec: int
    nanosec: int
    frame_id: str
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


def image_fields(buf: bytes | memoryview) -> ImageFields:
    """The fields of a serialized ``sensor_msgs/Image``, the pixels as a view (no copy).

    Deserializing a 640x480 frame copies its 0.9 MB into a Python object; a consumer that
    only reads the pixels (the detector, the live view) takes this view of them instead.
    Both byte orders are read (the header says which).

    Raises:
        CdrError: not CDR, or shorter than its fields say.
    """
    r = Reader(buf, big_endian_ok=True)
    sec = r.u32()
    nanosec = r.u32()
    frame_id = r.string()
    height, width = r.u32(), r.u32()
    encoding = r.string()
    is_bigendian = r.u8()
    step = r.u32()
    data = r.raw(r.u32())
    if sec >= 2**31:        # int32 on the wire
        sec -= 2**32
    return ImageFields(sec, nanosec, frame_id, height, width, encoding, is_bigendian, step, data)
