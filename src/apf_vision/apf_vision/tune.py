"""Find HSV thresholds from a sample image and write detector_node's parameter YAML.

Usage::

    python -m apf_vision.tune IMAGE [--out detector_params.yaml]
        [--red-roi X,Y,W,H] [--green-roi X,Y,W,H] [--preview preview.png]

Without ROIs the saturated pixels with red-ish (hue within 20 of 0) and green-ish (30..95) hue are
used; give ROIs (rectangles inside the target / an obstacle) when the scene has other colours.
The ranges are robust percentiles of those pixels with a margin. Load the result with
``--ros-args --params-file detector_params.yaml``.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from apf_common import cli
from apf_vision.image_codec import read_image
from apf_vision.segmentation import Colour, HsvRange, SegmentationParams, segment, threshold

PROG = 'python -m apf_vision.tune'


class TuneError(ValueError):
    """Not enough coloured pixels to derive thresholds from."""


@dataclass(frozen=True)
class Tuned:
    """HSV thresholds found, as detector_node parameter values."""

    red_hue_low_max: int
    red_hue_high_min: int
    red_sat_min: int
    red_val_min: int
    green_hue_min: int
    green_hue_max: int
    green_sat_min: int
    green_val_min: int

    def segmentation(self) -> SegmentationParams:
        """The SegmentationParams these values give."""
        return SegmentationParams(
            red=(HsvRange(0, self.red_hue_low_max, self.red_sat_min, 255, self.red_val_min),
                 HsvRange(self.red_hue_high_min, 179, self.red_sat_min, 255, self.red_val_min)),
            green=(HsvRange(self.green_hue_min, self.green_hue_max, self.green_sat_min, 255,
                            self.green_val_min),))

    def params_yaml(self, node_name: str = 'detector_node') -> str:
        """ROS 2 parameter file text, keyed ``/**/<node>`` so it applies in any namespace."""
        return yaml.safe_dump({f'/**/{node_name}': {'ros__parameters': dict(vars(self))}},
                               sort_keys=False)


def _roi_mask(shape: tuple[int, ...], roi: tuple[int, int, int, int] | None) -> np.ndarray:
    m = np.zeros(shape[:2], bool)
    if roi is None:
        m[:] = True
    else:
        x, y, w, h = roi
        m[y:y + h, x:x + w] = True
    return m


def _sat_val_min(s: np.ndarray, v: np.ndarray) -> tuple[int, int]:
    # Half of the darkest/palest few percent: keeps shadowed sides, still far above grey floor.
    return (int(np.clip(0.5 * np.percentile(s, 3), 50, 200)),
            int(np.clip(0.5 * np.percentile(v, 3), 20, 200)))


def tune(bgr: np.ndarray, red_roi: tuple[int, int, int, int] | None = None,
         green_roi: tuple[int, int, int, int] | None = None, min_pixels: int = 30) -> Tuned:
    """HSV thresholds for the red target and green obstacles seen in ``bgr``.

    Raises:
        TuneError: when fewer than ``min_pixels`` red or green pixels are found.
    """
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    h, s, v = (hsv[..., i].astype(int) for i in range(3))
    coloured = (s >= 70) & (v >= 30)
    red = coloured & ((h <= 20) | (h >= 160)) & _roi_mask(bgr.shape, red_roi)
    green = coloured & (h >= 30) & (h <= 95) & _roi_mask(bgr.shape, green_roi)
    for name, m in (('red', red), ('green', green)):
        if int(m.sum()) < min_pixels:
            raise TuneError(f'only {int(m.sum())} {name} pixels found (need {min_pixels}): '
                            f'give --{name}-roi around the {name} object')
    hr = np.where(h[red] >= 90, h[red] - 180, h[red])  # unwrap red around 0
    lo, hi = np.percentile(hr, [1, 99])
    rs, rv = _sat_val_min(s[red], v[red])
    gl, gh = np.percentile(h[green], [1, 99])
    gs, gv = _sat_val_min(s[green], v[green])
    return Tuned(red_hue_low_max=int(np.clip(hi + 4, 2, 30)),
                 red_hue_high_min=int(np.clip(180 + min(lo, 0) - 4, 150, 179)),
                 red_sat_min=rs, red_val_min=rv,
                 green_hue_min=int(np.clip(gl - 6, 25, 90)),
                 green_hue_max=int(np.clip(gh + 6, 45, 100)),
                 green_sat_min=gs, green_val_min=gv)


def write_image(path: Path, bgr: np.ndarray) -> None:
    """Write ``bgr`` in the format ``path``'s extension names.

    Raises:
        OSError: the file cannot be written.
        ValueError: an extension OpenCV has no encoder for.
    """
    try:
        ok, data = cv2.imencode(path.suffix, bgr)
    except cv2.error:  # no encoder for the extension (or none given)
        ok = False
    if not ok:
        raise ValueError(f'{path}: cannot write {path.suffix or "extension-less"} images: use '
                         '.png or .jpg')
    path.write_bytes(data.tobytes())


def _roi(text: str) -> tuple[int, int, int, int]:
    try:
        parts = [int(p) for p in text.split(',')]
    except ValueError:
        parts = []
    if len(parts) != 4 or min(parts[:2]) < 0 or min(parts[2:]) <= 0:
        raise argparse.ArgumentTypeError(
            f'ROI must be X,Y,W,H with X,Y >= 0 and W,H > 0, got {text[:40]!r}')
    return parts[0], parts[1], parts[2], parts[3]


@cli.guard_main(PROG)
def main(argv: list[str] | None = None) -> int:
    """Command line entry point; exit status 1 when too few coloured pixels are found."""
    ap = cli.Parser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('image', type=Path)
    ap.add_argument('--out', type=cli.output_file, default=Path('detector_params.yaml'))
    ap.add_argument('--red-roi', type=_roi)
    ap.add_argument('--green-roi', type=_roi)
    ap.add_argument('--preview', type=cli.output_file,
                    help='write the masks found with the new values')
    args = ap.parse_args(argv)
    if args.preview and not cv2.haveImageWriter(str(args.preview)):
        ap.error(f'argument --preview: cannot write {args.preview.suffix or "extension-less"} '
                 'images: use .png or .jpg')
    bgr = read_image(args.image)
    try:
        tuned = tune(bgr, args.red_roi, args.green_roi)
    except TuneError as err:
        print(f'{PROG}: {err}', file=sys.stderr)
        return 1
    args.out.write_text(tuned.params_yaml())
    seg = tuned.segmentation()
    blobs = segment(bgr, seg)
    n_red = sum(b.colour is Colour.RED for b in blobs)
    print(f'wrote {args.out}: {vars(tuned)}')
    print(f'with these values: {n_red} red and {len(blobs) - n_red} green blobs in the image')
    if args.preview:
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        prev = bgr // 3
        prev[threshold(hsv, seg.red) > 0] = (0, 0, 255)
        prev[threshold(hsv, seg.green) > 0] = (0, 255, 0)
        write_image(args.preview, prev)
    return 0


if __name__ == '__main__':
    sys.exit(main())
