from __future__ import annotations

import math

import numpy as np
import pytest
from apf_common.world import Floor, Pose2D
from apf_vision.render import OBSTACLE_BGR, TARGET_BGR, Renderer, RenderOptions
from apf_vision.scenes import default_camera, polar, scene

MODEL = default_camera()


def test_seeded_noise_is_reproducible_and_has_the_requested_sigma() -> None:
    w = scene(floor=Floor((128, 128, 128), 'flat', 0.25))
    clean = Renderer(MODEL, w).render(Pose2D(0, 0, 0)).astype(float)
    a = Renderer(MODEL, w, RenderOptions(noise_sigma=5.0, seed=1)).render(Pose2D(0, 0, 0))
    b = Renderer(MODEL, w, RenderOptions(noise_sigma=5.0, seed=1)).render(Pose2D(0, 0, 0))
    c = Renderer(MODEL, w, RenderOptions(noise_sigma=5.0, seed=2)).render(Pose2D(0, 0, 0))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    rows = slice(100, 480)  # the floor, away from the horizon
    assert np.std(a[rows].astype(float) - clean[rows]) == pytest.approx(5.0, rel=0.05)


def test_brightness_scales_the_image() -> None:
    w = scene(floor=Floor((100, 100, 100), 'flat', 0.25))
    base = Renderer(MODEL, w).render(Pose2D(0, 0, 0))[200:].mean()
    dark = Renderer(MODEL, w, RenderOptions(brightness=0.7)).render(Pose2D(0, 0, 0))[200:].mean()
    assert dark / base == pytest.approx(0.7, rel=0.02)


def test_blur_softens_edges() -> None:
    w = scene([*polar(1.0, 0.0, MODEL), 0.05, 0.2])
    sharp = Renderer(MODEL, w).render(Pose2D(0, 0, 0)).astype(float)
    soft = Renderer(MODEL, w, RenderOptions(blur_ksize=5)).render(Pose2D(0, 0, 0)).astype(float)
    assert np.abs(np.diff(soft, axis=1)).max() < np.abs(np.diff(sharp, axis=1)).max()


def test_cylinder_base_lands_where_the_camera_model_projects_it() -> None:
    c = [*polar(1.5, 0.2, MODEL), 0.06, 0.2]
    img = Renderer(MODEL, scene(c)).render(Pose2D(0, 0, 0))
    red = (img[..., 2] > 150) & (img[..., 1] < 80)
    ys, xs = np.nonzero(red)
    # Image rows are lines of constant forward distance (no roll), so the lowest red pixel is
    # the base circle's point nearest along the camera heading (what the detector relies on).
    near = [c[0] - c[2], c[1], 0.0]
    uv, _ = MODEL.project_base(np.array([near]))
    u, v = uv[0]
    assert ys.max() == pytest.approx(v, abs=1.5)
    assert xs[ys == ys.max()].mean() == pytest.approx(u, abs=3.0)


def test_nearer_object_occludes_farther_one() -> None:
    near = [*polar(1.0, 0.0, MODEL), 0.06, 0.2]
    far = [*polar(2.0, 0.0, MODEL), 0.08, 0.2]
    for target, obstacle, colour in ((near, [far], TARGET_BGR), (far, [near], OBSTACLE_BGR)):
        img = Renderer(MODEL, scene(target, obstacle)).render(Pose2D(0, 0, 0))
        uv, _ = MODEL.project_base(np.array([[near[0], near[1], 0.1]]))
        u, v = uv[0]
        px = img[round(v), round(u)].astype(float)
        side = np.array(colour) * 0.85
        assert np.abs(px - side).max() < 3, (px, colour)


def test_world_pose_moves_the_view() -> None:
    w = scene([3.0, 0.0, 0.05, 0.2])
    r = Renderer(MODEL, w)
    ahead = r.render(Pose2D(0, 0, 0))
    assert ((ahead[..., 2] > 150) & (ahead[..., 1] < 80)).sum() > 50
    turned = r.render(Pose2D(0, 0, math.pi / 2))  # target now behind the right shoulder
    assert ((turned[..., 2] > 150) & (turned[..., 1] < 80)).sum() == 0
    # Driving towards it makes it bigger.
    closer = r.render(Pose2D(1.5, 0, 0))
    assert ((closer[..., 2] > 150) & (closer[..., 1] < 80)).sum() > \
        2 * ((ahead[..., 2] > 150) & (ahead[..., 1] < 80)).sum()


@pytest.mark.parametrize(('x', 'seen'), [(0.2, True), (0.3, True), (0.16, None), (0.05, None),
                                         (-0.5, False)])
def test_objects_at_or_behind_the_camera_do_not_break_rendering(x: float,
                                                                seen: bool | None) -> None:
    img = Renderer(MODEL, scene(None, [[x, 0.0, 0.1, 0.2]])).render(Pose2D(0, 0, 0))
    assert img.shape == (480, 640, 3)
    green = (img[..., 1] > 120) & (img[..., 2] < 80)
    if seen is False:
        assert green.sum() == 0  # entirely behind
    elif seen:
        assert green[-1].sum() > 0  # reaches the bottom of the view


def test_checker_floor_tiles() -> None:
    w = scene(floor=Floor((150, 150, 150), 'checker', 0.25))
    img = Renderer(MODEL, w).render(Pose2D(0.0, 0.0, 0.0))
    # Floor points in the middle of two neighbouring tiles.
    pts = np.array([[1.125, 0.125, 0.0], [1.375, 0.125, 0.0]])
    uv, _ = MODEL.project_base(pts)
    a, b = (img[round(v), round(u)].astype(float) for u, v in uv)
    assert {round(a[0]), round(b[0])} == {150, round(150 * 0.82)}


@pytest.mark.parametrize('opts', [RenderOptions(), RenderOptions(noise_sigma=3.0, blur_ksize=3,
                                                                  seed=4)])
def test_render_into_a_buffer_gives_the_same_image(opts: RenderOptions) -> None:
    import array

    m = default_camera()
    world = scene([*polar(1.2, 0.1, m), 0.05, 0.2], [[*polar(0.8, -0.2, m), 0.07, 0.2]])
    buf = array.array('B', bytes(640 * 480 * 3))
    view = np.frombuffer(buf, np.uint8).reshape(480, 640, 3)
    got = Renderer(m, world, opts).render(Pose2D(0.1, 0.05, 0.1), out=view)
    assert got is view
    assert np.array_equal(view, Renderer(m, world, opts).render(Pose2D(0.1, 0.05, 0.1)))
