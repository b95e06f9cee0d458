from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from apf_common.world import Pose2D
from apf_vision.render import Renderer, RenderOptions
from apf_vision.scenes import default_camera, polar, scene
from apf_vision.segmentation import Colour, HsvRange, SegmentationParams, segment


def hsv_patch_image(hues: list[int], s: int = 200, v: int = 180) -> np.ndarray:
    """A grey image with one 30×30 square per hue, 20 px apart."""
    hsv = np.zeros((80, 60 * len(hues), 3), np.uint8)
    hsv[..., 1], hsv[..., 2] = 0, 120
    for i, h in enumerate(hues):
        hsv[25:55, 60 * i + 15:60 * i + 45] = (h, s, v)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


def test_red_is_found_on_both_sides_of_hue_zero_orange_is_not() -> None:
    img = hsv_patch_image([2, 176, 20, 60])  # red, red (wrapped), orange, green
    blobs = segment(img, SegmentationParams(downscale=1))
    reds = sorted(b.x0 for b in blobs if b.colour is Colour.RED)
    greens = [b.x0 for b in blobs if b.colour is Colour.GREEN]
    assert reds == [15, 75]
    assert greens == [195]
    # 30×30 squares; the elliptical opening rounds off a pixel at each corner.
    assert all(890 <= b.area_px <= 900 for b in blobs)


def test_grey_dark_and_pale_colours_are_not_segmented() -> None:
    img = hsv_patch_image([2, 60], s=40)  # washed out
    assert segment(img, SegmentationParams(downscale=1)) == []
    img = hsv_patch_image([2, 60], v=20)  # too dark
    assert segment(img, SegmentationParams(downscale=1)) == []


def test_specks_are_removed_and_min_area_applies() -> None:
    rng = np.random.default_rng(0)
    img = np.full((240, 320, 3), 128, np.uint8)
    ys, xs = rng.integers(0, 240, 300), rng.integers(0, 320, 300)
    far = (np.abs(ys - 105) > 12) | (np.abs(xs - 105) > 12)
    img[ys[far], xs[far]] = (0, 0, 255)  # isolated red pixels
    img[100:106, 100:106] = (0, 0, 255)  # 36 px: below the default 40
    assert segment(img, SegmentationParams(downscale=1)) == []
    img[100:110, 100:110] = (0, 0, 255)
    blobs = segment(img, SegmentationParams(downscale=1))
    assert len(blobs) == 1 and blobs[0].bbox == (100, 100, 109, 109)


@pytest.mark.parametrize('seed', range(8))
def test_coarse_to_fine_matches_full_resolution(seed: int) -> None:
    """The downscaled search pass changes where work is done, not the result."""
    model = default_camera()
    rng = np.random.default_rng(seed)
    obstacles = [[*polar(rng.uniform(0.5, 2.6), rng.uniform(-0.45, 0.45), model),
                  rng.uniform(0.03, 0.1), 0.2] for _ in range(3)]
    target = [*polar(rng.uniform(0.5, 2.6), rng.uniform(-0.45, 0.45), model), 0.05, 0.2]
    img = Renderer(model, scene(target, obstacles),
                   RenderOptions(noise_sigma=5, blur_ksize=3, seed=seed)).render(Pose2D(0, 0, 0))
    full = segment(img, SegmentationParams(downscale=1))
    assert full
    for ds in (2, 3, 4):
        coarse = segment(img, SegmentationParams(downscale=ds))
        key = sorted((b.colour, b.bbox, b.area_px) for b in coarse)
        assert key == sorted((b.colour, b.bbox, b.area_px) for b in full), ds


def test_bad_params() -> None:
    with pytest.raises(ValueError, match='hue range'):
        HsvRange(170, 10)
    with pytest.raises(ValueError, match='downscale'):
        SegmentationParams(downscale=8)
    with pytest.raises(ValueError, match='BGR'):
        segment(np.zeros((10, 10), np.uint8), SegmentationParams())


def test_blob_contains() -> None:
    img = hsv_patch_image([60])
    (b,) = segment(img, SegmentationParams(downscale=1))
    inside = b.contains(np.array([20, 14, 44, 45]), np.array([30, 30, 40, 30]))
    assert inside.tolist() == [True, False, True, False]
    assert math.isclose(b.area_px, 900, abs_tol=10)
