"""camera_node: an OpenCV camera (index, device path or video file) as ROS image topics.

A lifecycle node (it owns hardware): configure loads the calibration, activate opens the camera
and starts capturing, deactivate releases the camera.

Publishes camera/image_raw (bgr8) and camera/camera_info with sensor-data QoS, stamped when the
frame was grabbed from the device (before it is decoded). When the camera fails (unplugged, end
of a file) it releases it, reports WARN on /diagnostics and tries to reopen every
``reopen_period_s``; the node stays up. With ``autostart`` (the default) ``main()`` configures
and activates it: a calibration that cannot be used exits with EXIT_CONFIG (2), a camera that
cannot be opened at all with EXIT_FAILURE (1).
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from apf_common.node import CallbackGuard, ConfigError, ParamBinding, StartupError, main_for
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.timer import Timer
from sensor_msgs.msg import CameraInfo, Image

from apf_vision import qos
from apf_vision.camera_model import (
    CameraModelError,
    Intrinsics,
    load_camera_info_url,
    pinhole_from_fov,
)
from apf_vision.capture import FrameSource, OpenCvSource
from apf_vision.diagnostics import ERROR, OK, WARN, status_array
from apf_vision.node_params import CameraNodeParams
from apf_vision.ros_convert import ImageMsgBuffer, camera_info_msg


class CameraNode(LifecycleNode):
    """Reads frames from a FrameSource and publishes them with their camera_info.

    Lifecycle: configure loads the calibration and creates the publishers, activate opens the
    camera and starts capturing, deactivate stops and releases it, cleanup drops the publishers.
    ``main()`` configures and activates at start-up unless ``autostart`` is false (then a
    lifecycle manager drives the transitions). /diagnostics is published in every state.
    """

    def __init__(self, source: FrameSource | None = None, **kwargs: Any) -> None:
        kwargs.setdefault('allow_undeclared_parameters', True)
        super().__init__('camera_node', **kwargs)
        self._guard = CallbackGuard(self)
        self._binding = ParamBinding(self, CameraNodeParams, self._on_params)
        self._given_source = source
        self._frame_id = self._binding.values.frame_id
        self._source: FrameSource | None = None
        self._calibration: Intrinsics | None = None
        self._info_for_size: Intrinsics | None = None
        self._info_msg: CameraInfo | None = None
        self._buffer: ImageMsgBuffer | None = None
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
        self.configure_error = ''  # why the last configure failed
        # The calibration is a file: a set request for a new one is checked by loading it.
        self.add_on_set_parameters_callback(self._check_calibration)
        self.create_timer(1.0, self._guard.wrap('diagnostics', self._diagnose))

    @property
    def params(self) -> CameraNodeParams:
        """The current parameter values."""
        return self._binding.values

    @property
    def camera_open(self) -> bool:
        """True while frames can be read from the camera."""
        return self._open

    def startup(self) -> None:
        """Configure and activate, unless ``autostart`` is false (then a lifecycle manager does).

        :func:`apf_common.node.run_nodes` calls it once the node is in the executor.

        Raises:
            ConfigError: the calibration cannot be used (exit code EXIT_CONFIG).
            StartupError: the camera cannot be opened at all (exit code EXIT_FAILURE).
        """
        if not self.params.autostart:
            return
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise ConfigError(f'cannot configure camera_node: '
                              f'{self.configure_error or "see the error above"}')
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS or not self._open:
            raise StartupError(f'cannot open camera {self.params.device!r}: check the device '
                               'parameter, the cable and the permissions (or start with '
                               'autostart:=false and let a lifecycle manager retry)')

    # -- lifecycle -------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the calibration, create the source and the (lifecycle) publishers."""
        p = self._binding.values
        try:
            self._calibration = self._load_calibration(p.camera_info_url)
        except CameraModelError as err:
            self.configure_error = str(err)
            self.get_logger().error(f'configure failed: {err}')
            return TransitionCallbackReturn.FAILURE
        self.configure_error = ''
        self._frame_id = p.frame_id
        self._source = self._given_source or OpenCvSource(p.device, p.width, p.height, p.fps)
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
                f'cannot open camera {self._binding.values.device!r}: will retry')
        self._capture = self.create_timer(1.0 / self._binding.values.fps,
                                          self._guard.wrap('capture', self._tick))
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

    @staticmethod
    def _load_calibration(url: str) -> Intrinsics | None:
        return load_camera_info_url(url) if url else None

    def _check_calibration(self, params: list[Parameter]) -> SetParametersResult:
        for prm in params:
            if prm.name == 'camera_info_url' and isinstance(prm.value, str):
                try:
                    self._load_calibration(prm.value)
                except CameraModelError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _on_params(self, old: CameraNodeParams, new: CameraNodeParams) -> None:
        if new.camera_info_url != old.camera_info_url and self._state != 'unconfigured':
            self._calibration = self._load_calibration(new.camera_info_url)
        self._info_for_size = None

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
                                    math.radians(self._binding.values.default_hfov_deg))
        elif (cal.width, cal.height) != (width, height):
            self.get_logger().warning(f'calibration is {cal.width}x{cal.height}, frames are '
                                      f'{width}x{height}: scaling K')
            intr = cal.scaled(width, height)
        else:
            intr = cal
        self._info_for_size = intr
        self._info_msg = None
        return intr

    def _tick(self) -> None:
        if self._source is None or self._pub_image is None or self._pub_info is None:
            return
        now = time.monotonic()
        reopen_s = self._binding.values.reopen_period_s
        if not self._open:
            if now < self._next_open:
                return
            self._open = self._source.open()
            self._next_open = now + reopen_s
            if not self._open:
                return
            self._reconnects += 1
            self.get_logger().info('camera reopened')
        grabbed = self._source.grab()
        stamp = self.get_clock().now().to_msg()  # at capture: before the frame is decoded
        frame = self._source.retrieve() if grabbed else None
        if frame is None or frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            self._failures += 1
            self._open = False
            self._source.close()
            self._next_open = now + reopen_s
            self.get_logger().warning('camera read failed (unplugged?): reopening',
                                      throttle_duration_sec=2.0)
            return
        h, w = frame.shape[:2]
        intr = self._intrinsics(w, h)
        if self._buffer is None or (self._buffer.width, self._buffer.height) != (w, h):
            self._buffer = ImageMsgBuffer(w, h, self._frame_id)
        np.copyto(self._buffer.pixels, frame)
        self._pub_image.publish(self._buffer.message(stamp))
        if self._info_msg is None:
            self._info_msg = camera_info_msg(intr, self._frame_id, stamp)
        self._info_msg.header.stamp = stamp
        self._pub_info.publish(self._info_msg)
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
        if self._guard.total:
            level = max(level, WARN)
            text += f'; callback exceptions: {self._guard.last_error}'
        self._pub_diag.publish(status_array(self, 'capture', level, text, {
            'frames': self._frames, 'rate_hz': f'{rate:.1f}', 'reconnects': self._reconnects,
            'read_failures': self._failures, 'callback_errors': self._guard.total,
            'calibrated': self._calibration is not None}))

    def destroy_node(self) -> None:
        """Release the camera with the node."""
        self._stop_capture()
        super().destroy_node()


main = main_for(CameraNode, 'camera_node', events_executor=True)


if __name__ == '__main__':
    main(None)
