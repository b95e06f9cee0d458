"""Pinhole camera (K, D) mounted on the robot: pixels ↔ rays in base_link, floor projection.

Frames: ``base_link`` is REP-103 (x forward, y left, z up, origin on the floor under the robot
centre); the optical frame is z forward, x right, y down. The camera sits at (``x_m``, ``y_m``,
``height_m``) in base_link, turned by ``yaw_rad`` (positive left) and tilted down by ``pitch_rad``
(positive looks down). Pure: numpy/OpenCV in, numpy/frozen dataclasses out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

# Columns: the optical axes (x right, y down, z forward) expressed in the camera body frame
# (x forward, y left, z up).
_BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
SUPPORTED_DISTORTION = ('plumb_bob', 'rational_polynomial', '')
MIN_IMAGE_SIDE_PX = 16  # smaller images cannot show an object the detector could measure
MAX_IMAGE_SIDE_PX = 8192
# Focal length per image width: 0.01 is a 178.9 deg field of view, 100 is 0.57 deg [1].
MIN_FOCAL_PER_WIDTH, MAX_FOCAL_PER_WIDTH = 0.01, 100.0
MAX_DISTORTION_COEFF = 1e4  # |k_i|, |p_i|: real lenses are within tens
MAX_MOUNT_OFFSET_M = 10.0
MAX_MOUNT_HEIGHT_M = 10.0


class CameraModelError(ValueError):
    """Camera intrinsics or a calibration file are unusable."""


def _finite(values: tuple[float, ...]) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in values)


def intrinsics_problem(intr: Intrinsics) -> str:
    """Why ``intr`` cannot be used, or ``''``: every check of the camera model core.

    Image size within [MIN_IMAGE_SIDE_PX, MAX_IMAGE_SIDE_PX], K finite with fx, fy > 0 and a
    plausible field of view, no skew, bottom row (0, 0, 1), the principal point inside the image,
    a supported distortion model with finite coefficients of a length OpenCV knows.
    """
    w, h = intr.width, intr.height
    if not (isinstance(w, int) and isinstance(h, int)) or not (
            MIN_IMAGE_SIDE_PX <= w <= MAX_IMAGE_SIDE_PX
            and MIN_IMAGE_SIDE_PX <= h <= MAX_IMAGE_SIDE_PX):
        return (f'image size {w}x{h} outside {MIN_IMAGE_SIDE_PX}..{MAX_IMAGE_SIDE_PX} px per '
                'side: send the camera_info of the images')
    k = intr.k
    if len(k) != 9 or not _finite(k):
        return f'K must be 9 finite numbers, got {k}: recalibrate the camera'
    fx, skew, cx, fy, cy = k[0], k[1], k[2], k[4], k[5]
    lo, hi = MIN_FOCAL_PER_WIDTH * w, MAX_FOCAL_PER_WIDTH * w
    if not (lo <= fx <= hi and lo <= fy <= hi):
        return (f'focal lengths fx={fx}, fy={fy} outside {lo:g}..{hi:g} px for a {w} px wide '
                'image (fx, fy > 0, a field of view of 0.6..179 deg): recalibrate the camera')
    if not 0.2 <= fy / fx <= 5.0:
        return f'pixel aspect fy/fx = {fy / fx:.3g} outside 0.2..5: recalibrate the camera'
    if abs(skew) > 1e-6 * fx or k[3] != 0.0 or (k[6], k[7], k[8]) != (0.0, 0.0, 1.0):
        return (f'K must be [fx 0 cx; 0 fy cy; 0 0 1] (no skew), got {k}: recalibrate the '
                'camera')
    if not (-0.5 <= cx <= w - 0.5 and -0.5 <= cy <= h - 0.5):
        return (f'principal point ({cx}, {cy}) outside the {w}x{h} image: recalibrate the '
                'camera')
    if intr.distortion_model not in SUPPORTED_DISTORTION:
        return (f'distortion model {intr.distortion_model!r} unsupported: use plumb_bob or '
                'rational_polynomial (rectify fisheye images first)')
    if len(intr.d) not in (0, 4, 5, 8, 12, 14):
        return f'D must have 0, 4, 5, 8, 12 or 14 numbers, got {len(intr.d)}'
    if not _finite(intr.d) or any(abs(c) > MAX_DISTORTION_COEFF for c in intr.d):
        return (f'distortion coefficients must be finite and within +-{MAX_DISTORTION_COEFF:g},'
                f' got {intr.d}: recalibrate the camera')
    return ''


def mounting_problem(m: Mounting) -> str:
    """Why a camera mounting cannot be used, or ``''``."""
    values = (m.x_m, m.y_m, m.height_m, m.pitch_rad, m.yaw_rad)
    if not _finite(values):
        return (f'camera mounting must be finite, got x={m.x_m}, y={m.y_m}, '
                f'height={m.height_m}, pitch={m.pitch_rad}, yaw={m.yaw_rad}')
    if abs(m.x_m) > MAX_MOUNT_OFFSET_M or abs(m.y_m) > MAX_MOUNT_OFFSET_M:
        return (f'camera position ({m.x_m}, {m.y_m}) m is more than {MAX_MOUNT_OFFSET_M:g} m '
                'from base_link')
    if not 0.0 < m.height_m <= MAX_MOUNT_HEIGHT_M:
        return f'camera height must be in (0, {MAX_MOUNT_HEIGHT_M:g}] m, got {m.height_m}'
    if not -math.pi / 2 < m.pitch_rad < math.pi / 2:
        return f'camera pitch must be in (-pi/2, pi/2), got {m.pitch_rad}'
    if not -math.pi <= m.yaw_rad <= math.pi:
        return f'camera yaw must be in [-pi, pi], got {m.yaw_rad}'
    return ''


@dataclass(frozen=True)
class Intrinsics:
    """Image size [px], 3×3 camera matrix K (row-major) and distortion D (OpenCV order)."""

    width: int
    height: int
    k: tuple[float, ...]
    d: tuple[float, ...] = ()
    distortion_model: str = 'plumb_bob'

    def __post_init__(self) -> None:
        problem = intrinsics_problem(self)
        if problem:
            raise CameraModelError(problem)

    @property
    def k_matrix(self) -> np.ndarray:
        """K as a 3×3 float64 array."""
        return np.array(self.k, dtype=np.float64).reshape(3, 3)

    @property
    def d_vector(self) -> np.ndarray:
        """D as a float64 vector (empty when there is no distortion)."""
        return np.array(self.d, dtype=np.float64)

    @property
    def distorted(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return any(c != 0.0 for c in self.d)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same lens at another resolution (K scaled, D unchanged)."""
        sx, sy = width / self.width, height / self.height
        k = list(self.k)
        k[0], k[2] = k[0] * sx, (k[2] + 0.5) * sx - 0.5
        k[4], k[5] = k[4] * sy, (k[5] + 0.5) * sy - 0.5
        return Intrinsics(width, height, tuple(k), self.d, self.distortion_model)


