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

    def read(self) -> np.ndarray | None:
        """The next BGR frame, or None when the device failed (unplugged, end of file)."""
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

    def read(self) -> np.ndarray | None:
        """Grab and decode one frame."""
        if self._cap is None:
            return None
        ok, frame = self._cap.read()
        if not ok or frame is None or frame.ndim != 3:
            return None
        return frame

    def close(self) -> None:
        """Release the capture."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None
