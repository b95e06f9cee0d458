"""The robot's recent odometry poses, and its pose at any moment near them. Pure.

One home for "where was the robot at this stamp": the planner places each detection with the
pose at the frame's stamp and decides each tick for the pose at the tick's time; the fake camera
draws the robot where it was at a frame's capture time. Both need the same thing: interpolation
between two odometry samples (position linearly, yaw along the shorter arc) and, a little past
the newest sample, extrapolation at the motion between the two newest.

Policies (the same for every user):

* a non-finite stamp or pose is refused (``add`` returns False);
* a sample older than the newest by up to ``REORDER_S`` is refused (a message overtaken by a
  newer one); older by more, time went back (a bag replayed again, a simulator restarted): the
  history restarts with it;
* ``at`` answers None outside the kept span (older than ``horizon_s`` before the newest, or
  older than the oldest sample) and more than ``max_extrapolation_s`` past the newest; past
  the newest it extrapolates only when the two newest samples are at most
  ``EXTRAPOLATE_MAX_GAP_S`` apart (after a gap in odometry the newest pose is kept as it is).
"""
from __future__ import annotations

import bisect
import math

from apf_common.geometry import Pose2D, wrap_angle

# A sample older than the newest by at most this is a reordered message and is refused; older
# by more, time went back and the history restarts [s].
REORDER_S = 0.5
# Extrapolation uses the motion between the two newest poses only if they are this close [s].
EXTRAPOLATE_MAX_GAP_S = 0.1


class PoseHistory:
    """Timestamped odometry poses of the last ``horizon_s`` seconds, newest last."""

    def __init__(self, horizon_s: float = 2.0) -> None:
        if not horizon_s > 0.0:
            raise ValueError(f'horizon_s must be > 0, got {horizon_s}')
        self.horizon_s = horizon_s
        self._t: list[float] = []
        self._poses: list[Pose2D] = []

    def __len__(self) -> int:
        return len(self._t)

    def clear(self) -> None:
        """Forget every pose."""
        self._t.clear()
        self._poses.clear()

    @property
    def newest_t(self) -> float | None:
        """Stamp of the newest sample [s], or None."""
        return self._t[-1] if self._t else None

    def latest(self) -> tuple[float, Pose2D] | None:
        """Newest (stamp, pose), or None before the first sample."""
        return (self._t[-1], self._poses[-1]) if self._t else None

    def add(self, t_s: float, pose: Pose2D) -> bool:
        """Record ``pose`` at ``t_s``; False when it is refused (see the module's policies).

        A sample with the newest's stamp replaces it.
        """
        if not (math.isfinite(t_s) and pose.is_finite()):
            return False
        if self._t and t_s < self._t[-1]:
            if self._t[-1] - t_s <= REORDER_S:
                return False
            self.clear()                 # time went back: start again from this sample
        if self._t and t_s == self._t[-1]:
            self._poses[-1] = pose
            return True
        self._t.append(t_s)
        self._poses.append(pose)
        cut = bisect.bisect_left(self._t, t_s - self.horizon_s)
        if cut >= 16:  # amortised: at() ignores poses older than the horizon anyway
            del self._t[:cut]
            del self._poses[:cut]
        return True

    def at(self, t_s: float, max_extrapolation_s: float) -> Pose2D | None:
        """Pose at ``t_s``, or None if it is outside the history.

        Interpolated between the neighbouring samples; up to ``max_extrapolation_s`` after the
        newest, extrapolated at the motion between the two newest (a frame taken between two
        odometry messages is placed where the robot was then, not where it was at the last
        one: a robot turning at 1 rad/s turns 0.04 rad in one 25 Hz period).
        """
        if not self._t:
            return None
        if t_s >= self._t[-1]:
            dt = t_s - self._t[-1]
            if dt > max_extrapolation_s:
                return None
            newest = self._poses[-1]
            if len(self._t) < 2 or dt == 0.0 or \
                    self._t[-1] - self._t[-2] > EXTRAPOLATE_MAX_GAP_S:
                return newest
            return _lerp(self._poses[-2], newest, 1.0 + dt / (self._t[-1] - self._t[-2]))
        if t_s < self._t[0] or t_s < self._t[-1] - self.horizon_s:
            return None
        i = bisect.bisect_right(self._t, t_s)   # _t[i-1] <= t_s < _t[i]
        t0, t1 = self._t[i - 1], self._t[i]
        return _lerp(self._poses[i - 1], self._poses[i], (t_s - t0) / (t1 - t0))


def _lerp(a: Pose2D, b: Pose2D, f: float) -> Pose2D:
    """``a`` + f·(b − a), yaw along the shorter arc (f > 1 extrapolates)."""
    return Pose2D(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y),
                  wrap_angle(a.yaw + f * wrap_angle(b.yaw - a.yaw)))
