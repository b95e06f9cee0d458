"""fake_camera_node → detector_node as separate processes over real DDS: the world's objects come
back in base_link for the pose set on /odom (world = start ∘ odom), in detections stamped with the
frame's capture time."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from apf_common.world import Cylinder, Pose2D, load_world, objects_in_base
from apf_vision.scenes import default_camera
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from apf_msgs.msg import DetectedObject, Detections

REPO = Path(__file__).resolve().parents[1]
BIN = REPO / 'install' / 'apf_vision' / 'lib' / 'apf_vision'
MODEL = default_camera()
WORLD = """
arena: {x_min: 0.0, x_max: 4.0, y_min: 0.0, y_max: 3.0}
start: [0.5, 0.5, 0.6]
target: [3.0, 2.2, 0.05, 0.20]
obstacles:
  - [1.6, 1.0, 0.07, 0.20]
  - [2.0, 1.9, 0.06, 0.20]
  - [0.2, 2.8, 0.06, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
"""


def bbox(c_x: float, c_y: float, r: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Image bounding box (min uv, max uv) and optical depths of a cylinder in base_link."""
    a = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    ring = np.column_stack((c_x + r * np.cos(a), c_y + r * np.sin(a)))
    pts = np.vstack((np.column_stack((ring, np.zeros(48))),
                     np.column_stack((ring, np.full(48, h)))))
    uv, z = MODEL.project_base(pts)
    if (z <= 0).any():
        return np.full(2, -np.inf), np.full(2, np.inf)
    return uv.min(axis=0), uv.max(axis=0)


def cam_range(c: Cylinder) -> float:
    return math.hypot(c.x - MODEL.mounting.x_m, c.y - MODEL.mounting.y_m)


def unobstructed(c: Cylinder, others: list[Cylinder]) -> bool:
    """Fully inside the image, 0.4–2.5 m from the camera, not overlapping any nearer object."""
    if not 0.4 <= cam_range(c) <= 2.5:
        return False
    lo, hi = bbox(c.x, c.y, c.radius, c.height)
    if not ((lo > 3).all() and hi[0] < 636 and hi[1] < 476):
        return False
    for o in others:
        if o is c or cam_range(o) > cam_range(c):
            continue
        olo, ohi = bbox(o.x, o.y, o.radius, o.height)
        if (olo < hi + 3).all() and (lo < ohi + 3).all():
            return False
    return True


def odom_msg(pose: Pose2D, stamp: object) -> Odometry:
    m = Odometry()
    m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
    m.header.stamp = stamp
    m.pose.pose.position.x, m.pose.pose.position.y = pose.x, pose.y
    m.pose.pose.orientation.z = math.sin(pose.yaw / 2)
    m.pose.pose.orientation.w = math.cos(pose.yaw / 2)
    return m


def test_fake_camera_to_detector_round_trip(procs, ros_env, tmp_path: Path) -> None:
    world_file = tmp_path / 'world.yaml'
    world_file.write_text(WORLD)
    world = load_world(world_file)
    procs.start([BIN / 'fake_camera_node', '--ros-args', '-p', f'world_file:={world_file}',
                 '-p', 'fps:=15.0', '-p', 'noise_sigma:=3.0', '-p', 'seed:=7'], 'fake_camera')
    procs.start([BIN / 'detector_node'], 'detector')

    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = Node('roundtrip_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got: list[Detections] = []
    node.create_subscription(Detections, 'apf/detections', got.append, 10)
    pub = node.create_publisher(Odometry, 'odom', 10)
    try:
        # Poses in odom, each published repeatedly stamped now (as a driver would while the robot
        # stands); a frame captured after the third sample of a pose shows that pose (the
        # camera interpolates its odometry history to the capture time).
        for odom_pose in (Pose2D(0.0, 0.0, 0.0), Pose2D(0.6, 0.2, 0.15),
                          Pose2D(0.9, 0.8, -0.3)):
            robot = world.start.compose(odom_pose)
            in_base = objects_in_base(world, robot)
            cylinders = [c for _, c in in_base]
            expected = [(is_t, c) for is_t, c in in_base if unobstructed(c, cylinders)]
            assert expected, 'test pose sees nothing'
            deadline = time.monotonic() + 20.0
            match = None
            sent = 0
            settled_ns: int | None = None
            got.clear()
            while time.monotonic() < deadline and match is None:
                now = node.get_clock().now()
                pub.publish(odom_msg(odom_pose, now.to_msg()))
                sent += 1
                if sent == 3:
                    settled_ns = now.nanoseconds
                executor.spin_once(timeout_sec=0.05)
                if settled_ns is not None:
                    match = next((d for d in got if d.header.stamp.sec * 1_000_000_000
                                  + d.header.stamp.nanosec > settled_ns), None)
            assert match is not None, f'no detections for the pose {odom_pose}\n{procs.dump()}'
            assert match.header.frame_id == 'base_link'
            # Every object fully in view 0.4–2.5 m ahead is found, accurately ...
            for is_target, c in expected:
                kind = DetectedObject.TARGET if is_target else DetectedObject.OBSTACLE
                rng = math.hypot(c.x - MODEL.mounting.x_m, c.y - MODEL.mounting.y_m)
                best = min((o for o in match.objects if o.kind == kind),
                           key=lambda o, c=c: math.hypot(o.position.x - c.x, o.position.y - c.y))
                err = math.hypot(best.position.x - c.x, best.position.y - c.y)
                assert err <= max(0.03, 0.03 * rng), (odom_pose, c, best.position, err)
                assert abs(best.radius - c.radius) <= 0.2 * c.radius
                assert best.confidence >= 0.5
            # ... and nothing is reported that is not in the world (farther or cut-off objects
            # may be reported too, roughly where they are).
            for o in match.objects:
                kind_is_target = o.kind == DetectedObject.TARGET
                near = min(math.hypot(o.position.x - c.x, o.position.y - c.y)
                           for is_t, c in in_base if is_t == kind_is_target)
                assert near <= max(0.1, 0.05 * math.hypot(o.position.x, o.position.y)), o
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)


def test_bad_world_file_exits_with_a_clear_message(procs, tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0]\n')
    proc = procs.start([BIN / 'fake_camera_node', '--ros-args', '-p', f'world_file:={bad}'],
                       'fake_camera')
    assert proc.wait(timeout=30) == 2  # EXIT_CONFIG: fix the configuration
    log = procs.log(proc)
    assert 'start: expected a list of 3 numbers' in log and 'Traceback' not in log


# -- hostile input over DDS (issue 18) ---------------------------------------------------------
def _info(width: int, height: int, k: list[float], d: list[float] | None = None) -> CameraInfo:
    info = CameraInfo()
    info.width, info.height, info.distortion_model = width, height, 'plumb_bob'
    info.k = [float(v) for v in k]
    info.d = [float(v) for v in (d if d is not None else [0.0] * 5)]
    return info


def _image(width: int, height: int, step: int, n: int, encoding: str = 'bgr8') -> Image:
    img = Image()
    img.width, img.height, img.step, img.encoding = width, height, step, encoding
    img.data = bytes(n)
    return img


def test_detector_process_survives_hostile_images_and_camera_info(procs, ros_env) -> None:
    from apf_vision.render import Renderer
    from apf_vision.ros_convert import camera_info_msg, image_msg
    from apf_vision.scenes import polar, scene

    det_proc = procs.start([BIN / 'detector_node'], 'detector')
    target = [*polar(1.2, -0.2, MODEL), 0.05, 0.2]
    obstacle = [*polar(0.9, 0.25, MODEL), 0.07, 0.2]
    good_pixels = Renderer(MODEL, scene(target, [obstacle])).render(Pose2D())
    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = Node('hostile_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got: list[Detections] = []
    diags: list[DiagnosticArray] = []
    node.create_subscription(Detections, 'apf/detections', got.append, 10)
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    pub_img = node.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
    pub_info = node.create_publisher(CameraInfo, 'camera/camera_info', qos_profile_sensor_data)
    good_info = camera_info_msg(MODEL.intrinsics, 'camera_optical', Time())

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)

    def good_round(sec: int, info: CameraInfo = good_info) -> Detections:
        good = image_msg(good_pixels, 'camera_optical', Time(sec=sec))
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            pub_info.publish(info)
            pub_img.publish(good)
            spin(0.1)
            match = next((d for d in got if d.header.stamp.sec == sec), None)
            if match is not None:
                return match
        raise AssertionError(f'no detections for the good frame {sec}\n{procs.dump()}')

    def assert_right(d: Detections) -> None:
        kinds = sorted(o.kind for o in d.objects)
        assert kinds == [DetectedObject.TARGET, DetectedObject.OBSTACLE], d
        for o in d.objects:
            want = target if o.kind == DetectedObject.TARGET else obstacle
            assert math.hypot(o.position.x - want[0], o.position.y - want[1]) < 0.04

    try:
        assert_right(good_round(1))
        hostile_images = [(_info(3, 3, [2.0, 0, 1.0, 0, 2.0, 1.0, 0, 0, 1]), _image(3, 3, 9, 27)),
                          (_info(1, 1, [1.0, 0, 0.0, 0, 1.0, 0.0, 0, 0, 1]), _image(1, 1, 3, 3)),
                          (good_info, _image(0, 0, 0, 0)),
                          (good_info, _image(640, 480, 1920, 1920 * 479)),
                          (good_info, _image(100_000, 100_000, 300_000, 30)),
                          (good_info, _image(640, 480, 640, 640 * 480, 'mono8')),
                          (good_info, _image(640, 480, 1920, 640 * 480 * 3, 'yuv422'))]
        for info, img in hostile_images * 3:
            pub_info.publish(info)
            pub_img.publish(img)
            spin(0.03)
        assert_right(good_round(2))
        # fx = inf and NaN distortion: refused, the last good model stays in use.
        k_inf = list(MODEL.intrinsics.k)
        k_inf[0] = math.inf
        assert_right(good_round(3, _info(640, 480, k_inf)))
        assert_right(good_round(4, _info(640, 480, list(MODEL.intrinsics.k),
                                         [0.0, math.nan, 0.0, 0.0, 0.0])))
        assert_right(good_round(5))
        spin(1.2)
        texts = [s.message for a in diags for s in a.status if s.hardware_id == 'detector_node']
        assert any('image rejected' in t for t in texts), texts
        assert any('camera_info refused' in t and 'keeping the last good' in t for t in texts)
        assert det_proc.poll() is None, procs.dump()
        assert 'Traceback' not in procs.log(det_proc)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)


