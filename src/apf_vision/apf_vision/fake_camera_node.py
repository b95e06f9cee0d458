"""fake_camera_node: renders what the camera sees of a world file, from the robot's pose on /odom.

At ``fps`` it takes a frame: the stamp is the instant the frame shows, the robot is drawn at its
odometry pose at that instant and moving objects of the world file at their position then. The
instant is the capture time (the node's clock), unless /odom is late: the pose is extrapolated at
most ``odom_extrapolation_max_s`` (80 ms: two 25 Hz odometry periods) past the newest /odom, so on a
loaded computer the frame shows, and is stamped, newest + that bound (:func:`capture_time`; never a
pose guessed further ahead under a fresh stamp, which made static obstacles seem to move while the
robot turned). After ``odom_stale_s`` without /odom the base stands (its watchdog stopped it) and
frames show the capture time again; before any /odom, the start pose. World pose = start ∘ odom
(docs/CONTRACTS.md). World time 0 is ``world_start_s``, or the stamp of the first /odom (until then
the world stands still).

Rendered ahead (``render_ahead_max_s``): a tick renders the instant about one render time
later, waits for that instant if it finished early, and publishes then, so a frame is never
delivered before the instant its stamp says it shows, and the render time is not added to the
latency a real camera's exposure would not have (an ideal camera: exposure at the stamp,
delivery at once; a real camera adds its own readout and transfer).

Publishes camera/image_raw (bgr8) and camera/camera_info (sensor-data QoS): a frame nobody
subscribes to is neither rendered nor sent. The image is rendered into the message's own buffer
(no per-frame copies in Python).
"""
from __future__ import annotations

import math
import time
from typing import Any

import cv2
from apf_common.geometry import Pose2D
from apf_common.node import CallbackGuard, ParamBinding, main_for
from apf_common.pose_history import PoseHistory
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, Image

from apf_vision import qos
from apf_vision.camera_model import CameraModel
from apf_vision.diagnostics import OK, WARN, status_array
from apf_vision.node_params import FakeCameraParams
from apf_vision.render import Renderer
from apf_vision.ros_convert import ImageMsgBuffer, camera_info_msg, pose_from_odom


