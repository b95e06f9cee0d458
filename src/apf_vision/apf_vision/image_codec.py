"""sensor_msgs/Image payload ↔ numpy BGR, without cv_bridge. Pure: bytes in, arrays out."""
from __future__ import annotations

import cv2
import numpy as np

ACCEPTED_ENCODINGS = ('bgr8', 'rgb8')


class ImageFormatError(ValueError):
    """The image cannot be used: unsupported encoding or a buffer that does not match its size."""


def decode(encoding: str, width: int, height: int, step: int,
           data: bytes | memoryview) -> np.ndarray:
    """An image message's fields → H×W×3 uint8 BGR array.

    Args:
        encoding: ``bgr8`` or ``rgb8`` (rgb8 is converted, so red stays red).
        width: [px].
        height: [px].
        step: bytes per row (may include padding).
        data: the pixel buffer, ``step * height`` bytes.

    Raises:
        ImageFormatError: for other encodings (mono8, bayer, 16-bit, ...) or a size mismatch.
    """
    if encoding not in ACCEPTED_ENCODINGS:
        raise ImageFormatError(f'encoding {encoding!r} not supported: publish bgr8 or rgb8 '
                               '(colour is needed to tell red from green)')
    if width <= 0 or height <= 0:
        raise ImageFormatError(f'empty image {width}x{height}')
    if step < width * 3:
        raise ImageFormatError(f'step {step} < width*3 = {width * 3} for {encoding}')
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size != step * height:
        raise ImageFormatError(f'data has {buf.size} bytes, step*height = {step * height}: '
                               'malformed image')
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
