"""detector_node: camera images → red target and green obstacles on the floor, in base_link.

Subscribes camera/image_raw (bgr8 or rgb8) and camera/camera_info; publishes apf/detections
(apf_msgs/Detections, frame ``base_frame_id``, the image's stamp) and apf/debug_image (only while
subscribed, at most ``debug_image_max_rate_hz``). Frames are processed in the image callback: the
frame *is* the event, processing takes ~1-2 ms, and the subscription keeps only the newest frame,
so a slow moment drops frames instead of adding latency.

Hostile input: an image or camera_info the cores refuse is dropped with the reason (log,
rate-limited, and WARN/ERROR on /diagnostics); a refused camera_info leaves the last good camera
model in use; any other exception in a callback is caught at the node boundary
(:class:`apf_common.node.CallbackGuard`), counted on /diagnostics, and the node goes on. Nothing
is published for a frame that was not fully processed.
"""
from __future__ import annotations

import time
from typing import Any

import cv2
from apf_common.node import CallbackGuard, ParamBinding, main_for
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image

from apf_common import cdr
from apf_msgs.msg import Detections
from apf_vision import image_codec, qos
from apf_vision.alloc import keep_large_buffers
from apf_vision.camera_model import (
    CameraModel,
    CameraModelError,
    Intrinsics,
    load_camera_info_url,
)
from apf_vision.debug_draw import draw_debug
from apf_vision.detector import Detector, ImageError
from apf_vision.diagnostics import ERROR, OK, WARN, status_array
from apf_vision.image_codec import ImageFormatError
from apf_vision.node_params import DetectorNodeParams
from apf_vision.ros_convert import (
    camera_info_key,
    detections_cdr,
    image_from_msg,
    image_msg,
    intrinsics_from_msg,
)
from apf_vision.stats import Window

LOG_PERIOD_S = 2.0  # the same kind of problem is logged at most this often [s]


