"""fake_camera_node: renders what the camera sees of a world file, from the robot's pose on /odom.

Publishes /camera/image_raw (bgr8) and /camera/camera_info (sensor-data QoS) at ``fps``, stamped
with the time of the odometry pose it rendered (the current time before any /odom arrives, when
the robot is drawn at the world's start pose). World pose = start ∘ odom (docs/CONTRACTS.md).
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

import cv2
import rclpy
from apf_common.world import Pose2D, WorldError, find_world, load_world
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image

from apf_vision import qos
from apf_vision.camera_model import CameraModel, CameraModelError, pinhole_from_fov
from apf_vision.diagnostics import OK, WARN, status_array
from apf_vision.node_params import MOUNTING_SPECS, Spec, declare, merged, mounting_from
from apf_vision.render import Renderer, RenderOptions
from apf_vision.ros_convert import camera_info_msg, image_msg, load_camera_info_url, pose_from_odom
from apf_vision.spin import spin_until_shutdown

SPECS = (
    Spec('world_file', '', 'World YAML (docs/CONTRACTS.md); empty = the package\'s '
         'share/apf_common/worlds/default.yaml'),
    Spec('fps', 15.0, 'Frame rate [1/s]', 0.5, 120.0),
    Spec('width', 640, 'Image width [px] (ignored when camera_info_url is set)', 16, 4096),
    Spec('height', 480, 'Image height [px] (ignored when camera_info_url is set)', 16, 4096),
    Spec('hfov_deg', 60.0, 'Horizontal field of view of the ideal pinhole [deg]', 10.0, 170.0),
    Spec('camera_info_url', '', 'camera_calibration YAML to use instead of width/height/hfov '
         '(file://, package:// or a path)'),
    *MOUNTING_SPECS,
    Spec('noise_sigma', 0.0, 'Gaussian image noise standard deviation [grey levels]', 0.0, 50.0),
    Spec('brightness', 1.0, 'Brightness multiplier on the world lighting', 0.1, 3.0),
    Spec('blur_ksize', 0, 'Gaussian blur kernel [px], odd; 0 = off', 0, 31),
    Spec('seed', 0, 'Seed of the image noise', 0, 2**31 - 1),
    Spec('frame_id', 'camera_optical', 'frame_id of the images', read_only=True),
    Spec('num_threads', 1, 'OpenCV threads (1 leaves the other cores to the stack)', 1, 16),
)


class FakeCameraNode(Node):
    """Renders the world file from the pose on /odom and publishes it as a camera would."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('fake_camera_node', **kwargs)
        declare(self, SPECS)
        cv2.setNumThreads(int(self.get_parameter('num_threads').value))
        self._renderer, self._start = self._build(merged(self, SPECS))
        self._frame_id = str(self.get_parameter('frame_id').value)
        self._odom_pose: Pose2D | None = None
        self._odom_stamp: Time | None = None
        self._pub_image = self.create_publisher(Image, 'camera/image_raw', qos.SENSOR)
        self._pub_info = self.create_publisher(CameraInfo, 'camera/camera_info', qos.SENSOR)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.ODOM)
        self._timer = self.create_timer(1.0 / float(self.get_parameter('fps').value), self._tick)
        self.create_timer(1.0, self._diagnose)
        self._frames = 0
        self._render_s = 0.0
        self._last_diag = (time.monotonic(), 0)
        self.add_on_set_parameters_callback(self._on_set)
        intr = self._renderer.model.intrinsics
        self.get_logger().info(
            f'rendering {intr.width}x{intr.height} at {self.get_parameter("fps").value} fps')

    def _build(self, v: dict[str, Any]) -> tuple[Renderer, Pose2D]:
        """Renderer from merged parameter values; raises WorldError/CameraModelError/ValueError."""
        path = str(v['world_file']) or str(find_world('default'))
        world = load_world(path)
        if v['camera_info_url']:
            intr = load_camera_info_url(str(v['camera_info_url']))
        else:
            intr = pinhole_from_fov(int(v['width']), int(v['height']),
                                    math.radians(float(v['hfov_deg'])))
        opts = RenderOptions(float(v['noise_sigma']), float(v['brightness']),
                             int(v['blur_ksize']), int(v['seed']))
        return Renderer(CameraModel(intr, mounting_from(v)), world, opts), world.start

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        try:
            renderer, start = self._build(merged(self, SPECS, params))
        except (WorldError, CameraModelError, ValueError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._renderer, self._start = renderer, start
        for p in params:
            if p.name == 'num_threads':
                cv2.setNumThreads(int(p.value))
            if p.name == 'fps':
                self._timer.cancel()
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(1.0 / float(p.value), self._tick)
        return SetParametersResult(successful=True)

    def _on_odom(self, msg: Odometry) -> None:
        pose = pose_from_odom(msg)
        if not all(math.isfinite(c) for c in (pose.x, pose.y, pose.yaw)):
            self.get_logger().warning('odom pose is not finite: ignored, keeping the last pose',
                                      throttle_duration_sec=2.0)
            return
        self._odom_pose = pose
        self._odom_stamp = msg.header.stamp

    def _tick(self) -> None:
        odom, stamp = self._odom_pose, self._odom_stamp
        pose = self._start if odom is None else self._start.compose(odom)
        if stamp is None:
            stamp = self.get_clock().now().to_msg()
        t0 = time.perf_counter()
        img = self._renderer.render(pose)
        self._render_s += time.perf_counter() - t0
        self._pub_image.publish(image_msg(img, self._frame_id, stamp))
        self._pub_info.publish(camera_info_msg(self._renderer.model.intrinsics, self._frame_id,
                                               stamp))
        self._frames += 1

    def _diagnose(self) -> None:
        now = time.monotonic()
        t_prev, n_prev = self._last_diag
        rate = (self._frames - n_prev) / max(1e-6, now - t_prev)
        self._last_diag = (now, self._frames)
        level = OK if self._odom_pose is not None else WARN
        msg = 'rendering from /odom' if self._odom_pose is not None else \
            'no /odom yet: rendering the start pose'
        self._pub_diag.publish(status_array(self, 'render', level, msg, {
            'frames': self._frames, 'rate_hz': f'{rate:.1f}',
            'render_ms_mean': f'{1e3 * self._render_s / max(1, self._frames):.2f}'}))


def main(args: list[str] | None = None) -> None:
    """Run the fake camera until shut down."""
    rclpy.init(args=args)
    try:
        node = FakeCameraNode()
    except (WorldError, CameraModelError, ValueError, LookupError) as err:
        # Start-up configuration error (bad world file, calibration or parameter): say what
        # is wrong, exit 1.
        rclpy.logging.get_logger('fake_camera_node').fatal(str(err))
        rclpy.try_shutdown()
        sys.exit(1)
    spin_until_shutdown(node)


if __name__ == '__main__':
    main()
