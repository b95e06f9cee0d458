"""World model in odom: detections placed with the pose at their stamp, tracked with velocity.

Detections arrive in ``base_link`` stamped with the camera's capture time, typically 30–100 ms
after the robot has moved on. Each is transformed with the odometry pose *at its stamp*
(interpolated from a short history), so a late detection lands where the object really was then
(latency compensation). Every object is a track with a small constant-velocity Kalman filter
(:class:`~apf_planner_ros.planner.tracking.CvTrack`): tracks are predicted to the frame's stamp,
detections are assigned to them one-to-one by global nearest neighbour on the predicted
positions (a gate that widens with the prediction's uncertainty, and a velocity-consistency gate
``track_max_speed_mps``), so two objects whose paths cross stay two tracks. The outputs are
predicted to the world model's current time (the newest odometry stamp): a moving obstacle is
where it is now, not where the camera saw it. A track counts as *moving* only when its speed is
both above ``track_moving_speed_mps`` and significant, so static obstacles stay put.

Tracks are forgotten only when the camera should see them and does not (``obstacle_forget_s``),
or after ``memory_s`` out of view: an obstacle beside the robot, outside the ~60° view, is still
avoided. The cost is bounded whatever arrives: more than ``max_frame_obstacles`` obstacles in a
frame are merged conservatively (:func:`~apf_planner_ros.planner.tracking.merge_circles`), and
at most ``max_tracks`` tracks are kept (the farthest from the robot are dropped). An obstacle
reported with a NaN, infinite or negative radius is kept with ``unknown_radius_m``. Each of these
is counted in :attr:`WorldModel.stats` and said in the :class:`DetectionReport`.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D
from apf_common.pose_history import PoseHistory

from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.tracking import CvTrack, MotionWindow, associate, merge_circles


class ObjectKind(enum.IntEnum):
    """Same values as ``apf_msgs/DetectedObject``."""

    TARGET = 0
    OBSTACLE = 1


class Fit(enum.IntEnum):
    """How the detector recovered a cylinder; same values as ``apf_msgs/DetectedObject`` FIT_*."""

    FULL = 0        # both edges and the base: position and radius measured
    ONE_SIDE = 1    # one edge and the base arc
    EDGES = 2       # both edges, base hidden: radius is a prior, range scales with the radius
    BASE_POINT = 3  # nearest visible base point + a prior radius


@dataclass(frozen=True)
class Detection:
    """One detected cylinder in base_link at the detection's stamp."""

    kind: ObjectKind
    x_m: float
    y_m: float
    radius_m: float
    confidence: float = 1.0
    truncated: bool = False
    fit: Fit = Fit.FULL

    def with_radius(self, radius_m: float, camera_x_m: float) -> Detection:
        """This detection re-placed for a known ``radius_m``, when its radius was a prior.

        ``EDGES``: the edges fix the bearing and the angular size from the camera (at
        ``camera_x_m`` on the x axis of base_link), so the range scales with the radius;
        ``BASE_POINT``: the nearest visible base point stays, the centre lies one radius behind
        it. Measured fits are returned unchanged.
        """
        if self.fit not in (Fit.EDGES, Fit.BASE_POINT) or not self.radius_m > 0.0 or \
                not radius_m > 0.0:
            return self
        fx, ly = self.x_m - camera_x_m, self.y_m
        rng = math.hypot(fx, ly)
        if rng <= self.radius_m:
            return self
        new = rng * radius_m / self.radius_m if self.fit == Fit.EDGES else \
            rng - self.radius_m + radius_m
        k = new / rng
        return replace(self, x_m=camera_x_m + k * fx, y_m=k * ly, radius_m=radius_m)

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
        notes: what was done instead of the plain fusion, so it can be said: an obstacle kept
            with ``unknown_radius_m``, detections merged, tracks dropped at ``max_tracks``.
    """

    accepted: int
    rejected: tuple[str, ...] = ()
    placed: bool = True
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class TrackedObject:
    """A fused object in odom, predicted to the world model's current time.

    ``vx_mps, vy_mps`` are zero unless ``moving``: a track whose velocity is not significant is
    treated as standing still.
    """

    track_id: int
    x_m: float
    y_m: float
    radius_m: float
    last_seen_s: float
    hits: int
    in_view: bool
    unseen_in_view_s: float = 0.0  # time in view without a detection [s]
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    moving: bool = False
    merged: bool = False           # made of several merged detections

    @property
    def speed_mps(self) -> float:
        """Estimated speed [m/s] (0 when not moving)."""
        return math.hypot(self.vx_mps, self.vy_mps)


@dataclass
class WorldStats:
    """Counters of what the world model did to stay safe and bounded (for diagnostics).

    Attributes:
        radius_substituted: obstacles kept with ``unknown_radius_m`` (NaN/inf/negative radius).
        frames_merged: frames whose obstacles were merged (more than ``max_frame_obstacles``).
        tracks_dropped: tracks dropped at ``max_tracks`` (farthest from the robot first).
        note: the latest such event, in words; ``note_s`` its stamp [s].
    """

    radius_substituted: int = 0
    frames_merged: int = 0
    tracks_dropped: int = 0
    note: str = ''
    note_s: float = -math.inf


class _Track:
    """One object: its constant-velocity filter, plus the smoothed position used while static.

    A track that does not count as moving reports the exponentially smoothed position (weight
    ``smoothing`` × confidence, as before velocities were estimated), so a static scene is seen
    exactly as without the filter; a moving one reports the filter's prediction.
    """

    __slots__ = ('first_xy', 'hits', 'in_view', 'kf', 'last_seen', 'measured', 'merged',
                 'motion', 'radius', 'sx', 'sy', 'track_id', 'view_since', 'walked_on')

    def __init__(self, track_id: int, xy: tuple[float, float], *, radius: float, t: float,
                 r: float, p: PlannerParams, merged: bool = False,
                 measured: bool = False) -> None:
        x, y = xy
        self.track_id, self.radius, self.merged = track_id, radius, merged
        self.measured = measured  # the radius comes from at least one whole silhouette
        self.first_xy = xy  # where it was first seen (odom)
        self.kf = CvTrack(x, y, t, r, _prior_speed_sigma(p))
        self.motion = MotionWindow()
        self.motion.add(t, x, y)
        self.sx, self.sy = x, y
        self.last_seen, self.hits, self.in_view = t, 1, True
        self.view_since = t  # when it last came into view
        self.walked_on = True  # lost while moving: it may have walked on (seen empty: False)

    def association_point(self, t: float, p: PlannerParams) -> tuple[float, float, float]:
        """Where a detection at ``t`` of this object is expected, and the variance [m, m²].

        A moving track: its filter extrapolated (association looks further ahead than the
        outputs, ``_ASSOCIATION_COAST``). A static one: the filter's position, not extrapolated
        along the filter's velocity (with the variance of the extrapolation): its velocity is
        noise (a few cm/s), and carried over seconds unseen it moved the expectation 0.2 m —
        into the next obstacle's detections, which then dragged the track off its own object
        (closed loop: the robot left beside an untracked obstacle, stuck looking at its floor).
        """
        x, y, var = self.kf.predicted(t, _ASSOCIATION_COAST * p.track_coast_s)
        if self.motion.moving:
            return x, y, var
        # The variance still grows unseen (seen again from elsewhere, an object's fit may lie
        # farther off), but the gate it widens is capped for a static track (_fuse_obstacles).
        return self.kf.x, self.kf.y, var

    def set_in_view(self, vis: bool, now: float) -> None:
        if vis and not self.in_view:
            self.view_since = now
        self.in_view = vis

    def unseen_in_view_s(self, now: float) -> float:
        """How long the camera should have seen it and did not (0 when out of view) [s]."""
        return now - max(self.last_seen, self.view_since) if self.in_view else 0.0

    def update(self, xy: tuple[float, float], *, r: float, radius: float, t: float,
               p: PlannerParams, w: float, update_radius: bool, merged: bool = False) -> None:
        x, y = xy
        was_moving = self.motion.moving
        last = self.motion.last()
        if not was_moving and last is not None and \
                math.hypot(x - last[1], y - last[2]) > p.association_gate_m:
            # A static track's detection this far from its last one (within its gate, which
            # allows its radius more) is not motion evidence: a viewpoint's fit bias, or a
            # close neighbour's detection. Read as motion, a 0.3 m swap in 0.9 s was 0.5 m/s
            # and the "mover" was held for memory_s (launched fig10). The track continues
            # from here: its motion test and velocity start again, so motion is what it is
            # then seen doing in view.
            self.motion.restart()
            self.kf = CvTrack(x, y, t, r, _prior_speed_sigma(p))
            self.first_xy = xy
        kf = self.kf
        kf.predict(t, _q(p))
        kf.update(x, y, r, p.track_max_speed_mps)
        self.motion.add(t, x, y)
        if self.motion.classify(p.track_moving_speed_mps, p.track_position_sigma_m,
                                p.track_moving_enter_sd) or \
                was_moving:
            self.sx, self.sy = kf.x, kf.y  # static again: continue from where the filter is
        else:
            self.sx += w * (x - self.sx)
            self.sy += w * (y - self.sy)
        if update_radius:
            self.radius = radius if not self.measured else \
                self.radius + w * (radius - self.radius)
            self.measured = True
        if merged:  # a merged circle's radius follows at once: it must contain its blobs
            self.radius = max(self.radius, radius)
        self.merged = merged
        self.last_seen = max(self.last_seen, t)
        self.hits += 1
        self.walked_on = True

    def state_at(self, now: float, p: PlannerParams, caution: bool = False,
                 hold_unconfirmed: bool = False) -> tuple[float, float, float, float, float]:
        """Position [m], velocity [m/s] and radius [m] at ``now``.

        A static track: its smoothed position and radius. A moving one is somewhere between
        its last estimate and where its velocity would have taken it since (it may have stopped
        or slowed, unseen): the circle around that segment, centre ``x + v·Δ/2``, radius
        ``r + |v|·Δ/2``, ``Δ`` the time since the estimate, at most ``track_coast_s``. Beyond
        that its velocity is no longer trusted (reported 0; the circle stays until the camera
        sees that it is gone, or ``memory_s``).

        ``hold_unconfirmed`` (the target): a track moving by the speed test but not confirmed
        (:meth:`confirmed_moving`) and unseen for more than :data:`_HOLD_UNSEEN_S` is reported
        static. A static object whose fit drifts with the view (partly seen at the image edge
        while the robot turns) passes the speed test for a moment; out of view at that moment,
        its extrapolation ran away with the bias: launched fig9, the target 0.12 m off and 0.08
        m wider, and the robot "arrived" 0.59 m from its centre. For an obstacle the circle
        over the segment still covers where it was, so it keeps the wider circle (safe side).
        """
        kf = self.kf
        if hold_unconfirmed and self.motion.moving and now - self.last_seen > _HOLD_UNSEEN_S \
                and not self.confirmed_moving(now, p):
            return self.sx, self.sy, 0.0, 0.0, self.radius
        if not self.motion.moving:
            unseen = now - self.last_seen - p.caution_after_s
            if caution and unseen > 0.0:
                # Objects move here: one out of sight for a while may have moved too.
                return self.sx, self.sy, 0.0, 0.0, self.radius + min(
                    p.caution_speed_mps * unseen, p.caution_max_m)
            return self.sx, self.sy, 0.0, 0.0, self.radius
        age = max(now - kf.t, 0.0)
        dt = min(age, p.track_coast_s)
        speed = math.hypot(kf.vx, kf.vy)
        x, y = kf.x + 0.5 * dt * kf.vx, kf.y + 0.5 * dt * kf.vy
        radius = self.radius + 0.5 * dt * speed
        if not self.coasting(now, p):
            return x, y, 0.0, 0.0, radius
        return x, y, kf.vx, kf.vy, radius

    def coasting(self, now: float, p: PlannerParams) -> bool:
        """A mover whose velocity is still trusted: seen within ``track_coast_s``."""
        return bool(self.motion.moving) and now - self.last_seen <= p.track_coast_s

    def walk_on(self, now: float, p: PlannerParams) -> npt.NDArray[np.float64]:
        """Where a mover held after ``track_coast_s`` may have walked on: (K, 3) circles.

        The held circle covers its path up to ``track_coast_s``; beyond, an object seen
        walking most likely walks on (a crossing obstacle lost at the edge of the view and
        held where it was met the robot 0.4 m on, 4 s later, closed loop). The chain goes on
        along its velocity to where :data:`_WALK_ON_SPEED_MARGIN` times its speed would have
        taken it by now (at most ``track_slide_s`` after its last detection), circles of its
        own radius widened by :data:`_WALK_ON_SPREAD` of the way walked, at most one radius
        apart and at most :data:`_WALK_ON_MAX`. Empty for a static track, one seen since, or
        one whose chain the camera saw empty (``walked_on``). It is not cut where it meets
        the robot: a walker coming head-on walks into a robot that stands in its way, and the
        chain through the robot and on behind it is what makes the navigator step off the
        walker's line (cut there, launched ``head_on`` was struck at rest 3 times in 5).
        """
        kf = self.kf
        speed = math.hypot(kf.vx, kf.vy)
        end = min(now, self.last_seen + p.track_slide_s) - kf.t
        begin = p.track_coast_s + self.last_seen - kf.t
        if not (self.motion.moving and self.walked_on) or speed < 1e-6 or end <= begin:
            return _NO_CIRCLES
        end *= _WALK_ON_SPEED_MARGIN
        n = min(_WALK_ON_MAX, max(1, math.ceil((end - begin) * speed / max(self.radius, 0.02))))
        a = np.linspace(begin, end, n + 1)[1:]
        return np.column_stack([kf.x + a * kf.vx, kf.y + a * kf.vy,
                                self.radius + _WALK_ON_SPREAD * speed * a])

    def confirmed_moving(self, now: float, p: PlannerParams) -> bool:
        """Moving for ``caution_confirm_s`` and ``caution_confirm_m`` from where first seen.

        A static object whose fit drifts as the robot turns can pass the motion test for a
        moment, but it does not travel: caution (unseen static tracks grow) waits for this.
        """
        return bool(self.motion.moving) and \
            now - self.motion.moving_since >= p.caution_confirm_s and \
            math.hypot(self.kf.x - self.first_xy[0], self.kf.y - self.first_xy[1]) >= \
            p.caution_confirm_m

    def frozen(self, now: float, p: PlannerParams, hold_unconfirmed: bool = False
               ) -> TrackedObject:
        x, y, vx, vy, radius = self.state_at(now, p, hold_unconfirmed=hold_unconfirmed)
        return TrackedObject(self.track_id, x, y, radius, self.last_seen, self.hits,
                             self.in_view, self.unseen_in_view_s(now), vx, vy,
                             self.motion.moving, self.merged)


# An unconfirmed mover unseen this long is held where it was (the target; _Track.state_at) [s]:
# three frames at 15 fps, so a followed target is still extrapolated between its frames.
_HOLD_UNSEEN_S = 0.2

# Association extrapolates a track this many track_coast_s past its last detection.
_ASSOCIATION_COAST = 4.0


def _q(p: PlannerParams) -> float:
    """Process noise spectral density of the constant-velocity filter [m²/s³]."""
    return p.track_accel_sigma_mps2 ** 2


_NO_CIRCLES = np.zeros((0, 3))
_WALK_ON_MAX = 40  # circles in one track's walk-on chain (bounded cost)
# The chain reaches as far as this times the estimated speed would take the mover: a velocity
# fitted from a few seconds of 2 cm detections, partly at the image's edge, was 30 % short.
_WALK_ON_SPEED_MARGIN = 1.5
# ... and its circles widen by this fraction of the way walked (the fitted direction is a few
# degrees off: 0.09 m sideways after 10 s at 0.05 m/s in the unit test).
_WALK_ON_SPREAD = 0.15


def _prior_speed_sigma(p: PlannerParams) -> float:
    """Standard deviation of a new track's unknown velocity [m/s]."""
    return min(0.5, p.track_max_speed_mps)


