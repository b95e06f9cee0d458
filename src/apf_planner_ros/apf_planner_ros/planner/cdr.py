"""Odometry pose read straight from its serialized CDR buffer (no rclpy message objects).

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
from typing import NamedTuple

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