def pinhole_from_fov(width: int, height: int, hfov_rad: float) -> Intrinsics:
    """An ideal pinhole with square pixels, principal point at the image centre, no distortion.

    Args:
        width: image width [px].
        height: image height [px].
        hfov_rad: horizontal field of view [rad], in (0, π).
    """
    if not 0.0 < hfov_rad < math.pi:  # also refuses NaN
        raise CameraModelError(f'hfov_rad must be in (0, pi), got {hfov_rad}')
    f = (width / 2.0) / math.tan(hfov_rad / 2.0)
    return Intrinsics(width, height, (f, 0.0, (width - 1) / 2.0, 0.0, f, (height - 1) / 2.0,
                                      0.0, 0.0, 1.0), (0.0,) * 5)


def parse_camera_info_yaml(data: Any) -> Intrinsics:
    """Intrinsics from the YAML that ``camera_calibration`` / camera_info_manager write.

    Raises:
        CameraModelError: naming the missing or malformed key.
    """
    if not isinstance(data, dict):
        raise CameraModelError('camera info YAML: expected a mapping at the top level')

    def matrix(key: str, n: int | None) -> tuple[float, ...]:
        entry = data.get(key)
        values = entry.get('data') if isinstance(entry, dict) else None
        if not isinstance(values, list) or (n is not None and len(values) != n):
            raise CameraModelError(f'camera info YAML: {key}.data must be a list'
                                   + (f' of {n} numbers' if n else ''))
        try:
            return tuple(float(v) for v in values)
        except (TypeError, ValueError, OverflowError):
            raise CameraModelError(f'camera info YAML: {key}.data holds a non-number') from None

    for key in ('image_width', 'image_height'):
        if not isinstance(data.get(key), int) or isinstance(data.get(key), bool):
            raise CameraModelError(f'camera info YAML: {key} must be an integer')
    return Intrinsics(int(data['image_width']), int(data['image_height']),
                      matrix('camera_matrix', 9), matrix('distortion_coefficients', None),
                      str(data.get('distortion_model', 'plumb_bob')))


