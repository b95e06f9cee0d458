"""Odometry read from, and markers written to, serialized CDR (no rclpy message objects).

``planner_node`` subscribes ``/odom`` (50 Hz) with ``raw=True`` and reads only what it uses:
the stamp, the position and the orientation. rclpy's own conversion builds a dozen Python
objects per message, among them two numpy arrays for the covariances (~50 us of CPU each time,
a visible share of the node's CPU); this reads 7 doubles with one ``struct`` call.

Only the encoding ROS 2 uses on the wire here is read: plain CDR (XCDR1), little endian
(encapsulation ``00 01``). Anything else (big endian, XCDR2, a truncated buffer) returns
``None`` and the caller deserializes the message the ordinary way, so the result never depends
on this reader guessing.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

_CDR_LE = b'\x00\x01'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iII')      # header.stamp.sec, .nanosec, len(header.frame_id)
_POSE = struct.Struct('<7d')        # position x, y, z; orientation x, y, z, w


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

    Layout (offsets from the end of the 4-byte encapsulation header, CDR alignment relative to
    it): ``int32 sec, uint32 nanosec, string frame_id, string child_frame_id`` (a string is a
    uint32 length including the NUL, then the bytes; aligned to 4), then the pose's 7 float64
    aligned to 8.

    Args:
        buf: the serialized message, as a ``raw=True`` subscription delivers it.

    Returns:
        The stamp (``sec + 1e-9 * nanosec``, as ``planner_node`` computes it from a message) and
        the pose, bit-identical to the deserialized message's fields; None when the buffer is
        not plain little-endian CDR or too short (deserialize it instead).
    """
    n = len(buf)
    if n < 16 or buf[0:2] != _CDR_LE:
        return None
    sec, nanosec, len1 = _STAMP.unpack_from(buf, 4)
    rel = 12 + len1
    rel = (rel + 3) & ~3
    if 4 + rel + 4 > n:
        return None
    rel += 4 + _U32.unpack_from(buf, 4 + rel)[0]
    rel = (rel + 7) & ~7
    if 4 + rel + _POSE.size > n:
        return None
    x, y, z, qx, qy, qz, qw = _POSE.unpack_from(buf, 4 + rel)
    return OdomPose(float(sec) + 1e-9 * float(nanosec), x, y, z, qx, qy, qz, qw)


# ---------------------------------------------------------------------- MarkerArray, written
_F64x7 = _POSE
_F64x3 = struct.Struct('<3d')
_F32x4 = struct.Struct('<4f')
_I32x3 = struct.Struct('<3i')
_STAMP_ONLY = struct.Struct('<iI')
_EMPTY_STRING = _U32.pack(1) + b'\x00'


class MarkerSpec(NamedTuple):
    """The fields of a ``visualization_msgs/Marker`` the planner sets; the rest are defaults.

    ``points`` is an (N, 3) float64 array (x, y, z), or None for no points.
    """

    frame_id: str
    sec: int
    nanosec: int
    ns: str
    id: int
    type: int
    action: int
    pose: tuple[float, float, float, float, float, float, float]   # x, y, z, qx, qy, qz, qw
    scale: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    points: npt.NDArray[np.float64] | None = None


class _Writer:
    """Plain little-endian CDR (XCDR1), alignment relative to the end of the 4-byte header."""

    def __init__(self) -> None:
        self.b = bytearray(b'\x00\x01\x00\x00')

    def align(self, n: int) -> None:
        pad = -(len(self.b) - 4) % n
        if pad:
            self.b += bytes(pad)

    def u32(self, v: int) -> None:
        self.align(4)
        self.b += _U32.pack(v)

    def string(self, s: str) -> None:
        data = s.encode()
        self.align(4)
        self.b += _U32.pack(len(data) + 1)
        self.b += data
        self.b += b'\x00'

    def empty_string(self) -> None:
        self.align(4)
        self.b += _EMPTY_STRING

    def marker(self, m: MarkerSpec) -> None:
        b = self.b
        self.align(4)
        b += _STAMP_ONLY.pack(m.sec, m.nanosec)            # header.stamp
        self.string(m.frame_id)                            # header.frame_id
        self.string(m.ns)
        self.align(4)
        b += _I32x3.pack(m.id, m.type, m.action)
        self.align(8)
        b += _F64x7.pack(*m.pose)
        b += _F64x3.pack(*m.scale)
        b += _F32x4.pack(*m.rgba)                          # aligned: 8-aligned + 80 bytes
        b += _STAMP_ONLY.pack(0, 0)                        # lifetime
        b += b'\x00'                                       # frame_locked
        pts = m.points
        n = 0 if pts is None else int(pts.shape[0])
        self.u32(n)                                        # points
        if n:
            self.align(8)
            b += np.ascontiguousarray(pts, dtype='<f8').tobytes()
        self.u32(0)                                        # colors
        self.empty_string()                                # texture_resource
        self.align(4)
        b += _STAMP_ONLY.pack(0, 0)                        # texture.header.stamp
        self.empty_string()                                # texture.header.frame_id
        self.empty_string()                                # texture.format
        self.u32(0)                                        # texture.data
        self.u32(0)                                        # uv_coordinates
        self.empty_string()                                # text
        self.empty_string()                                # mesh_resource
        self.empty_string()                                # mesh_file.filename
        self.u32(0)                                        # mesh_file.data
        b += b'\x00'                                       # mesh_use_embedded_materials


def marker_array_cdr(markers: Sequence[MarkerSpec]) -> bytes:
    """A ``visualization_msgs/MarkerArray`` serialized as rclpy would (plain CDR LE).

    Building ``Marker`` and thousands of ``geometry_msgs/Point`` objects and converting them
    field by field cost the planner ~1.4 ms per publication; this packs each marker with a
    few ``struct`` calls and its points as one array. The bytes equal
    ``rclpy.serialization.serialize_message`` of the same markers (tested), and
    ``Publisher.publish`` sends them as they are.
    """
    w = _Writer()
    w.u32(len(markers))
    for m in markers:
        w.marker(m)
    return bytes(w.b)
