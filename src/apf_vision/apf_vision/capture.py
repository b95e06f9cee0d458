"""Frame sources behind a Protocol: an OpenCV VideoCapture (camera index, device or file)."""
from __future__ import annotations

from typing import Protocol

import cv2
import numpy as np


class FrameSource(Protocol):
    """Where camera_node gets frames; implementations: :class:`OpenCvSource`, test mocks."""

    def open(self) -> bool:
        """(Re)open the device; True when frames can be read."""
        ...

    def grab(self) -> bool:
        """Wait for the next frame and take it from the device; False when the device failed.

        The frame's stamp is taken when this returns (capture), before it is decoded.
        """
        ...

    def retrieve(self) -> np.ndarray | None:
        """The grabbed frame decoded to BGR, or None when the device failed (unplugged, EOF)."""
        ...

    def close(self) -> None:
        """Release the device."""
        ...


def parse_device(device: str) -> int | str:
    """``'0'`` → camera index 0; anything else (``/dev/video2``, a file) stays a path."""
    return int(device) if device.strip().isdigit() else device


class OpenCvSource:
    """cv2.VideoCapture with requested size and rate (the driver may pick the nearest mode)."""

    def __init__(self, device: str, width: int, height: int, fps: float) -> None:
        self.device = parse_device(device)
        self.width, self.height, self.fps = width, height, fps
        self._cap: cv2.VideoCapture | None = None

    def open(self) -> bool:
        """Open (or reopen) the device and request the mode."""
        self.close()
        cap = cv2.VideoCapture(self.device)
        if not cap.isOpened():
            cap.release()
            return False
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        cap.set(cv2.CAP_PROP_FPS, self.fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # newest frame, not a queue of old ones
        self._cap = cap
        return True

    def grab(self) -> bool:
        """Take the next frame from the device (not yet decoded)."""
        return self._cap is not None and bool(self._cap.grab())

    def retrieve(self) -> np.ndarray | None:
        """Decode the grabbed frame."""
        if self._cap is None:
            return None
        ok, frame = self._cap.retrieve()
        if not ok or frame is None or frame.ndim != 3:
            return None
        return frame

    def close(self) -> None:
        """Release the capture."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None
