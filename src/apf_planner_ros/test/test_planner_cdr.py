"""The planner's MarkerArray writer (planner.cdr) against rclpy's own serialization."""
from __future__ import annotations

import numpy as np
from apf_planner_ros.planner.cdr import MarkerSpec, marker_array_cdr
from geometry_msgs.msg import Point
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

# The odometry reader moved to apf_common.cdr; its tests are apf_common/test/test_cdr.py.
_NAMES = st.text(alphabet='abcdefghijklmnopqrstuvwxyz_/0123456789', max_size=23)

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
