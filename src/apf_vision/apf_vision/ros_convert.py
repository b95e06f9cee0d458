"""Conversions between ROS messages and the vision cores' types (no node, no spinning).

Images cross here without Python-level copies: :func:`image_from_msg` is a numpy view of the
message's buffer, and :class:`ImageMsgBuffer` renders into a buffer that becomes the message's
``data`` by reference (assigning bytes or a numpy array would copy 0.9 MB per frame, a
``memoryview`` even goes element by element: 29 ms for 640×480).
"""
from __future__ import annotations

import array
import math

import numpy as np
from apf_common.geometry import Pose2D
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image

from apf_common import cdr
from apf_msgs.msg import DetectedObject
from apf_vision import image_codec
from apf_vision.camera_model import Intrinsics
from apf_vision.detector import Detection, Fit


def intrinsics_from_msg(msg: CameraInfo) -> Intrinsics:
    """CameraInfo → Intrinsics (raises CameraModelError for unusable K, D, size or model)."""
    return Intrinsics(int(msg.width), int(msg.height), tuple(float(v) for v in msg.k),
                      tuple(float(v) for v in msg.d), str(msg.distortion_model))


def camera_info_key(msg: CameraInfo) -> tuple[object, ...]:
    """What makes two CameraInfo messages describe the same camera (cheap to compare)."""
    return (msg.width, msg.height, msg.distortion_model, np.asarray(msg.k).tobytes(),
            np.asarray(msg.d, dtype=np.float64).tobytes())


def camera_info_msg(intr: Intrinsics, frame_id: str, stamp: Time) -> CameraInfo:
    """Intrinsics → CameraInfo (R = identity, P = [K | 0])."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = intr.width, intr.height
    msg.distortion_model = intr.distortion_model or 'plumb_bob'
    msg.d = [float(v) for v in (intr.d or (0.0,) * 5)]
    msg.k = [float(v) for v in intr.k]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    k = intr.k
    msg.p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


class ImageMsgBuffer:
    """One bgr8 Image message whose pixel buffer is rendered into in place and reused.

    ``pixels`` is an H×W×3 numpy view of the message's ``data`` (an ``array('B')`` that the
    message holds by reference: it is built with ``check_fields``, whose setter keeps an
    ``array('B')`` as is). Write the frame into ``pixels``, then publish :meth:`message`;
    rclpy copies the buffer into the C message during ``publish``, so the next frame may
    overwrite it afterwards.
    """

    def __init__(self, width: int, height: int, frame_id: str) -> None:
        self.width, self.height = width, height
        self._data = array.array('B', bytes(width * height * 3))
        self.pixels = np.frombuffer(self._data, dtype=np.uint8).reshape(height, width, 3)
        msg = Image(check_fields=True)
        msg.header.frame_id = frame_id
        msg.height, msg.width, msg.encoding, msg.is_bigendian = height, width, 'bgr8', 0
        msg.step = width * 3
        msg.data = self._data
        self._msg = msg

    def message(self, stamp: Time) -> Image:
        """The message with ``stamp``, holding the current ``pixels``."""
        self._msg.header.stamp = stamp
        return self._msg


def image_msg(img: np.ndarray, frame_id: str, stamp: Time) -> Image:
    """BGR array → a new sensor_msgs/Image (bgr8); for a stream use :class:`ImageMsgBuffer`."""
    enc, w, h, step, data = image_codec.encode_bgr(img)
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step = h, w, enc, 0, step
    msg.data = data
    return msg


def image_from_msg(msg: Image) -> np.ndarray:
    """sensor_msgs/Image (bgr8 or rgb8) → BGR array; raises image_codec.ImageFormatError."""
    return image_codec.decode(msg.encoding, int(msg.width), int(msg.height), int(msg.step),
                              memoryview(msg.data))


_FIT = {Fit.FULL: DetectedObject.FIT_FULL, Fit.ONE_SIDE: DetectedObject.FIT_ONE_SIDE,
        Fit.EDGES: DetectedObject.FIT_EDGES, Fit.RADIUS_PRIOR: DetectedObject.FIT_BASE_POINT}


def detections_cdr(dets: tuple[Detection, ...], frame_id: str, sec: int, nanosec: int) -> bytes:
    """Core detections → a serialized apf_msgs/Detections; an invalid detection is left out.

    (The detector drops them already; this is the last line before the wire: a NaN, infinite or
    non-positive radius or position must never be published.) Written as CDR bytes
    (:mod:`apf_common.cdr`), which ``Publisher.publish`` sends as they are.
    """
    return cdr.detections_cdr(sec, nanosec, frame_id, [
        cdr.DetectedObjectFields(
            DetectedObject.TARGET if d.colour == 0 else DetectedObject.OBSTACLE,
            d.x_m, d.y_m, 0.0, d.radius_m, d.confidence, (d.u_px, d.v_px, 0.0),
            float(d.area_px), bool(d.truncated), _FIT[d.fit])
        for d in dets if d.is_valid()])


def pose_from_odom(msg: Odometry) -> Pose2D:
    """Planar pose of base_link in odom from an Odometry message."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return Pose2D(float(p.x), float(p.y), yaw)
