"""World model in odom: detections placed with the pose at their stamp, tracked, forgotten.

Detections arrive in ``base_link`` stamped with the camera's capture time, typically 30–100 ms
after the robot has moved on. Each is transformed with the odometry pose *at its stamp*
(interpolated from a short history), so a late detection lands where the object really is.
Obstacles are associated to tracks by nearest neighbour within a gate, smoothed exponentially,
and forgotten only when the camera should see them and does not (``obstacle_forget_s``), or after
``memory_s`` out of view: an obstacle beside the robot, outside the ~60° view, is still avoided.
"""
from __future__ import annotations

import bisect
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D, wrap_angle

from apf_planner_ros.planner.params import PlannerParams


class PoseHistory:
    """Odometry poses of the last ``horizon_s`` seconds, interpolated at any stamp."""

    def __init__(self, horizon_s: float) -> None:
        self.horizon_s = horizon_s
        self._t: list[float] = []
        self._poses: list[Pose2D] = []

    def __len__(self) -> int:
        return len(self._t)

    def clear(self) -> None:
        """Forget every pose (time jumped backwards, e.g. a bag restarted)."""
        self._t.clear()
        self._poses.clear()

    def add(self, t_s: float, pose: Pose2D) -> None:
        """Append a pose; a stamp older than the newest resets the history (time went back)."""
        if self._t and t_s < self._t[-1]:
            self.clear()
        if self._t and t_s == self._t[-1]:
            self._poses[-1] = pose
            return
        self._t.append(t_s)
        self._poses.append(pose)
        cut = bisect.bisect_left(self._t, t_s - self.horizon_s)
        if cut >= 16:  # amortised: at() ignores poses older than the horizon anyway
            del self._t[:cut]
            del self._poses[:cut]

    def latest(self) -> tuple[float, Pose2D] | None:
        """Newest (stamp, pose), or None before the first odometry."""
        return (self._t[-1], self._poses[-1]) if self._t else None

    def at(self, t_s: float, max_extrapolation_s: float) -> Pose2D | None:
        """Pose at ``t_s``, or None if it is outside the history.

        Interpolated between the neighbouring poses; the newest pose up to
        ``max_extrapolation_s`` after it; None when too old or too far in the future.
        """
        if not self._t:
            return None
        if t_s >= self._t[-1]:
            return self._poses[-1] if t_s - self._t[-1] <= max_extrapolation_s else None
        if t_s < self._t[0] or t_s < self._t[-1] - self.horizon_s:
            return None
        i = bisect.bisect_right(self._t, t_s)
        t0, t1 = self._t[i - 1], self._t[i]
        p0, p1 = self._poses[i - 1], self._poses[i]
        u = (t_s - t0) / (t1 - t0)
        return Pose2D(p0.x + u * (p1.x - p0.x), p0.y + u * (p1.y - p0.y),
                      wrap_angle(p0.yaw + u * wrap_angle(p1.yaw - p0.yaw)))


class ObjectKind(enum.IntEnum):
    """Same values as ``apf_msgs/DetectedObject``."""

    TARGET = 0
    OBSTACLE = 1


@dataclass(frozen=True)
class Detection:
    """One detected cylinder in base_link at the detection's stamp."""

    kind: ObjectKind
    x_m: float
    y_m: float
    radius_m: float
    confidence: float = 1.0
    truncated: bool = False

    def is_finite(self) -> bool:
        """True when position, radius and confidence are all finite."""
        return all(math.isfinite(v) for v in (self.x_m, self.y_m, self.radius_m, self.confidence))


@dataclass(frozen=True)
class DetectionReport:
    """What happened to one detections message.

    Attributes:
        accepted: objects fused into the tracks.
        rejected: why objects (or the whole message) were not used.
        placed: False when no pose was known at the message's stamp (nothing was used).
    """

    accepted: int
    rejected: tuple[str, ...] = ()
    placed: bool = True


@dataclass(frozen=True)
class TrackedObject:
    """A fused object in odom."""

    track_id: int
    x_m: float
    y_m: float
    radius_m: float
    last_seen_s: float
    hits: int
    in_view: bool
    unseen_in_view_s: float = 0.0  # time in view without a detection [s]


