"""The robot's recent odometry poses, and its pose at any moment near them. Pure.

The fake camera stamps a frame with its capture time and must draw the robot where it was then,
which is between two odometry samples or a little after the newest one. :class:`PoseHistory`
interpolates between samples (position linearly, yaw along the shorter arc) and extrapolates
beyond the newest at the velocity of the last two, at most ``max_extrapolation_s``; a time older
than the oldest sample gets the oldest pose.
"""
from __future__ import annotations

import bisect
import math
from collections import deque

from apf_common.geometry import Pose2D, wrap_angle


class PoseHistory:
    """Timestamped poses, newest last.

    Args:
        max_extrapolation_s: how far past the newest sample a pose is extrapolated [s].
        keep_s: samples older than this relative to the newest are dropped [s].
    """

    def __init__(self, max_extrapolation_s: float = 0.5, keep_s: float = 2.0) -> None:
        self.max_extrapolation_s = max_extrapolation_s
        self.keep_s = keep_s
        self._t: deque[float] = deque()
        self._p: deque[Pose2D] = deque()

    def __len__(self) -> int:
        return len(self._t)

    @property
    def newest_t(self) -> float | None:
        """Time of the newest sample [s], or None."""
        return self._t[-1] if self._t else None

    def add(self, t_s: float, pose: Pose2D) -> bool:
        """Record ``pose`` at ``t_s``; False (and ignored) when not finite or older than the newest.

        A sample with the newest's time replaces it.
        """
        if not (math.isfinite(t_s) and pose.is_finite()):
            return False
        if self._t and t_s < self._t[-1]:
            return False
        if self._t and t_s == self._t[-1]:
            self._p[-1] = pose
            return True
        self._t.append(t_s)
        self._p.append(pose)
        while len(self._t) > 2 and self._t[0] < t_s - self.keep_s:
            self._t.popleft()
            self._p.popleft()
        return True

    def at(self, t_s: float) -> Pose2D | None:
        """The pose at ``t_s`` [s], or None with no samples."""
        if not self._t:
            return None
        ts, ps = self._t, self._p
        if len(ts) == 1 or t_s <= ts[0]:
            return ps[0] if t_s <= ts[0] else ps[-1]
        if t_s >= ts[-1]:
            dt = min(t_s - ts[-1], self.max_extrapolation_s)
            return _lerp(ps[-2], ps[-1], 1.0 + dt / (ts[-1] - ts[-2]))
        i = bisect.bisect_right(ts, t_s)  # ts[i-1] <= t_s < ts[i]
        a, b = ts[i - 1], ts[i]
        return _lerp(ps[i - 1], ps[i], (t_s - a) / (b - a))


def _lerp(a: Pose2D, b: Pose2D, f: float) -> Pose2D:
    """``a`` + f·(b − a), yaw along the shorter arc (f > 1 extrapolates)."""
    return Pose2D(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y),
                  wrap_angle(a.yaw + f * wrap_angle(b.yaw - a.yaw)))
