"""Conversions between ROS messages and the vision cores' types (no node, no spinning)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory
from apf_common.world import Pose2D
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image

from apf_msgs.msg import DetectedObject, Detections
from apf_vision import image_codec
from apf_vision.camera_model import CameraModelError, Intrinsics, load_camera_info_yaml
from apf_vision.detector import Detection


def intrinsics_from_msg(msg: CameraInfo) -> Intrinsics:
    """CameraInfo → Intrinsics (raises CameraModelError for unusable K, D or model)."""
    return Intrinsics(int(msg.width), int(msg.height), tuple(float(v) for v in msg.k),
                      tuple(float(v) for v in msg.d), str(msg.distortion_model))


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


def image_msg(img: np.ndarray, frame_id: str, stamp: Time) -> Image:
    """BGR array → sensor_msgs/Image (bgr8)."""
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


def detections_msg(dets: tuple[Detection, ...], frame_id: str, stamp: Time) -> Detections:
    """Core detections → apf_msgs/Detections."""
    out = Detections()
    out.header.stamp = stamp
    out.header.frame_id = frame_id
    for d in dets:
        o = DetectedObject()
        o.kind = DetectedObject.TARGET if d.colour == 0 else DetectedObject.OBSTACLE
        o.position.x, o.position.y, o.position.z = d.x_m, d.y_m, 0.0
        o.radius = d.radius_m
        o.confidence = d.confidence
        o.pixel.x, o.pixel.y, o.pixel.z = d.u_px, d.v_px, 0.0
        o.area_px = float(d.area_px)
        o.truncated = d.truncated
        out.objects.append(o)
    return out


def pose_from_odom(msg: Odometry) -> Pose2D:
    """Planar pose of base_link in odom from an Odometry message."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return Pose2D(float(p.x), float(p.y), yaw)


def resolve_url(url: str) -> Path:
    """``file:///abs``, ``package://pkg/rel`` or a plain path → a filesystem path."""
    if url.startswith('file://'):
        return Path(url[len('file://'):])
    if url.startswith('package://'):
        pkg, _, rel = url[len('package://'):].partition('/')
        return Path(get_package_share_directory(pkg)) / rel
    return Path(url)


def load_camera_info_url(url: str) -> Intrinsics:
    """Intrinsics from a camera_info_url (camera_calibration YAML)."""
    try:
        return load_camera_info_yaml(resolve_url(url))
    except LookupError as err:  # ament_index PackageNotFoundError
        raise CameraModelError(f'camera_info_url {url}: {err}') from None
