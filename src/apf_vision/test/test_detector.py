"""Accuracy of the detector on frames the renderer draws (seeded), as the issue demands."""
from __future__ import annotations

import math

import numpy as np
import pytest
from apf_common.world import Floor, Pose2D, World
from apf_vision.camera_model import CameraModel
from apf_vision.detector import Detection, Detector, DetectorParams, Fit
from apf_vision.render import Renderer, RenderOptions
from apf_vision.scenes import default_camera, polar, scene
from apf_vision.segmentation import Colour

MODEL = default_camera()
DETECTOR = Detector(MODEL)
OPTIONS = {
    'clean': RenderOptions(),
    'dark_x0.7': RenderOptions(brightness=0.7),
    'bright_x1.3': RenderOptions(brightness=1.3),
    'noise_5': RenderOptions(noise_sigma=5.0, seed=3),
    'blur_3': RenderOptions(blur_ksize=3),
    'all_dark': RenderOptions(brightness=0.7, noise_sigma=5.0, blur_ksize=3, seed=4),
    'all_bright': RenderOptions(brightness=1.3, noise_sigma=5.0, blur_ksize=3, seed=5),
}


def hull_bbox(model: CameraModel, c: list[float]) -> tuple[float, float, float, float]:
    """Image bounding box of a cylinder [x, y, r, h] in base_link."""
    a = np.linspace(0, 2 * math.pi, 64, endpoint=False)
    ring = np.column_stack((c[0] + c[2] * np.cos(a), c[1] + c[2] * np.sin(a)))
    pts = np.vstack((np.column_stack((ring, np.zeros(64))),
                     np.column_stack((ring, np.full(64, c[3])))))
    uv, z = model.project_base(pts)
    assert (z > 0).all()
    return uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()


def inside(model: CameraModel, c: list[float], margin: float = 3.0) -> bool:
    u0, v0, u1, v1 = hull_bbox(model, c)
    intr = model.intrinsics
    return u0 > margin and v0 > margin and u1 < intr.width - 1 - margin and \
        v1 < intr.height - 1 - margin


def cam_range(c: list[float] | Detection) -> float:
    m = MODEL.mounting
    x, y = (c.x_m, c.y_m) if isinstance(c, Detection) else (c[0], c[1])
    return math.hypot(x - m.x_m, y - m.y_m)


def random_scene(rng: np.random.Generator) -> tuple[list[float], list[float]]:
    """A fully visible red target right of centre and a green obstacle left of it, apart."""
    while True:
        objs = []
        for side in (-1.0, 1.0):
            r = rng.uniform(0.03, 0.12)
            c = [*polar(rng.uniform(0.4, 2.5), side * rng.uniform(0.0, math.radians(26)), MODEL),
                 r, rng.uniform(0.10, 0.22)]
            objs.append(c)
        if all(inside(MODEL, c) for c in objs):
            a, b = hull_bbox(MODEL, objs[0]), hull_bbox(MODEL, objs[1])
            if a[0] > b[2] + 4 or b[0] > a[2] + 4:
                return objs[0], objs[1]


def match(dets: tuple[Detection, ...], colour: Colour, c: list[float]) -> Detection:
    same = [d for d in dets if d.colour is colour]
    assert same, f'no {colour.name} detection for {c}'
    return min(same, key=lambda d: math.hypot(d.x_m - c[0], d.y_m - c[1]))


def check(d: Detection, c: list[float], tol_scale: float = 1.0) -> None:
    rng = cam_range(c)
    err = math.hypot(d.x_m - c[0], d.y_m - c[1])
    assert err <= tol_scale * max(0.03, 0.03 * rng), \
        f'position error {err:.3f} m at range {rng:.2f} m: got ({d.x_m:.3f}, {d.y_m:.3f}), want {c}'
    assert abs(d.radius_m - c[2]) <= 0.2 * c[2] * tol_scale, f'radius {d.radius_m:.3f}, want {c[2]}'


@pytest.mark.parametrize('opt', list(OPTIONS), ids=list(OPTIONS))
@pytest.mark.parametrize('seed', range(10))
def test_accuracy_on_rendered_frames(opt: str, seed: int) -> None:
    target, obstacle = random_scene(np.random.default_rng(seed))
    img = Renderer(MODEL, scene(target, [obstacle]), OPTIONS[opt]).render(Pose2D(0, 0, 0))
    dets = DETECTOR.detect(img).detections
    assert len(dets) == 2, f'expected exactly 2 detections, got {dets}'
    for colour, c in ((Colour.RED, target), (Colour.GREEN, obstacle)):
        d = match(dets, colour, c)
        check(d, c)
        assert d.fit is Fit.FULL and not d.truncated
        assert d.confidence > 0.5


