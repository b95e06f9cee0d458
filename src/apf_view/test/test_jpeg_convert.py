from __future__ import annotations

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from apf_view.jpeg import ImageFormatError, RawImage, to_jpeg

from apf_view import ros_convert

NS = SimpleNamespace


def _decode(jpeg: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img


def _halves(w: int = 64, h: int = 48) -> np.ndarray:
    img = np.zeros((h, w, 3), np.uint8)
    img[:, : w // 2] = (0, 0, 255)      # BGR red on the left
    img[:, w // 2:] = (0, 255, 0)       # green on the right
    return img


def test_bgr8_keeps_its_colours_and_rgb8_is_swapped() -> None:
    bgr = _halves()
    out = _decode(to_jpeg(RawImage(64, 48, 'bgr8', 64 * 3, bgr.tobytes()), 90, 640))
    assert out.shape == (48, 64, 3)
    assert out[24, 8, 2] > 200 and out[24, 8, 1] < 60          # red stays red
    rgb = bgr[:, :, ::-1].copy()
    out = _decode(to_jpeg(RawImage(64, 48, 'rgb8', 64 * 3, rgb.tobytes()), 90, 640))
    assert out[24, 8, 2] > 200 and out[24, 56, 1] > 200


def test_row_padding_and_scaling_down() -> None:
    bgr = _halves(640, 480)
    padded = np.zeros((480, 640 * 3 + 16), np.uint8)
    padded[:, : 640 * 3] = bgr.reshape(480, -1)
    out = _decode(to_jpeg(RawImage(640, 480, 'bgr8', 640 * 3 + 16, padded.tobytes()), 80, 320))
    assert out.shape == (240, 320, 3)
    assert out[120, 40, 2] > 200 and out[120, 280, 1] > 200
    mono = _decode(to_jpeg(RawImage(640, 480, 'mono8', 640, np.full(640 * 480, 200,
                                                                    np.uint8).tobytes()),
                           80, 100))
    assert mono.shape == (75, 100, 3) and abs(int(mono[30, 50, 0]) - 200) < 5


@pytest.mark.parametrize(('img', 'match'), [
    (RawImage(4, 4, '16UC1', 8, bytes(32)), 'not shown on the page'),
    (RawImage(4, 4, 'bgr8', 12, bytes(20)), '20 bytes, 48 expected'),
    (RawImage(4, 4, 'bgr8', 8, bytes(48)), 'bad image size'),
])
def test_unusable_images_say_why(img: RawImage, match: str) -> None:
    with pytest.raises(ImageFormatError, match=match):
        to_jpeg(img, 80, 640)


def _q(yaw: float) -> NS:
    return NS(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _marker(mtype: int, *, ns: str = 'obstacles', mid: int = 1, x: float = 0.0,
            y: float = 0.0, yaw: float = 0.0, scale: float = 0.2, points: tuple = (),
            action: int = 0, frame: str = 'odom') -> NS:
    return NS(ns=ns, id=mid, type=mtype, action=action, header=NS(frame_id=frame),
              pose=NS(position=NS(x=x, y=y, z=0.0), orientation=_q(yaw)),
              scale=NS(x=scale, y=scale, z=0.1), color=NS(r=0.1, g=0.8, b=0.1, a=0.5),
              points=[NS(x=px, y=py, z=0.0) for px, py in points])


def test_markers_seen_from_above() -> None:
    cyl = ros_convert.marker_shape(_marker(ros_convert.CYLINDER, x=1.0, y=2.0, scale=0.3))
    assert cyl is not None and cyl.kind == 'circle' and cyl.points == ((1.0, 2.0),)
    assert math.isclose(cyl.radius_m, 0.15) and cyl.color == 'rgba(26,204,26,0.50)'
    line = ros_convert.marker_shape(_marker(ros_convert.LINE_STRIP, x=1.0, yaw=math.pi / 2,
                                            points=((0.0, 0.0), (1.0, 0.0))))
    assert line is not None and line.kind == 'line'
    assert line.points[0] == (1.0, 0.0)
    assert math.isclose(line.points[1][0], 1.0, abs_tol=1e-9) and math.isclose(
        line.points[1][1], 1.0)                                # the marker's pose applies
    arrow = ros_convert.marker_shape(_marker(ros_convert.ARROW, x=1.0, yaw=math.pi,
                                             scale=0.5))
    assert arrow is not None and arrow.points[0] == (1.0, 0.0)
    assert math.isclose(arrow.points[1][0], 0.5)
    assert ros_convert.marker_shape(_marker(9)) is None       # text: not drawn


def test_marker_array_actions_and_frames() -> None:
    msg = NS(markers=[_marker(0, action=ros_convert.DELETEALL, ns=''),
                      _marker(ros_convert.CYLINDER, mid=3),
                      _marker(ros_convert.CYLINDER, mid=4, frame='base_link'),
                      _marker(ros_convert.CYLINDER, mid=5, action=ros_convert.DELETE)])
    acts = ros_convert.markers(msg, 'odom')
    assert [(a.action, a.ns, a.id) for a in acts] == [
        ('deleteall', '', 0), ('add', 'obstacles', 3), ('delete', 'obstacles', 5)]


def test_detections_odom_and_status() -> None:
    obj = NS(kind=1, position=NS(x=1.5, y=-0.2), radius=0.1)
    frame, dets = ros_convert.detections(NS(header=NS(frame_id='base_link'), objects=[obj]),
                                         {0: 'TARGET', 1: 'OBSTACLE'})
    assert frame == 'base_link' and dets[0].kind == 'obstacle' and dets[0].x == 1.5
    pose, vel = ros_convert.odom(NS(
        pose=NS(pose=NS(position=NS(x=1.0, y=2.0), orientation=_q(0.5))),
        twist=NS(twist=NS(linear=NS(x=0.1, y=0.2), angular=NS(z=0.3)))))
    assert (pose.x, pose.y) == (1.0, 2.0) and math.isclose(pose.yaw, 0.5)
    assert vel == (0.1, 0.2, 0.3)
