"""The detector's debug image: masks tinted over the frame, detections outlined and labelled."""
from __future__ import annotations

import cv2
import numpy as np

from apf_vision.detector import DetectionFrame, Fit
from apf_vision.segmentation import Colour

_TINT = {Colour.RED: (0, 0, 255), Colour.GREEN: (0, 255, 0)}


def draw_debug(bgr: np.ndarray, frame: DetectionFrame) -> np.ndarray:
    """A copy of ``bgr`` with blob masks tinted and each detection labelled in base_link."""
    out = (bgr // 2).astype(np.uint8)
    for b in frame.blobs:
        x0, y0, x1, y1 = b.bbox
        roi = out[y0:y1 + 1, x0:x1 + 1]
        roi[b.mask] = (roi[b.mask] // 2 + np.array(_TINT[b.colour], np.uint8) // 2)
    for d in frame.detections:
        colour = (255, 255, 255) if d.fit is Fit.FULL else (0, 255, 255)
        u, v = round(d.u_px), round(d.v_px)
        cv2.drawMarker(out, (u, v), colour, cv2.MARKER_CROSS, 12, 1)
        label = f'{d.x_m:.2f},{d.y_m:+.2f} r{d.radius_m:.3f} c{d.confidence:.2f}'
        if d.truncated:
            label += ' T'
        cv2.putText(out, label, (max(0, u - 60), max(12, v - 8)), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    colour, 1, cv2.LINE_AA)
    return out