@pytest.mark.parametrize('range_m', [0.4, 0.7, 1.0, 1.5, 2.0, 2.5])
@pytest.mark.parametrize('opt', ['clean', 'all_dark', 'all_bright'])
def test_straight_ahead_ranges(range_m: float, opt: str) -> None:
    c = [*polar(range_m, 0.0, MODEL), 0.05, 0.2]
    img = Renderer(MODEL, scene(c), OPTIONS[opt]).render(Pose2D(0, 0, 0))
    dets = DETECTOR.detect(img).detections
    assert len(dets) == 1
    check(match(dets, Colour.RED, c), c)


def empty_worlds() -> list[World]:
    return [scene(), scene(floor=Floor((150, 150, 150), 'flat', 0.25)),
            scene(floor=Floor((90, 110, 120), 'checker', 0.1)),
            scene(floor=Floor((200, 200, 205), 'checker', 0.5), brightness=1.3)]


@pytest.mark.parametrize('world_index', range(4))
@pytest.mark.parametrize('opt', list(OPTIONS), ids=list(OPTIONS))
def test_no_detection_on_empty_floor(world_index: int, opt: str) -> None:
    world = empty_worlds()[world_index]
    r = Renderer(MODEL, world, OPTIONS[opt])
    # Looking across the arena, at its edge (tape and outer floor), and at a corner.
    for pose in (Pose2D(0, 0, 0), Pose2D(4.0, 0.0, 0.0), Pose2D(4.5, 2.5, 0.8)):
        frame = DETECTOR.detect(r.render(pose))
        assert frame.detections == () and frame.blobs == ()


@pytest.mark.parametrize('opt', ['clean', 'all_dark', 'all_bright'])
@pytest.mark.parametrize('side', [1.0, -1.0])
def test_partly_out_of_view_is_flagged_and_roughly_placed(opt: str, side: float) -> None:
    # Bearing puts about half of the cylinder beyond the left/right image border.
    rng = 1.2
    c = [*polar(rng, side * math.radians(30.0), MODEL), 0.08, 0.2]
    img = Renderer(MODEL, scene(None, [c]), OPTIONS[opt]).render(Pose2D(0, 0, 0))
    dets = DETECTOR.detect(img).detections
    assert len(dets) == 1
    d = dets[0]
    assert d.truncated and d.fit is not Fit.FULL
    # One edge and the base are seen: position still good, radius less so.
    err = math.hypot(d.x_m - c[0], d.y_m - c[1])
    assert err <= max(0.05, 0.05 * rng), (d, c)
    assert d.confidence < 0.8


def test_object_below_the_image_uses_the_radius_prior() -> None:
    c = [*polar(0.3, 0.0, MODEL), 0.06, 0.2]  # its base is below the bottom image row
    img = Renderer(MODEL, scene(None, [c])).render(Pose2D(0, 0, 0))
    d = DETECTOR.detect(img).detections[0]
    assert d.truncated and d.fit is Fit.EDGES  # both edges seen, the radius is the prior
    assert math.hypot(d.x_m - c[0], d.y_m - c[1]) < 0.03  # prior = true radius here


@pytest.mark.parametrize('opt', ['clean', 'all_dark', 'all_bright'])
def test_touching_side_by_side_are_split(opt: str) -> None:
    a = [*polar(1.0, 0.0, MODEL), 0.07, 0.2]
    b = [a[0], a[1] + 0.14, 0.07, 0.2]  # touching on the floor, same range
    img = Renderer(MODEL, scene(None, [a, b]), OPTIONS[opt]).render(Pose2D(0, 0, 0))
    frame = DETECTOR.detect(img)
    assert len(frame.blobs) == 1  # one merged green region ...
    assert len(frame.detections) == 2  # ... two cylinders
    for c in (a, b):
        check(match(frame.detections, Colour.GREEN, c), c)


@pytest.mark.parametrize('opt', ['clean', 'all_dark', 'all_bright'])
def test_one_behind_the_other(opt: str) -> None:
    near = [*polar(1.0, 0.0, MODEL), 0.07, 0.2]
    far = [*polar(1.6, math.radians(4.5), MODEL), 0.07, 0.2]
    img = Renderer(MODEL, scene(None, [near, far]), OPTIONS[opt]).render(Pose2D(0, 0, 0))
    frame = DETECTOR.detect(img)
    assert len(frame.blobs) == 1 and len(frame.detections) == 2
    d_near = match(frame.detections, Colour.GREEN, near)
    check(d_near, near)
    assert not d_near.truncated
    d_far = match(frame.detections, Colour.GREEN, far)
    assert d_far.truncated
    assert math.hypot(d_far.x_m - far[0], d_far.y_m - far[1]) < max(0.03, 0.03 * cam_range(far))