def load_camera_info_yaml(path: str | Path) -> Intrinsics:
    """Read a camera_calibration YAML file (see :func:`parse_camera_info_yaml`)."""
    try:
        raw = Path(path).read_bytes()[:CAMERA_INFO_MAX_BYTES + 1]
    except OSError as err:
        raise CameraModelError(f'cannot read camera info {path}: {err.strerror}') from None
    if len(raw) > CAMERA_INFO_MAX_BYTES:
        raise CameraModelError(f'camera info {path} is larger than {CAMERA_INFO_MAX_BYTES} '
                               'bytes: not a calibration file')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError:
        raise CameraModelError(f'camera info {path} is not text (binary file?)') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CameraModelError(f'camera info {path} is not valid YAML: {err}'[:300]) from None
    except RecursionError:
        raise CameraModelError(f'camera info {path}: nested too deeply') from None
    try:
        return parse_camera_info_yaml(data)
    except CameraModelError as err:
        raise CameraModelError(f'{path}: {err}') from None


CAMERA_INFO_MAX_BYTES = 1_000_000


def resolve_url(url: str) -> Path:
    """``file:///abs``, ``package://pkg/rel`` or a plain path → a filesystem path.

    Raises:
        CameraModelError: a ``package://`` URL naming a package that is not installed.
    """
    if url.startswith('file://'):
        return Path(url[len('file://'):])
    if url.startswith('package://'):
        from ament_index_python.packages import (  # noqa: PLC0415 — only for package:// URLs
            PackageNotFoundError,
            get_package_share_directory,
        )
        pkg, _, rel = url[len('package://'):].partition('/')
        try:
            return Path(get_package_share_directory(pkg)) / rel
        except PackageNotFoundError:
            raise CameraModelError(f'camera_info_url {url}: package {pkg!r} not found') from None
    return Path(url)


def load_camera_info_url(url: str) -> Intrinsics:
    """Intrinsics from a camera_info_url (a camera_calibration YAML; see :func:`resolve_url`)."""
    return load_camera_info_yaml(resolve_url(url))


