"""apf_common.cdr against rclpy's own serialization, byte for byte, at every alignment."""
from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import Twist
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image

from apf_common import cdr
from apf_msgs.msg import DetectedObject, Detections, PlannerStatus, StepperState

_F64 = st.floats(allow_nan=True, allow_infinity=True, width=64)
_F32 = st.floats(allow_nan=False, allow_infinity=True, width=32)
_NAMES = st.text(alphabet='abcdefghijklmnopqrstuvwxyz_/0123456789', max_size=23)
# Lengths in bytes vary; no NUL, no lone surrogates (not encodable as UTF-8, which ROS strings
# are: rclpy itself refuses them).
_TEXT = st.text(st.characters(blacklist_characters='\x00', blacklist_categories=('Cs',)),
                max_size=40)
_SEC = st.integers(-2**31, 2**31 - 1)
_NSEC = st.integers(0, 999_999_999)
_U32 = st.integers(0, 2**32 - 1)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def _equal(buf: bytes, msg: object) -> bool:
    """``buf`` is ``msg`` serialized: same length, and the same message read back.

    Not a byte comparison: fast-cdr leaves its alignment padding uninitialised, and NaN != NaN
    (``repr`` shows every field, NaN as ``nan``).
    """
    ref = serialize_message(msg)
    return len(buf) == len(ref) and \
        repr(deserialize_message(buf, type(msg))) == repr(deserialize_message(ref, type(msg)))


@settings(max_examples=300, deadline=None)
@given(frame=_NAMES, child=_NAMES, sec=_SEC, nanosec=_NSEC,
       pose=st.lists(_F64, min_size=7, max_size=7), twist=st.lists(_F64, min_size=6, max_size=6),
       cov=st.lists(st.floats(-1e9, 1e9), min_size=72, max_size=72))
def test_odometry_template_is_what_rclpy_serializes(*, frame: str, child: str, sec: int,
                                                    nanosec: int, pose: list[float],
                                                    twist: list[float],
                                                    cov: list[float]) -> None:
    m = Odometry()
    m.header.frame_id, m.child_frame_id = frame, child
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    p, t = m.pose.pose, m.twist.twist
    (p.position.x, p.position.y, p.position.z,
     p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) = pose
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = twist
    m.pose.covariance, m.twist.covariance = cov[:36], cov[36:]
    tpl = cdr.OdometryTemplate(frame, child, cov[:36], cov[36:])
    tpl.pack(1, 2, (9.0,) * 7, (8.0,) * 6)      # refilled: nothing of the last message stays
    got = tpl.pack(sec, nanosec, tuple(pose), tuple(twist))  # type: ignore[arg-type]
    assert _equal(got, m)
    back = cdr.odometry_pose(got)
    assert back is not None and back.stamp_s == float(sec) + 1e-9 * float(nanosec)
    assert all(_same(a, b) for a, b in zip(back[1:], pose, strict=True))


def test_odometry_template_rejects_wrong_covariances() -> None:
    with pytest.raises(ValueError, match='36 values'):
        cdr.OdometryTemplate('odom', 'base_link', [0.0] * 6, [0.0] * 36)


@settings(max_examples=300, deadline=None)
@given(frame=_NAMES, child=_NAMES, sec=_SEC, nanosec=_NSEC,
       vals=st.lists(_F64, min_size=7, max_size=7))
def test_odometry_pose_reads_what_rclpy_deserializes(frame: str, child: str, sec: int,
                                                     nanosec: int, vals: list[float]) -> None:
    m = Odometry()
    m.header.frame_id, m.child_frame_id = frame, child
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    p = m.pose.pose
    (p.position.x, p.position.y, p.position.z,
     p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) = vals
    got = cdr.odometry_pose(serialize_message(m))
    assert got is not None
    assert all(_same(a, b) for a, b in zip(got[1:], vals, strict=True))