class DetectorNode(Node):
    """HSV detector of the red target and green obstacles, metric on the floor."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault('allow_undeclared_parameters', True)
        super().__init__('detector_node', **kwargs)
        keep_large_buffers()  # images: reuse 0.9 MB buffers instead of page-faulting new ones
        self._guard = CallbackGuard(self, log_period_s=LOG_PERIOD_S)
        self._binding = ParamBinding(self, DetectorNodeParams, self._on_params)
        p = self._binding.values
        cv2.setNumThreads(p.num_threads)
        self._intrinsics: Intrinsics | None = (
            load_camera_info_url(p.camera_info_url) if p.camera_info_url else None)
        self._info_key: tuple[object, ...] | None = None
        self._info_problem = ''  # why the newest camera_info was refused ('' = it was not)
        self._detector: Detector | None = None
        self._pub = self.create_publisher(Detections, 'apf/detections', qos.DETECTIONS)
        self._pub_debug = self.create_publisher(Image, 'apf/debug_image', qos.SENSOR)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        # Both as serialized CDR (apf_common.cdr): the pixels are read as a view of the
        # buffer, and a camera_info the same as the last one (all but its stamp) is not
        # converted at all.
        self.create_subscription(Image, 'camera/image_raw',
                                 self._guard.wrap('image', self._on_image_raw),
                                 qos.SENSOR_LATEST, raw=True)
        self.create_subscription(CameraInfo, 'camera/camera_info',
                                 self._guard.wrap('camera_info', self._on_info_raw), qos.SENSOR,
                                 raw=True)
        self._info_raw: bytes = b''
        self.create_timer(1.0, self._guard.wrap('diagnostics', self._diagnose))
        self._frames = 0
        self._rejected = 0
        self._clipped_frames = 0
        self._busy_s = 0.0
        self._problems: dict[str, str] = {}  # kind → newest text, since the last diagnostics
        self._last_log: dict[str, float] = {}
        self._last_debug = -1e9
        self._errors_seen = 0
        self._latency = Window()  # frame stamp → detections published [ms]
        self._callback = Window()  # image callback start → detections published [ms]
        self._last_diag = (time.monotonic(), 0)

    # -- parameters ------------------------------------------------------------------------
    def _on_params(self, old: DetectorNodeParams, new: DetectorNodeParams) -> None:
        self._detector = None  # rebuilt with the new settings on the next frame
        if new.num_threads != old.num_threads:
            cv2.setNumThreads(new.num_threads)
        if new.camera_info_url != old.camera_info_url and new.camera_info_url:
            self._intrinsics = load_camera_info_url(new.camera_info_url)  # validated already
            self._info_key = None  # the topic's next camera_info applies again

    # -- inputs ----------------------------------------------------------------------------
    def _problem(self, kind: str, text: str) -> None:
        """Remember ``text`` for /diagnostics; log it at most every LOG_PERIOD_S per kind."""
        self._problems[kind] = text
        now = time.monotonic()
        if now - self._last_log.get(kind, -1e9) >= LOG_PERIOD_S:
            self._last_log[kind] = now
            self.get_logger().warning(text)

    def _on_info_raw(self, buf: bytes) -> None:
        body = buf[12:] if buf[:2] == cdr.CDR_LE else buf   # all but the encapsulation + stamp
        if body == self._info_raw:
            return
        self._info_raw = body
        self._on_info(deserialize_message(buf, CameraInfo))

    def _on_info(self, msg: CameraInfo) -> None:
        key = camera_info_key(msg)
        if key == self._info_key:
            return  # the same camera as the last one (accepted or refused): nothing to do
        self._info_key = key
        try:
            intr = intrinsics_from_msg(msg)
        except (CameraModelError, ValueError, TypeError, OverflowError) as err:
            keep = ('keeping the last good camera model' if self._intrinsics is not None
                    else 'no camera model yet: images are dropped')
            self._info_problem = f'camera_info refused: {err} ({keep})'
            self._problem('camera_info', self._info_problem)
            return
        self._info_problem = ''
        if intr != self._intrinsics:
            self._intrinsics = intr
            self._detector = None

    def _reject(self, text: str) -> None:
        self._rejected += 1
        self._problem('image', f'image rejected: {text}')

    def _on_image_raw(self, buf: bytes) -> None:
        t0 = time.perf_counter()
        try:
            f = cdr.image_fields(buf)
        except cdr.CdrError as err:
            self._reject(f'not a serialized sensor_msgs/Image: {err}')
            return
        try:
            bgr = image_codec.decode(f.encoding, f.width, f.height, f.step, f.data)
        except ImageFormatError as err:
            self._reject(str(err))
            return
        self._detect(t0, bgr, f.frame_id, f.sec, f.nanosec)

    def _on_image(self, msg: Image) -> None:
        t0 = time.perf_counter()
        try:
            bgr = image_from_msg(msg)
        except ImageFormatError as err:
            self._reject(str(err))
            return
        self._detect(t0, bgr, msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec)

    def _detect(self, t0: float, bgr: Any, frame_id: str, sec: int, nanosec: int) -> None:
        if self._intrinsics is None:
            self._reject(self._info_problem or 'no camera_info yet (topic camera/camera_info or '
                         'camera_info_url): image dropped')
            return
        p = self._binding.values
        if self._detector is None:
            self._detector = Detector(CameraModel(self._intrinsics, p.mounting()),
                                      p.detector_params())
        try:
            frame = self._detector.detect(bgr)
        except ImageError as err:  # image size != camera_info size
            self._reject(str(err))
            return
        if frame.clipped:
            self._clipped_frames += 1
            self._problem('clipped', f'{frame.clipped} blobs beyond max_objects '
                          f'({p.max_objects}) left out (the largest are kept)')
        self._pub.publish(detections_cdr(frame.detections, p.base_frame_id, sec, nanosec))
        now_ns = self.get_clock().now().nanoseconds
        self._latency.add(1e-6 * (now_ns - (sec * 1_000_000_000 + nanosec)))
        busy = time.perf_counter() - t0
        self._callback.add(1e3 * busy)
        self._frames += 1
        self._busy_s += busy
        if p.publish_debug_image and self._pub_debug.get_subscription_count() > 0:
            mono = time.monotonic()
            if mono - self._last_debug >= 1.0 / p.debug_image_max_rate_hz:
                self._last_debug = mono
                self._pub_debug.publish(image_msg(draw_debug(bgr, frame), frame_id,
                                                  Time(sec=sec, nanosec=nanosec)))

    # -- diagnostics -----------------------------------------------------------------------
    def _diagnose(self) -> None:
        now = time.monotonic()
        t_prev, n_prev = self._last_diag
        rate = (self._frames - n_prev) / max(1e-6, now - t_prev)
        self._last_diag = (now, self._frames)
        errors = self._guard.total
        if errors > self._errors_seen:
            self._problems['exception'] = (f'{errors - self._errors_seen} callback exception(s) '
                                           f'caught: {self._guard.last_error}')
            self._errors_seen = errors
        if self._intrinsics is None:
            level = ERROR
            text = self._info_problem or 'no camera_info'
        elif self._problems:
            level, text = WARN, '; '.join(self._problems.values())
        else:
            level, text = OK, 'detecting'
        self._problems = {}
        lat, cb = self._latency.take(), self._callback.take()
        self._pub_diag.publish(status_array(self, 'detector', level, text[:500], {
            'frames': self._frames, 'rejected': self._rejected, 'rate_hz': f'{rate:.1f}',
            'ms_per_frame': f'{1e3 * self._busy_s / max(1, self._frames):.2f}',
            'callback_ms_p50': f'{cb.p50:.2f}', 'callback_ms_p99': f'{cb.p99:.2f}',
            'stamp_to_publish_ms_p50': f'{lat.p50:.2f}',
            'stamp_to_publish_ms_p99': f'{lat.p99:.2f}',
            'clipped_frames': self._clipped_frames, 'callback_errors': errors,
            **self._guard.cpu_report(),   # work (callbacks) vs the process's CPU
            'camera_model': 'none' if self._intrinsics is None else
            f'{self._intrinsics.width}x{self._intrinsics.height} fx={self._intrinsics.k[0]:.1f}'}))


# The EventsExecutor: the Python executor's per-wake overhead was a third of the CPU here.
main = main_for(DetectorNode, 'detector_node', events_executor=True)


if __name__ == '__main__':
    main(None)
