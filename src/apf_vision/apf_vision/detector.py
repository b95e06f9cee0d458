"""Blobs → vertical cylinders on the floor, in base_link, with a confidence.

Geometry (see README): every silhouette edge of a vertical cylinder lies in a vertical plane
through the camera, so all its pixels back-project to one azimuth; the two edge azimuths give the
bearing β and the half-angle δ (sin δ = r / d). The lowest pixel of the blob images the point of the
base circle nearest along the camera heading, f_min = d cos β − r. Together:
d = f_min / (cos β − sin δ), r = d sin δ. When a side is cut by the image border or hidden by a
nearer object, the remaining side, f_min and the bottom arc (each column's lowest pixel lies on the
base circle) are fitted instead; without a usable bottom, a prior radius is used. Touching blobs
are split where the bottom profile jumps (occlusion) or has a notch (side by side). Pure.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from apf_vision.camera_model import CameraModel, cylinder_from_silhouette
from apf_vision.segmentation import Blob, Colour, SegmentationParams, find_blobs


class ImageError(ValueError):
    """An image the detector cannot use (shape, type, or a size other than the camera's)."""


def _keep(blobs: list[Blob], n: int) -> tuple[list[Blob], int]:
    """At most ``n`` blobs: the largest red one (the target), then the largest of any colour.

    Returns the kept blobs (red first, each colour largest first, as :func:`find_blobs` orders
    them) and how many were dropped.
    """
    if len(blobs) <= n:
        return blobs, 0
    reds = [b for b in blobs if b.colour is Colour.RED]
    ranked = sorted(blobs, key=lambda b: (-b.area_px, -b.bbox[3]))  # nearest among equals
    keep_ids = {id(reds[0])} if reds else set()
    for b in ranked:
        if len(keep_ids) >= n:
            break
        keep_ids.add(id(b))
    kept = [b for b in blobs if id(b) in keep_ids]
    return kept, len(blobs) - len(kept)


class Fit(enum.Enum):
    """How a detection's cylinder was recovered, best first."""

    FULL = 'full'  # both silhouette edges and the bottom seen
    ONE_SIDE = 'one_side'  # one edge + bottom + bottom-arc fit
    RADIUS_PRIOR = 'radius_prior'  # nearest visible base point + the default radius
    EDGES = 'edges'  # both edges, base hidden: default radius, range along the bearing scales
    # with the true radius (the edges fix the angular size)


@dataclass(frozen=True)
class DetectorParams:
    """Detector settings (segmentation plus geometry sanity limits).

    Attributes:
        segmentation: colour thresholds and clean-up.
        min_radius_m: smaller recovered radii are rejected [m].
        max_radius_m: larger recovered radii are rejected [m].
        default_radius_m: radius assumed when it cannot be measured [m].
        max_range_m: detections farther than this from base_link are dropped [m].
        min_confidence: detections below this confidence are dropped.
        max_objects: blobs examined per frame (the largest; the largest red one always), and
            detections reported; bounds the cost of a frame full of specks.
    """

    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    min_radius_m: float = 0.01
    max_radius_m: float = 0.5
    default_radius_m: float = 0.06
    max_range_m: float = 6.0
    min_confidence: float = 0.1
    max_objects: int = 32

    def __post_init__(self) -> None:
        if not self.max_objects >= 1:
            raise ValueError(f'max_objects must be >= 1, got {self.max_objects}')
        if not 0.0 < self.min_radius_m <= self.default_radius_m <= self.max_radius_m:
            raise ValueError('need 0 < min_radius_m <= default_radius_m <= max_radius_m, got '
                             f'{self.min_radius_m}, {self.default_radius_m}, {self.max_radius_m}')
        if self.max_range_m <= 0.0 or not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError('max_range_m must be > 0 and min_confidence in [0, 1]')


@dataclass(frozen=True)
class Detection:
    """One cylinder seen in one frame (mirrors apf_msgs/DetectedObject).

    Attributes:
        colour: RED (target) or GREEN (obstacle).
        x_m: footprint centre in base_link, forward [m].
        y_m: footprint centre in base_link, left [m].
        radius_m: footprint radius [m].
        confidence: 0..1.
        u_px: blob centroid column [px].
        v_px: blob centroid row [px].
        area_px: blob (segment) area [px²].
        truncated: part of the object is outside the image or hidden behind another object.
        fit: how the cylinder was recovered.
    """

    colour: Colour
    x_m: float
    y_m: float
    radius_m: float
    confidence: float
    u_px: float
    v_px: float
    area_px: int
    truncated: bool
    fit: Fit

    def is_valid(self) -> bool:
        """Finite position, a finite radius > 0 and a confidence in [0, 1]: publishable."""
        return (math.isfinite(self.x_m) and math.isfinite(self.y_m)
                and math.isfinite(self.radius_m) and self.radius_m > 0.0
                and 0.0 <= self.confidence <= 1.0)


@dataclass(frozen=True, eq=False)
class DetectionFrame:
    """Everything found in one image: detections (most confident first) and the raw blobs.

    ``clipped`` counts the blobs (or coarse regions) left out because the frame held more than
    ``max_objects``: when it is > 0, some smaller objects in view are not reported.
    """

    detections: tuple[Detection, ...]
    blobs: tuple[Blob, ...]
    clipped: int = 0


@dataclass(frozen=True, eq=False)
class _Profile:
    """Per column of a blob: lowest row [px], its floor point (heading frame), range, flags."""

    rows: np.ndarray
    floor: np.ndarray
    down: np.ndarray
    range_m: np.ndarray
    base_like: np.ndarray  # the lowest pixel lies on the base circle, not on a leaning edge
    hidden: np.ndarray     # the lowest pixel touches a nearer blob of the other colour


@dataclass
class _Segment:
    blob: Blob
    c0: int  # first column (in the blob's crop)
    c1: int  # last column, inclusive
    left_ok: bool = True
    right_ok: bool = True


def _runs_at_least(flags: np.ndarray, n: int) -> np.ndarray:
    """Which True entries belong to a run of at least ``n`` consecutive True entries."""
    f = np.concatenate(([False], flags.astype(bool), [False]))
    edges = np.flatnonzero(np.diff(f.astype(np.int8)))
    starts, ends = edges[::2], edges[1::2]
    out = np.zeros(len(flags), dtype=bool)
    for a, b in zip(starts, ends, strict=True):
        if b - a >= n:
            out[a:b] = True
    return out


def _median3(x: np.ndarray) -> np.ndarray:
    """Running median over 3 samples (ends repeated)."""
    if len(x) < 3:
        return x.astype(np.float64)
    p = np.concatenate(([x[0]], x, [x[-1]])).astype(np.float64)
    a, b, c = p[:-2], p[1:-1], p[2:]
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


class Detector:
    """Finds the red target and green obstacles in BGR images from one camera."""

    def __init__(self, model: CameraModel, params: DetectorParams | None = None) -> None:
        self.model = model
        self.params = params or DetectorParams()
        m = model.mounting
        self._cam_xy = np.array([m.x_m, m.y_m])
        self._cos_yaw, self._sin_yaw = math.cos(m.yaw_rad), math.sin(m.yaw_rad)

    def detect(self, bgr: np.ndarray) -> DetectionFrame:
        """Detections in one BGR image whose size matches the camera model.

        Raises:
            ImageError: not an H×W×3 uint8 image of the camera model's size.
        """
        intr = self.model.intrinsics
        if not isinstance(bgr, np.ndarray) or bgr.ndim != 3 or bgr.shape[2] != 3 or \
                bgr.dtype != np.uint8:
            raise ImageError(f'expected an H×W×3 uint8 BGR image, got '
                             f'{getattr(bgr, "shape", "?")} {getattr(bgr, "dtype", "?")}')
        if bgr.shape[:2] != (intr.height, intr.width):
            raise ImageError(f'image is {bgr.shape[1]}x{bgr.shape[0]}, camera model is '
                             f'{intr.width}x{intr.height}: send the matching camera_info')
        p = self.params
        found = find_blobs(bgr, p.segmentation, 2 * p.max_objects)
        blobs, clipped = _keep(found.blobs, p.max_objects)
        clipped += found.clipped
        out: list[Detection] = []
        for blob in blobs:
            others = [b for b in blobs if b.colour is not blob.colour]
            prof = self._profile(blob, others)
            for seg in self._split(blob, prof):
                det = self._fit(seg, prof, others)
                if det is not None and det.confidence >= p.min_confidence and det.is_valid():
                    out.append(det)
        out.sort(key=lambda d: -d.confidence)
        if len(out) > p.max_objects:
            clipped += len(out) - p.max_objects
            out = out[:p.max_objects]
        return DetectionFrame(tuple(out), tuple(blobs), clipped)

    # -- geometry helpers ------------------------------------------------------------------
    def _heading(self, xy: np.ndarray) -> np.ndarray:
        """Floor points (base_link) → camera heading frame (f forward, l left) [m]."""
        d = xy - self._cam_xy
        return np.column_stack((self._cos_yaw * d[:, 0] + self._sin_yaw * d[:, 1],
                                -self._sin_yaw * d[:, 0] + self._cos_yaw * d[:, 1]))

    def _azimuth(self, uv: np.ndarray) -> np.ndarray:
        """Azimuth [rad] in the heading frame (left positive) of the rays through pixels."""
        r = self.model.rays_base(uv)
        f = self._cos_yaw * r[:, 0] + self._sin_yaw * r[:, 1]
        lat = -self._sin_yaw * r[:, 0] + self._cos_yaw * r[:, 1]
        return np.arctan2(lat, f)

    def _profile(self, blob: Blob, others: list[Blob]) -> _Profile:
        """The bottom profile of a blob (``others``: blobs of the other colour)."""
        mask = blob.mask
        h = mask.shape[0]
        low = h - 1 - np.argmax(mask[::-1], axis=0)
        cols = np.arange(mask.shape[1]) + blob.x0
        rows = low + blob.y0
        xy, down = self.model.pixels_to_floor(np.column_stack((cols, rows + 0.5)))
        fl = self._heading(np.where(down[:, None], xy, 0.0))
        # Along a base arc the lowest row changes slowly; along a leaning silhouette edge (the
        # pitched camera makes vertical edges lean) it changes by several rows per column.
        dv = np.abs(np.diff(rows))
        gentle = dv <= 2
        base_like = np.zeros(len(rows), dtype=bool)
        if len(rows) > 1:
            base_like[:-1] |= gentle
            base_like[1:] |= gentle
        else:
            base_like[:] = True
        # A column whose lowest pixel touches a nearer blob of the other colour shows where that
        # blob hides this one, not this one's base.
        hidden = self._hidden_below(cols, rows, others, blob)
        base_like &= ~hidden
        # A base arc is a run of columns; an isolated gentle pair on a leaning edge is not one.
        base_like &= _runs_at_least(base_like, 3)
        return _Profile(rows, fl, down, np.hypot(fl[:, 0], fl[:, 1]), base_like, hidden)

    # -- splitting -------------------------------------------------------------------------
    def _split(self, blob: Blob, prof: _Profile) -> list[_Segment]:
        """Split a blob where its bottom profile shows two objects."""
        n = len(prof.rows)
        if n < 8 or not np.all(prof.down):
            return [_Segment(blob, 0, n - 1)]
        rng = prof.range_m
        v = _median3(prof.rows)
        base = prof.base_like
        cuts: list[tuple[int, str, int]] = []  # (first column of right part, kind, farther side)
        # Occlusion: the lowest row jumps by several rows and the floor range by a lot, and the
        # farther side is a run of base-arc columns (a leaning edge is steep: no split there).
        dv = np.abs(np.diff(v))
        drng = np.abs(np.diff(rng))
        for i in np.nonzero(dv >= 3)[0]:
            if i < 2 or i > n - 4 or drng[i] <= max(0.06, 0.06 * min(rng[i], rng[i + 1])):
                continue
            farther = 0 if rng[i] > rng[i + 1] else 1
            run = base[i - 2:i + 1] if farther == 0 else base[i + 1:i + 4]
            if run.all():
                cuts.append((int(i) + 1, 'jump', farther))
        # Side by side: a notch (local minimum of the lowest row) well above both neighbours.
        m = 4
        if n > 2 * m + 1:
            centre = np.arange(m, n - m)
            # Running minimum over 2m+1 columns (an erosion, in C).
            run_min = cv2.erode(v.astype(np.float32)[None, :],
                                np.ones((1, 2 * m + 1), np.uint8)).ravel()
            local_min = v[centre] <= run_min[centre]
            pre_v = np.maximum.accumulate(v)[centre - 1]
            suf_v = np.maximum.accumulate(v[::-1])[::-1][centre + 1]
            pre_r = np.minimum.accumulate(rng)[centre - 1]
            suf_r = np.minimum.accumulate(rng[::-1])[::-1][centre + 1]
            depth_px = np.minimum(pre_v, suf_v) - v[centre]
            prom = np.minimum(rng[centre] - pre_r, rng[centre] - suf_r)
            # A notch whose floor is a nearer blob's outline is that blob hiding the middle of
            # this one (a wide target behind a narrow obstacle), not a gap between two objects.
            notch = local_min & (depth_px >= 3) & (prom > np.maximum(0.02, 0.02 * rng[centre])) \
                & ~prof.hidden[centre]
            for i in centre[notch]:
                if not any(abs(c - i) <= m for c, _, _ in cuts):
                    cuts.append((int(i), 'notch', -1))
        segs: list[_Segment] = []
        start, left_ok = 0, True
        for c, kind, farther in sorted(cuts):
            if c - start < 3:
                continue
            right_ok = not (kind == 'jump' and farther == 0)
            segs.append(_Segment(blob, start, c - 1, left_ok, right_ok))
            start, left_ok = c, not (kind == 'jump' and farther == 1)
        segs.append(_Segment(blob, start, n - 1, left_ok, True))
        return segs

    # -- cylinder fit ----------------------------------------------------------------------
    def _fit(self, seg: _Segment, prof: _Profile, others: list[Blob]) -> Detection | None:
        p = self.params
        blob = seg.blob
        width, height = self.model.intrinsics.width, self.model.intrinsics.height
        sub = blob.mask[:, seg.c0:seg.c1 + 1]
        row_any = sub.any(axis=1)
        rr = np.nonzero(row_any)[0]
        if len(rr) == 0:
            return None
        left = np.argmax(sub[rr], axis=1)
        right = sub.shape[1] - 1 - np.argmax(sub[rr, ::-1], axis=1)
        u_left = left + blob.x0 + seg.c0
        u_right = right + blob.x0 + seg.c0
        v_rows = rr + blob.y0
        area = int(sub.sum())
        # Rows whose edge is the true silhouette: not at the image border and not against a
        # nearer blob of the other colour. All silhouette rows share one azimuth, so the extreme
        # over the good rows is the tangent; a side needs enough of them to be trusted.
        good_l = (u_left > 0) & ~self._hidden(u_left - 2, v_rows, others, blob)
        good_r = (u_right < width - 1) & ~self._hidden(u_right + 2, v_rows, others, blob)
        left_ok = seg.left_ok and good_l.mean() >= 0.3
        right_ok = seg.right_ok and good_r.mean() >= 0.3
        cut = slice(seg.c0, seg.c1 + 1)
        rows_b, fl, down = prof.rows[cut], prof.floor[cut], prof.down[cut]
        hid = prof.hidden[cut]
        arc_ok = down & prof.base_like[cut] & (rows_b < height - 1)
        bottom_ok = bool(arc_ok.any())
        nearest_hidden = False
        if bottom_ok:
            i_min = int(np.argmin(np.where(arc_ok, fl[:, 0], np.inf)))
            f_min = float(fl[i_min, 0])
            # The nearest point is hidden if it sits at an occluded cut or the image bottom, or
            # beside columns a nearer blob hides (the true nearest point may lie behind it).
            if (i_min == 0 and not seg.left_ok) or (i_min == len(fl) - 1 and not seg.right_ok):
                bottom_ok = False
            if rows_b.max() >= height - 1 and rows_b[i_min] < rows_b.max():
                bottom_ok = False
            nearest_hidden = bool(hid[max(0, i_min - 3):i_min + 4].any())
        gl = good_l if good_l.any() else np.ones_like(good_l)
        gr = good_r if good_r.any() else np.ones_like(good_r)
        n_l = int(gl.sum())
        az = self._azimuth(np.column_stack((np.concatenate((u_left[gl] - 0.5, u_right[gr] + 0.5)),
                                            np.concatenate((v_rows[gl], v_rows[gr])))))
        a_left, a_right = float(az[:n_l].max()), float(az[n_l:].min())
        truncated = not (left_ok and right_ok and bottom_ok)
        arc = fl[arc_ok]
        centre: tuple[float, float] | None = None
        if nearest_hidden:
            # Part of the base is behind a nearer object: both edges and the visible base
            # points fix the cylinder (f_min is not its nearest point); one edge does not.
            found = self._tangents_arc_fit(a_left, a_right, arc) if left_ok and right_ok \
                else None
            if found is not None:
                centre, r, fit = (found[0], found[1]), found[2], Fit.FULL
        elif left_ok and right_ok and bottom_ok:
            found = cylinder_from_silhouette(a_left, a_right, f_min)
            if found is not None:
                centre, r, fit = (found[0], found[1]), found[2], Fit.FULL
        elif bottom_ok and (left_ok or right_ok) and len(arc) >= 3:
            centre, r = self._one_side_fit(arc, f_min, a_left if left_ok else a_right, left_ok)
            fit = Fit.ONE_SIDE
        if centre is None:
            r = p.default_radius_m
            fit = Fit.RADIUS_PRIOR
            if left_ok and right_ok and a_left > a_right:
                fit = Fit.EDGES
                delta = (a_left - a_right) / 2
                d = r / math.sin(delta)
                beta = (a_left + a_right) / 2
                centre = (d * math.cos(beta), d * math.sin(beta))
            elif len(arc) and not nearest_hidden:
                # Nearest visible bottom point, pushed back by the radius along its bearing.
                j = int(np.argmin(np.hypot(arc[:, 0], arc[:, 1])))
                b = math.atan2(arc[j, 1], arc[j, 0])
                rho = math.hypot(arc[j, 0], arc[j, 1]) + r
                centre = (rho * math.cos(b), rho * math.sin(b))
            else:
                return None
        # Partly hidden base: measured whole (FULL from both edges and the visible base
        # points) or not (a prior radius: truncated).
        truncated = truncated or (nearest_hidden and fit is not Fit.FULL)
        if not p.min_radius_m <= r <= p.max_radius_m:
            return None
        # Back from the heading frame to base_link.
        fx, ly = centre
        x = self._cam_xy[0] + self._cos_yaw * fx - self._sin_yaw * ly
        y = self._cam_xy[1] + self._sin_yaw * fx + self._cos_yaw * ly
        if math.hypot(x, y) > p.max_range_m or fx <= 0.0:
            return None
        conf = self._confidence(area, arc, (fx, ly), r, fit)
        # Centroid from the per-row extents' midpoints weighted by run length (exact for convex
        # rows, and rows of a cylinder's silhouette are convex).
        run = (right - left + 1).astype(np.float64)
        u_c = float(((u_left + u_right) * run).sum() / (2.0 * run.sum()))
        v_c = float((v_rows * run).sum() / run.sum())
        return Detection(blob.colour, float(x), float(y), float(r), conf, u_c, v_c, area,
                         truncated, fit)

    @staticmethod
    def _hidden(u: np.ndarray, v: np.ndarray, others: list[Blob], blob: Blob) -> np.ndarray:
        """Which probe pixels fall on a blob of the other colour that stands nearer.

        The blob whose lowest row is lower in the image stands nearer on the floor.
        """
        hit = np.zeros(np.shape(u), dtype=bool)
        own_bottom = blob.bbox[3]
        for o in others:
            if o.bbox[3] > own_bottom:
                hit |= o.contains(u, v)
        return hit

    @staticmethod
    def _hidden_below(u: np.ndarray, v: np.ndarray, others: list[Blob],
                      blob: Blob) -> np.ndarray:
        """Which lowest pixels (``u``, ``v``) touch a nearer blob of the other colour below.

        Probed 1-3 rows below and up to 3 columns aside: where the nearer blob is a little
        narrower, or their outlines meet at a slant, the pixel straight below misses it.
        """
        hit = np.zeros(np.shape(u), dtype=bool)
        if not any(o.bbox[3] > blob.bbox[3] for o in others):
            return hit
        for dv in (1, 2, 3):
            for du in (-3, -2, -1, 0, 1, 2, 3):
                hit |= Detector._hidden(u + du, v + dv, others, blob)
        return hit

    @staticmethod
    def _tangents_arc_fit(a_left: float, a_right: float,
                          arc: np.ndarray) -> tuple[float, float, float] | None:
        """A cylinder from its two edge azimuths and visible base points (heading frame).

        The centre lies on the bisector at distance d with r = d sin δ; a near-side base point p
        gives d = (p·u + √((p·u)² − |p|² cos²δ)) / cos²δ. The median over the points is taken.
        """
        beta, delta = 0.5 * (a_left + a_right), 0.5 * (a_left - a_right)
        if delta <= 0.0 or len(arc) == 0:
            return None
        c2 = math.cos(delta) ** 2
        pu = arc[:, 0] * math.cos(beta) + arc[:, 1] * math.sin(beta)
        disc = pu * pu - (arc[:, 0] ** 2 + arc[:, 1] ** 2) * c2
        ok = (disc >= 0.0) & (pu > 0.0)
        if not ok.any():
            return None
        d = float(np.median((pu[ok] + np.sqrt(disc[ok])) / c2))
        return d * math.cos(beta), d * math.sin(beta), d * math.sin(delta)

    def _one_side_fit(self, arc: np.ndarray, f_min: float, alpha: float,
                      left: bool) -> tuple[tuple[float, float] | None, float]:
        """Radius that best fits the bottom arc, given one tangent azimuth and f_min.

        The centre for a radius r is fixed by the tangent and f_min; r is searched on a grid. A far
        arc spans ~1 px in depth, so residuals are weighed in pixels (floor metres per image row
        grow with range²) and a soft prior on ``default_radius_m`` keeps flat arcs sane.
        """
        p = self.params
        r = np.geomspace(p.min_radius_m, p.max_radius_m, 160)
        fc = f_min + r
        sa, ca = math.sin(alpha), math.cos(alpha)
        lc = ((-r if left else r) + sa * fc) / ca
        dist = np.hypot(arc[None, :, 0] - fc[:, None], arc[None, :, 1] - lc[:, None])
        h = self.model.mounting.height_m
        m_per_row = (arc[:, 0] ** 2 + arc[:, 1] ** 2 + h * h) / (self.model.intrinsics.k[4] * h)
        resid_px = (dist - r[:, None]) / m_per_row[None, :]
        prior = ((np.log(r / p.default_radius_m)) / math.log(2.0)) ** 2
        cost = (resid_px ** 2).mean(axis=1) + prior
        k = int(np.argmin(cost))
        return (float(fc[k]), float(lc[k])), float(r[k])

    def _confidence(self, area: int, arc: np.ndarray, centre: tuple[float, float], r: float,
                    fit: Fit) -> float:
        """0..1 from blob size, how well the bottom arc lies on the circle, and the fit kind."""
        size = 1.0 - math.exp(-area / (3.0 * self.params.segmentation.min_area_px))
        if len(arc) >= 3:
            resid = np.abs(np.hypot(arc[:, 0] - centre[0], arc[:, 1] - centre[1]) - r)
            rng = math.hypot(*centre)
            tol = max(0.01, 0.5 * r, 0.02 * rng)
            k = len(resid) // 2  # the median, via partition (np.median's overhead is large here)
            part = np.partition(resid, [k - 1, k]) if len(resid) % 2 == 0 else \
                np.partition(resid, k)
            med = float(part[k]) if len(resid) % 2 else 0.5 * float(part[k - 1] + part[k])
            shape = math.exp(-((med / tol) ** 2))
        else:
            shape = 0.5
        kind = {Fit.FULL: 1.0, Fit.ONE_SIDE: 0.7, Fit.RADIUS_PRIOR: 0.35, Fit.EDGES: 0.35}[fit]
        return float(np.clip(size * (0.4 + 0.6 * shape) * kind, 0.0, 1.0))