class _Track:
    __slots__ = ('hits', 'in_view', 'last_seen', 'radius', 'track_id', 'view_since', 'x', 'y')

    def __init__(self, track_id: int, x: float, y: float, radius: float, t: float) -> None:
        self.track_id, self.x, self.y, self.radius = track_id, x, y, radius
        self.last_seen, self.hits, self.in_view = t, 1, True
        self.view_since = t  # when it last came into view

    def set_in_view(self, vis: bool, now: float) -> None:
        if vis and not self.in_view:
            self.view_since = now
        self.in_view = vis

    def unseen_in_view_s(self, now: float) -> float:
        """How long the camera should have seen it and did not (0 when out of view) [s]."""
        return now - max(self.last_seen, self.view_since) if self.in_view else 0.0

    def update(self, x: float, y: float, radius: float, t: float, *, w: float,
               update_radius: bool) -> None:
        self.x += w * (x - self.x)
        self.y += w * (y - self.y)
        if update_radius:
            self.radius += w * (radius - self.radius)
        self.last_seen = max(self.last_seen, t)
        self.hits += 1

    def frozen(self, now: float) -> TrackedObject:
        return TrackedObject(self.track_id, self.x, self.y, self.radius, self.last_seen,
                             self.hits, self.in_view, self.unseen_in_view_s(now))


def _weight(p: PlannerParams, det: Detection) -> float:
    """Smoothing weight of one detection: less for weak or truncated blobs."""
    return p.smoothing * min(1.0, max(det.confidence, 0.2)) * (0.5 if det.truncated else 1.0)