def test_readers_leave_other_encodings_and_short_buffers_to_rclpy() -> None:
    """Big endian, XCDR2 or truncated: None (the node deserializes those the ordinary way)."""
    m = Odometry()
    m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
    d = Detections()
    d.header.frame_id = 'base_link'
    d.objects = [DetectedObject(), DetectedObject()]
    odom = serialize_message(m)
    pose_end = 4 + 8 + 12 + 4 + 4 + 10 + 2 + 56   # header, two strings, padding, 7 doubles
    for buf, read, needed in ((odom, cdr.odometry_pose, pose_end),
                              (serialize_message(Twist()), cdr.twist_values, 52),
                              (serialize_message(d), cdr.detections_fields, None)):
        assert read(buf) is not None
        assert read(b'\x00\x00' + buf[2:]) is None      # CDR big endian
        assert read(b'\x00\x07' + buf[2:]) is None      # XCDR2 little endian
        assert read(buf[:needed or len(buf)]) is not None
        for n in range(0, (needed or len(buf)) - 1):
            assert read(buf[:n]) is None, (read, n)
    huge = bytearray(serialize_message(d))
    huge[28:32] = (10**6).to_bytes(4, 'little')   # object count (after 'base_link') past the end
    assert cdr.detections_fields(bytes(huge)) is None


@settings(max_examples=200, deadline=None)
@given(vals=st.lists(_F64, min_size=6, max_size=6))
def test_twist_both_ways(vals: list[float]) -> None:
    m = Twist()
    m.linear.x, m.linear.y, m.linear.z, m.angular.x, m.angular.y, m.angular.z = vals
    assert _equal(cdr.twist_cdr(vals), m)
    got = cdr.twist_values(serialize_message(m))
    assert got is not None and all(_same(a, b) for a, b in zip(got, vals, strict=True))


@settings(max_examples=300, deadline=None)
@given(frame=_NAMES, sec=_SEC, nanosec=_NSEC,
       pos=st.lists(st.integers(-2**63, 2**63 - 1), min_size=4, max_size=4),
       rates=st.lists(_F32, min_size=8, max_size=8), flags=st.lists(st.booleans(), min_size=4,
                                                                    max_size=4),
       crc=_U32, rec=_U32)
def test_stepper_state_is_what_rclpy_serializes(*, frame: str, sec: int, nanosec: int,
                                                pos: list[int], rates: list[float],
                                                flags: list[bool], crc: int, rec: int) -> None:
    m = StepperState()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    m.position_steps, m.rate_steps_per_s, m.commanded_steps_per_s = pos, rates[:4], rates[4:]
    m.link_up, m.enabled, m.estop, m.watchdog_tripped = flags
    m.crc_errors, m.reconnects = crc, rec
    link_up, enabled, estop, watchdog = flags
    assert _equal(cdr.stepper_state_cdr(
        sec, nanosec, frame, position_steps=pos, rate_steps_per_s=rates[:4],
        commanded_steps_per_s=rates[4:], link_up=link_up, enabled=enabled, estop=estop,
        watchdog_tripped=watchdog, crc_errors=crc, reconnects=rec), m)


@settings(max_examples=300, deadline=None)
@given(frame=_NAMES, sec=_SEC, nanosec=_NSEC, state=st.integers(0, 255), method=_NAMES,
       forces=st.lists(st.floats(allow_nan=False), min_size=9, max_size=9), dist=_F32,
       n=_U32, detail=_TEXT)
def test_planner_status_is_what_rclpy_serializes(*, frame: str, sec: int, nanosec: int,
                                                 state: int, method: str, forces: list[float],
                                                 dist: float, n: int, detail: str) -> None:
    m = PlannerStatus()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    m.state, m.method, m.distance_to_goal, m.obstacles_tracked, m.detail = \
        state, method, dist, n, detail
    for vec, (x, y, z) in zip((m.attractive, m.repulsive, m.total),
                              (forces[0:3], forces[3:6], forces[6:9]), strict=True):
        vec.x, vec.y, vec.z = x, y, z
    assert _equal(cdr.planner_status_cdr(
        sec, nanosec, frame, state=state, method=method, forces=forces, distance_to_goal=dist,
        obstacles_tracked=n, detail=detail), m)


_OBJECTS = st.lists(st.tuples(st.integers(0, 1), st.lists(st.floats(-1e6, 1e6), min_size=6,
                                                         max_size=6),
                              st.lists(_F32, min_size=3, max_size=3), st.booleans(),
                              st.integers(0, 3)), max_size=6)


