"""camera_node: an OpenCV camera (index, device path or video file) as ROS image topics.

A lifecycle node (it owns hardware): configure → activate starts capturing, deactivate releases
the camera.

Publishes /camera/image_raw (bgr8) and /camera/camera_info with sensor-data QoS, stamped with the
time the frame was read. When the camera fails (unplugged, end of a file) it releases it, reports
WARN on /diagnostics and tries to reopen every ``reopen_period_s``; the node stays up.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.timer import Timer
from sensor_msgs.msg import CameraInfo, Image

from apf_vision import qos
from apf_vision.camera_model import CameraModelError, Intrinsics, pinhole_from_fov
from apf_vision.capture import FrameSource, OpenCvSource
from apf_vision.diagnostics import ERROR, OK, WARN, status_array
from apf_vision.node_params import Spec, declare, merged
from apf_vision.ros_convert import camera_info_msg, image_msg, load_camera_info_url
from apf_vision.spin import spin_until_shutdown

SPECS = (
    Spec('device', '0', 'Camera index ("0"), device path (/dev/video2) or video file',
         read_only=True),
    Spec('width', 640, 'Requested frame width [px]', 16, 4096, read_only=True),
    Spec('height', 480, 'Requested frame height [px]', 16, 4096, read_only=True),
    Spec('fps', 30.0, 'Requested and published frame rate [1/s]', 0.5, 240.0, read_only=True),
    Spec('frame_id', 'camera_optical', 'frame_id of the images', read_only=True),
    Spec('camera_info_url', '', 'camera_calibration YAML (file://, package:// or a path); '
         'empty = an uncalibrated pinhole with default_hfov_deg'),
    Spec('default_hfov_deg', 60.0, 'Horizontal FOV assumed without calibration [deg]', 10.0,
         170.0),
    Spec('reopen_period_s', 1.0, 'Wait between attempts to reopen a failed camera [s]', 0.05,
         60.0),
    Spec('autostart', True, 'Configure and activate at start-up (false: wait for a lifecycle '
         'manager)', read_only=True),
)


class CameraNode(LifecycleNode):
    """Reads frames from a FrameSource and publishes them with their camera_info.

    Lifecycle: configure loads the calibration and creates the publishers, activate opens the
    camera and starts capturing, deactivate stops and releases it, cleanup drops the publishers.
    ``main()`` configures and activates at start-up unless ``autostart`` is false (then a
    lifecycle manager drives the transitions). /diagnostics is published in every state.
    """

    def __init__(self, source: FrameSource | None = None, **kwargs: Any) -> None:
        super().__init__('camera_node', **kwargs)
        declare(self, SPECS)
        self._given_source = source
        self._frame_id = str(self.get_parameter('frame_id').value)
        self._source: FrameSource | None = None
        self._calibration: Intrinsics | None = None
        self._info_for_size: Intrinsics | None = None
        self._pub_image: Publisher | None = None
        self._pub_info: Publisher | None = None
        self._capture: Timer | None = None
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self._open = False
        self._state = 'unconfigured'
        self._next_open = time.monotonic()
        self._frames = 0
        self._reconnects = 0
        self._failures = 0
        self._last_diag = (time.monotonic(), 0)
        self.add_on_set_parameters_callback(self._on_set)
        self.create_timer(1.0, self._diagnose)

    # -- lifecycle -------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the calibration, create the source and the (lifecycle) publishers."""
        v = merged(self, SPECS)
        try:
            self._calibration = self._load_calibration(v)
        except (CameraModelError, LookupError) as err:
            self.get_logger().error(f'configure failed: {err}')
            return TransitionCallbackReturn.FAILURE
        self._frame_id = str(v['frame_id'])
        self._source = self._given_source or OpenCvSource(str(v['device']), int(v['width']),
                                                          int(v['height']), float(v['fps']))
        self._pub_image = self.create_lifecycle_publisher(Image, 'camera/image_raw', qos.SENSOR)
        self._pub_info = self.create_lifecycle_publisher(CameraInfo, 'camera/camera_info',
                                                         qos.SENSOR)
        self._state = 'inactive'
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the camera (or keep retrying) and start capturing."""
        assert self._source is not None
        self._open = self._source.open()
        self._next_open = time.monotonic()
        if not self._open:
            self.get_logger().warning(
                f'cannot open camera {self.get_parameter("device").value!r}: will retry')
        self._capture = self.create_timer(1.0 / float(self.get_parameter('fps').value),
                                          self._tick)
        self._state = 'active'
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop capturing and release the camera."""
        self._stop_capture()
        self._state = 'inactive'
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the publishers and the source."""
        self._stop_capture()
        for pub in (self._pub_image, self._pub_info):
            if pub is not None:
                self.destroy_publisher(pub)
        self._pub_image = self._pub_info = None
        self._source = None
        self._state = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Release the camera."""
        self._stop_capture()
        self._state = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def _stop_capture(self) -> None:
        if self._capture is not None:
            self.destroy_timer(self._capture)
            self._capture = None
        if self._source is not None:
            self._source.close()
        self._open = False

    def _load_calibration(self, v: dict[str, Any]) -> Intrinsics | None:
        if not v['camera_info_url']:
            return None
        return load_camera_info_url(str(v['camera_info_url']))

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        v = merged(self, SPECS, params)
        try:
            self._calibration = self._load_calibration(v)
        except (CameraModelError, LookupError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._info_for_size = None
        return SetParametersResult(successful=True)

    def _intrinsics(self, width: int, height: int) -> Intrinsics:
        """Calibration for this frame size (scaled if the camera picked another mode)."""
        cached = self._info_for_size
        if cached is not None and (cached.width, cached.height) == (width, height):
            return cached
        cal = self._calibration
        if cal is None:
            self.get_logger().warning('no camera_info_url: publishing an uncalibrated pinhole '
                                      'camera_info; calibrate for metric accuracy')
            intr = pinhole_from_fov(width, height,
                                    math.radians(float(self.get_parameter('default_hfov_deg')
                                                       .value)))
        elif (cal.width, cal.height) != (width, height):
            self.get_logger().warning(f'calibration is {cal.width}x{cal.height}, frames are '
                                      f'{width}x{height}: scaling K')
            intr = cal.scaled(width, height)
        else:
            intr = cal
        self._info_for_size = intr
        return intr

    def _tick(self) -> None:
        if self._source is None or self._pub_image is None or self._pub_info is None:
            return
        now = time.monotonic()
        if not self._open:
            if now < self._next_open:
                return
            self._open = self._source.open()
            self._next_open = now + float(self.get_parameter('reopen_period_s').value)
            if not self._open:
                return
            self._reconnects += 1
            self.get_logger().info('camera reopened')
        frame = self._source.read()
        stamp = self.get_clock().now().to_msg()
        if frame is None:
            self._failures += 1
            self._open = False
            self._source.close()
            self._next_open = now + float(self.get_parameter('reopen_period_s').value)
            self.get_logger().warning('camera read failed (unplugged?): reopening',
                                      throttle_duration_sec=2.0)
            return
        h, w = frame.shape[:2]
        self._pub_image.publish(image_msg(frame, self._frame_id, stamp))
        self._pub_info.publish(camera_info_msg(self._intrinsics(w, h), self._frame_id, stamp))
        self._frames += 1

    def _diagnose(self) -> None:
        now = time.monotonic()
        t_prev, n_prev = self._last_diag
        rate = (self._frames - n_prev) / max(1e-6, now - t_prev)
        self._last_diag = (now, self._frames)
        if self._state != 'active':
            level, text = OK, f'{self._state} (lifecycle): not capturing'
        elif not self._open:
            level, text = (ERROR, 'camera not open') if self._frames == 0 else \
                (WARN, 'camera lost: reopening')
        else:
            level, text = OK, 'streaming'
        self._pub_diag.publish(status_array(self, 'capture', level, text, {
            'frames': self._frames, 'rate_hz': f'{rate:.1f}', 'reconnects': self._reconnects,
            'read_failures': self._failures,
            'calibrated': self._calibration is not None}))

    def destroy_node(self) -> None:
        """Release the camera with the node."""
        self._stop_capture()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run the camera driver until shut down (configured and activated unless autostart:=false)."""
    rclpy.init(args=args)
    node = CameraNode()
    if node.get_parameter('autostart').value:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            # Start-up configuration error (bad calibration): the reason is logged; exit 1.
            node.get_logger().fatal('cannot configure: see the error above')
            node.destroy_node()
            rclpy.try_shutdown()
            sys.exit(1)
        node.trigger_activate()
    spin_until_shutdown(node)


if __name__ == '__main__':
    main()
