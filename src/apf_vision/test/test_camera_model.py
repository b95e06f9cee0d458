from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from apf_vision.camera_model import (
    CameraModel,
    CameraModelError,
    Intrinsics,
    Mounting,
    cylinder_from_silhouette,
    load_camera_info_yaml,
    pinhole_from_fov,
)
from hypothesis import given, settings
from hypothesis import strategies as st

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def default_model(d: tuple[float, ...] = (), yaw: float = 0.0) -> CameraModel:
    k = pinhole_from_fov(640, 480, math.radians(60)).k
    return CameraModel(Intrinsics(640, 480, k, d), Mounting(0.16, 0.0, 0.25, 0.35, yaw))


def test_principal_ray_meets_floor_at_pitch_distance() -> None:
    m = default_model()
    xy, ok = m.pixels_to_floor(np.array([[319.5, 239.5]]))
    assert ok[0]
    assert xy[0] == pytest.approx([0.16 + 0.25 / math.tan(0.35), 0.0])


def test_left_of_image_is_left_of_robot_and_top_is_farther() -> None:
    m = default_model()
    xy, _ = m.pixels_to_floor(np.array([[100.0, 300.0], [319.5, 300.0], [319.5, 400.0]]))
    assert xy[0, 1] > 0.05  # image left → +y (REP-103)
    assert xy[1, 0] > xy[2, 0]  # higher in the image → farther away


def test_above_horizon_is_invalid() -> None:
    m = default_model()
    xy, ok = m.pixels_to_floor(np.array([[320.0, m.horizon_v() - 5.0]]))
    assert not ok[0] and np.isnan(xy[0]).all()


@pytest.mark.parametrize('d', [(), (-0.28, 0.07, 0.001, -0.0005, 0.0)])
@pytest.mark.parametrize('yaw', [0.0, 0.3])
def test_floor_round_trip(d: tuple[float, ...], yaw: float) -> None:
    m = default_model(d, yaw)
    rng = np.random.default_rng(1)
    uv = np.column_stack((rng.uniform(20, 620, 200), rng.uniform(m.horizon_v() + 30, 470, 200)))
    xy, ok = m.pixels_to_floor(uv)
    assert ok.all()
    back, z = m.project_base(np.column_stack((xy, np.zeros(len(xy)))))
    assert (z > 0).all()
    np.testing.assert_allclose(back, uv, atol=1e-3)


def test_homography_matches_projection() -> None:
    m = default_model(yaw=0.2)
    pts = np.array([[1.0, 0.2, 0.0], [2.0, -0.5, 0.0], [0.6, 0.1, 0.0]])
    uv, _ = m.project_base(pts)
    h = m.floor_homography() @ np.column_stack((pts[:, :2], np.ones(3))).T
    np.testing.assert_allclose((h[:2] / h[2]).T, uv, atol=1e-9)


def test_load_camera_calibration_yaml() -> None:
    intr = load_camera_info_yaml(CONFIG / 'camera_info_640x480.yaml')
    ref = pinhole_from_fov(640, 480, math.radians(60))
    assert (intr.width, intr.height) == (640, 480)
    assert intr.k == pytest.approx(ref.k)
    assert not intr.distorted


@pytest.mark.parametrize(('text', 'match'), [
    ('image_width: 640\nimage_height: 480\ncamera_matrix: {data: [1, 2]}', r'camera_matrix'),
    ('image_height: 480', r'image_width'),
    ('image_width: 640\nimage_height: 480\ncamera_matrix: {data: [500,0,320,0,500,240,0,0,1]}\n'
     'distortion_model: equidistant\ndistortion_coefficients: {data: [0, 0, 0, 0]}',
     r'equidistant.*unsupported'),
])
def test_bad_calibration_files(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / 'c.yaml'
    p.write_text(text)
    with pytest.raises(CameraModelError, match=match):
        load_camera_info_yaml(p)


def test_scaled_intrinsics_keep_the_field_of_view() -> None:
    a = pinhole_from_fov(640, 480, math.radians(60))
    b = a.scaled(1280, 960)
    ref = pinhole_from_fov(1280, 960, math.radians(60))
    assert b.k == pytest.approx(ref.k)


def test_bad_mounting() -> None:
    with pytest.raises(CameraModelError, match='height'):
        Mounting(height_m=0.0)
    with pytest.raises(CameraModelError, match='pitch'):
        Mounting(pitch_rad=2.0)


@pytest.mark.parametrize(('f', 'lat', 'r'), [(1.0, 0.0, 0.05), (2.0, -0.6, 0.1), (0.4, 0.2, 0.12)])
def test_cylinder_from_exact_silhouette(f: float, lat: float, r: float) -> None:
    d = math.hypot(f, lat)
    beta, delta = math.atan2(lat, f), math.asin(r / d)
    got = cylinder_from_silhouette(beta + delta, beta - delta, f - r)
    assert got == pytest.approx((f, lat, r))
    assert cylinder_from_silhouette(beta - delta, beta + delta, f - r) is None


mountings = st.builds(Mounting, st.floats(-0.3, 0.3), st.floats(-0.2, 0.2), st.floats(0.1, 1.0),
                      st.floats(0.1, 1.0), st.floats(-0.8, 0.8))


@settings(max_examples=60, deadline=None)
@given(mountings, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_floor_round_trip_any_mounting(mount: Mounting, fu: float, fv: float) -> None:
    model = CameraModel(pinhole_from_fov(640, 480, math.radians(60)), mount)
    v_min = max(0.0, model.horizon_v() + 5.0)
    uv = np.array([[fu * 639, v_min + fv * (479 - v_min)]])
    if uv[0, 1] > 479:
        return
    xy, ok = model.pixels_to_floor(uv)
    assert ok[0]
    back, z = model.project_base(np.column_stack((xy, [0.0])))
    assert z[0] > 0
    np.testing.assert_allclose(back, uv, atol=1e-6)