@pytest.mark.parametrize(('exe', 'args', 'code', 'text'), [
    ('detector_node', ['-p', 'max_objects:=0'], 2, 'max_objects'),
    ('detector_node', ['-p', 'min_radius_m:=0.2'], 2, 'min_radius_m'),
    ('detector_node', ['-p', 'camera_info_url:=/nonexistent/cal.yaml'], 2, 'cannot read'),
    ('fake_camera_node', ['-p', 'blur_ksize:=4'], 2, 'odd'),
    ('camera_node', ['-p', 'camera_info_url:=/nonexistent/cal.yaml', '-p',
                     'device:=/nonexistent/video9'], 2, 'cannot read'),
    ('camera_node', ['-p', 'device:=/nonexistent/video9'], 1, 'cannot open camera'),
])
def test_start_up_errors_exit_with_the_code_and_a_reason(procs, exe: str, args: list[str],
                                                         code: int, text: str) -> None:
    proc = procs.start([BIN / exe, '--ros-args', *args], exe)
    assert proc.wait(timeout=30) == code, procs.dump()
    log = procs.log(proc)
    assert text in log and 'Traceback' not in log, log


@pytest.mark.parametrize('exe', ['detector_node', 'fake_camera_node', 'camera_node'])
def test_nodes_stop_cleanly_on_sigterm(procs, ros_env, exe: str, tmp_path: Path) -> None:
    """The EventsExecutor main: SIGTERM ends the node at once, exit 0, no error in the log."""
    import cv2

    args: list[str] = []
    if exe == 'camera_node':
        video = tmp_path / 'clip.avi'
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*'MJPG'), 30.0, (64, 48))
        for _ in range(5):
            writer.write(np.zeros((48, 64, 3), np.uint8))
        writer.release()
        args = ['--ros-args', '-p', f'device:={video}']
    proc = procs.start([BIN / exe, *args], exe)
    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = Node('sigterm_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen: list[int] = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend(
        1 for s in m.status if s.hardware_id == exe), 10)
    try:
        deadline = time.monotonic() + 20.0
        while len(seen) < 2 and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert len(seen) >= 2, procs.dump()  # running its callbacks for a second
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)
    t0 = time.monotonic()
    assert procs.terminate(proc) == 0, procs.dump()
    assert time.monotonic() - t0 < 3.0
    log = procs.log(proc)
    assert 'FATAL' not in log and 'Traceback' not in log and 'Exception' not in log, log