def capture_time(now_s: float, newest_odom_s: float | None, max_extrapolation_s: float,
                 stale_s: float) -> float:
    """The instant a frame shows [s]: now, unless /odom is late, then newest + the bound.

    The simulated camera knows the robot only from /odom, so a frame cannot honestly show a
    later instant than the newest pose plus a short extrapolation. When /odom has not come for
    ``stale_s`` the base is standing (its watchdog stopped it) and the frame shows now again.
    """
    if newest_odom_s is None:
        return now_s
    late = now_s - newest_odom_s
    if max_extrapolation_s < late <= stale_s:
        return newest_odom_s + max_extrapolation_s
    return now_s


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class FakeCameraNode(Node):
    """Renders the world file from the pose on /odom and publishes it as a camera would."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault('allow_undeclared_parameters', True)
        super().__init__('fake_camera_node', **kwargs)
        self._guard = CallbackGuard(self)
        self._binding = ParamBinding(self, FakeCameraParams, self._on_params)
        p = self._binding.values
        cv2.setNumThreads(p.num_threads)
        self._build(p)
        self._history = PoseHistory()
        self._world_start_s: float | None = p.world_start_s or None
        self._pub_image = self.create_publisher(Image, 'camera/image_raw', qos.SENSOR)
        self._pub_info = self.create_publisher(CameraInfo, 'camera/camera_info', qos.SENSOR)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self.create_subscription(Odometry, 'odom', self._guard.wrap('odom', self._on_odom),
                                 qos.ODOM)
        self._tick_cb = self._guard.wrap('frame', self._tick)
        self._timer = self.create_timer(1.0 / p.fps, self._tick_cb)
        self.create_timer(1.0, self._guard.wrap('diagnostics', self._diagnose))
        self._frames = 0
        self._idle_ticks = 0
        self._bad_odom = 0
        self._render_s = 0.0
        self._render_recent_s = 0.0   # recent worst render time [s] (render_ahead_max_s)
        self._early_s = 0.0           # time frames waited for their stamp [s]
        self._last_world_t = 0.0
        self._last_odom_age_s = float('nan')
        self._last_capture_s = -math.inf
        self._waiting_odom = 0   # ticks skipped: /odom late, the instant already taken
        self._last_diag = (time.monotonic(), 0)
        intr = self._renderer.model.intrinsics
        origin = 'the first /odom' if self._world_start_s is None else f'{self._world_start_s} s'
        self.get_logger().info(f'rendering {intr.width}x{intr.height} at {p.fps} fps; world '
                               f'time 0 = {origin}')

    def _build(self, p: FakeCameraParams) -> None:
        """Renderer, image buffer and camera_info for the parameters (validated already)."""
        world = p.world()
        intr = p.intrinsics()
        self._renderer = Renderer(CameraModel(intr, p.mounting()), world, p.render_options())
        self._start: Pose2D = world.start
        self._buffer = ImageMsgBuffer(intr.width, intr.height, p.frame_id)
        self._info = camera_info_msg(intr, p.frame_id, self.get_clock().now().to_msg())

    def _on_params(self, old: FakeCameraParams, new: FakeCameraParams) -> None:
        if new.num_threads != old.num_threads:
            cv2.setNumThreads(new.num_threads)
        self._build(new)
        if new.world_start_s != old.world_start_s:
            self._world_start_s = new.world_start_s or None
        if new.fps != old.fps:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / new.fps, self._tick_cb)

    def _on_odom(self, msg: Odometry) -> None:
        t_s = _stamp_s(msg.header.stamp)
        if not self._history.add(t_s, pose_from_odom(msg)):
            self._bad_odom += 1
            self.get_logger().warning('odom pose not finite, or up to 0.5 s older than the '
                                      'newest (reordered): ignored, keeping the last pose',
                                      throttle_duration_sec=2.0)
            return
        if self._world_start_s is None:
            self._world_start_s = t_s
            self.get_logger().info(f'world time 0 = the first /odom stamp, {t_s:.3f} s')

    def world_time(self, stamp_s: float) -> float:
        """World time [s] of a frame stamped ``stamp_s`` (0 until the origin is known)."""
        if self._world_start_s is None:
            return 0.0
        return max(0.0, stamp_s - self._world_start_s)

    def _tick(self) -> None:
        want_image = self._pub_image.get_subscription_count() > 0
        want_info = self._pub_info.get_subscription_count() > 0
        if not (want_image or want_info):
            self._idle_ticks += 1
            return
        now = self.get_clock().now()
        p = self._binding.values
        # Render ahead: the frame shows the instant one (recent, worst) render time from now,
        # so it is ready when that instant comes; never published before it (below).
        ahead = min(p.render_ahead_max_s, 1.25 * self._render_recent_s) if want_image else 0.0
        t_s = capture_time(now.nanoseconds * 1e-9 + ahead, self._history.newest_t,
                           p.odom_extrapolation_max_s, p.odom_stale_s)
        if t_s <= self._last_capture_s:   # /odom late: this instant was taken already
            self._waiting_odom += 1
            return
        self._last_capture_s = t_s
        stamp = Time(nanoseconds=round(t_s * 1e9), clock_type=now.clock_type).to_msg()
        if want_image:
            odom = self._history.at(t_s, p.odom_extrapolation_max_s)
            if odom is None:   # /odom stale (the base stands, capture_time) or none yet
                latest = self._history.latest()
                odom = None if latest is None else latest[1]
            pose = self._start if odom is None else self._start.compose(odom)
            newest = self._history.newest_t
            self._last_odom_age_s = float('nan') if newest is None else t_s - newest
            self._last_world_t = self.world_time(t_s)
            t0 = time.perf_counter()
            self._renderer.render(pose, self._last_world_t, out=self._buffer.pixels)
            took = time.perf_counter() - t0
            self._render_s += took
            # The worst of the last few render times (decays 5 % per frame): the lead.
            self._render_recent_s = max(took, 0.95 * self._render_recent_s)
            early = t_s - self.get_clock().now().nanoseconds * 1e-9
            if early > 0.0:        # a frame is never delivered before the instant it shows
                self._early_s += early
                time.sleep(early)
            self._pub_image.publish(self._buffer.message(stamp))
            self._frames += 1
        else:
            self._idle_ticks += 1
        if want_info:
            self._info.header.stamp = stamp
            self._pub_info.publish(self._info)

    def _diagnose(self) -> None:
        now = time.monotonic()
        t_prev, n_prev = self._last_diag
        rate = (self._frames - n_prev) / max(1e-6, now - t_prev)
        self._last_diag = (now, self._frames)
        if self._guard.total:
            level, msg = WARN, f'callback exceptions: {self._guard.last_error}'
        elif len(self._history) == 0:
            level, msg = WARN, 'no /odom yet: rendering the start pose'
        else:
            level, msg = OK, 'rendering from /odom'
        self._pub_diag.publish(status_array(self, 'render', level, msg, {
            'frames': self._frames, 'rate_hz': f'{rate:.1f}',
            'render_ms_mean': f'{1e3 * self._render_s / max(1, self._frames):.2f}',
            'waited_for_stamp_ms_mean': f'{1e3 * self._early_s / max(1, self._frames):.2f}',
            'idle_ticks': self._idle_ticks, 'odom_rejected': self._bad_odom,
            'frames_waiting_for_odom': self._waiting_odom,
            'odom_age_ms': f'{1e3 * self._last_odom_age_s:.1f}',
            'world_start_s': 'first /odom (not yet)' if self._world_start_s is None
            else f'{self._world_start_s:.3f}',
            'world_time_s': f'{self._last_world_t:.3f}', 'callback_errors': self._guard.total}))


# The EventsExecutor: the Python executor's per-wake overhead was a third of the CPU here.
main = main_for(FakeCameraNode, 'fake_camera_node', events_executor=True)


if __name__ == '__main__':
    main(None)