@pytest.mark.parametrize('red_in_front', [True, False])
def test_red_and_green_overlapping(red_in_front: bool) -> None:
    front = [*polar(1.0, 0.0, MODEL), 0.05, 0.2]
    back = [*polar(1.65, math.radians(3.5), MODEL), 0.07, 0.2]
    target, obstacle = (front, back) if red_in_front else (back, front)
    img = Renderer(MODEL, scene(target, [obstacle]), OPTIONS['all_dark']).render(Pose2D(0, 0, 0))
    dets = DETECTOR.detect(img).detections
    assert len(dets) == 2
    colour_front = Colour.RED if red_in_front else Colour.GREEN
    d_front = match(dets, colour_front, front)
    check(d_front, front)
    assert not d_front.truncated
    d_back = match(dets, Colour.GREEN if red_in_front else Colour.RED, back)
    assert d_back.truncated  # hidden partly behind the other colour
    assert math.hypot(d_back.x_m - back[0], d_back.y_m - back[1]) < 0.06


def test_distorted_lens_is_undistorted() -> None:
    from apf_vision.camera_model import Intrinsics

    intr = Intrinsics(640, 480, MODEL.intrinsics.k, (-0.25, 0.06, 0.0, 0.0, 0.0))
    model = CameraModel(intr, MODEL.mounting)
    c = [*polar(1.3, math.radians(20), model), 0.06, 0.2]
    img = Renderer(model, scene(None, [c])).render(Pose2D(0, 0, 0))
    d = Detector(model).detect(img).detections
    assert len(d) == 1
    check(d[0], c)
    # The same image read as if undistorted lands elsewhere: the distortion model matters.
    wrong = DETECTOR.detect(img).detections[0]
    assert math.hypot(wrong.x_m - c[0], wrong.y_m - c[1]) > 0.05


def test_params_limits() -> None:
    c = [*polar(1.0, 0.0, MODEL), 0.05, 0.2]
    img = Renderer(MODEL, scene(c)).render(Pose2D(0, 0, 0))
    assert Detector(MODEL, DetectorParams(max_range_m=0.8)).detect(img).detections == ()
    assert Detector(MODEL, DetectorParams(max_radius_m=0.06, default_radius_m=0.04,
                                          min_radius_m=0.01)).detect(img).detections
    with pytest.raises(ValueError, match='min_radius_m'):
        DetectorParams(min_radius_m=0.2, default_radius_m=0.1)


def test_wrong_image_size_is_an_error() -> None:
    with pytest.raises(ValueError, match='camera_info'):
        DETECTOR.detect(np.zeros((240, 320, 3), np.uint8))


