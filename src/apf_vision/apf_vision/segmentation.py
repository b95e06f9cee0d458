"""Colour segmentation: BGR image → red and green blobs (connected regions) with full-res masks.

Coarse-to-fine for speed: HSV thresholds on a ``downscale``-times smaller copy find where the
colours are; only those regions (padded) are converted and thresholded again at full resolution,
cleaned with morphology and split into connected components. OpenCV hue is 0..179, so red, which
wraps around 0, is two ranges. Pure: numpy/OpenCV only.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import cv2
import numpy as np

_PAIRWISE_MERGE_MAX = 16  # more rectangles than this are merged on a canvas
DEFAULT_MAX_BLOBS = 256  # per colour and frame, when the caller gives no bound


class Colour(enum.IntEnum):
    """Colour classes; values equal apf_msgs/DetectedObject kinds (TARGET=0, OBSTACLE=1)."""

    RED = 0
    GREEN = 1


@dataclass(frozen=True)
class HsvRange:
    """An inclusive box in OpenCV HSV (H 0..179, S and V 0..255)."""

    h_min: int
    h_max: int
    s_min: int = 0
    s_max: int = 255
    v_min: int = 0
    v_max: int = 255

    def __post_init__(self) -> None:
        if not (0 <= self.h_min <= self.h_max <= 179):
            raise ValueError(f'hue range must satisfy 0 <= h_min <= h_max <= 179, got '
                             f'{self.h_min}..{self.h_max}')
        if not (0 <= self.s_min <= self.s_max <= 255 and 0 <= self.v_min <= self.v_max <= 255):
            raise ValueError(f'S and V ranges must be within 0..255 and min <= max: {self}')

    @property
    def lower(self) -> tuple[int, int, int]:
        """Lower bound for ``cv2.inRange``."""
        return (self.h_min, self.s_min, self.v_min)

    @property
    def upper(self) -> tuple[int, int, int]:
        """Upper bound for ``cv2.inRange``."""
        return (self.h_max, self.s_max, self.v_max)


def _default_red() -> tuple[HsvRange, ...]:
    return (HsvRange(0, 10, 110, 255, 50, 255), HsvRange(168, 179, 110, 255, 50, 255))


def _default_green() -> tuple[HsvRange, ...]:
    return (HsvRange(40, 85, 90, 255, 40, 255),)


@dataclass(frozen=True)
class SegmentationParams:
    """Thresholds and clean-up of the colour segmentation.

    Attributes:
        red: HSV ranges of the target colour (usually two, around hue 0).
        green: HSV ranges of the obstacle colour.
        open_ksize: morphological opening kernel [px] (removes specks); 0 or 1 = off.
        close_ksize: morphological closing kernel [px] (fills holes); 0 or 1 = off.
        min_area_px: blobs smaller than this at full resolution are dropped [px²].
        downscale: the coarse pass runs on an image this many times smaller (1 = off).
    """

    red: tuple[HsvRange, ...] = field(default_factory=_default_red)
    green: tuple[HsvRange, ...] = field(default_factory=_default_green)
    open_ksize: int = 3
    close_ksize: int = 3
    min_area_px: int = 40
    downscale: int = 4

    def __post_init__(self) -> None:
        if not self.red or not self.green:
            raise ValueError('need at least one HSV range for red and for green')
        if self.downscale not in (1, 2, 3, 4):
            raise ValueError(f'downscale must be 1, 2, 3 or 4, got {self.downscale}')
        if self.min_area_px < 1:
            raise ValueError(f'min_area_px must be >= 1, got {self.min_area_px}')

    def ranges(self, colour: Colour) -> tuple[HsvRange, ...]:
        """The HSV ranges of ``colour``."""
        return self.red if colour is Colour.RED else self.green


@dataclass(frozen=True, eq=False)
class Blob:
    """One connected region of one colour.

    Attributes:
        colour: which class.
        mask: boolean mask of the blob, cropped to its bounding box.
        x0: column of ``mask[:, 0]`` in the image [px].
        y0: row of ``mask[0]`` in the image [px].
        area_px: number of pixels.
    """

    colour: Colour
    mask: np.ndarray
    x0: int
    y0: int
    area_px: int

    @property
    def bbox(self) -> tuple[int, int, int, int]:
        """``(x0, y0, x1, y1)``, inclusive [px]."""
        h, w = self.mask.shape
        return self.x0, self.y0, self.x0 + w - 1, self.y0 + h - 1

    def contains(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Whether image pixels (``u``, ``v``) belong to the blob."""
        h, w = self.mask.shape
        cu, cv_ = np.asarray(u) - self.x0, np.asarray(v) - self.y0
        inside = (cu >= 0) & (cu < w) & (cv_ >= 0) & (cv_ < h)
        out = np.zeros(np.shape(cu), dtype=bool)
        out[inside] = self.mask[cv_[inside], cu[inside]]
        return out


def threshold(hsv: np.ndarray, ranges: tuple[HsvRange, ...]) -> np.ndarray:
    """uint8 mask (255 = in any range) of an HSV image."""
    mask = cv2.inRange(hsv, ranges[0].lower, ranges[0].upper)
    for r in ranges[1:]:
        mask = cv2.bitwise_or(mask, cv2.inRange(hsv, r.lower, r.upper))
    return mask


