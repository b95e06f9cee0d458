"""sensor_msgs/Image payload ↔ numpy BGR, without cv_bridge. Pure: bytes in, arrays out.

Every image is checked before any byte of it reaches OpenCV: the encoding, the size (at least
:data:`~apf_vision.camera_model.MIN_IMAGE_SIDE_PX` and at most
:data:`~apf_vision.camera_model.MAX_IMAGE_SIDE_PX` per side), the row step and the buffer length.
Decoding is a numpy *view* of the message's buffer (no copy) for bgr8.
"""
from __future__ import annotations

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