class WorldModel:
    """Tracked obstacles and the target in odom, fed with odometry and detections."""

    def __init__(self, params: PlannerParams) -> None:
        self.params = params
        self.poses = PoseHistory(params.pose_history_s)
        self._obstacles: list[_Track] = []
        self._target: _Track | None = None
        self._next_id = 0
        self._obstacle_array: npt.NDArray[np.float64] = np.zeros((0, 3))
        self._array_dirty = False
        self._now = -math.inf  # time of the last update() [s]

    def set_params(self, params: PlannerParams) -> None:
        """Use new parameters from the next update on (tracks are kept)."""
        self.params = params
        self.poses.horizon_s = params.pose_history_s

    def reset(self) -> None:
        """Forget every track and pose."""
        self.poses.clear()
        self._obstacles.clear()
        self._target = None
        self._array_dirty = True

    # ------------------------------------------------------------------ inputs
    def add_odometry(self, t_s: float, pose: Pose2D) -> None:
        """Record the robot's pose at ``t_s`` (odom stamp)."""
        self.poses.add(t_s, pose)

    def add_detections(self, stamp_s: float, detections: Sequence[Detection]) -> DetectionReport:
        """Fuse one frame's detections (base_link at ``stamp_s``) into the tracks."""
        p = self.params
        pose = self.poses.at(stamp_s, p.max_pose_extrapolation_s)
        if pose is None:
            latest = self.poses.latest()
            where = 'no odometry yet' if latest is None else \
                f'stamp {stamp_s:.3f} s vs odometry {latest[0]:.3f} s'
            return DetectionReport(0, (f'cannot place detections: {where} (outside the '
                                       f'{p.pose_history_s} s pose history)',), placed=False)
        rejected: list[str] = []
        best_target: Detection | None = None
        accepted = 0
        frame: list[Detection] = []
        for det in detections:
            if not det.is_finite():
                rejected.append(f'non-finite detection ignored: {det}')
                continue
            if det.radius_m < 0.0:
                rejected.append(f'negative radius {det.radius_m} ignored')
                continue
            if det.confidence < p.min_confidence:
                continue  # not an error: the detector reports weak blobs too
            accepted += 1
            if det.kind == ObjectKind.TARGET:
                if best_target is None or det.confidence > best_target.confidence:
                    best_target = det
            else:
                frame.append(det)
        if frame:
            self._fuse_obstacles(pose, stamp_s, frame)
        if best_target is not None:
            self._fuse_target(pose, stamp_s, best_target)
        return DetectionReport(accepted, tuple(rejected))

    def _fuse_obstacles(self, pose: Pose2D, t: float, dets: Sequence[Detection]) -> None:
        """Associate one frame's obstacles to tracks: each track takes at most one detection.

        Greedy by distance within ``association_gate_m``, so two obstacles closer together than
        the gate stay two tracks (merging them would put one "average" obstacle where neither
        is); a detection left without a track starts one.
        """
        p = self.params
        world = [pose.to_world(d.x_m, d.y_m) for d in dets]
        tracks = self._obstacles
        pairs: list[tuple[int, int]] = []
        if tracks:
            dxy = np.array(world)[:, None, :] - np.array([(t.x, t.y) for t in tracks])[None]
            dist = np.hypot(dxy[..., 0], dxy[..., 1])
            ii, jj = np.nonzero(dist <= p.association_gate_m)
            order = np.argsort(dist[ii, jj], kind='stable')
            pairs = list(zip(ii[order].tolist(), jj[order].tolist(), strict=True))
        det_done: set[int] = set()
        trk_done: set[int] = set()
        for i, j in pairs:
            if i in det_done or j in trk_done:
                continue
            det_done.add(i)
            trk_done.add(j)
            d = dets[i]
            tracks[j].update(*world[i], d.radius_m, t, w=_weight(p, d),
                             update_radius=not d.truncated)
        for i, d in enumerate(dets):
            if i not in det_done:
                tracks.append(_Track(self._next_id, *world[i], d.radius_m, t))
                self._next_id += 1
        self._array_dirty = True

    def _fuse_target(self, pose: Pose2D, t: float, det: Detection) -> None:
        p = self.params
        wx, wy = pose.to_world(det.x_m, det.y_m)
        tr = self._target
        if tr is not None and math.hypot(tr.x - wx, tr.y - wy) <= p.association_gate_m:
            tr.update(wx, wy, det.radius_m, t, w=_weight(p, det),
                      update_radius=not det.truncated)
        else:  # first sighting, or the target was moved: follow the new one
            self._target = _Track(self._next_id, wx, wy, det.radius_m, t)
            self._next_id += 1

    # ------------------------------------------------------------------ maintenance
    def update(self, now_s: float, pose: Pose2D) -> None:
        """Mark which tracks the camera should see from ``pose`` and forget stale ones."""
        p = self.params
        tracks = [*self._obstacles, *([self._target] if self._target is not None else [])]
        if not tracks:
            return
        visible = self._visible(pose, tracks)
        keep: list[_Track] = []
        self._now = now_s
        for tr, vis in zip(tracks[:len(self._obstacles)], visible, strict=False):
            tr.set_in_view(bool(vis), now_s)
            if tr.unseen_in_view_s(now_s) > p.obstacle_forget_s or \
                    now_s - tr.last_seen > p.memory_s:
                self._array_dirty = True
                continue
            keep.append(tr)
        self._obstacles = keep
        if self._target is not None:
            self._target.set_in_view(bool(visible[-1]), now_s)
            if now_s - self._target.last_seen > p.memory_s:
                self._target = None

    def _visible(self, pose: Pose2D, tracks: Sequence[_Track]) -> npt.NDArray[np.bool_]:
        """Which tracks the camera would report: inside the (slightly shrunk) view, not hidden."""
        p = self.params
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cam_x, cam_y = pose.x + c * p.camera_x_m, pose.y + s * p.camera_x_m
        xy = np.array([(t.x, t.y) for t in tracks])
        rad = np.array([t.radius for t in tracks])
        dx, dy = xy[:, 0] - cam_x, xy[:, 1] - cam_y
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        rng = np.hypot(fwd, left)
        bearing = np.arctan2(left, fwd)
        # Margins: an object at the edge of the view or range is often not detected; do not
        # forget it for that.
        vis = (np.abs(bearing) < 0.5 * p.camera_fov_rad * 0.85) & \
            (rng > p.camera_min_range_m + 0.05) & (rng < p.camera_max_range_m - 0.1)
        if len(tracks) > 1 and vis.any():
            half = np.arcsin(np.clip(rad / np.maximum(rng, 1e-6), 0.0, 1.0))
            diff = np.abs((bearing[:, None] - bearing[None, :] + np.pi) % (2 * np.pi) - np.pi)
            # i is hidden when a nearer object j covers its centre bearing.
            hidden = (rng[None, :] < rng[:, None]) & (diff < half[None, :] + 0.5 * half[:, None])
            np.fill_diagonal(hidden, False)
            vis &= ~hidden.any(axis=1)
        return vis

    # ------------------------------------------------------------------ outputs
    @property
    def target(self) -> TrackedObject | None:
        """The fused target, or None if none is known."""
        return self._target.frozen(self._now) if self._target is not None else None

    def obstacles(self) -> list[TrackedObject]:
        """Snapshots of the tracked obstacles."""
        return [t.frozen(self._now) for t in self._obstacles]

    def obstacle_array(self) -> npt.NDArray[np.float64]:
        """Obstacles as the core wants them: shape (N, 3), columns x, y, radius [m]."""
        if self._array_dirty or len(self._obstacle_array) != len(self._obstacles):
            self._obstacle_array = np.array([(t.x, t.y, t.radius) for t in self._obstacles],
                                            dtype=np.float64).reshape(-1, 3)
            self._array_dirty = False
        return self._obstacle_array

    def __len__(self) -> int:
        return len(self._obstacles)
