"""A ROS image's pixels as a JPEG for the page (scaled down, colour order fixed). Pure."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# encoding → (channels, numpy dtype, OpenCV conversion to BGR or None)
_ENCODINGS: dict[str, tuple[int, type, int | None]] = {
    'bgr8': (3, np.uint8, None),
    'rgb8': (3, np.uint8, cv2.COLOR_RGB2BGR),
    'bgra8': (4, np.uint8, cv2.COLOR_BGRA2BGR),
    'rgba8': (4, np.uint8, cv2.COLOR_RGBA2BGR),
    'mono8': (1, np.uint8, None),
    '8UC1': (1, np.uint8, None),
    '8UC3': (3, np.uint8, None),
}


class ImageFormatError(ValueError):
    """The image cannot be shown (an encoding the page does not support, or bad sizes)."""


@dataclass(frozen=True)
class RawImage:
    """The fields of a sensor_msgs/Image the encoder needs; ``data`` is not copied."""

    width: int
    height: int
    encoding: str
    step: int
    data: bytes | memoryview


def to_jpeg(img: RawImage, quality: int, max_width_px: int) -> bytes:
    """JPEG bytes of ``img``, scaled down to at most ``max_width_px`` wide.

    Raises:
        ImageFormatError: unsupported encoding, or data shorter than ``height * step``.
    """
    if img.encoding not in _ENCODINGS:
        raise ImageFormatError(f'image encoding {img.encoding!r} is not shown on the page '
                               f'(supported: {", ".join(_ENCODINGS)})')
    channels, dtype, conv = _ENCODINGS[img.encoding]
    if img.width <= 0 or img.height <= 0 or img.step < img.width * channels:
        raise ImageFormatError(f'bad image size {img.width}x{img.height}, step {img.step}')
    buf: np.ndarray = np.frombuffer(img.data, dtype=dtype)
    if buf.size < img.height * img.step:
        raise ImageFormatError(f'image data has {buf.size} bytes, {img.height * img.step} '
                               'expected (height * step)')
    rows = buf[:img.height * img.step].reshape(img.height, img.step)
    px = rows[:, :img.width * channels].reshape(img.height, img.width, channels)
    if img.width > max_width_px:
        h = max(1, round(img.height * max_width_px / img.width))
        px = cv2.resize(px, (max_width_px, h), interpolation=cv2.INTER_AREA)
        if px.ndim == 2:
            px = px[:, :, None]
    if conv is not None:
        px = cv2.cvtColor(px, conv)
    ok, enc = cv2.imencode('.jpg', px, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ImageFormatError('OpenCV could not encode the image as JPEG')
    return enc.tobytes()