@settings(max_examples=300, deadline=None)
@given(frame=_NAMES, sec=_SEC, nanosec=_NSEC, objects=_OBJECTS)
def test_detections_both_ways(frame: str, sec: int, nanosec: int,
                              objects: list[tuple[int, list[float], list[float], bool, int]]
                              ) -> None:
    m = Detections()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    fields = []
    for kind, xyz, (radius, confidence, area), truncated, fit in objects:
        o = DetectedObject(kind=kind, radius=radius, confidence=confidence, area_px=area,
                           truncated=truncated, fit=fit)
        o.position.x, o.position.y, o.position.z = xyz[:3]
        o.pixel.x, o.pixel.y, o.pixel.z = xyz[3:]
        m.objects.append(o)
        fields.append(cdr.DetectedObjectFields(kind, *xyz[:3], radius, confidence,
                                               tuple(xyz[3:]), area, truncated, fit))
    buf = serialize_message(m)
    assert _equal(cdr.detections_cdr(sec, nanosec, frame, fields), m)
    back = cdr.detections_fields(buf)
    assert back is not None
    assert (back.sec, back.nanosec, back.frame_id) == (sec, nanosec, frame)
    for got, o in zip(back.objects, m.objects, strict=True):
        assert (got.kind, got.x, got.y, got.z, got.truncated, got.fit) == \
            (o.kind, o.position.x, o.position.y, o.position.z, o.truncated, o.fit)
        assert got.pixel == (o.pixel.x, o.pixel.y, o.pixel.z)
        assert (got.radius, got.confidence, got.area_px) == (o.radius, o.confidence, o.area_px)


def _image_be(*, sec: int, nanosec: int, frame_id: str, height: int, width: int,
              encoding: str, is_bigendian: int, step: int, data: bytes) -> bytes:
    """A sensor_msgs/Image in big-endian CDR, written here field by field (rclpy writes LE)."""
    out = bytearray(b'\x00\x00\x00\x00')   # CDR_BE encapsulation

    def align4() -> None:
        out.extend(b'\x00' * (-(len(out) - 4) % 4))

    def u32(v: int) -> None:
        align4()
        out.extend((v & 0xFFFFFFFF).to_bytes(4, 'big'))

    def string(s: str) -> None:
        b = s.encode() + b'\x00'
        u32(len(b))
        out.extend(b)
    u32(sec)
    u32(nanosec)
    string(frame_id)
    u32(height)
    u32(width)
    string(encoding)
    out.append(is_bigendian)
    u32(step)
    u32(len(data))
    out.extend(data)
    return bytes(out)


_IMAGE = dict(sec=_SEC, nanosec=_NSEC, frame_id=_TEXT, height=st.integers(0, 64),
              width=st.integers(0, 64), encoding=_NAMES, is_bigendian=st.integers(0, 1),
              step=_U32, data=st.binary(max_size=300))


@settings(max_examples=300, deadline=None)
@given(**_IMAGE)
def test_image_fields_reads_what_rclpy_writes_and_big_endian_alike(
        *, sec: int, nanosec: int, frame_id: str, height: int, width: int, encoding: str,
        is_bigendian: int, step: int, data: bytes) -> None:
    """Every field at every string length (so every alignment), the pixels as a view."""
    msg = Image()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id, msg.encoding = frame_id, encoding
    msg.height, msg.width, msg.is_bigendian, msg.step = height, width, is_bigendian, step
    msg.data = data
    fields = dict(sec=sec, nanosec=nanosec, frame_id=frame_id, height=height, width=width,
                  encoding=encoding, is_bigendian=is_bigendian, step=step, data=data)
    want = tuple(fields.values())
    for buf in (serialize_message(msg), _image_be(**fields)):
        f = cdr.image_fields(buf)
        assert isinstance(f.data, memoryview)
        assert (*f[:8], bytes(f.data)) == want
        for cut in sorted({len(buf) - 1, len(buf) // 2, 3}):   # truncated: refused, not garbage
            if cut < len(buf) - len(data) or data:
                with pytest.raises(cdr.CdrError):
                    cdr.image_fields(buf[:cut])


def test_reader_reads_big_endian_only_where_allowed() -> None:
    be = _image_be(sec=7, nanosec=8, frame_id='cam', height=2, width=3, encoding='bgr8',
                   is_bigendian=0, step=9, data=b'\x01' * 18)
    with pytest.raises(cdr.CdrError):
        cdr.Reader(be)                         # little endian only by default
    r = cdr.Reader(be, big_endian_ok=True)
    assert (r.u32(), r.u32(), r.string()) == (7, 8, 'cam')
    with pytest.raises(cdr.CdrError):
        r.unpack(cdr.struct.Struct('<d'))      # unpack stays little endian: refused
