"""Hostile input to the vision cores: property and fuzz tests (issue 18).

Every image, camera model, mounting and parameter set is either refused with the module's own
error (a reason a user can act on) or gives finite, plausible output; nothing else escapes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from apf_common.params import ParamError
from apf_common.world import Arena, Cylinder, Pose2D, World
from apf_vision.camera_model import (
    MIN_IMAGE_SIDE_PX,
    CameraModel,
    CameraModelError,
    Intrinsics,
    Mounting,
    pinhole_from_fov,
)
from apf_vision.detector import Detection, Detector, DetectorParams, Fit, ImageError
from apf_vision.image_codec import ImageFormatError, decode
from apf_vision.node_params import CameraNodeParams, DetectorNodeParams, FakeCameraParams
from apf_vision.render import Renderer
from apf_vision.ros_convert import detections_cdr
from apf_vision.scenes import default_camera, polar, scene
from apf_vision.segmentation import Colour, SegmentationParams, find_blobs, segment
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message

from apf_msgs.msg import Detections

MODEL = default_camera()
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
wild = st.one_of(floats, st.integers(-10**6, 10**6).map(float),
                 st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1.0, math.nan, math.inf]))


# -- images --------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(st.sampled_from(['bgr8', 'rgb8', 'mono8', 'bgra8', '16UC1', '', 'BGR8', 'bgr8\x00']),
       st.integers(-5, 5000), st.integers(-5, 5000), st.integers(-5, 20000),
       st.integers(0, 200_000))
def test_decode_returns_an_image_or_says_why(enc: str, w: int, h: int, step: int, n: int) -> None:
    try:
        img = decode(enc, w, h, step, bytes(n))
    except ImageFormatError as err:
        assert str(err)
        return
    assert img.shape == (h, w, 3) and img.dtype == np.uint8
    assert w >= MIN_IMAGE_SIDE_PX and h >= MIN_IMAGE_SIDE_PX and n == step * h


@pytest.mark.parametrize(('w', 'h', 'step', 'n', 'match'), [
    (3, 3, 9, 27, 'outside 16'), (1, 1, 3, 3, 'outside 16'), (0, 0, 0, 0, 'outside 16'),
    (640, 480, 1920, 1920 * 479, 'malformed'), (100_000, 100_000, 300_000, 10, 'outside'),
    (640, 480, 10**9, 10, 'step'), (640, 480, 1919, 1919 * 480, 'step'),
])
def test_degenerate_images_are_refused_before_opencv(w: int, h: int, step: int, n: int,
                                                     match: str) -> None:
    with pytest.raises(ImageFormatError, match=match):
        decode('bgr8', w, h, step, bytes(n))


@pytest.mark.parametrize('shape', [(1, 1, 3), (3, 3, 3), (2, 500, 3), (17, 3, 3), (0, 5, 3)])
def test_segmentation_of_tiny_images_does_not_raise(shape: tuple[int, int, int]) -> None:
    img = np.zeros(shape, np.uint8)
    if 0 in shape:
        with pytest.raises(ValueError, match='expected'):
            segment(img, SegmentationParams())
        return
    img[..., 2] = 200  # red everywhere
    for blob in segment(img, SegmentationParams(min_area_px=1)):
        assert blob.area_px >= 1


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(MIN_IMAGE_SIDE_PX, 200), st.integers(MIN_IMAGE_SIDE_PX, 160),
       st.integers(0, 2**31 - 1))
def test_detector_on_random_images_gives_valid_detections(w: int, h: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    model = CameraModel(pinhole_from_fov(w, h, math.radians(60.0)), Mounting())
    img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    # Blocks of pure red / green so there are blobs to fit.
    for _ in range(4):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        img[y:y + int(rng.integers(1, 40)), x:x + int(rng.integers(1, 40))] = \
            (0, 0, 220) if rng.random() < 0.5 else (40, 200, 40)
    frame = Detector(model, DetectorParams(segmentation=SegmentationParams(min_area_px=4))) \
        .detect(img)
    for d in frame.detections:
        assert d.is_valid(), d


def test_detector_refuses_an_image_of_another_size_or_type() -> None:
    det = Detector(MODEL)
    with pytest.raises(ImageError, match='camera model is 640x480'):
        det.detect(np.zeros((3, 3, 3), np.uint8))
    with pytest.raises(ImageError, match='uint8'):
        det.detect(np.zeros((480, 640, 3), np.float32))
    with pytest.raises(ImageError, match='uint8'):
        det.detect(np.zeros((480, 640), np.uint8))


# -- camera models ---------------------------------------------------------------------------
@settings(max_examples=400, deadline=None)
@given(st.integers(-10, 10_000), st.integers(-10, 10_000), st.lists(wild, min_size=9,
                                                                     max_size=9),
       st.lists(wild, min_size=0, max_size=6))
def test_intrinsics_are_refused_or_finite(w: int, h: int, k: list[float], d: list[float]) -> None:
    try:
        intr = Intrinsics(w, h, tuple(k), tuple(d))
    except CameraModelError as err:
        assert str(err)
        return
    model = CameraModel(intr, Mounting())
    xy, ok = model.pixels_to_floor(np.array([[w / 2.0, h - 1.0]]))
    assert np.isfinite(xy[ok]).all()


@pytest.mark.parametrize(('k', 'd', 'match'), [
    ((math.inf, 0, 319.5, 0, 554.3, 239.5, 0, 0, 1), (0.0,) * 5, 'finite'),
    ((554.3, 0, 319.5, 0, math.nan, 239.5, 0, 0, 1), (0.0,) * 5, 'finite'),
    ((554.3, 0, 319.5, 0, 554.3, 239.5, 0, 0, 1), (0.0, math.nan, 0.0, 0.0, 0.0), 'distortion'),
    ((554.3, 0, 319.5, 0, 554.3, 239.5, 0, 0, 1), (math.inf, 0.0, 0.0, 0.0, 0.0), 'distortion'),
    ((-554.3, 0, 319.5, 0, 554.3, 239.5, 0, 0, 1), (0.0,) * 5, 'focal'),
    ((1e9, 0, 319.5, 0, 1e9, 239.5, 0, 0, 1), (0.0,) * 5, 'focal'),
    ((554.3, 0, 5000.0, 0, 554.3, 239.5, 0, 0, 1), (0.0,) * 5, 'principal point'),
    ((554.3, 3.0, 319.5, 0, 554.3, 239.5, 0, 0, 1), (0.0,) * 5, 'skew'),
    ((554.3, 0, 319.5, 0, 554.3, 239.5, 0, 0, 2), (0.0,) * 5, r'0 0 1'),
])
def test_bad_intrinsics_say_why(k: tuple[float, ...], d: tuple[float, ...], match: str) -> None:
    with pytest.raises(CameraModelError, match=match):
        Intrinsics(640, 480, k, d)


@settings(max_examples=300, deadline=None)
@given(wild, wild, wild, wild, wild)
def test_mountings_are_refused_or_finite(x: float, y: float, z: float, pitch: float,
                                         yaw: float) -> None:
    try:
        m = Mounting(x, y, z, pitch, yaw)
    except CameraModelError as err:
        assert str(err)
        return
    assert all(math.isfinite(v) for v in (m.x_m, m.y_m, m.height_m, m.pitch_rad, m.yaw_rad))
    assert m.height_m > 0


@pytest.mark.parametrize('field', ['x_m', 'y_m', 'height_m', 'pitch_rad', 'yaw_rad'])
def test_nan_mounting_is_refused(field: str) -> None:
    with pytest.raises(CameraModelError, match='finite'):
        Mounting(**{field: math.nan})


# -- parameters ------------------------------------------------------------------------------
PARAM_VALUES = st.one_of(floats, st.integers(-10**12, 10**12), st.booleans(),
                         st.text(max_size=8), st.lists(floats, max_size=3))


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([DetectorNodeParams, FakeCameraParams, CameraNodeParams]), st.data())
def test_parameter_tables_refuse_with_a_reason_or_build(table: type, data: st.DataObject) -> None:
    specs = table.specs()
    names = data.draw(st.lists(st.sampled_from([s.name for s in specs]), min_size=1,
                               max_size=4, unique=True))
    values = {n: data.draw(PARAM_VALUES) for n in names}
    try:
        p = table.from_mapping(values)
    except ParamError as err:
        assert str(err)
        return
    if isinstance(p, DetectorNodeParams):
        p.detector_params()
        p.mounting()
    elif isinstance(p, FakeCameraParams):
        p.intrinsics()
        p.mounting()
        p.render_options()


@pytest.mark.parametrize(('values', 'match'), [
    ({'camera_height_m': math.nan}, 'finite'), ({'camera_pitch_rad': math.inf}, 'finite'),
    ({'min_radius_m': 0.2}, 'radius'), ({'green_hue_min': 90}, 'hue'),
    ({'max_objects': 0}, 'max_objects'), ({'camera_info_url': '/nonexistent.yaml'}, 'cannot read'),
])
def test_detector_parameters_refused_with_reason(values: dict[str, object], match: str) -> None:
    with pytest.raises(ParamError, match=match):
        DetectorNodeParams.from_mapping(values)


# -- bounded work ----------------------------------------------------------------------------
def carpet(n_cols: int = 40, n_rows: int = 25, size: int = 7) -> np.ndarray:
    """A 640×480 frame with a grid of small green squares (a hedge): n_cols × n_rows blobs."""
    img = np.full((480, 640, 3), 150, np.uint8)
    for i in range(n_cols):
        for j in range(n_rows):
            x, y = 4 + i * 16, 4 + j * 19
            img[y:y + size, x:x + size] = (40, 200, 40)
    return img


def test_a_green_carpet_is_bounded_and_reported_as_clipped() -> None:
    img = carpet()
    n_blobs = len(segment(img, SegmentationParams()))
    assert n_blobs == 256  # segment's own bound (DEFAULT_MAX_BLOBS) of the 1000 squares
    found = find_blobs(img, SegmentationParams(), 64)
    assert len(found.blobs) == 64 and found.clipped > 0
    frame = Detector(MODEL, DetectorParams(max_objects=32)).detect(img)
    assert len(frame.blobs) <= 32 and len(frame.detections) <= 32 and frame.clipped > 0
    assert all(d.is_valid() for d in frame.detections)


def test_the_target_is_kept_among_many_larger_obstacles() -> None:
    img = carpet(size=12)
    t = [*polar(2.5, 0.0, MODEL), 0.03, 0.2]
    target_only = Renderer(MODEL, scene(t)).render(Pose2D(0, 0, 0))
    red = (target_only[..., 2] > 150) & (target_only[..., 1] < 80)
    img[red] = target_only[red]
    frame = Detector(MODEL, DetectorParams(max_objects=4)).detect(img)
    assert any(b.colour is Colour.RED for b in frame.blobs)
    assert frame.clipped > 0


# -- what is published -------------------------------------------------------------------------
@pytest.mark.parametrize('bad', [
    {'radius_m': math.nan}, {'radius_m': math.inf}, {'radius_m': -0.05}, {'radius_m': 0.0},
    {'x_m': math.nan}, {'y_m': -math.inf}, {'confidence': math.nan},
])
def test_invalid_detections_are_never_published(bad: dict[str, float]) -> None:
    good = dict(colour=Colour.GREEN, x_m=1.0, y_m=0.0, radius_m=0.05, confidence=0.9, u_px=1.0,
                v_px=1.0, area_px=100, truncated=False, fit=Fit.FULL)
    dets = (Detection(**good), Detection(**(good | bad)))  # type: ignore[arg-type]
    msg = deserialize_message(detections_cdr(dets, 'base_link', 0, 0), Detections)
    assert len(msg.objects) == 1 and msg.objects[0].radius == np.float32(0.05)


# -- moving world ------------------------------------------------------------------------------
def test_renderer_draws_moving_objects_where_they_are_at_the_world_time() -> None:
    from apf_common.world import Motion

    still = scene(None, [[1.2, 0.0, 0.07, 0.2]])
    moving = World(Arena(-1.0, 5.0, -3.0, 3.0), Pose2D(), None, (Cylinder(1.2, -0.6, 0.07, 0.2),),
                   obstacle_motions=(Motion(velocity=(0.0, 0.2)),))
    r_moving = Renderer(MODEL, moving)
    at_3s = r_moving.render(Pose2D(), t_s=3.0)  # 0.6 m to the left: at (1.2, 0.0)
    assert np.array_equal(at_3s, Renderer(MODEL, still).render(Pose2D()))
    assert not np.array_equal(r_moving.render(Pose2D(), t_s=0.0), at_3s)
    det = Detector(MODEL).detect(r_moving.render(Pose2D(), t_s=2.0)).detections
    assert len(det) == 1 and math.hypot(det[0].x_m - 1.2, det[0].y_m + 0.2) < 0.03


def test_fuzz_campaign_raises_nothing_and_publishes_nothing_invalid() -> None:
    from apf_vision.bench import bench_fuzz

    counts = bench_fuzz(300, seed=11)
    assert counts['exceptions'] == 0 and counts['invalid_detections'] == 0, counts
    assert counts['image_refused'] > 0 and counts['camera_refused'] > 0  # it did probe both
    assert counts['frames_detected'] > 0


def test_keep_large_buffers_is_accepted_by_glibc() -> None:
    import platform

    from apf_vision.alloc import keep_large_buffers

    ok = keep_large_buffers()
    assert isinstance(ok, bool)
    if platform.libc_ver()[0] == 'glibc':
        assert ok
    big = bytearray(4_000_000)  # still allocates and frees normally
    del big
