"""Markers written as serialized CDR (no rclpy message objects); odometry read from it.

The CDR reader and writer are :mod:`apf_common.cdr` (one home for the stack's serialized
messages); this module adds the planner's ``MarkerArray``. ``odometry_pose`` is re-exported
from there for the planner node.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from apf_common.cdr import OdomPose, Writer, odometry_pose

__all__ = ['MarkerSpec', 'OdomPose', 'marker_array_cdr', 'odometry_pose']

# ---------------------------------------------------------------------- MarkerArray, written
_F64x7 = struct.Struct('<7d')
_F64x3 = struct.Struct('<3d')
_F32x4 = struct.Struct('<4f')
_I32x3 = struct.Struct('<3i')
_STAMP_ONLY = struct.Struct('<iI')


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


class _Writer(Writer):
    """The generic CDR writer plus one ``visualization_msgs/Marker``."""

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
