"""Memory of the floor the camera has observed, in odom: where an unseen obstacle cannot stand.

The camera is the only obstacle sensor and sees a ±30° wedge between ~0.4 m and 2.5 m from the
lens. An obstacle is *detected* when its centre lies in that wedge and is not hidden behind a
nearer object. So a frame tells, for every floor point ``c`` of the wedge outside the shadows of
the detected objects, "no undetected obstacle has its centre at ``c``". :class:`SeenSpace`
remembers those points; :meth:`SeenSpace.swept_unknown` lists the cells, not remembered, where
the centre of an obstacle of radius up to ``seen_object_radius_m`` could touch the robot's
footprint swept along a segment — only where there are none may the robot translate.

**Representation: a small rolling grid of last-seen times.** ``seen_window_m`` × ``seen_window_m``
around the robot with ``seen_cell_m`` cells (8 m / 0.04 m: 200 × 200 float64 = 320 kB, fixed;
float64 because the times are stamps since the epoch: float32 resolves them only to 128 s);
the window re-centres by whole cells when the robot nears its edge, forgetting what falls out.
Chosen over polar sectors (they are tied to one viewpoint: once the robot moves, "behind the
obstacle seen from there" is a region no sector around the new pose describes) and over
free-space polygons (the union of wedges minus shadows is non-convex and grows with every
frame; clipping it needs a polygon library and costs more than marking a few thousand cells).
A frame marks the cells of its wedge's bounding box (≈ 50 × 63 cells at the defaults) with a
few numpy operations; the check of a swept footprint reads a few hundred cells. Times instead of
booleans let the memory expire (``seen_memory_s``): an obstacle may be put down later.

Conservative by construction:

* a cell counts as seen when its *centre* was in the wedge; the swept footprint is widened by
  ``seen_object_radius_m`` plus half a cell diagonal, so an obstacle of that radius overlapping
  the footprint has its centre in a checked cell;
* a shadow starts at the detected object's centre range and spans its angular half-width (the
  detector misses an object behind a nearer one only while the nearer one covers its centre);
* floor beside a tracked object (within its radius + the robot's + ``seen_object_radius_m``)
  does not block (see :meth:`SeenSpace.swept_unknown`): it is tracked, the safety filter keeps
  the margin to it;
* the body's own disk is free wherever the robot has been, and at start-up the disk of
  ``seen_start_free_m`` around the first pose is taken as free: the camera cannot see there
  (the lens's blind zone), so nothing may stand there when the robot is put down.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D

_NEVER = -np.inf
_BIN_RAD = math.radians(0.25)  # bearing bins of the shadow test [rad]
# Floor within an object's radius plus this many seen_object_radius_m of a tracked object does
# not block (see SeenSpace.swept_unknown).
LIFT_OBJECT_RADII = 1.0
LIFT_ROBOT_RADII = 0.85


@dataclass(frozen=True)
class ViewWedge:
    """The part of the floor where the detector reports an object's centre (base_link).

    Attributes:
        camera_x_m: lens ahead of base_link [m].
        half_fov_rad: half the horizontal field of view, less a margin [rad].
        min_range_m: nearest reported centre distance from the lens [m].
        max_range_m: farthest reported centre distance from the lens [m].
    """

    camera_x_m: float
    half_fov_rad: float
    min_range_m: float
    max_range_m: float


@dataclass(frozen=True)
class Shadow:
    """Floor hidden behind one detected object (lens-relative polar) [m, rad]."""

    range_m: float
    bearing_rad: float
    half_width_rad: float
    radius_m: float


class SeenSpace:
    """Rolling grid (odom) of the time each cell was last observed free of obstacle centres."""

    def __init__(self, cell_m: float, window_m: float, memory_s: float,
                 object_radius_m: float) -> None:
        """Make an empty memory.

        Args:
            cell_m: cell size [m].
            window_m: side of the square window kept around the robot [m].
            memory_s: an observation counts for this long [s].
            object_radius_m: largest radius of an obstacle that may stand on unobserved floor [m].
        """
        self.cell_m = cell_m
        self.n = max(8, math.ceil(window_m / cell_m))
        self.memory_s = memory_s
        self.object_radius_m = object_radius_m
        self._t = np.full((self.n, self.n), _NEVER, dtype=np.float64)
        self._i0 = 0  # odom cell index of the window's row/column 0 (x, y)
        self._j0 = 0
        self._started = False
        self._now = 0.0

    @property
    def nbytes(self) -> int:
        """Memory held by the grid [bytes] (fixed)."""
        return int(self._t.nbytes)

    def clear(self) -> None:
        """Forget everything; the next pose is a new start."""
        self._t.fill(_NEVER)
        self._started = False

    # ------------------------------------------------------------------ window
    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self.cell_m), math.floor(y / self.cell_m)

    def _recentre(self, x: float, y: float) -> None:
        """Keep the robot within the middle half of the window (shift by whole cells)."""
        ci, cj = self._cell(x, y)
        half = self.n // 2
        di = ci - (self._i0 + half)
        dj = cj - (self._j0 + half)
        quarter = self.n // 4
        if abs(di) <= quarter and abs(dj) <= quarter and self._started:
            return
        if not self._started:
            self._i0, self._j0 = ci - half, cj - half
            return
        shifted = np.full_like(self._t, _NEVER)
        n = self.n
        src_i = slice(max(0, di), min(n, n + di))
        dst_i = slice(max(0, -di), min(n, n - di))
        src_j = slice(max(0, dj), min(n, n + dj))
        dst_j = slice(max(0, -dj), min(n, n - dj))
        if src_i.start < src_i.stop and src_j.start < src_j.stop:
            shifted[dst_i, dst_j] = self._t[src_i, src_j]
        self._t = shifted
        self._i0 += di
        self._j0 += dj

    def _box(self, x0: float, x1: float, y0: float, y1: float
             ) -> tuple[slice, slice, npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
        """Window slices and cell-centre coordinates (odom) of a bounding box."""
        c = self.cell_m
        i_lo = max(math.floor(x0 / c) - self._i0, 0)
        i_hi = min(math.floor(x1 / c) - self._i0 + 1, self.n)
        j_lo = max(math.floor(y0 / c) - self._j0, 0)
        j_hi = min(math.floor(y1 / c) - self._j0 + 1, self.n)
        if i_lo >= i_hi or j_lo >= j_hi:
            return None
        xs = (np.arange(i_lo, i_hi, dtype=np.float64) + self._i0 + 0.5) * c
        ys = (np.arange(j_lo, j_hi, dtype=np.float64) + self._j0 + 0.5) * c
        return slice(i_lo, i_hi), slice(j_lo, j_hi), xs, ys

    # ------------------------------------------------------------------ marking
    def mark_body(self, now_s: float, pose: Pose2D, radius_m: float) -> None:
        """The robot's own disk is free; the first call also frees the start disk.

        Call at every tick with the current pose (and once with ``start_free_m`` at start-up:
        :meth:`start`).
        """
        self._now = now_s
        self._recentre(pose.x, pose.y)
        self._started = True
        self._mark_disk(now_s, pose.x, pose.y, radius_m)

    def start(self, now_s: float, pose: Pose2D, start_free_m: float) -> None:
        """First pose: the blind disk of ``start_free_m`` around it is taken as free."""
        self.clear()
        self._recentre(pose.x, pose.y)
        self._started = True
        self._now = now_s
        self._mark_disk(now_s, pose.x, pose.y, start_free_m)

    @property
    def started(self) -> bool:
        """Whether :meth:`start` (or :meth:`mark_body`) has run."""
        return self._started

    def _mark_disk(self, now_s: float, x: float, y: float, r: float) -> None:
        box = self._box(x - r, x + r, y - r, y + r)
        if box is None:
            return
        si, sj, xs, ys = box
        inside = (xs[:, None] - x) ** 2 + (ys[None, :] - y) ** 2 <= r * r
        view = self._t[si, sj]
        view[inside] = now_s

    def forget_disk(self, x: float, y: float, r: float) -> None:
        """Mark a disk (odom) unobserved again: where a remembered obstacle was forgotten."""
        box = self._box(x - r, x + r, y - r, y + r)
        if box is None:
            return
        si, sj, xs, ys = box
        inside = (xs[:, None] - x) ** 2 + (ys[None, :] - y) ** 2 <= r * r
        view = self._t[si, sj]
        view[inside] = _NEVER

    def mark_frame(self, stamp_s: float, pose: Pose2D, wedge: ViewWedge,
                   objects: Sequence[tuple[float, float, float]]) -> None:
        """One camera frame: its wedge, minus the shadows of ``objects``, was observed.

        Args:
            stamp_s: capture time [s].
            pose: robot pose (odom) at the capture time.
            wedge: where the detector reports objects.
            objects: every detected object of the frame as (x, y, radius) in base_link [m],
                whatever its kind or confidence (each hides what is behind it).
        """
        if not self._started:
            return
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cx, cy = pose.x + c * wedge.camera_x_m, pose.y + s * wedge.camera_x_m
        r = wedge.max_range_m
        h = wedge.half_fov_rad
        # Bounding box of the wedge (apex, both far corners, the far arc's extreme points).
        pts = [(cx, cy)]
        for a in (-h, h, 0.0):
            pts.append((cx + r * math.cos(pose.yaw + a), cy + r * math.sin(pose.yaw + a)))
        for k in range(-3, 4):  # axis extremes of the arc within the wedge
            a = 0.5 * math.pi * k
            rel = math.atan2(math.sin(a - pose.yaw), math.cos(a - pose.yaw))
            if abs(rel) <= h:
                pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        xs_b, ys_b = [p[0] for p in pts], [p[1] for p in pts]
        box = self._box(min(xs_b), max(xs_b), min(ys_b), max(ys_b))
        if box is None:
            return
        si, sj, xs, ys = box
        dx = xs[:, None] - cx
        dy = ys[None, :] - cy
        fwd = c * dx + s * dy
        left = -s * dx + c * dy
        r2 = fwd * fwd + left * left
        seen = (r2 >= wedge.min_range_m ** 2) & (r2 <= wedge.max_range_m ** 2)
        if h < 0.5 * math.pi:
            # |bearing| <= h without an arctan per cell: ahead, within tan(h) of the axis
            # (cells on the wedge's edges are taken as the arctan test takes them, to rounding).
            seen &= (fwd > 0.0) & (np.abs(left) <= math.tan(h) * fwd)
        else:
            seen &= np.abs(np.arctan2(left, fwd)) <= h
        if objects:
            # Shadows through bearing bins: per bin the nearest range an object hides from, so
            # the cost is one slice per object plus one lookup per cell (200 blobs stay cheap).
            nbins = math.ceil(2.0 * h / _BIN_RAD) + 1
            hide_from = np.full(nbins, np.inf)
            for ox, oy, orad in objects:
                ofwd, oleft = ox - wedge.camera_x_m, oy
                d = math.hypot(ofwd, oleft)
                if d <= 1e-6:
                    continue
                b = math.atan2(oleft, ofwd)
                half = math.asin(min(1.0, orad / d))
                lo = max(0, math.floor((b - half + h) / _BIN_RAD))
                hi = min(nbins - 1, math.floor((b + half + h) / _BIN_RAD))
                if lo <= hi:
                    np.minimum(hide_from[lo:hi + 1], d, out=hide_from[lo:hi + 1])
            bearing = np.arctan2(left, fwd)
            idx = np.clip(((bearing + h) / _BIN_RAD).astype(np.int64), 0, nbins - 1)
            seen &= np.sqrt(r2) <= hide_from[idx]
        # A detected object's own disk is never free floor: should its track go astray (be
        # forgotten, or drawn onto another object's detections), the floor where it stands
        # stays unobserved. (Tracked objects lift a larger disk round themselves in
        # swept_unknown, so passing beside one is not blocked.)
        c = self.cell_m
        for ox, oy, orad in objects:
            wx, wy = pose.to_world(ox, oy)
            r = orad + c
            i_lo = max(math.floor((wx - r) / c) - self._i0 - si.start, 0)
            i_hi = min(math.floor((wx + r) / c) - self._i0 - si.start + 1, len(xs))
            j_lo = max(math.floor((wy - r) / c) - self._j0 - sj.start, 0)
            j_hi = min(math.floor((wy + r) / c) - self._j0 - sj.start + 1, len(ys))
            if i_lo < i_hi and j_lo < j_hi:
                sub = (xs[i_lo:i_hi, None] - wx) ** 2 + (ys[None, j_lo:j_hi] - wy) ** 2 <= r * r
                seen[i_lo:i_hi, j_lo:j_hi] &= ~sub
        view = self._t[si, sj]
        view[seen] = stamp_s

    # ------------------------------------------------------------------ queries
    def swept_unknown(self, now_s: float, a: tuple[float, float], b: tuple[float, float],
                      radius_m: float, *, objects: npt.NDArray[np.float64] | None = None,
                      widen_m: float = 0.0, walls: npt.NDArray[np.float64] | None = None
                      ) -> npt.NDArray[np.float64]:
        """Cells where an unseen obstacle could touch a disk of ``radius_m`` swept from a to b.

        ``objects`` (N, 3: x, y, radius, odom) are the tracked objects: a cell closer to one
        than its radius + 0.85 ``radius_m`` + ``object_radius_m`` does not count. The floor
        right behind an obstacle lies in its shadow while the robot approaches and in the lens's
        blind zone once the robot is beside it: no viewpoint on a path round it observes it,
        and without this the robot could never pass an obstacle. An obstacle hidden there
        would stand directly behind the tracked one (seen from the approach); the camera sees
        a same-height object behind another above it, and the safety filter takes it as soon
        as it is detected (a known limit: a taller obstacle hiding a small one). The lift is
        kept smaller than the stand-off the robot keeps (robot + margins): a track that goes
        astray (drawn onto another object's detections) must not lift the floor where its
        obstacle really stands (a detected object's own disk is never marked free).
        ``widen_m`` widens the swept disk (a preview of the floor beside the path), not that
        exclusion.
        ``walls`` (K, 3: inward normal, offset; ``planner.boundary``): cells outside the
        boundary do not count either (no obstacle stands beyond the arena's wall).

        Returns:
            (K, 2) centres (odom) of the cells not observed within ``memory_s`` (K = 0: the
            sweep is safe); cells outside the window count as unobserved.
        """
        reach = radius_m + widen_m + self.object_radius_m + 0.7072 * self.cell_m
        x0, x1 = min(a[0], b[0]) - reach, max(a[0], b[0]) + reach
        y0, y1 = min(a[1], b[1]) - reach, max(a[1], b[1]) + reach
        box = self._box(x0, x1, y0, y1)
        if box is None:
            return np.array([[b[0], b[1]]])
        si, sj, xs, ys = box
        # The unobserved cells first (usually few), then their distance to the segment: the
        # same cells as the distance over the whole box, at a fraction of the cost (issue 16).
        ii, jj = np.nonzero(self._t[si, sj] < now_s - self.memory_s)
        cx, cy = xs[ii], ys[jj]
        abx, aby = b[0] - a[0], b[1] - a[1]
        l2 = abx * abx + aby * aby
        rx = cx - a[0]
        ry = cy - a[1]
        if l2 > 0.0:
            t = np.clip((rx * abx + ry * aby) / l2, 0.0, 1.0)
            rx = rx - t * abx
            ry = ry - t * aby
        near = rx * rx + ry * ry <= reach * reach
        out = np.column_stack([cx[near], cy[near]])
        if len(out) and objects is not None and len(objects):
            # Only the few unknown cells are compared with the objects.
            lift = objects[:, 2] + LIFT_ROBOT_RADII * radius_m + \
                LIFT_OBJECT_RADII * self.object_radius_m
            d2 = (out[:, None, 0] - objects[None, :, 0]) ** 2 + \
                (out[:, None, 1] - objects[None, :, 1]) ** 2
            out = out[~np.any(d2 <= lift[None, :] ** 2, axis=1)]
        if len(out) and walls is not None and len(walls):
            out = out[np.all(out @ walls[:, :2].T - walls[:, 2] >= 0.0, axis=1)]
        c = self.cell_m
        inside = (x0 >= (self._i0 + 1) * c and x1 < (self._i0 + self.n - 1) * c and
                  y0 >= (self._j0 + 1) * c and y1 < (self._j0 + self.n - 1) * c)
        return out if inside else np.vstack([out, [[b[0], b[1]]]])

    def known_fraction(self, now_s: float) -> float:
        """Share of the window observed within the memory (for diagnostics)."""
        return float(np.mean(self._t >= now_s - self.memory_s))

    def cells(self, now_s: float) -> npt.NDArray[np.float64]:
        """Centres (odom) of the remembered cells, shape (K, 2) (markers)."""
        ii, jj = np.nonzero(self._t >= now_s - self.memory_s)
        return np.column_stack([(ii + self._i0 + 0.5) * self.cell_m,
                                (jj + self._j0 + 0.5) * self.cell_m])
