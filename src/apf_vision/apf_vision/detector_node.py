"""detector_node: camera images → red target and green obstacles on the floor, in base_link.

Subscribes /camera/image_raw (bgr8 or rgb8) and /camera/camera_info; publishes /apf/detections
(apf_msgs/Detections, frame ``base_frame_id``, the image's stamp) and /apf/debug_image. Frames are
processed in the image callback: the frame *is* the event, processing takes ~1-2 ms, and the
subscription keeps only the newest frame, so a slow moment drops frames instead of adding latency.
"""
from __future__ import annotations

import sys
import time
from typing import Any

import cv2
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image

from apf_msgs.msg import Detections
from apf_vision import qos
from apf_vision.camera_model import CameraModel, CameraModelError, Intrinsics
from apf_vision.debug_draw import draw_debug
from apf_vision.detector import Detector, DetectorParams
from apf_vision.diagnostics import ERROR, OK, WARN, status_array
from apf_vision.image_codec import ImageFormatError
from apf_vision.node_params import MOUNTING_SPECS, Spec, declare, merged, mounting_from
from apf_vision.ros_convert import (
    detections_msg,
    image_from_msg,
    image_msg,
    intrinsics_from_msg,
    load_camera_info_url,
)
from apf_vision.segmentation import HsvRange, SegmentationParams
from apf_vision.spin import spin_until_shutdown

SPECS = (
    Spec('red_hue_low_max', 10, 'Red, lower hue range 0..this (OpenCV hue 0..179)', 0, 179),
    Spec('red_hue_high_min', 168, 'Red, upper hue range this..179 (red wraps around 0)', 0, 179),
    Spec('red_sat_min', 110, 'Red, minimum saturation', 0, 255),
    Spec('red_val_min', 50, 'Red, minimum value (brightness)', 0, 255),
    Spec('green_hue_min', 40, 'Green, minimum hue', 0, 179),
    Spec('green_hue_max', 85, 'Green, maximum hue', 0, 179),
    Spec('green_sat_min', 90, 'Green, minimum saturation', 0, 255),
    Spec('green_val_min', 40, 'Green, minimum value (brightness)', 0, 255),
    Spec('open_ksize', 3, 'Morphological opening kernel [px] (removes specks), 0 = off', 0, 15),
    Spec('close_ksize', 3, 'Morphological closing kernel [px] (fills holes), 0 = off', 0, 15),
    Spec('min_area_px', 40, 'Smallest blob kept [px^2]', 1, 1000000),
    Spec('downscale', 4, 'Coarse pass on an image this many times smaller (1 = off)', 1, 4),
    Spec('min_radius_m', 0.01, 'Smallest plausible object radius [m]', 0.001, 2.0),
    Spec('max_radius_m', 0.5, 'Largest plausible object radius [m]', 0.001, 5.0),
    Spec('default_radius_m', 0.06, 'Radius assumed when it cannot be measured [m]', 0.001, 5.0),
    Spec('max_range_m', 6.0, 'Detections farther from base_link are dropped [m]', 0.1, 100.0),
    Spec('min_confidence', 0.1, 'Detections below this confidence are dropped', 0.0, 1.0),
    *MOUNTING_SPECS,
    Spec('camera_info_url', '', 'Calibration YAML used until /camera/camera_info arrives '
         '(file://, package:// or a path); empty = wait for the topic'),
    Spec('publish_debug_image', True, 'Publish /apf/debug_image (only while subscribed)'),
    Spec('base_frame_id', 'base_link', 'frame_id of the detections', read_only=True),
    Spec('num_threads', 1, 'OpenCV threads (1 leaves the other cores to the stack)', 1, 16),
)


def detector_params(v: dict[str, Any]) -> DetectorParams:
    """DetectorParams from merged parameter values (raises ValueError when inconsistent)."""
    seg = SegmentationParams(
        red=(HsvRange(0, int(v['red_hue_low_max']), int(v['red_sat_min']), 255,
                      int(v['red_val_min']), 255),
             HsvRange(int(v['red_hue_high_min']), 179, int(v['red_sat_min']), 255,
                      int(v['red_val_min']), 255)),
        green=(HsvRange(int(v['green_hue_min']), int(v['green_hue_max']),
                        int(v['green_sat_min']), 255, int(v['green_val_min']), 255),),
        open_ksize=int(v['open_ksize']), close_ksize=int(v['close_ksize']),
        min_area_px=int(v['min_area_px']), downscale=int(v['downscale']))
    return DetectorParams(seg, float(v['min_radius_m']), float(v['max_radius_m']),
                          float(v['default_radius_m']), float(v['max_range_m']),
                          float(v['min_confidence']))