@pytest.mark.parametrize('seed', range(40))
def test_random_clutter_never_raises_and_stays_sane(seed: int) -> None:
    """Arbitrary red/green shapes, noise and borders: no exception, finite plausible output."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8) // 4 + 100
    import cv2

    for _ in range(rng.integers(1, 12)):
        colour = [(30, 30, 200), (40, 170, 40)][int(rng.integers(2))]
        centre = (int(rng.integers(-50, 690)), int(rng.integers(-50, 530)))
        axes = (int(rng.integers(2, 200)), int(rng.integers(2, 200)))
        cv2.ellipse(img, centre, axes, float(rng.uniform(0, 180)), 0, 360, colour, -1)
        if rng.random() < 0.3:
            pt = (int(rng.integers(0, 640)), int(rng.integers(0, 480)))
            cv2.rectangle(img, pt, (pt[0] + int(rng.integers(1, 300)),
                                    pt[1] + int(rng.integers(1, 300))), colour, -1)
    frame = DETECTOR.detect(img)
    p = DETECTOR.params
    for d in frame.detections:
        assert all(math.isfinite(v) for v in (d.x_m, d.y_m, d.radius_m, d.confidence))
        assert p.min_radius_m <= d.radius_m <= p.max_radius_m
        assert 0.0 <= d.confidence <= 1.0
        assert d.x_m > MODEL.mounting.x_m and math.hypot(d.x_m, d.y_m) <= p.max_range_m


def hidden_scene(rng: np.random.Generator) -> tuple[list[float], list[float]]:
    """A red target partly hidden behind a nearer green obstacle on (or near) its line of sight.

    The obstacle stands 15-85 % of the way, offset sideways by less than the two radii, so it
    hides the middle, one side or the whole base of the target; both stay inside the image.
    """
    while True:
        t_rng, bearing = rng.uniform(1.0, 2.4), math.radians(rng.uniform(-20.0, 20.0))
        target = [*polar(t_rng, bearing, MODEL), rng.uniform(0.06, 0.14), rng.uniform(0.2, 0.35)]
        o_r = rng.uniform(0.03, 0.08)
        off = rng.uniform(-1.0, 1.0) * (target[2] + o_r) * 0.9
        o_rng = t_rng * rng.uniform(0.15, 0.85)
        if o_rng < 0.45 or o_rng > t_rng - target[2] - o_r - 0.05:
            continue
        ox, oy = polar(o_rng, bearing, MODEL)
        obstacle = [ox - math.sin(bearing) * off, oy + math.cos(bearing) * off, o_r,
                    rng.uniform(0.1, 0.25)]
        if inside(MODEL, target) and hull_bbox(MODEL, obstacle)[0] > 3 and \
                hull_bbox(MODEL, obstacle)[2] < MODEL.intrinsics.width - 4:
            return target, obstacle


def check_hidden(dets: tuple[Detection, ...], target: list[float],
                 obstacle: list[float], colour: Colour = Colour.RED) -> None:
    """``target``: the hidden cylinder (of ``colour``); ``obstacle``: the nearer one."""
    reds = [d for d in dets if d.colour is colour]
    assert len(reds) <= 1, f'the hidden object came out as {len(reds)} pieces: {reds}'
    for d in reds:
        rng = cam_range(target)
        err = math.hypot(d.x_m - target[0], d.y_m - target[1])
        if not d.truncated:
            assert err <= 1.5 * max(0.03, 0.03 * rng), (d, target, obstacle)
            assert abs(d.radius_m - target[2]) <= 0.3 * target[2], (d, target)
        # Bearing from the camera: within the target's silhouette, whatever the range.
        m = MODEL.mounting
        want = math.atan2(target[1] - m.y_m, target[0] - m.x_m)
        got = math.atan2(d.y_m - m.y_m, d.x_m - m.x_m)
        assert abs(got - want) <= math.asin(target[2] / rng), (d, target, obstacle)


@pytest.mark.parametrize('seed', range(12))
def test_approaching_a_target_behind_an_obstacle(seed: int) -> None:
    """The robot drives at an obstacle in line with the target, as in the collinear scene.

    From far (the target shows on both sides and above) to near (the obstacle hides its whole
    base), every frame obeys the occlusion rules of the test below.
    """
    rng = np.random.default_rng(100 + seed)
    gap = rng.uniform(0.25, 0.6)                       # obstacle centre to target centre [m]
    t_r, o_r = rng.uniform(0.07, 0.14), rng.uniform(0.03, 0.07)
    t_h, o_h = rng.uniform(0.22, 0.35), rng.uniform(0.12, 0.25)
    side = rng.uniform(-0.5, 0.5) * (t_r - o_r)
    for t_rng in np.arange(2.4, gap + 0.5, -0.1):
        target = [*polar(float(t_rng), 0.0, MODEL), t_r, t_h]
        obstacle = [target[0] - gap, side, o_r, o_h]
        img = Renderer(MODEL, scene(target, [obstacle])).render(Pose2D(0, 0, 0))
        check_hidden(DETECTOR.detect(img).detections, target, obstacle)


@pytest.mark.parametrize('hidden', [Colour.RED, Colour.GREEN], ids=['red_behind', 'green_behind'])
@pytest.mark.parametrize('seed', range(40))
def test_partly_hidden_target_is_placed_right_or_flagged(seed: int, hidden: Colour) -> None:
    """Occlusion by a nearer object: no confident wrong place, no phantom slivers.

    Where the nearer blob's outline is taken for the hidden object's base or side (the class of
    the collinear-axis defect: a 0.2 m target behind a 0.1 m obstacle came out as two 2 cm
    slivers 8 cm aside, or at 3.6 m with r = 0.3 m), the fit is wrong but looks whole.
    A detection that is not truncated must be as accurate as a fully visible one; a truncated
    one may be off, but only in range (along its bearing).
    """
    far, near = hidden_scene(np.random.default_rng(seed))
    # Either colour may stand in front: the red target behind a green obstacle, or a green
    # obstacle behind the red target.
    world = scene(far, [near]) if hidden is Colour.RED else scene(near, [far])
    img = Renderer(MODEL, world).render(Pose2D(0, 0, 0))
    check_hidden(DETECTOR.detect(img).detections, far, near, hidden)
