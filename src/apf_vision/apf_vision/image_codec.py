"""sensor_msgs/Image payload ↔ numpy BGR, without cv_bridge. Pure: bytes in, arrays out.

Every image is checked before any byte of it reaches OpenCV: the encoding, the size (at least
:data:`~apf_vision.camera_model.MIN_IMAGE_SIDE_PX` and at most
:data:`~apf_vision.camera_model.MAX_IMAGE_SIDE_PX` per side), the row step and the buffer length.
Decoding is a numpy *view* of the message's buffer (no copy) for bgr8. Image *files* (the
tools' input) are read by :func:`read_image`, with the same size checks.
"""
from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from apf_vision.camera_model import MAX_IMAGE_SIDE_PX, MIN_IMAGE_SIDE_PX

ACCEPTED_ENCODINGS = ('bgr8', 'rgb8')
MAX_ROW_PADDING_BYTES = 4096  # step may exceed width*3 by this much (alignment), not more


class ImageFormatError(ValueError):
    """The image cannot be used: unsupported encoding or a buffer that does not match its size."""


def check_layout(encoding: str, width: int, height: int, step: int, size: int) -> None:
    """Refuse, with the reason, an image whose declared layout is unusable.

    Args:
        encoding: the message's encoding.
        width: [px].
        height: [px].
        step: bytes per row (may include padding).
        size: bytes in the data buffer.

    Raises:
        ImageFormatError: naming what is wrong and what to send instead.
    """
    if encoding not in ACCEPTED_ENCODINGS:
        raise ImageFormatError(f'encoding {encoding[:40]!r} not supported: publish bgr8 or rgb8 '
                               '(colour is needed to tell red from green)')
    if not (MIN_IMAGE_SIDE_PX <= width <= MAX_IMAGE_SIDE_PX
            and MIN_IMAGE_SIDE_PX <= height <= MAX_IMAGE_SIDE_PX):
        raise ImageFormatError(f'image size {width}x{height} outside {MIN_IMAGE_SIDE_PX}..'
                               f'{MAX_IMAGE_SIDE_PX} px per side')
    if not width * 3 <= step <= width * 3 + MAX_ROW_PADDING_BYTES:
        raise ImageFormatError(f'step {step} must be width*3 = {width * 3} (plus at most '
                               f'{MAX_ROW_PADDING_BYTES} bytes of row padding) for {encoding}')
    if size != step * height:
        raise ImageFormatError(f'data has {size} bytes, step*height = {step * height}: '
                               'malformed image')


def decode(encoding: str, width: int, height: int, step: int,
           data: bytes | memoryview | np.ndarray) -> np.ndarray:
    """An image message's fields → H×W×3 uint8 BGR array.

    Args:
        encoding: ``bgr8`` or ``rgb8`` (rgb8 is converted, so red stays red).
        width: [px].
        height: [px].
        step: bytes per row (may include padding).
        data: the pixel buffer, ``step * height`` bytes (anything with the buffer protocol).

    Returns:
        For bgr8 a read-only view of ``data`` (no copy); for rgb8 a converted copy.

    Raises:
        ImageFormatError: for other encodings (mono8, bayer, 16-bit, ...), sizes outside the
            limits, a step that does not fit the width, or a buffer of the wrong length.
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    check_layout(encoding, width, height, step, buf.size)
    img = buf.reshape(height, step)[:, :width * 3].reshape(height, width, 3)
    if encoding == 'rgb8':
        return cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    return img


def encode_bgr(img: np.ndarray) -> tuple[str, int, int, int, bytes]:
    """H×W×3 uint8 BGR array → ``(encoding, width, height, step, data)``."""
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ImageFormatError(f'expected H×W×3 uint8, got {img.shape} {img.dtype}')
    h, w = img.shape[:2]
    return 'bgr8', w, h, w * 3, np.ascontiguousarray(img).tobytes()


MAX_IMAGE_FILE_BYTES = 200_000_000  # an image file larger than this is refused unread [bytes]


@contextlib.contextmanager
def _stderr_silenced() -> Iterator[None]:
    """File descriptor 2 on /dev/null for the block (C libraries write there directly)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def read_image(path: Path) -> np.ndarray:
    """A BGR image file (any format OpenCV decodes), bounded in size.

    Read here rather than by ``cv2.imread``, which prints its own warning and returns None.

    Raises:
        OSError: missing, unreadable, or a directory.
        ValueError: larger than :data:`MAX_IMAGE_FILE_BYTES`, not an image, or a size outside
            the camera model's ``MIN_IMAGE_SIDE_PX..MAX_IMAGE_SIDE_PX`` per side.
    """
    size = path.stat().st_size
    if size > MAX_IMAGE_FILE_BYTES:
        raise ValueError(f'image {path}: {size} bytes, larger than {MAX_IMAGE_FILE_BYTES}')
    data = np.frombuffer(path.read_bytes(), np.uint8)
    with _stderr_silenced():  # libpng and OpenCV print their own lines about a broken file
        bgr = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if bgr is None:
        raise ValueError(f'image {path}: not an image file OpenCV can decode (PNG, JPEG, ...)')
    h, w = bgr.shape[:2]
    if not (MIN_IMAGE_SIDE_PX <= w <= MAX_IMAGE_SIDE_PX
            and MIN_IMAGE_SIDE_PX <= h <= MAX_IMAGE_SIDE_PX):
        raise ValueError(f'image {path}: {w}x{h} px, outside {MIN_IMAGE_SIDE_PX}..'
                         f'{MAX_IMAGE_SIDE_PX} px per side')
    return bgr
