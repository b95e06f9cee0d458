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


class CameraModelError(ValueError):
    """Camera intrinsics or a calibration file are unusable."""


@dataclass(frozen=True)
class Intrinsics:
    """Image size [px], 3×3 camera matrix K (row-major) and distortion D (OpenCV order)."""

    width: int
    height: int
    k: tuple[float, ...]
    d: tuple[float, ...] = ()
    distortion_model: str = 'plumb_bob'

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise CameraModelError(f'image size must be positive, got {self.width}x{self.height}')
        if len(self.k) != 9 or self.k[0] <= 0.0 or self.k[4] <= 0.0:
            raise CameraModelError(f'K must be 9 numbers with fx, fy > 0, got {self.k}')
        if self.distortion_model not in SUPPORTED_DISTORTION:
            raise CameraModelError(
                f'distortion model {self.distortion_model!r} unsupported: use plumb_bob or '
                'rational_polynomial (rectify fisheye images first)')
        if len(self.d) not in (0, 4, 5, 8, 12, 14):
            raise CameraModelError(f'D must have 0, 4, 5, 8, 12 or 14 numbers, got {len(self.d)}')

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
    if not 0.0 < hfov_rad < math.pi:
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
        except (TypeError, ValueError):
            raise CameraModelError(f'camera info YAML: {key}.data holds a non-number') from None

    for key in ('image_width', 'image_height'):
        if not isinstance(data.get(key), int):
            raise CameraModelError(f'camera info YAML: {key} must be an integer')
    return Intrinsics(int(data['image_width']), int(data['image_height']),
                      matrix('camera_matrix', 9), matrix('distortion_coefficients', None),
                      str(data.get('distortion_model', 'plumb_bob')))


def load_camera_info_yaml(path: str | Path) -> Intrinsics:
    """Read a camera_calibration YAML file (see :func:`parse_camera_info_yaml`)."""
    try:
        return parse_camera_info_yaml(yaml.safe_load(Path(path).read_text()))
    except OSError as err:
        raise CameraModelError(f'cannot read camera info {path}: {err.strerror}') from None
    except yaml.YAMLError as err:
        raise CameraModelError(f'camera info {path} is not valid YAML: {err}') from None


@dataclass(frozen=True)
class Mounting:
    """Where the camera sits on the robot (base_link) [m] and how it is turned [rad]."""

    x_m: float = 0.16
    y_m: float = 0.0
    height_m: float = 0.25
    pitch_rad: float = 0.35
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.height_m <= 0.0:
            raise CameraModelError(f'camera height must be > 0 m, got {self.height_m}')
        if not -math.pi / 2 < self.pitch_rad < math.pi / 2:
            raise CameraModelError(f'camera pitch must be in (-pi/2, pi/2), got {self.pitch_rad}')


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
