"""Where on the floor (base_link) are these pixels? A check of the camera model and mounting.

Usage::

    python -m apf_vision.pixel_to_floor [--camera-info URL] [--camera-height-m 0.25 ...] U,V ...
    python -m apf_vision.pixel_to_floor --click IMAGE      # click pixels in a window

Lay a tape measure on the floor, read pixel coordinates off a camera image, and compare.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from apf_common import cli
from apf_vision.camera_model import (
    MAX_MOUNT_HEIGHT_M,
    MAX_MOUNT_OFFSET_M,
    CameraModel,
    CameraModelError,
    Mounting,
    load_camera_info_yaml,
)
from apf_vision.image_codec import read_image
from apf_vision.scenes import default_camera

PROG = 'python -m apf_vision.pixel_to_floor'


def floor_points(model: CameraModel, pixels: list[tuple[float, float]]) -> list[str]:
    """One line per pixel: ``u,v -> x, y [m]`` or why it is not on the floor."""
    xy, ok = model.pixels_to_floor(np.array(pixels, dtype=float))
    out = []
    for (u, v), p, good in zip(pixels, xy, ok, strict=True):
        if good:
            cam = model.position_base
            rng = math.hypot(p[0] - cam[0], p[1] - cam[1])
            out.append(f'{u:.1f},{v:.1f} -> x={p[0]:.3f} m, y={p[1]:+.3f} m '
                       f'(range from camera {rng:.3f} m)')
        else:
            out.append(f'{u:.1f},{v:.1f} -> above the horizon: not on the floor')
    return out


def _pixel(text: str) -> tuple[float, float]:
    try:
        u, v = (float(p) for p in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'pixel must be U,V, got {text[:40]!r}') from None
    if not (math.isfinite(u) and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f'pixel must be finite numbers U,V, got {text[:40]!r}')
    return u, v


@cli.guard_main(PROG, cv2.error)
def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = cli.Parser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('pixels', nargs='*', type=_pixel, help='U,V pixel coordinates')
    ap.add_argument('--camera-info', type=Path, help='camera_calibration YAML (default: the '
                    '640x480, 60 deg pinhole)')
    d = Mounting()
    # The closed hull of what Mounting accepts (it refuses a height of 0 and pitch +-pi/2).
    offset = cli.float_in(-MAX_MOUNT_OFFSET_M, MAX_MOUNT_OFFSET_M)
    ap.add_argument('--camera-x-m', type=offset, default=d.x_m)
    ap.add_argument('--camera-y-m', type=offset, default=d.y_m)
    ap.add_argument('--camera-height-m', type=cli.float_in(0.0, MAX_MOUNT_HEIGHT_M),
                    default=d.height_m)
    ap.add_argument('--camera-pitch-rad', type=cli.float_in(-math.pi / 2, math.pi / 2),
                    default=d.pitch_rad)
    ap.add_argument('--camera-yaw-rad', type=cli.float_in(-math.pi, math.pi), default=d.yaw_rad)
    ap.add_argument('--click', type=Path, help='show IMAGE and print the floor point of clicks')
    args = ap.parse_args(argv)
    if not args.pixels and not args.click:
        ap.error('give U,V pixels or --click IMAGE')
    try:
        mount = Mounting(args.camera_x_m, args.camera_y_m, args.camera_height_m,
                         args.camera_pitch_rad, args.camera_yaw_rad)
        model = CameraModel(load_camera_info_yaml(args.camera_info), mount) \
            if args.camera_info else default_camera(mounting=mount)
    except CameraModelError as err:
        print(f'{PROG}: {err}', file=sys.stderr)
        return 2
    img = read_image(args.click) if args.click else None
    for line in floor_points(model, args.pixels):
        print(line)
    if img is not None:

        def on_mouse(event: int, u: int, v: int, _flags: int, _param: object) -> None:
            if event == cv2.EVENT_LBUTTONDOWN:
                print(floor_points(model, [(float(u), float(v))])[0], flush=True)

        try:
            cv2.namedWindow('pixel_to_floor')
        except cv2.error:
            print(f'{PROG}: no display for --click; pass U,V pixels instead', file=sys.stderr)
            return 2
        cv2.setMouseCallback('pixel_to_floor', on_mouse)
        cv2.imshow('pixel_to_floor', img)
        while cv2.waitKey(50) not in (27, ord('q')):
            if cv2.getWindowProperty('pixel_to_floor', cv2.WND_PROP_VISIBLE) < 1:
                break
        cv2.destroyAllWindows()
    return 0


if __name__ == '__main__':
    sys.exit(main())