def _weight(p: PlannerParams, det: Detection) -> float:
    """Smoothing weight of one detection's radius: less for weak or truncated blobs."""
    return p.smoothing * min(1.0, max(det.confidence, 0.2)) * (0.5 if det.truncated else 1.0)


def _variance(p: PlannerParams, det: Detection) -> float:
    """Measurement variance of a detected position [m²]: σ, doubled when truncated, / conf."""
    sigma = p.track_position_sigma_m * (2.0 if det.truncated else 1.0)
    return sigma * sigma / min(1.0, max(det.confidence, 0.2))


class WorldModel:
    """Tracked obstacles and the target in odom, fed with odometry and detections."""

    def __init__(self, params: PlannerParams) -> None:
        self.params = params
        self.poses = PoseHistory(params.pose_history_s)
        self._obstacles: list[_Track] = []
        self._target: _Track | None = None
        self._next_id = 0
        self._obstacle_array: npt.NDArray[np.float64] = np.zeros((0, 3))
        self._velocity_array: npt.NDArray[np.float64] = np.zeros((0, 2))
        self._motion_array: npt.NDArray[np.float64] = np.zeros((0, 3))
        self._chain_array: npt.NDArray[np.float64] = _NO_CIRCLES  # walk_on_circles()
        self._array_dirty = False
        self._now = -math.inf  # time of the last update() [s]
        self._moving_seen_s = -math.inf  # last update() with a moving track [s]
        self._robot_xy: tuple[float, float] | None = None  # pose at the last update() [m]
        self.stats = WorldStats()

    def set_params(self, params: PlannerParams) -> None:
        """Use new parameters from the next update on (tracks are kept)."""
        self.params = params
        self.poses.horizon_s = params.pose_history_s
        self._array_dirty = True

    def reset(self) -> None:
        """Forget every track and pose."""
        self.poses.clear()
        self._obstacles.clear()
        self._target = None
        self._array_dirty = True

    @property
    def now_s(self) -> float:
        """The time the outputs are predicted to: the stamp of the last :meth:`update` [s]."""
        return self._now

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
        notes: list[str] = []
        best_target: Detection | None = None
        accepted = 0
        frame: list[Detection] = []
        for raw in detections:
            if not (math.isfinite(raw.x_m) and math.isfinite(raw.y_m)):
                rejected.append(f'non-finite detection ignored: {raw}')
                continue
            det = raw if math.isfinite(raw.confidence) else \
                replace(raw, confidence=1.0)  # "something is here": believe it
            if det.confidence < p.min_confidence:
                continue  # not an error: the detector reports weak blobs too
            if not (math.isfinite(det.radius_m) and det.radius_m >= 0.0):
                if det.kind == ObjectKind.TARGET:
                    rejected.append(f'target with radius {det.radius_m} ignored')
                    continue
                notes.append(f'obstacle radius {det.radius_m} kept as {p.unknown_radius_m} m '
                             '(unknown_radius_m)')
                self.stats.radius_substituted += 1
                det = replace(det, radius_m=p.unknown_radius_m, truncated=False)
            accepted += 1
            if det.kind == ObjectKind.TARGET:
                if best_target is None or det.confidence > best_target.confidence:
                    best_target = det
            else:
                frame.append(det)
        if frame:
            notes.extend(self._fuse_obstacles(pose, stamp_s, frame))
        if best_target is not None:
            self._fuse_target(pose, stamp_s, best_target)
        if notes:
            self.stats.note, self.stats.note_s = '; '.join(notes[:3]), stamp_s
        return DetectionReport(accepted, tuple(rejected), notes=tuple(notes))

    def _fuse_obstacles(self, pose: Pose2D, t: float, dets: Sequence[Detection]) -> list[str]:
        """Associate one frame's obstacles to tracks (global nearest neighbour, one-to-one).

        Tracks are predicted to the frame's stamp ``t``; a detection may update a track when it
        lies within the track's gate (``association_gate_m``, widened to three standard
        deviations of the prediction, at most 3×) and is velocity-consistent (reaching it since
        the last detection needs at most ``track_max_speed_mps``). Unassigned detections start
        tracks. Returns notes on merging and dropping.
        """
        p = self.params
        notes: list[str] = []
        dets = self._known_radii(pose, t, dets)
        body = np.array([(d.x_m, d.y_m, d.radius_m) for d in dets], dtype=np.float64)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        xy = np.column_stack([pose.x + c * body[:, 0] - s * body[:, 1],
                              pose.y + s * body[:, 0] + c * body[:, 1]])
        rad = body[:, 2]
        merged = False
        if len(dets) <= p.max_frame_obstacles:
            var = np.array([_variance(p, d) for d in dets])
            weights = [_weight(p, d) for d in dets]
            truncated = [d.truncated for d in dets]
        else:
            n_in = len(dets)
            xy, rad, cell = merge_circles(xy, rad, p.max_frame_obstacles)
            var = np.full(len(xy), p.track_position_sigma_m ** 2)
            weights = [1.0] * len(xy)
            truncated = [False] * len(xy)
            merged = True
            self.stats.frames_merged += 1
            notes.append(f'{n_in} obstacle detections merged into {len(xy)} (cell {cell:.2f} m; '
                         f'max_frame_obstacles {p.max_frame_obstacles})')
        tracks = self._obstacles
        pairs: list[tuple[int, int]] = []
        if tracks:
            # Association predicts further than the outputs (which hold a track after
            # track_coast_s): an object hidden behind another while their paths cross is found
            # again where its velocity took it, not handed the other's detection.
            pred = np.array([tr.association_point(t, p) for tr in tracks])
            last = np.array([(tr.kf.x, tr.kf.y, tr.last_seen) for tr in tracks])
            dist = np.hypot(xy[:, None, 0] - pred[None, :, 0], xy[:, None, 1] - pred[None, :, 1])
            var_pred = pred[:, 2] + p.track_position_sigma_m ** 2
            # The gate widens with the prediction's deviation, up to 3 × association_gate_m for
            # a moving track. A static track's only up to association_gate_m plus its radius
            # (a partly seen cylinder's fit moves with its size; at most as wide): its
            # deviation grows unseen with the filter's velocity variance, which is for an
            # object that starts to move, and one that does is seen moving in view (a new
            # track; the old one is dropped when its place is seen empty). Wider, a track
            # whose object was out of view took an untracked neighbour's detection 0.3 m away
            # (launched fig10, every run: refits of one object ≤ 0.13 m apart, swaps
            # ≥ 0.29 m), and the swap read as motion.
            widest = np.array([3.0 * p.association_gate_m if tr.motion.moving
                               else min(3.0, 1.0 + tr.radius / p.association_gate_m)
                               * p.association_gate_m for tr in tracks])
            gate_m = np.clip(3.03 * np.sqrt(var_pred), p.association_gate_m, widest)
            since = np.maximum(t - last[:, 2], 0.0)
            jump = np.hypot(xy[:, None, 0] - last[None, :, 0], xy[:, None, 1] - last[None, :, 1])
            consistent = jump <= p.association_gate_m + p.track_max_speed_mps * since[None, :]
            pairs = associate(dist, (dist <= gate_m[None, :]) & consistent)
        done = set()
        for i, j in pairs:
            done.add(i)
            tracks[j].update((float(xy[i, 0]), float(xy[i, 1])), r=float(var[i]),
                             radius=float(rad[i]), t=t, p=p, w=weights[i],
                             update_radius=not truncated[i], merged=merged)
        for i in range(len(xy)):
            if i not in done:
                tracks.append(_Track(self._next_id, (float(xy[i, 0]), float(xy[i, 1])),
                                     radius=float(rad[i]), t=t, r=float(var[i]), p=p,
                                     merged=merged, measured=not truncated[i]))
                self._next_id += 1
        if len(tracks) > p.max_tracks:
            d = [math.hypot(tr.kf.x - pose.x, tr.kf.y - pose.y) for tr in tracks]
            order = sorted(range(len(tracks)), key=d.__getitem__)
            dropped = len(tracks) - p.max_tracks
            self._obstacles = [tracks[k] for k in sorted(order[:p.max_tracks])]
            self.stats.tracks_dropped += dropped
            notes.append(f'{dropped} tracks farthest from the robot dropped (beyond '
                         f'{d[order[p.max_tracks]]:.2f} m; max_tracks {p.max_tracks})')
        self._array_dirty = True
        return notes

    def _known_radii(self, pose: Pose2D, t: float,
                     dets: Sequence[Detection]) -> Sequence[Detection]:
        """Detections whose radius was the detector's prior, re-placed for a track's radius.

        A hidden base (behind a nearer object, or below the image) leaves the range to the
        detector's default radius; a track measured whole knows the true one. Each such
        detection takes the measured track that, re-placed with its radius, it lands nearest
        (within the widest association gate); the rest stay as they came.
        """
        p = self.params
        known = [tr for tr in self._obstacles if tr.measured]
        if not known or all(d.fit not in (Fit.EDGES, Fit.BASE_POINT) for d in dets):
            return dets
        pred = [tr.association_point(t, p) for tr in known]
        out = list(dets)
        for i, d in enumerate(dets):
            if d.fit not in (Fit.EDGES, Fit.BASE_POINT):
                continue
            best, best_m = d, 3.0 * p.association_gate_m
            for tr, (px, py, _) in zip(known, pred, strict=True):
                cand = d.with_radius(tr.radius, p.camera_x_m)
                wx, wy = pose.to_world(cand.x_m, cand.y_m)
                gap = math.hypot(wx - px, wy - py)
                if gap < best_m:
                    best, best_m = cand, gap
            out[i] = best
        return out

    def _fuse_target(self, pose: Pose2D, t: float, det: Detection) -> None:
        p = self.params
        tr = self._target
        if tr is not None and tr.measured:
            det = det.with_radius(tr.radius, p.camera_x_m)  # a prior radius: use the known one
        wx, wy = pose.to_world(det.x_m, det.y_m)
        if tr is not None:
            px, py, ppp = tr.association_point(t, p)
            gate = min(max(3.03 * math.sqrt(ppp + p.track_position_sigma_m ** 2),
                           p.association_gate_m), 3.0 * p.association_gate_m)
            jump = math.hypot(wx - tr.kf.x, wy - tr.kf.y)
            reach = p.association_gate_m + p.track_max_speed_mps * max(t - tr.last_seen, 0.0)
            if math.hypot(px - wx, py - wy) <= gate and jump <= reach:
                tr.update((wx, wy), r=_variance(p, det), radius=det.radius_m, t=t, p=p,
                          w=_weight(p, det), update_radius=not det.truncated)
                return
        # First sighting, or the target was moved (put down elsewhere): follow the new one.
        self._target = _Track(self._next_id, (wx, wy), radius=det.radius_m, t=t,
                              r=_variance(p, det), p=p, measured=not det.truncated)
        self._next_id += 1

    # ------------------------------------------------------------------ maintenance
    def update(self, now_s: float, pose: Pose2D) -> None:
        """Predict to ``now_s``; mark which tracks the camera should see from ``pose``; forget."""
        p = self.params
        if now_s != self._now or self._robot_xy != (pose.x, pose.y):
            self._array_dirty = True
        self._now = now_s
        self._robot_xy = (pose.x, pose.y)
        # Caution (static tracks out of sight may have moved) only once motion is confirmed: a
        # track moving for caution_confirm_s, not one noisy fit (a false alarm would shrink
        # every gap for caution_s and can block a static scene). And it must have gone
        # somewhere: caution_confirm_m from where it was first seen. A static object whose
        # detections drift with the view (the fit's bias changes as it crosses the image while
        # the robot turns) can pass the speed test for a second, but it does not travel; in
        # launched fig10 missions that grew every unseen track by 0.25 m.
        if any(t.confirmed_moving(now_s, p) for t in self._obstacles):
            self._moving_seen_s = now_s
        tracks = [*self._obstacles, *([self._target] if self._target is not None else [])]
        if not tracks:
            return
        visible = self._visible(pose, tracks)
        for tr in self._obstacles:
            chain = tr.walk_on(now_s, p)
            if len(chain) and self._view_of(pose, chain[:, :2])[2].any():
                tr.walked_on = False  # the camera sees where it would have walked: not there
                self._array_dirty = True
        keep: list[_Track] = []
        for tr, vis in zip(tracks[:len(self._obstacles)], visible, strict=False):
            tr.set_in_view(bool(vis), now_s)
            if tr.unseen_in_view_s(now_s) > p.obstacle_forget_s or \
                    (now_s - tr.last_seen > p.memory_s and not self._in_blind_zone(tr, pose)):
                self._array_dirty = True
                continue
            keep.append(tr)
        self._obstacles = keep
        if self._target is not None:
            self._target.set_in_view(bool(visible[-1]), now_s)
            if now_s - self._target.last_seen > p.memory_s:
                self._target = None

    # Beyond the camera's nearest range by this much before a static track may be forgotten [m].
    _BLIND_MARGIN_M = 0.05

    def _in_blind_zone(self, track: _Track, pose: Pose2D) -> bool:
        """A static track whose near side no turn of the camera can show (``memory_s`` waits).

        Forgetting an object only time has passed over is safe where the robot can look
        before it drives there (its floor is un-observed again); beside the robot, closer than
        the camera's nearest range (``camera_x_m + camera_min_range_m``), it cannot: forgotten
        there, the obstacle the robot stands next to was gone from the safety filter, and
        the robot drove into it (launched fig10, CI). A moving track is a guess, not kept.
        """
        if track.motion.moving:
            return False
        p = self.params
        reach = p.camera_x_m + p.camera_min_range_m + self._BLIND_MARGIN_M
        return math.hypot(track.sx - pose.x, track.sy - pose.y) - track.radius < reach

    def _view_of(self, pose: Pose2D, xy: npt.NDArray[np.float64]
                 ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                            npt.NDArray[np.bool_]]:
        """Range and bearing from the camera of points (odom), and which are well in its view.

        Margins: an object at the edge of the view or range is often not detected; it is not
        forgotten for that (``_visible``), nor its walk-on chain dropped (``update``).
        """
        p = self.params
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        dx = xy[:, 0] - pose.x - c * p.camera_x_m
        dy = xy[:, 1] - pose.y - s * p.camera_x_m
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        rng = np.hypot(fwd, left)
        bearing = np.arctan2(left, fwd)
        vis = (np.abs(bearing) < 0.5 * p.camera_fov_rad * 0.85) & \
            (rng > p.camera_min_range_m + 0.05) & (rng < p.camera_max_range_m - 0.1)
        return rng, bearing, vis

    def walk_on_circles(self) -> npt.NDArray[np.float64]:
        """Every held mover's walk-on chain (:meth:`_Track.walk_on`), (K, 3) in odom.

        Computed once per change of the world (with :meth:`obstacle_array`): a tick asks for
        it up to four times (the navigator, the braking guard, the backing, the guess look).
        """
        self._refresh()
        return self._chain_array

    def movers_in_motion(self) -> int:
        """Moving tracks whose velocity is still trusted: seen within ``track_coast_s``.

        A mover held longer is where it was held, or on its walk-on chain
        (:meth:`walk_on_circles`), or — the chain seen empty — it stopped or turned out of
        view, which the camera settles when it sees the place again.
        """
        return sum(t.coasting(self._now, self.params) for t in self._obstacles)

    def _visible(self, pose: Pose2D, tracks: Sequence[_Track]) -> npt.NDArray[np.bool_]:
        """Which tracks the camera would report: inside the (slightly shrunk) view, not hidden."""
        p = self.params
        xy = np.array([t.state_at(self._now, p)[:2] for t in tracks])
        # The objects' own radii, not their circles: a held mover's circle (grown by where it
        # may have gone) is a guess, and as wide as it gets, any nearer object "hid" its centre
        # — never in view, it could not be seen gone, and was held for memory_s.
        rad = np.array([t.radius for t in tracks])
        rng, bearing, vis = self._view_of(pose, xy)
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
        """The fused target at the current time, or None if none is known."""
        if self._target is None:
            return None
        return self._target.frozen(self._now, self.params, hold_unconfirmed=True)

    def obstacles(self) -> list[TrackedObject]:
        """Snapshots of the tracked obstacles at the current time."""
        return [t.frozen(self._now, self.params) for t in self._obstacles]

    def _refresh(self) -> None:
        if self._array_dirty or len(self._obstacle_array) != len(self._obstacles):
            caution = self._caution()
            states = [t.state_at(self._now, self.params, caution) for t in self._obstacles]
            if caution and self._robot_xy is not None:
                states = [self._not_into_robot(t, s) for t, s in zip(self._obstacles, states,
                                                                     strict=True)]
            self._obstacle_array = np.array([(s[0], s[1], s[4]) for s in states],
                                            dtype=np.float64).reshape(-1, 3)
            self._velocity_array = np.array([(s[2], s[3]) for s in states],
                                            dtype=np.float64).reshape(-1, 2)
            self._motion_array = np.array(
                [(1.0, t.kf.vx, t.kf.vy) if t.motion.moving else (0.0, 0.0, 0.0)
                 for t in self._obstacles], dtype=np.float64).reshape(-1, 3)
            chains = [c for c in (t.walk_on(self._now, self.params) for t in self._obstacles)
                      if len(c)]
            self._chain_array = np.vstack(chains) if chains else _NO_CIRCLES
            self._array_dirty = False

    # Caution growth stops this much beyond the safety margin from the robot's circle [m].
    _CAUTION_ROOM_M = 0.01

    def _not_into_robot(self, track: _Track, state: tuple[float, float, float, float, float]
                        ) -> tuple[float, float, float, float, float]:
        """A caution-grown circle cut back so that it does not reach the robot.

        Caution is a guess (an unseen object may have moved), the robot's own footprint is not:
        grown into it, the circle would make the navigator back away from what it has not seen
        (and pin it against a wall), and the safety filter stop it for good. The growth stops
        ``safety_margin_m + _CAUTION_ROOM_M`` from the robot's circle (never below the track's
        own radius); the robot, looking, sees where the object is.
        """
        x, y, vx, vy, radius = state
        if track.motion.moving or radius <= track.radius or self._robot_xy is None:
            return state  # a moving track's circle is its motion, not a guess
        p = self.params
        gap = math.hypot(x - self._robot_xy[0], y - self._robot_xy[1]) - p.robot_radius_m \
            - p.safety_margin_m - self._CAUTION_ROOM_M
        return x, y, vx, vy, max(track.radius, min(radius, gap))

    def obstacle_array(self) -> npt.NDArray[np.float64]:
        """Obstacles as the core wants them, at the current time: (N, 3) x, y, radius [m]."""
        self._refresh()
        return self._obstacle_array

    def obstacle_velocities(self) -> npt.NDArray[np.float64]:
        """Velocities (N, 2) [m/s] in odom, rows as :meth:`obstacle_array` (0 when static)."""
        self._refresh()
        return self._velocity_array

    def motion_estimates(self) -> npt.NDArray[np.float64]:
        """(N, 3) rows as :meth:`obstacle_array`: moving (1/0) and the filter's velocity [m/s].

        Unlike :meth:`obstacle_velocities`, the velocity stays while a track is held (past
        ``track_coast_s``); zeros for a static track. Moving means the motion test, not
        :meth:`_Track.confirmed_moving` (keep right acts at once: ``docs/moving_world.md``).
        """
        self._refresh()
        return self._motion_array

    def guessed(self) -> list[TrackedObject]:
        """Out-of-view tracks whose circle is a guess: a mover, or a static one grown by caution.

        Looking at them is what settles where they are (seen again: the circle shrinks to the
        measurement, or the track is dropped as gone).
        """
        self._refresh()
        return [t.frozen(self._now, self.params) for t, row in zip(
            self._obstacles, self._obstacle_array, strict=True)
            if not t.in_view and (t.motion.moving or row[2] > t.radius + 1e-9)]

    def objects_move(self) -> bool:
        """Whether a track moves, or one was confirmed moving within ``caution_s``.

        Then floor observed free some time ago may have been entered since (the robot must
        not back onto it out of the camera's view).
        """
        return self.moving_count() > 0 or self._caution()

    def _caution(self) -> bool:
        """A track was confirmed moving within ``caution_s`` (unseen static tracks may grow)."""
        return self._now - self._moving_seen_s <= self.params.caution_s

    def moving_count(self) -> int:
        """How many obstacle tracks count as moving."""
        return sum(t.motion.moving for t in self._obstacles)

    def __len__(self) -> int:
        return len(self._obstacles)