@dataclass(frozen=True)
class Mounting:
    """Where the camera sits on the robot (base_link) [m] and how it is turned [rad]."""

    x_m: float = 0.16
    y_m: float = 0.0
    height_m: float = 0.25
    pitch_rad: float = 0.35
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        problem = mounting_problem(self)
        if problem:
            raise CameraModelError(problem)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics plus mounting: the geometry every vision component shares."""

    intrinsics: Intrinsics
    mounting: Mounting = field(default_factory=Mounting)

    @cached_property
    def position_base(self) -> np.ndarray:
        """Optical centre in base_link [m]."""
        m = self.mounting
        return np.array([m.x_m, m.y_m, m.height_m])

    @cached_property
    def rotation_base_optical(self) -> np.ndarray:
        """R such that ``v_base = R @ v_optical``."""
        m = self.mounting
        cy, sy = math.cos(m.yaw_rad), math.sin(m.yaw_rad)
        cp, sp = math.cos(m.pitch_rad), math.sin(m.pitch_rad)
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])  # +pitch tips x down
        return rz @ ry @ _BODY_FROM_OPTICAL

    def normalized(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted normalized image coordinates (x/z, y/z) of pixels ``uv`` (N×2)."""
        pts = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        if self.intrinsics.distorted:
            # The default 5 iterations leave ~0.04 px error at the corners of a wide lens.
            criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-9)
            return cv2.undistortPoints(pts, self.intrinsics.k_matrix,
                                       self.intrinsics.d_vector, None, None, None,
                                       criteria).reshape(-1, 2)
        k = self.intrinsics.k
        p = pts.reshape(-1, 2)
        return np.column_stack(((p[:, 0] - k[2]) / k[0], (p[:, 1] - k[5]) / k[4]))

    def rays_base(self, uv: np.ndarray) -> np.ndarray:
        """Directions (N×3, not normalized) in base_link of the rays through pixels ``uv``."""
        n = self.normalized(uv)
        r = self.rotation_base_optical
        return n @ r[:, :2].T + r[:, 2]

    def pixels_to_floor(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the rays through pixels ``uv`` meet the floor (z = 0).

        Returns:
            ``(xy, valid)``: N×2 floor points in base_link [m] and a mask of rays that point down
            (rays at or above the horizon have NaN points).
        """
        rays = self.rays_base(uv)
        down = rays[:, 2] < -1e-9
        t = np.where(down, -self.mounting.height_m / np.where(down, rays[:, 2], -1.0), np.nan)
        xy = self.position_base[:2] + rays[:, :2] * t[:, None]
        return xy, down

    def project_base(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels of base_link points (N×3), with distortion; and their optical depth z [m]."""
        p_opt = (np.asarray(points, dtype=np.float64) - self.position_base) @ \
            self.rotation_base_optical
        z = p_opt[:, 2]
        safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
        n = p_opt[:, :2] / safe[:, None]
        if self.intrinsics.distorted:
            obj = np.column_stack((n, np.ones(len(n))))
            uv, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), self.intrinsics.k_matrix,
                                      self.intrinsics.d_vector)
            return uv.reshape(-1, 2), z
        k = self.intrinsics.k
        return np.column_stack((n[:, 0] * k[0] + k[2], n[:, 1] * k[4] + k[5])), z

    def floor_homography(self) -> np.ndarray:
        """3×3 H mapping floor points (x, y, 1) in base_link to pixels (undistorted pinhole)."""
        r_ob = self.rotation_base_optical.T
        t = -r_ob @ self.position_base
        return self.intrinsics.k_matrix @ np.column_stack((r_ob[:, 0], r_ob[:, 1], t))

    def horizon_v(self) -> float:
        """Image row of the horizon at the image centre column (undistorted pinhole) [px]."""
        k = self.intrinsics.k
        m = self.mounting
        return k[5] - k[4] * math.tan(m.pitch_rad)


def cylinder_from_silhouette(azimuth_left_rad: float, azimuth_right_rad: float,
                             f_min_m: float) -> tuple[float, float, float] | None:
    """A vertical cylinder from its two silhouette azimuths and its nearest forward distance.

    All in the camera's horizontal heading frame (origin under the optical centre, f along the
    camera heading, l to the left). Every silhouette edge of a vertical cylinder lies in a vertical
    plane through the camera, so it has one azimuth; the edges give the bearing β and half-angle δ
    (sin δ = r / d), and the lowest image row of the blob is the base point nearest along the
    heading, ``f_min = d cos β − r``.

    Args:
        azimuth_left_rad: azimuth of the left edge (left positive) [rad].
        azimuth_right_rad: azimuth of the right edge [rad], smaller than the left one.
        f_min_m: forward distance of the nearest base point [m].

    Returns:
        ``(f, l, r)``: centre and radius [m], or None when the inputs admit no cylinder.
    """
    beta = (azimuth_left_rad + azimuth_right_rad) / 2.0
    delta = (azimuth_left_rad - azimuth_right_rad) / 2.0
    denom = math.cos(beta) - math.sin(delta)
    if delta <= 0.0 or denom <= 1e-6 or f_min_m <= 0.0:
        return None
    d = f_min_m / denom
    return d * math.cos(beta), d * math.sin(beta), d * math.sin(delta)
