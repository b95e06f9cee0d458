"""Node tests: the three nodes in a real rclpy graph inside this process."""
from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import rclpy
from apf_common.world import Pose2D, load_world
from apf_vision.camera_node import CameraNode
from apf_vision.detector_node import DetectorNode
from apf_vision.fake_camera_node import FakeCameraNode, capture_time
from apf_vision.node_params import FakeCameraParams
from apf_vision.render import Renderer
from apf_vision.ros_convert import camera_info_msg, image_msg
from apf_vision.scenes import default_camera, polar, scene
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from apf_msgs.msg import DetectedObject, Detections

MODEL = default_camera()
WORLDS = Path(__file__).resolve().parents[2] / 'apf_common' / 'worlds'


class Graph:
    """An rclpy context with an executor and a helper node for test pubs/subs."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.probe = Node('probe', context=self.context)
        self.executor.add_node(self.probe)

    def add(self, node: Node) -> Node:
        self.executor.add_node(node)
        return node

    def spin_until(self, cond: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if cond():
                return
            self.executor.spin_once(timeout_sec=0.02)
        raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')

    def collect(self, msg_type: type, topic: str, qos: object = 10) -> list:
        box: list = []
        self.probe.create_subscription(msg_type, topic, box.append, qos)
        return box

    def close(self) -> None:
        for n in self.executor.get_nodes():
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def graph() -> Iterator[Graph]:
    g = Graph()
    try:
        yield g
    finally:
        g.close()


def odom(x: float, y: float, yaw: float, stamp_s: float) -> Odometry:
    m = Odometry()
    m.header.frame_id = 'odom'
    ns = round(stamp_s * 1e9)
    m.header.stamp.sec, m.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return m


# -- fake camera ---------------------------------------------------------------------------
def test_fake_camera_renders_start_pose_before_odom_then_follows_odom(graph: Graph) -> None:
    graph.add(FakeCameraNode(context=graph.context, parameter_overrides=[
        Parameter('world_file', value=str(WORLDS / 'default.yaml')),
        Parameter('fps', value=30.0)]))
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    infos = graph.collect(CameraInfo, 'camera/camera_info', qos_profile_sensor_data)
    graph.spin_until(lambda: len(images) >= 2 and len(infos) >= 2, 10.0, 'first images')
    img = images[-1]
    assert (img.width, img.height, img.encoding, img.step) == (640, 480, 'bgr8', 1920)
    assert len(img.data) == 640 * 480 * 3
    assert img.header.frame_id == 'camera_optical'
    assert infos[-1].k[0] == pytest.approx(MODEL.intrinsics.k[0])
    now = graph.probe.get_clock().now().nanoseconds * 1e-9
    assert abs(img.header.stamp.sec + img.header.stamp.nanosec * 1e-9 - now) < 5.0
    # Before any /odom the robot is drawn at the world's start pose.
    world = load_world(WORLDS / 'default.yaml')
    ref = Renderer(MODEL, world)
    pixels = np.frombuffer(img.data, np.uint8).reshape(480, 640, 3)
    assert np.array_equal(pixels, ref.render(world.start))
    # Then from start ∘ odom (one sample: its pose), stamped with the capture time.
    pub = graph.probe.create_publisher(Odometry, 'odom', 10)
    graph.spin_until(lambda: pub.get_subscription_count() > 0, 5.0, 'odom subscriber')
    pub.publish(odom(0.4, 0.1, 0.3, stamp_s=1234))
    moved = ref.render(world.start.compose(Pose2D(0.4, 0.1, 0.3)))
    graph.spin_until(lambda: np.array_equal(
        np.frombuffer(images[-1].data, np.uint8).reshape(480, 640, 3), moved), 5.0,
        'frame of the odom pose')
    assert not np.array_equal(moved, ref.render(world.start))
    now = graph.probe.get_clock().now().nanoseconds * 1e-9
    stamp = images[-1].header.stamp.sec + images[-1].header.stamp.nanosec * 1e-9
    assert abs(stamp - now) < 1.0  # the capture time, not the odometry's
    assert infos[-1].header.stamp.sec > 1234


def test_capture_time_never_past_the_newest_odom_plus_the_bound() -> None:
    """The instant a frame shows: now; newest /odom + bound while /odom is late; now when stale."""
    assert capture_time(10.0, None, 0.03, 0.5) == 10.0             # no /odom yet
    assert capture_time(10.0, 9.99, 0.03, 0.5) == 10.0             # fresh: capture now
    assert capture_time(10.0, 9.8, 0.03, 0.5) == pytest.approx(9.83)   # late: newest + 30 ms
    assert capture_time(10.0, 9.4, 0.03, 0.5) == 10.0              # stale: the base stands
    assert capture_time(10.0, 10.2, 0.03, 0.5) == 10.0             # odom ahead of the clock


def test_fake_camera_with_late_odom_stamps_the_instant_it_shows(graph: Graph) -> None:
    """/odom always 0.2 s old: frames are taken (and stamped) at the newest stamp + the bound."""
    bound = FakeCameraParams().odom_extrapolation_max_s
    assert bound < 0.2
    graph.add(FakeCameraNode(context=graph.context, parameter_overrides=[
        Parameter('world_file', value=str(WORLDS / 'default.yaml')),
        Parameter('fps', value=30.0)]))
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    diags = graph.collect(DiagnosticArray, '/diagnostics', 10)
    pub = graph.probe.create_publisher(Odometry, 'odom', 10)
    graph.spin_until(lambda: pub.get_subscription_count() > 0 and images, 5.0, 'the camera')
    sent: list[float] = []

    def late_odom() -> None:
        sent.append(graph.probe.get_clock().now().nanoseconds * 1e-9 - 0.2)
        pub.publish(odom(0.4, 0.1, 0.3, stamp_s=sent[-1]))

    graph.probe.create_timer(0.02, late_odom)

    def stamp(m: Image) -> float:
        return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

    def taken_late() -> list[float]:
        return [stamp(m) for m in images if any(abs(stamp(m) - (t + bound)) < 1e-4 for t in sent)]

    graph.spin_until(lambda: len(taken_late()) >= 5, 10.0, 'frames at an odom stamp + the bound')
    stamps = [stamp(m) for m in images]
    assert all(b > a for a, b in itertools.pairwise(stamps))   # never back, never twice
    graph.spin_until(lambda: any(
        int(dict((kv.key, kv.value) for kv in st.values).get('frames_waiting_for_odom', '0')) > 0
        for d in diags for st in d.status), 5.0, 'ticks skipped while /odom catches up')


def test_fake_camera_rejects_bad_world_file_param(graph: Graph, tmp_path: Path) -> None:
    node = graph.add(FakeCameraNode(context=graph.context))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('arena: {x_min: 0}\nstart: [0, 0, 0]\n')
    res = node.set_parameters([Parameter('world_file', value=str(bad))])[0]
    assert not res.successful and 'arena.x_max' in res.reason
    res = node.set_parameters([Parameter('blur_ksize', value=4)])[0]
    assert not res.successful and 'odd' in res.reason
    assert node.set_parameters([Parameter('noise_sigma', value=5.0)])[0].successful
    assert node.set_parameters([Parameter('fps', value=300.0)])[0].successful is False


# -- detector ------------------------------------------------------------------------------
TARGET = [*polar(1.2, -0.2, MODEL), 0.05, 0.2]
OBSTACLE = [*polar(0.9, 0.25, MODEL), 0.07, 0.2]


def frame() -> np.ndarray:
    return Renderer(MODEL, scene(TARGET, [OBSTACLE])).render(Pose2D(0, 0, 0))


class DetectorHarness:
    def __init__(self, graph: Graph, **overrides: object) -> None:
        self.graph = graph
        self.node = graph.add(DetectorNode(context=graph.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()]))
        self.dets = graph.collect(Detections, 'apf/detections')
        self.diags = graph.collect(DiagnosticArray, '/diagnostics')
        p = graph.probe
        self.pub_img = p.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
        self.pub_info = p.create_publisher(CameraInfo, 'camera/camera_info',
                                           qos_profile_sensor_data)
        graph.spin_until(lambda: self.pub_img.get_subscription_count() > 0 and
                         self.pub_info.get_subscription_count() > 0, 5.0, 'detector subs')

    def send(self, msg: Image, sec: int) -> Detections | None:
        """Publish camera_info and an image stamped ``sec``; the matching Detections or None."""
        msg.header.stamp.sec = sec
        self.pub_info.publish(camera_info_msg(MODEL.intrinsics, 'camera_optical',
                                              msg.header.stamp))
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            self.pub_img.publish(msg)
            try:
                self.graph.spin_until(lambda: any(d.header.stamp.sec == sec for d in self.dets),
                                      0.3, 'detections')
            except AssertionError:
                continue
            return next(d for d in self.dets if d.header.stamp.sec == sec)
        return None


def assert_scene(d: Detections) -> None:
    assert d.header.frame_id == 'base_link'
    kinds = sorted(o.kind for o in d.objects)
    assert kinds == [DetectedObject.TARGET, DetectedObject.OBSTACLE]
    for o in d.objects:
        want = TARGET if o.kind == DetectedObject.TARGET else OBSTACLE
        assert math.hypot(o.position.x - want[0], o.position.y - want[1]) < 0.04
        assert o.radius == pytest.approx(want[2], rel=0.2)
        assert 0.5 < o.confidence <= 1.0 and not o.truncated


def test_detector_bgr8_gives_objects_in_base_link_with_image_stamp(graph: Graph) -> None:
    h = DetectorHarness(graph)
    d = h.send(image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg()), 101)
    assert d is not None
    assert_scene(d)


def test_detector_rgb8_keeps_red_red(graph: Graph) -> None:
    h = DetectorHarness(graph)
    rgb = cv2.cvtColor(frame(), cv2.COLOR_BGR2RGB)
    msg = image_msg(rgb, 'camera_optical', h.node.get_clock().now().to_msg())
    msg.encoding = 'rgb8'
    d = h.send(msg, 102)
    assert d is not None
    assert_scene(d)
    # The classic bug, for contrast: RGB bytes labelled bgr8 turn red blue → no target.
    msg.encoding = 'bgr8'
    wrong = h.send(msg, 103)
    assert wrong is not None
    assert DetectedObject.TARGET not in [o.kind for o in wrong.objects]


@pytest.mark.parametrize('breakage', ['mono8', 'short_data', 'bad_step'])
def test_detector_rejects_bad_images_and_stays_alive(graph: Graph, breakage: str) -> None:
    h = DetectorHarness(graph)
    good = image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg())
    bad = image_msg(frame(), 'camera_optical', good.header.stamp)
    if breakage == 'mono8':
        gray = cv2.cvtColor(frame(), cv2.COLOR_BGR2GRAY)
        bad.encoding, bad.step, bad.data = 'mono8', 640, gray.tobytes()
    elif breakage == 'short_data':
        bad.data = bytes(frame().tobytes()[:-10])
    else:
        bad.step = 1000
    assert h.send(bad, 201) is None
    graph.spin_until(lambda: any(s.level == b'\x01' and 'image rejected' in s.message
                                 for a in h.diags for s in a.status), 5.0, 'WARN diagnostic')
    d = h.send(good, 202)  # still alive and working
    assert d is not None
    assert_scene(d)


def test_detector_parameters_live_and_validated(graph: Graph) -> None:
    h = DetectorHarness(graph)
    node = h.node
    res = node.set_parameters([Parameter('min_radius_m', value=0.2)])[0]
    assert not res.successful and 'min_radius_m' in res.reason
    res = node.set_parameters([Parameter('green_hue_min', value=90)])[0]  # > green_hue_max
    assert not res.successful and 'hue' in res.reason
    assert not node.set_parameters([Parameter('red_sat_min', value=300)])[0].successful
    msg = image_msg(frame(), 'camera_optical', node.get_clock().now().to_msg())
    assert node.set_parameters([Parameter('max_range_m', value=1.2)])[0].successful
    d = h.send(msg, 301)
    assert d is not None
    assert [o.kind for o in d.objects] == [DetectedObject.OBSTACLE]  # target is 1.36 m away
    assert node.set_parameters([Parameter('max_range_m', value=6.0)])[0].successful
    d = h.send(msg, 302)
    assert d is not None
    assert_scene(d)


def test_detector_without_camera_info_reports_error(graph: Graph) -> None:
    node = graph.add(DetectorNode(context=graph.context))
    diags = graph.collect(DiagnosticArray, '/diagnostics')
    pub = graph.probe.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
    graph.spin_until(lambda: pub.get_subscription_count() > 0, 5.0, 'subscriber')
    pub.publish(image_msg(frame(), 'camera_optical', node.get_clock().now().to_msg()))
    graph.spin_until(lambda: any(s.level == b'\x02' and 'camera_info' in s.message
                                 for a in diags for s in a.status), 5.0, 'ERROR diagnostic')


# -- camera driver -------------------------------------------------------------------------
def start_camera(graph: Graph, params: list[Parameter]) -> CameraNode:
    """A camera_node configured and activated (what main() does with autostart)."""
    cam = CameraNode(context=graph.context, parameter_overrides=params)
    graph.add(cam)
    assert cam.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert cam.trigger_activate() == TransitionCallbackReturn.SUCCESS
    return cam


def test_camera_node_streams_a_video_and_reopens_after_it_ends(graph: Graph,
                                                              tmp_path: Path) -> None:
    video = tmp_path / 'clip.avi'
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'MJPG'), 30.0, (640, 480))
    assert writer.isOpened()
    for _ in range(10):
        writer.write(frame())
    writer.release()
    cam = start_camera(graph, [Parameter('device', value=str(video)),
                               Parameter('fps', value=60.0),
                               Parameter('reopen_period_s', value=0.1)])
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    infos = graph.collect(CameraInfo, 'camera/camera_info', qos_profile_sensor_data)
    diags = graph.collect(DiagnosticArray, '/diagnostics')

    def reconnects() -> int:
        vals = [int(kv.value) for a in diags for s in a.status for kv in s.values
                if kv.key == 'reconnects']
        return max(vals, default=0)

    graph.spin_until(lambda: len(images) > 15 and reconnects() >= 1, 15.0,
                     'frames across the end of the file and a reopen')
    assert images[0].encoding == 'bgr8' and (images[0].width, images[0].height) == (640, 480)
    assert infos[0].k[0] == pytest.approx(MODEL.intrinsics.k[0], rel=1e-6)  # uncalibrated 60°
    # The frames are the video's (lossy MJPG): the detector still sees the scene in them.
    data = np.frombuffer(images[-1].data, np.uint8).reshape(480, 640, 3)
    assert np.abs(data.astype(int) - frame().astype(int)).mean() < 6.0
    # Lifecycle: inactive → no frames (camera released, diagnostics say so); active → frames.
    assert cam.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    graph.spin_until(lambda: any('inactive' in s.message for a in diags for s in a.status), 5.0,
                     'inactive diagnostic')
    n = len(images)
    graph.spin_until(lambda: True, 0.5, 'quiet')
    assert len(images) == n
    assert cam.trigger_activate() == TransitionCallbackReturn.SUCCESS
    graph.spin_until(lambda: len(images) > n + 3, 5.0, 'frames after re-activation')


def test_camera_node_survives_a_missing_device(graph: Graph) -> None:
    start_camera(graph, [Parameter('device', value='/nonexistent/video9'),
                         Parameter('reopen_period_s', value=0.1)])
    diags = graph.collect(DiagnosticArray, '/diagnostics')
    graph.spin_until(lambda: any(s.level == b'\x02' for a in diags for s in a.status), 5.0,
                     'ERROR diagnostic for a camera that cannot be opened')


def test_fake_camera_ignores_non_finite_odom(graph: Graph) -> None:
    graph.add(FakeCameraNode(context=graph.context, parameter_overrides=[
        Parameter('world_file', value=str(WORLDS / 'default.yaml')),
        Parameter('fps', value=30.0)]))
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    pub = graph.probe.create_publisher(Odometry, 'odom', 10)
    graph.spin_until(lambda: pub.get_subscription_count() > 0, 5.0, 'odom subscriber')
    world = load_world(WORLDS / 'default.yaml')
    want = Renderer(MODEL, world).render(world.start.compose(Pose2D(0.2, 0.0, 0.0)))

    def shows_pose(m: Image) -> bool:
        return np.array_equal(np.frombuffer(m.data, np.uint8).reshape(480, 640, 3), want)

    pub.publish(odom(0.2, 0.0, 0.0, stamp_s=77))
    graph.spin_until(lambda: bool(images) and shows_pose(images[-1]), 5.0, 'pose 77')
    pub.publish(odom(float('nan'), 0.0, 0.0, stamp_s=78))
    n = len(images)
    graph.spin_until(lambda: len(images) > n + 5, 5.0, 'frames after a NaN pose')
    assert all(shows_pose(m) for m in images[n:])  # kept the last good pose


def test_detector_debug_image_only_while_subscribed(graph: Graph) -> None:
    h = DetectorHarness(graph)
    msg = image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg())
    assert h.send(msg, 401) is not None
    debug = graph.collect(Image, 'apf/debug_image', qos_profile_sensor_data)
    graph.spin_until(lambda: h.node._pub_debug.get_subscription_count() > 0, 5.0, 'debug sub')
    deadline = time.monotonic() + 5.0
    while not debug and time.monotonic() < deadline:
        h.send(msg, 402)
        graph.executor.spin_once(timeout_sec=0.05)
    assert debug, 'no debug image while subscribed'
    d = debug[-1]
    assert (d.width, d.height, d.encoding) == (640, 480, 'bgr8')
    pixels = np.frombuffer(d.data, np.uint8).reshape(480, 640, 3)
    assert not np.array_equal(pixels, frame())  # tinted and annotated
    assert h.node.set_parameters([Parameter('publish_debug_image', value=False)])[0].successful
    n = len(debug)
    for sec in (403, 404, 405):
        assert h.send(msg, sec) is not None
    graph.spin_until(lambda: True, 0.5, 'settle')
    assert len(debug) == n


def test_camera_node_scales_a_calibration_to_the_frame_size(graph: Graph, tmp_path: Path) -> None:
    video = tmp_path / 'small.avi'
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'MJPG'), 30.0, (320, 240))
    for _ in range(5):
        writer.write(cv2.resize(frame(), (320, 240)))
    writer.release()
    cal = Path(__file__).resolve().parents[1] / 'config' / 'camera_info_640x480.yaml'
    start_camera(graph, [Parameter('device', value=str(video)), Parameter('fps', value=30.0),
                         Parameter('camera_info_url', value=f'file://{cal}')])
    infos = graph.collect(CameraInfo, 'camera/camera_info', qos_profile_sensor_data)
    graph.spin_until(lambda: bool(infos), 10.0, 'camera_info')
    info = infos[-1]
    assert (info.width, info.height) == (320, 240)
    assert info.k[0] == pytest.approx(554.256 / 2, rel=1e-4)
    assert info.k[2] == pytest.approx(159.5, abs=1e-6)


def test_camera_node_configure_fails_on_a_bad_calibration(graph: Graph, tmp_path: Path) -> None:
    bad = tmp_path / 'cal.yaml'
    bad.write_text('image_width: 640\n')
    cam = CameraNode(context=graph.context, parameter_overrides=[
        Parameter('device', value='/nonexistent'), Parameter('camera_info_url', value=str(bad))])
    graph.add(cam)
    assert cam.trigger_configure() == TransitionCallbackReturn.FAILURE


# -- hostile input (issue 18) ------------------------------------------------------------------
def diag_values(diags: list, key: str) -> list[str]:
    return [kv.value for a in diags for s in a.status for kv in s.values if kv.key == key]


def raw_info(width: int, height: int, k: list[float], d: list[float] | None = None) -> CameraInfo:
    info = CameraInfo()
    info.width, info.height, info.distortion_model = width, height, 'plumb_bob'
    info.k = [float(v) for v in k]
    info.d = [float(v) for v in (d if d is not None else [0.0] * 5)]
    return info


def raw_image(width: int, height: int, step: int, n: int, encoding: str = 'bgr8') -> Image:
    img = Image()
    img.width, img.height, img.step, img.encoding = width, height, step, encoding
    img.data = bytes(n)
    return img


def test_detector_survives_degenerate_images_with_matching_camera_info(graph: Graph) -> None:
    h = DetectorHarness(graph)
    for w, hh in ((3, 3), (1, 1)):  # the cv2.error of the coarse resize, before the fix
        h.pub_info.publish(raw_info(w, hh, [2.0, 0, 1.0, 0, 2.0, 1.0, 0, 0, 1]))
        h.pub_img.publish(raw_image(w, hh, 3 * w, 3 * w * hh))
        graph.executor.spin_once(timeout_sec=0.05)
    for bad in (raw_image(0, 0, 0, 0), raw_image(640, 480, 1920, 1920 * 479),
                raw_image(100_000, 100_000, 300_000, 30), raw_image(640, 480, 2**32 - 1, 10),
                raw_image(640, 480, 1920, 640 * 480 * 3, '16UC3'),
                raw_image(640, 480, 640, 640 * 480, 'mono8')):
        h.pub_img.publish(bad)
        graph.executor.spin_once(timeout_sec=0.05)
    graph.spin_until(lambda: any(s.level in (b'\x01', b'\x02') and 'refused' in s.message
                                 for a in h.diags for s in a.status), 5.0,
                     'WARN/ERROR naming the refused camera_info')
    d = h.send(image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg()), 501)
    assert d is not None  # alive, and the good camera model applies again
    assert_scene(d)
    assert int(diag_values(h.diags, 'rejected')[-1]) >= 2
    assert diag_values(h.diags, 'callback_errors')[-1] == '0'  # refused, not crashed


def test_detector_keeps_the_last_good_camera_model(graph: Graph) -> None:
    h = DetectorHarness(graph)
    msg = image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg())
    assert h.send(msg, 601) is not None
    k = list(MODEL.intrinsics.k)
    k[0] = math.inf  # before the fix: accepted, objects placed at y = 0
    h.pub_info.publish(raw_info(640, 480, k))
    graph.spin_until(lambda: any(s.level == b'\x01' and 'keeping the last good' in s.message
                                 and 'finite' in s.message for a in h.diags for s in a.status),
                     5.0, 'WARN: camera_info refused, last good model kept')
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and not any(d.header.stamp.sec == 602 for d in h.dets):
        msg.header.stamp.sec = 602
        h.pub_img.publish(msg)
        h.pub_info.publish(raw_info(640, 480, k))  # the bad one keeps coming
        graph.executor.spin_once(timeout_sec=0.1)
    d = next(d for d in h.dets if d.header.stamp.sec == 602)
    assert_scene(d)  # still right, with the last good model


def test_detector_without_a_good_camera_model_says_why(graph: Graph) -> None:
    h = DetectorHarness(graph)
    d = [0.0, math.nan, 0.0, 0.0, 0.0]  # before the fix: 0 detections, no warning
    msg = image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg())
    for _ in range(5):
        h.pub_info.publish(raw_info(640, 480, list(MODEL.intrinsics.k), d))
        h.pub_img.publish(msg)
        graph.executor.spin_once(timeout_sec=0.05)
    graph.spin_until(lambda: any(s.level == b'\x02' and 'distortion' in s.message
                                 for a in h.diags for s in a.status), 5.0,
                     'ERROR naming the distortion')
    assert not h.dets  # nothing wrong published


def test_detector_callback_exception_is_caught_counted_and_the_node_goes_on(
        graph: Graph, monkeypatch: pytest.MonkeyPatch) -> None:
    from apf_vision.detector import Detector

    h = DetectorHarness(graph)
    real = Detector.detect

    def boom(self: Detector, bgr: np.ndarray) -> object:
        raise cv2.error('injected failure')

    monkeypatch.setattr(Detector, 'detect', boom)
    msg = image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg())
    assert h.send(msg, 701) is None
    graph.spin_until(lambda: any(s.level == b'\x01' and 'injected failure' in s.message
                                 for a in h.diags for s in a.status), 5.0, 'WARN with the error')
    assert int(diag_values(h.diags, 'callback_errors')[-1]) >= 1
    monkeypatch.setattr(Detector, 'detect', real)
    d = h.send(msg, 702)
    assert d is not None
    assert_scene(d)


def test_detector_bounds_a_green_carpet_and_says_so(graph: Graph) -> None:
    h = DetectorHarness(graph, max_objects=8)
    img = np.full((480, 640, 3), 150, np.uint8)
    for i in range(40):
        for j in range(25):
            img[4 + j * 19:11 + j * 19, 4 + i * 16:11 + i * 16] = (40, 200, 40)
    d = h.send(image_msg(img, 'camera_optical', h.node.get_clock().now().to_msg()), 801)
    assert d is not None and len(d.objects) <= 8
    assert all(math.isfinite(o.radius) and o.radius > 0 for o in d.objects)
    graph.spin_until(lambda: any(s.level == b'\x01' and 'max_objects' in s.message
                                 for a in h.diags for s in a.status), 5.0, 'clipped WARN')


def test_fake_camera_renders_nothing_nobody_subscribes_to(graph: Graph) -> None:
    graph.add(FakeCameraNode(context=graph.context, parameter_overrides=[
        Parameter('world_file', value=str(WORLDS / 'default.yaml')),
        Parameter('fps', value=30.0)]))
    diags = graph.collect(DiagnosticArray, '/diagnostics')
    graph.spin_until(lambda: len(diag_values(diags, 'idle_ticks')) >= 2 and
                     int(diag_values(diags, 'idle_ticks')[-1]) > 20, 5.0, 'idle ticks')
    assert set(diag_values(diags, 'frames')) == {'0'}
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    graph.spin_until(lambda: len(images) >= 3, 5.0, 'frames once subscribed')


def test_fake_camera_renders_moving_objects_at_the_frame_stamp(graph: Graph,
                                                               tmp_path: Path) -> None:
    from apf_common.world import find_world
    from apf_vision.detector import Detector

    world_file = tmp_path / 'moving.yaml'
    world_file.write_text(
        'arena: {x_min: 0.0, x_max: 4.0, y_min: -2.0, y_max: 2.0}\n'
        'start: [0.0, 0.0, 0.0]\n'
        'obstacles:\n'
        '  - {at: [1.36, -0.5], radius: 0.07, height: 0.2, velocity: [0.0, 0.25]}\n')
    assert find_world(str(world_file))
    world = load_world(world_file)
    t0 = graph.probe.get_clock().now().nanoseconds * 1e-9 - 1.0
    graph.add(FakeCameraNode(context=graph.context, parameter_overrides=[
        Parameter('world_file', value=str(world_file)), Parameter('fps', value=15.0),
        Parameter('world_start_s', value=t0)]))
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    graph.spin_until(lambda: len(images) >= 4, 10.0, 'frames')
    det = Detector(MODEL)
    for m in images[-3:]:
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 - t0
        want = world.at(t).obstacles[0]
        pixels = np.frombuffer(m.data, np.uint8).reshape(480, 640, 3)
        found = det.detect(pixels).detections
        assert len(found) == 1, t
        assert math.hypot(found[0].x_m - want.x, found[0].y_m - want.y) < 0.03, (t, want,
                                                                                  found[0])


def test_detector_parameters_as_users_write_them(graph: Graph) -> None:
    node = graph.add(DetectorNode(context=graph.context, parameter_overrides=[
        Parameter('max_range_m', value=3)]))  # an integer for a float parameter
    assert node.get_parameter('max_range_m').value == 3
    res = node.set_parameters([Parameter('max_objetcs', value=5)])[0]
    assert not res.successful and 'did you mean max_objects' in res.reason
    assert node.set_parameters([Parameter('min_radius_m', value=1)])[0].successful is False
    assert node.set_parameters([Parameter('max_objects', value=5)])[0].successful
    with pytest.raises(Exception, match='camera_height_m'):
        DetectorNode(context=graph.context, parameter_overrides=[
            Parameter('camera_height_m', value=float('nan'))])


def test_detector_storm_of_random_camera_info_and_images(graph: Graph) -> None:
    """200 seeded random CameraInfo and Image messages: refused or used, never an exception."""
    h = DetectorHarness(graph)
    rng = np.random.default_rng(5)
    wild = [0.0, -1.0, math.nan, math.inf, -math.inf, 1e308, 1e-308, 554.3, 319.5]
    for _ in range(200):
        w = int(rng.choice([0, 1, 3, 16, 64, 640, 2**31]))
        hh = int(rng.choice([0, 1, 3, 16, 48, 480, 2**31]))
        k = [float(rng.choice(wild)) for _ in range(9)]
        d = [float(rng.choice(wild)) for _ in range(int(rng.choice([0, 4, 5, 8, 3])))]
        info = raw_info(w, hh, k, d)
        info.distortion_model = str(rng.choice(['plumb_bob', 'equidistant', '', 'x' * 300]))
        h.pub_info.publish(info)
        iw, ih = int(rng.choice([1, 16, 64, 640])), int(rng.choice([1, 16, 48, 480]))
        step = iw * 3 + int(rng.choice([0, 0, 1, -1]))
        n = max(0, step * ih + int(rng.choice([0, 0, -1, 7])))
        h.pub_img.publish(raw_image(iw, ih, step, n, str(rng.choice(['bgr8', 'rgb8', 'mono8']))))
        graph.executor.spin_once(timeout_sec=0.005)
    d = h.send(image_msg(frame(), 'camera_optical', h.node.get_clock().now().to_msg()), 901)
    assert d is not None
    assert_scene(d)
    graph.spin_until(lambda: len(diag_values(h.diags, 'callback_errors')) >= 1, 5.0, 'diag')
    assert diag_values(h.diags, 'callback_errors')[-1] == '0'  # every input handled, none raised


def test_fake_camera_draws_the_odometry_pose_interpolated_to_the_capture_time(
        graph: Graph, tmp_path: Path) -> None:
    from apf_vision.detector import Detector

    world_file = tmp_path / 'one.yaml'
    world_file.write_text('arena: {x_min: -1.0, x_max: 4.0, y_min: -2.0, y_max: 2.0}\n'
                          'start: [0.0, 0.0, 0.0]\nobstacles:\n  - [2.2, 0.0, 0.07, 0.2]\n')
    graph.add(FakeCameraNode(context=graph.context, parameter_overrides=[
        Parameter('world_file', value=str(world_file)), Parameter('fps', value=30.0)]))
    images = graph.collect(Image, 'camera/image_raw', qos_profile_sensor_data)
    pub = graph.probe.create_publisher(Odometry, 'odom', 10)
    graph.spin_until(lambda: pub.get_subscription_count() > 0, 5.0, 'odom subscriber')
    # Two samples bracketing the next 1.5 s: x goes 0 → 0.6 m; frames in between are drawn at
    # the pose interpolated to their stamps.
    t0 = graph.probe.get_clock().now().nanoseconds * 1e-9 + 0.2
    for t, x in ((t0, 0.0), (t0 + 1.5, 0.6)):
        m = odom(x, 0.0, 0.0, stamp_s=int(t))
        m.header.stamp.nanosec = round((t - int(t)) * 1e9) % 1_000_000_000
        pub.publish(m)
    graph.spin_until(lambda: any(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > t0 + 1.2
                                 for m in images), 10.0, 'frames across the interval')
    det = Detector(MODEL)
    checked = 0
    for m in images:
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if not t0 + 0.1 < t < t0 + 1.4:
            continue
        x_robot = 0.6 * (t - t0) / 1.5
        found = det.detect(np.frombuffer(m.data, np.uint8).reshape(480, 640, 3)).detections
        assert len(found) == 1
        assert abs(found[0].x_m - (2.2 - x_robot)) < 0.03, (t - t0, found[0].x_m, 2.2 - x_robot)
        checked += 1
    assert checked >= 10