def _merge_rects(rects: list[list[int]], width: int, height: int) -> list[list[int]]:
    """Merge overlapping ``[x0, y0, x1, y1]`` rectangles (exclusive ends) until none overlap.

    A few rectangles are merged pairwise; many (a hedge of specks) on a canvas whose connected
    regions give the merged boxes, so the cost stays linear in the image size.
    """
    if len(rects) > _PAIRWISE_MERGE_MAX:
        canvas = np.zeros((height, width), dtype=np.uint8)
        while True:
            canvas[:] = 0
            for x0, y0, x1, y1 in rects:
                canvas[y0:y1, x0:x1] = 255
            contours, _ = cv2.findContours(canvas, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            merged = []
            for c in contours:
                x, y, w, h = cv2.boundingRect(c)
                merged.append([x, y, x + w, y + h])
            if len(merged) == len(rects):
                return merged
            rects = merged
    merged_any = True
    while merged_any and len(rects) > 1:
        merged_any = False
        out: list[list[int]] = []
        for r in rects:
            for o in out:
                if r[0] < o[2] and o[0] < r[2] and r[1] < o[3] and o[1] < r[3]:
                    o[:] = [min(o[0], r[0]), min(o[1], r[1]), max(o[2], r[2]), max(o[3], r[3])]
                    merged_any = True
                    break
            else:
                out.append(list(r))
        rects = out
    return rects


def _kernel(ksize: int) -> np.ndarray | None:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (ksize, ksize)) if ksize > 1 else None


class BlobSet(NamedTuple):
    """The blobs of one image and how many were left out to keep the cost bounded."""

    blobs: list[Blob]
    clipped: int  # regions or blobs dropped beyond max_blobs (the smallest)


def segment(bgr: np.ndarray, params: SegmentationParams) -> list[Blob]:
    """Red and green blobs of a BGR image (at most DEFAULT_MAX_BLOBS per colour).

    Args:
        bgr: H×W×3 uint8 image in BGR order.
        params: thresholds and clean-up.

    Returns:
        Blobs of at least ``params.min_area_px`` pixels, red first, each largest first.
    """
    return find_blobs(bgr, params, DEFAULT_MAX_BLOBS).blobs


def _largest(items: list[tuple[int, ...]], n: int) -> tuple[list[tuple[int, ...]], int]:
    """The ``n`` largest items (area = item[0]; among equals the nearest, bottom row item[1]).

    Returns them and how many were dropped.
    """
    if len(items) <= n:
        return items, 0
    items.sort(key=lambda it: (-it[0], -it[1]))
    return items[:n], len(items) - n


def find_blobs(bgr: np.ndarray, params: SegmentationParams, max_blobs: int) -> BlobSet:
    """Red and green blobs of a BGR image, at most ``max_blobs`` of each colour (the largest).

    The cost is bounded whatever the image holds: coarse regions and fine blobs beyond
    ``max_blobs`` per colour are dropped (smallest first) before any per-blob work, and counted.

    Raises:
        ValueError: not an H×W×3 uint8 image.
    """
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8 or min(bgr.shape[:2]) < 1:
        raise ValueError(f'expected an H×W×3 uint8 BGR image, got {bgr.shape} {bgr.dtype}')
    height, width = bgr.shape[:2]
    # A tiny image has no coarse pass to speak of (and a 0-pixel resize is an OpenCV error).
    ds = max(1, min(params.downscale, height, width))
    small = bgr if ds == 1 else cv2.resize(bgr, (width // ds, height // ds),
                                           interpolation=cv2.INTER_NEAREST)
    hsv_small = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
    open_k, close_k = _kernel(params.open_ksize), _kernel(params.close_ksize)
    min_small = max(1, params.min_area_px // (ds * ds) // 2)
    pad = ds + max(params.open_ksize, params.close_ksize) + 2
    blobs: list[Blob] = []
    clipped = 0
    for colour in (Colour.RED, Colour.GREEN):
        ranges = params.ranges(colour)
        coarse = threshold(hsv_small, ranges)
        # findContours + boundingRect is ~30x cheaper than connectedComponentsWithStats here.
        contours, _ = cv2.findContours(coarse, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        boxes: list[tuple[int, ...]] = []
        for c in contours:
            x, y, w, h = cv2.boundingRect(c)
            if w * h >= min_small:
                boxes.append((w * h, y + h, x, y, w, h))
        boxes, dropped = _largest(boxes, max_blobs)
        clipped += dropped
        rects = [[max(0, x * ds - pad), max(0, y * ds - pad),
                  min(width, (x + w) * ds + pad), min(height, (y + h) * ds + pad)]
                 for _, _, x, y, w, h in boxes]
        candidates: list[tuple[int, ...]] = []
        regions: list[tuple[Any, int, int]] = []  # (fine contours, region x0, y0)
        for x0, y0, x1, y1 in _merge_rects(rects, width, height):
            hsv = cv2.cvtColor(bgr[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
            mask = threshold(hsv, ranges)
            if open_k is not None:
                mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, open_k)
            if close_k is not None:
                mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, close_k)
            fine, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            regions.append((fine, x0, y0))
            for j, c in enumerate(fine):
                bx, by, bw, bh = cv2.boundingRect(c)
                if bw * bh >= params.min_area_px:
                    candidates.append((bw * bh, y0 + by + bh, len(regions) - 1, j, x0 + bx,
                                       y0 + by, bw, bh))
        candidates, dropped = _largest(candidates, max_blobs)
        clipped += dropped
        found: list[Blob] = []
        for _, _, region, j, bx, by, bw, bh in candidates:
            # The region inside this outer contour (holes filled), restricted to its box.
            fine, rx0, ry0 = regions[region]
            crop_mask = np.zeros((bh, bw), dtype=np.uint8)
            cv2.drawContours(crop_mask, fine, j, 255, thickness=cv2.FILLED,
                             offset=(rx0 - bx, ry0 - by))
            crop = crop_mask > 0
            area = int(np.count_nonzero(crop))
            if area >= params.min_area_px:
                found.append(Blob(colour, crop, bx, by, area))
        found.sort(key=lambda b: -b.area_px)
        blobs.extend(found)
    return BlobSet(blobs, clipped)