class DetectorNode(Node):
    """HSV detector of the red target and green obstacles, metric on the floor."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('detector_node', **kwargs)
        declare(self, SPECS)
        v = merged(self, SPECS)
        self._params = detector_params(v)
        self._mounting = mounting_from(v)
        cv2_threads(int(v['num_threads']))
        self._intrinsics: Intrinsics | None = None
        self._detector: Detector | None = None
        if v['camera_info_url']:
            self._intrinsics = load_camera_info_url(str(v['camera_info_url']))
        self._frame_id = str(v['base_frame_id'])
        self._pub = self.create_publisher(Detections, 'apf/detections', qos.DETECTIONS)
        self._pub_debug = self.create_publisher(Image, 'apf/debug_image', qos.SENSOR)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self.create_subscription(Image, 'camera/image_raw', self._on_image, qos.SENSOR_LATEST)
        self.create_subscription(CameraInfo, 'camera/camera_info', self._on_info, qos.SENSOR)
        self.create_timer(1.0, self._diagnose)
        self.add_on_set_parameters_callback(self._on_set)
        self._frames = 0
        self._rejected = 0
        self._busy_s = 0.0
        self._last_problem = ''
        self._last_diag = (time.monotonic(), 0)

    # -- inputs ----------------------------------------------------------------------------
    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        v = merged(self, SPECS, params)
        try:
            new_params = detector_params(v)
            new_mount = mounting_from(v)
        except (ValueError, CameraModelError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._params, self._mounting = new_params, new_mount
        self._detector = None  # rebuilt with the new settings on the next frame
        cv2_threads(int(v['num_threads']))
        return SetParametersResult(successful=True)

    def _on_info(self, msg: CameraInfo) -> None:
        try:
            intr = intrinsics_from_msg(msg)
        except CameraModelError as err:
            self._problem(f'camera_info rejected: {err}')
            return
        if intr != self._intrinsics:
            self._intrinsics = intr
            self._detector = None

    def _problem(self, text: str) -> None:
        self._last_problem = text
        self.get_logger().warning(text, throttle_duration_sec=2.0)

    def _on_image(self, msg: Image) -> None:
        t0 = time.perf_counter()
        try:
            bgr = image_from_msg(msg)
        except ImageFormatError as err:
            self._rejected += 1
            self._problem(f'image rejected: {err}')
            return
        if self._intrinsics is None:
            self._rejected += 1
            self._problem('no camera_info yet (topic camera/camera_info or camera_info_url): '
                          'image dropped')
            return
        if self._detector is None:
            self._detector = Detector(CameraModel(self._intrinsics, self._mounting), self._params)
        try:
            frame = self._detector.detect(bgr)
        except ValueError as err:  # image size != camera_info size
            self._rejected += 1
            self._problem(f'image rejected: {err}')
            return
        self._pub.publish(detections_msg(frame.detections, self._frame_id, msg.header.stamp))
        if self.get_parameter('publish_debug_image').value and \
                self._pub_debug.get_subscription_count() > 0:
            self._pub_debug.publish(image_msg(draw_debug(bgr, frame), msg.header.frame_id,
                                              msg.header.stamp))
        self._frames += 1
        self._busy_s += time.perf_counter() - t0

    def _diagnose(self) -> None:
        now = time.monotonic()
        t_prev, n_prev = self._last_diag
        rate = (self._frames - n_prev) / max(1e-6, now - t_prev)
        self._last_diag = (now, self._frames)
        if self._intrinsics is None:
            level, text = ERROR, 'no camera_info'
        elif self._last_problem:
            level, text = WARN, self._last_problem
        else:
            level, text = OK, 'detecting'
        self._last_problem = ''
        self._pub_diag.publish(status_array(self, 'detector', level, text, {
            'frames': self._frames, 'rejected': self._rejected, 'rate_hz': f'{rate:.1f}',
            'ms_per_frame': f'{1e3 * self._busy_s / max(1, self._frames):.2f}'}))


def cv2_threads(n: int) -> None:
    """Limit OpenCV's worker threads (the stack shares few cores)."""
    cv2.setNumThreads(n)


def main(args: list[str] | None = None) -> None:
    """Run the detector until shut down."""
    rclpy.init(args=args)
    try:
        node = DetectorNode()
    except (CameraModelError, ValueError, LookupError) as err:
        # Start-up configuration error (bad calibration or parameter): say what is wrong, exit 1.
        rclpy.logging.get_logger('detector_node').fatal(str(err))
        rclpy.try_shutdown()
        sys.exit(1)
    spin_until_shutdown(node)


if __name__ == '__main__':
    main()
