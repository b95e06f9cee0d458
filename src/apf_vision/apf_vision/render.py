"""The fake camera's renderer: what the robot's camera sees of a world, from a pose.

Floor: a texture of the arena in world coordinates, warped into the image with one homography per
pose (``cv2.warpPerspective``). Cylinders: each is a convex prism, so its image is the convex hull
of its projected (near-plane clipped) vertices; they are drawn far to near (painter's algorithm),
the lit top cap after the side. Then optional lens distortion (one ``cv2.remap``), blur, brightness
and sensor noise from a seeded generator. Pure: numpy/OpenCV only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from apf_common.world import Cylinder, Pose2D, World

from apf_vision.camera_model import CameraModel

TARGET_BGR = (35, 30, 200)
OBSTACLE_BGR = (45, 165, 40)
SKY_BGR = (205, 195, 185)
_NEAR_M = 0.02  # near clipping plane [m]
_SEGMENTS = 48  # polygon segments per cylinder circle
_TEXTURE_RES_M = 0.02  # floor texture resolution [m/px]
_MARGIN_M = 4.0  # floor texture beyond the arena [m]
_NOISE_BANK = 6  # pre-drawn noise frames


@dataclass(frozen=True)
class RenderOptions:
    """Image degradations, applied after rendering.

    Attributes:
        noise_sigma: standard deviation of additive Gaussian noise [grey levels], 0 = none.
        brightness: multiplier on the world's lighting (0.7–1.3 is a realistic range).
        blur_ksize: Gaussian blur kernel size [px], odd; 0 or 1 = no blur.
        seed: seed of the noise generator (same seed, same images).
    """

    noise_sigma: float = 0.0
    brightness: float = 1.0
    blur_ksize: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.noise_sigma < 0.0 or self.brightness <= 0.0:
            raise ValueError('noise_sigma must be >= 0 and brightness > 0')
        if self.blur_ksize > 1 and self.blur_ksize % 2 == 0:
            raise ValueError(f'blur_ksize must be odd, got {self.blur_ksize}')


def _scaled(bgr: tuple[int, int, int], gain: float) -> tuple[float, float, float]:
    return (min(255.0, bgr[0] * gain), min(255.0, bgr[1] * gain), min(255.0, bgr[2] * gain))


def _floor_texture(world: World, gain: float) -> tuple[np.ndarray, np.ndarray, tuple[float, ...]]:
    """Floor image over the arena plus a margin; returns it, world-from-texture H, border colour."""
    a, f = world.arena, world.floor
    x0, y1 = a.x_min - _MARGIN_M, a.y_max + _MARGIN_M
    w = math.ceil((a.x_max - a.x_min + 2 * _MARGIN_M) / _TEXTURE_RES_M)
    h = math.ceil((a.y_max - a.y_min + 2 * _MARGIN_M) / _TEXTURE_RES_M)
    xs = x0 + (np.arange(w) + 0.5) * _TEXTURE_RES_M
    ys = y1 - (np.arange(h) + 0.5) * _TEXTURE_RES_M
    base = np.array(_scaled(f.color_bgr, gain), dtype=np.float32)
    outer = base * 0.7
    inside_x = (xs >= a.x_min) & (xs <= a.x_max)
    inside_y = (ys >= a.y_min) & (ys <= a.y_max)
    # Per-pixel tone: 0 outside the arena, 1 / 0.82 for the checker, 1.35 on the boundary tape.
    tone = np.zeros((h, w), dtype=np.float32)
    if f.texture == 'checker':
        px = (np.floor(xs / f.tile_m) % 2).astype(np.int8)
        py = (np.floor(ys / f.tile_m) % 2).astype(np.int8)
        inner = np.where((py[:, None] ^ px[None, :]) == 0, 1.0, 0.82).astype(np.float32)
    else:
        inner = np.ones((h, w), dtype=np.float32)
    inside = inside_y[:, None] & inside_x[None, :]
    tone[inside] = inner[inside]
    near_x = np.minimum(np.abs(xs - a.x_min), np.abs(xs - a.x_max)) < 0.02
    near_y = np.minimum(np.abs(ys - a.y_min), np.abs(ys - a.y_max)) < 0.02
    tape = ((near_x[None, :] & inside_y[:, None]) | (near_y[:, None] & inside_x[None, :]))
    tone[tape] = 1.35
    lut = np.stack([np.minimum(255.0, base * t) for t in (0.7, 0.82, 1.0, 1.35)])
    index = np.searchsorted(np.array([0.5, 0.9, 1.1]), tone).astype(np.uint8)
    img = lut.astype(np.uint8)[index]
    world_from_tex = np.array([[_TEXTURE_RES_M, 0.0, x0 + 0.5 * _TEXTURE_RES_M],
                               [0.0, -_TEXTURE_RES_M, y1 - 0.5 * _TEXTURE_RES_M],
                               [0.0, 0.0, 1.0]])
    return img, world_from_tex, tuple(float(c) for c in outer)


class Renderer:
    """Renders a world through one camera model; reuse it for every frame."""

    def __init__(self, model: CameraModel, world: World, options: RenderOptions | None = None):
        self.model = model
        self.world = world
        self.options = options or RenderOptions()
        gain = world.brightness * self.options.brightness
        self._gain = gain
        self._texture, self._world_from_tex, self._border = _floor_texture(world, gain)
        self._sky = _scaled(SKY_BGR, gain)
        intr = model.intrinsics
        self._size = (intr.width, intr.height)
        self._h_img_from_base = model.floor_homography()
        # Rows at or above the horizon (plus a guard row) get the sky: the floor homography is
        # singular there.
        self._sky_rows = int(np.clip(math.floor(model.horizon_v()) + 2, 0, intr.height))
        self._rng = np.random.default_rng(self.options.seed)
        self._noise: list[tuple[np.ndarray, np.ndarray]] = []
        if self.options.noise_sigma > 0.0:
            for _ in range(_NOISE_BANK):
                n = self._rng.standard_normal((intr.height, intr.width, 3), dtype=np.float32)
                n *= self.options.noise_sigma
                n = np.rint(n)  # round, not truncate: truncation would shrink sigma
                self._noise.append((np.clip(n, 0, 255).astype(np.uint8),
                                    np.clip(-n, 0, 255).astype(np.uint8)))
        self._distort_maps: tuple[np.ndarray, np.ndarray] | None = None
        if intr.distorted:
            # For every distorted output pixel, where it lies in the ideal pinhole image.
            u, v = np.meshgrid(np.arange(intr.width, dtype=np.float64),
                               np.arange(intr.height, dtype=np.float64))
            n = model.normalized(np.column_stack((u.ravel(), v.ravel())))
            k = intr.k
            self._distort_maps = (
                (n[:, 0] * k[0] + k[2]).reshape(u.shape).astype(np.float32),
                (n[:, 1] * k[4] + k[5]).reshape(u.shape).astype(np.float32))
        circle = np.linspace(0.0, 2.0 * math.pi, _SEGMENTS, endpoint=False)
        self._cos, self._sin = np.cos(circle), np.sin(circle)

    def render(self, robot: Pose2D, t_s: float = 0.0, out: np.ndarray | None = None) -> np.ndarray:
        """The camera image (H×W×3 uint8, BGR) with base_link at world pose ``robot``.

        Args:
            robot: base_link's pose in the world frame.
            t_s: world time [s]: moving objects are drawn where they are then
                (:meth:`apf_common.world.World.at`).
            out: if given, an H×W×3 uint8 array the image is written into (and returned).
        """
        c, s = math.cos(robot.yaw), math.sin(robot.yaw)
        base_from_world = np.array([[c, s, -(c * robot.x + s * robot.y)],
                                    [-s, c, s * robot.x - c * robot.y],
                                    [0.0, 0.0, 1.0]])
        h = self._h_img_from_base @ base_from_world @ self._world_from_tex
        o = self.options
        # Without post-processing the frame is drawn straight into ``out`` (no extra buffer).
        direct = out is not None and self._distort_maps is None and o.blur_ksize <= 1 and \
            not self._noise
        img = cv2.warpPerspective(self._texture, h, self._size, dst=out if direct else None,
                                  flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                  borderValue=self._border)
        img[:self._sky_rows] = self._sky
        world = self.world.at(t_s)
        items: list[tuple[Cylinder, tuple[int, int, int]]] = []
        if world.target is not None:
            items.append((world.target, TARGET_BGR))
        items.extend((o, OBSTACLE_BGR) for o in world.obstacles)
        cam = self.model.position_base
        placed: list[tuple[float, Cylinder, tuple[int, int, int]]] = []
        for cyl, color in items:
            bx, by = robot.to_body(cyl.x, cyl.y)
            dist = math.hypot(bx - cam[0], by - cam[1]) - cyl.radius
            placed.append((dist, Cylinder(bx, by, cyl.radius, cyl.height), color))
        placed.sort(key=lambda p: -p[0])  # far to near
        for _, cyl, color in placed:
            self._draw_cylinder(img, cyl, color)
        if self._distort_maps is not None:
            img = cv2.remap(img, *self._distort_maps, interpolation=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        if o.blur_ksize > 1:
            img = cv2.GaussianBlur(img, (o.blur_ksize, o.blur_ksize), 0)
        if self._noise:
            pos, neg = self._noise[int(self._rng.integers(len(self._noise)))]
            img = cv2.subtract(cv2.add(img, pos), neg)
        if out is not None and img is not out:
            np.copyto(out, img)
            return out
        return img

    def _draw_cylinder(self, img: np.ndarray, cyl: Cylinder, color: tuple[int, int, int]) -> None:
        """Draw one cylinder (base_link coordinates) over ``img``."""
        ring = np.column_stack((cyl.x + cyl.radius * self._cos, cyl.y + cyl.radius * self._sin))
        n = len(ring)
        bottom = np.column_stack((ring, np.zeros(n)))
        top = np.column_stack((ring, np.full(n, cyl.height)))
        verts = np.vstack((bottom, top))
        r_bo = self.model.rotation_base_optical
        z = (verts - self.model.position_base) @ r_bo[:, 2]
        if np.all(z <= _NEAR_M):
            return
        if np.any(z <= _NEAR_M):
            verts = self._clip_near(bottom, top, z[:n], z[n:])
        uv, _ = self._project_pinhole(verts)
        side = _scaled(color, self._gain * 0.85)
        self._fill(img, uv, side)
        cam_z = self.model.mounting.height_m
        if cam_z > cyl.height and np.all(z[n:] > _NEAR_M):
            cap, _ = self._project_pinhole(top)
            self._fill(img, cap, _scaled(color, self._gain * 1.05))

    @staticmethod
    def _clip_near(bottom: np.ndarray, top: np.ndarray, zb: np.ndarray,
                   zt: np.ndarray) -> np.ndarray:
        """Vertices of the prism cut by the near plane: those in front plus edge crossings."""
        pts = [bottom[zb > _NEAR_M], top[zt > _NEAR_M]]
        n = len(bottom)
        nxt = np.roll(np.arange(n), -1)
        for ring, zr in ((bottom, zb), (top, zt)):
            cross = (zr > _NEAR_M) != (zr[nxt] > _NEAR_M)
            t = (_NEAR_M - zr[cross]) / (zr[nxt][cross] - zr[cross])
            pts.append(ring[cross] + t[:, None] * (ring[nxt][cross] - ring[cross]))
        vert = (zb > _NEAR_M) != (zt > _NEAR_M)
        t = (_NEAR_M - zb[vert]) / (zt[vert] - zb[vert])
        pts.append(bottom[vert] + t[:, None] * (top[vert] - bottom[vert]))
        return np.vstack(pts)

    def _project_pinhole(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ideal pinhole projection (distortion, if any, is applied to the whole image later)."""
        p = (pts - self.model.position_base) @ self.model.rotation_base_optical
        z = np.maximum(p[:, 2], _NEAR_M)
        k = self.model.intrinsics.k
        return np.column_stack((p[:, 0] / z * k[0] + k[2], p[:, 1] / z * k[4] + k[5])), z

    @staticmethod
    def _fill(img: np.ndarray, uv: np.ndarray, color: tuple[float, float, float]) -> None:
        if len(uv) < 3:
            return
        shift = 4
        lim = 1e6
        pts = np.round(np.clip(uv, -lim, lim) * (1 << shift)).astype(np.int32)
        hull = cv2.convexHull(pts)
        cv2.fillConvexPoly(img, hull, color, lineType=cv2.LINE_AA, shift=shift)
