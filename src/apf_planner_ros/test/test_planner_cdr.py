"""The raw odometry reader (planner.cdr) against rclpy's own deserialization."""
from __future__ import annotations

import math

import numpy as np
from apf_planner_ros.planner.cdr import MarkerSpec, marker_array_cdr, odometry_pose
from geometry_msgs.msg import Point
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
_NAMES = st.text(alphabet='abcdefghijklmnopqrstuvwxyz_/0123456789', max_size=23)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@settings(max_examples=300, deadline=None)
@given(frame=_NAMES, child=_NAMES, sec=st.integers(-2**31, 2**31 - 1),
       nanosec=st.integers(0, 999_999_999), vals=st.lists(_FLOATS, min_size=7, max_size=7))
def test_reads_what_rclpy_deserializes(frame: str, child: str, sec: int, nanosec: int,
                                       vals: list[float]) -> None:
    """Every string length (so every alignment) and value, NaN and inf included."""
    m = Odometry()
    m.header.frame_id, m.child_frame_id = frame, child
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    p = m.pose.pose
    (p.position.x, p.position.y, p.position.z,
     p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) = vals
    m.twist.twist.linear.x = 123.0      # fields after the pose are not read
    m.pose.covariance[0] = 7.0
    got = odometry_pose(serialize_message(m))
    assert got is not None
    assert got.stamp_s == float(sec) + 1e-9 * float(nanosec)
    for a, b in zip(got[1:], vals, strict=True):
        assert _same(a, b), (got, vals)


def test_other_encodings_and_short_buffers_are_left_to_rclpy() -> None:
    """Big endian, XCDR2 or truncated: None (the node deserializes those the ordinary way)."""
    m = Odometry()
    m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
    buf = serialize_message(m)
    assert odometry_pose(buf) is not None
    assert odometry_pose(b'\x00\x00' + buf[2:]) is None      # CDR big endian
    assert odometry_pose(b'\x00\x07' + buf[2:]) is None      # XCDR2 little endian
    for n in (0, 3, 15, 30, 60):
        assert odometry_pose(buf[:n]) is None
    huge = bytearray(buf)
    huge[12:16] = (10**6).to_bytes(4, 'little')              # frame_id length past the end
    assert odometry_pose(bytes(huge)) is None


_FINITE = st.floats(-1e6, 1e6, width=64)
_F32 = st.floats(0.0, 1.0, width=32)


@st.composite
def _specs(draw: st.DrawFn) -> MarkerSpec:
    n = draw(st.integers(0, 40))
    pts = np.array(draw(st.lists(st.tuples(_FINITE, _FINITE, _FINITE), min_size=n,
                                 max_size=n)), dtype=np.float64).reshape(n, 3)
    return MarkerSpec(draw(_NAMES), draw(st.integers(-2**31, 2**31 - 1)),
                      draw(st.integers(0, 999_999_999)), draw(_NAMES),
                      draw(st.integers(-2**31, 2**31 - 1)), draw(st.integers(0, 11)),
                      draw(st.sampled_from([Marker.ADD, Marker.DELETEALL])),
                      tuple(draw(st.lists(_FINITE, min_size=7, max_size=7))),  # type: ignore
                      tuple(draw(st.lists(_FINITE, min_size=3, max_size=3))),  # type: ignore
                      tuple(draw(st.lists(_F32, min_size=4, max_size=4))),  # type: ignore
                      pts if n or draw(st.booleans()) else None)


def _as_message(s: MarkerSpec) -> Marker:
    m = Marker()
    m.header.frame_id, m.header.stamp.sec, m.header.stamp.nanosec = s.frame_id, s.sec, s.nanosec
    m.ns, m.id, m.type, m.action = s.ns, s.id, s.type, s.action
    q = m.pose
    (q.position.x, q.position.y, q.position.z,
     q.orientation.x, q.orientation.y, q.orientation.z, q.orientation.w) = s.pose
    m.scale.x, m.scale.y, m.scale.z = s.scale
    m.color.r, m.color.g, m.color.b, m.color.a = s.rgba
    if s.points is not None:
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in s.points]
    return m


@settings(max_examples=200, deadline=None)
@given(specs=st.lists(_specs(), max_size=6))
def test_marker_array_bytes_are_the_message_rclpy_sends(specs: list[MarkerSpec]) -> None:
    """The written bytes deserialize to the MarkerArray built field by field, and (padding
    aside, which rclpy leaves uninitialised) have its length."""
    ours = marker_array_cdr(specs)
    ref = MarkerArray(markers=[_as_message(s) for s in specs])
    theirs = serialize_message(ref)
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, MarkerArray) == deserialize_message(theirs, MarkerArray)
