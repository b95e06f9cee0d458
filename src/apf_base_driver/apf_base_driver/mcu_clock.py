"""When the microcontroller measured a STATUS, in host time, from its ``uptime_ms`` counter.

The host reads the serial line in ticks (``send_rate_hz``), so a STATUS is seen 0–40 ms (at 25 Hz;
more on a loaded computer) after the MCU sampled its step counters, and stamping odometry with the
read time puts that jitter into every pose: a robot turning at 1 rad/s then seems 1–2 cm off at 1 m,
so a static obstacle placed with that pose seems to move. ROS stamps a measurement with when it was
taken (REP-103's acquisition time, as camera and IMU drivers do).

:class:`McuClock` maps the MCU's clock to the host's from the pairs (uptime, read time): every
read comes *after* the measurement, so ``read − uptime`` is the clock offset plus a delay that
is never negative; over a window the lower envelope of those differences is the offset plus the
smallest delay. It fits a line (the MCU's crystal or resonator runs up to ±0.5 % off, so the
offset drifts by milliseconds per second) and takes the line's lowest placement that keeps every
sample's delay ≥ 0. A measurement is then stamped ``uptime + offset``: it keeps the smallest
delay (the wire time) but not the jitter. Never later than its read, never before the previous
stamp. A counter that goes back (the MCU restarted) or a wrap of the 32-bit counter (49 days)
starts again. Pure: no rclpy.
"""
from __future__ import annotations

from collections import deque

import numpy as np

WRAP_MS = 1 << 32
MAX_SKEW = 0.02          # |clock rate − 1| believed at most (resonators: 0.5 %) [1]
MIN_FIT_SPAN_S = 0.5     # below this span of samples the rate is taken as 1 [s]
MAX_JUMP_S = 1.0         # an offset change larger than this starts again [s]
REFIT_EVERY = 25         # samples between two fits (0.5 s at 50 Hz; between, O(1) per sample)


class McuClock:
    """Host time [s] of each STATUS's measurement.

    Args:
        window_s: span of samples the offset and rate are fitted over [s].
    """

    def __init__(self, window_s: float = 5.0) -> None:
        self.window_s = window_s
        self._u: deque[float] = deque()     # MCU time of each sample [s] (unwrapped)
        self._o: deque[float] = deque()     # read time − MCU time [s]
        self._last_ms: int | None = None
        self._wraps = 0
        self._last_stamp = -np.inf
        self._slope = 0.0                   # fitted d(offset)/d(MCU time) [1]
        self._env: float | None = None      # lower envelope of offset − slope·u [s]
        self._since_fit = 0
        self.restarts = 0                   # counter went back: estimates dropped
        self.jumps = 0                      # offset jumped by > MAX_JUMP_S: estimates dropped

    def reset(self) -> None:
        """Forget every sample (a new link, a restarted MCU)."""
        self._u.clear()
        self._o.clear()
        self._last_ms = None
        self._wraps = 0
        self._env = None
        self._slope = 0.0

    def stamp(self, uptime_ms: int, read_s: float) -> float:
        """When the STATUS with ``uptime_ms`` was measured, in the clock of ``read_s`` [s]."""
        uptime_ms &= WRAP_MS - 1
        if self._last_ms is not None:
            back = (self._last_ms - uptime_ms) % WRAP_MS
            if uptime_ms < self._last_ms and back < WRAP_MS // 2:
                self.restarts += 1          # went back: the MCU restarted
                self.reset()
            elif uptime_ms < self._last_ms:
                self._wraps += 1            # forward across 2^32 ms
        self._last_ms = uptime_ms
        u = (self._wraps * WRAP_MS + uptime_ms) * 1e-3
        o = read_s - u
        if self._o and abs(o - self._o[-1]) > MAX_JUMP_S:
            self.jumps += 1                 # the offset jumped: a host clock step, a new MCU
            self.reset()
            self._last_ms = uptime_ms
        self._u.append(u)
        self._o.append(o)
        while self._u and u - self._u[0] > self.window_s:
            self._u.popleft()
            self._o.popleft()
        self._since_fit += 1
        if self._env is None or self._since_fit >= REFIT_EVERY:
            self._fit()
        else:   # between fits: the same rate, the envelope lowered by the new sample
            self._env = min(self._env, o - self._slope * u)
        assert self._env is not None
        stamp = u + self._env + self._slope * u
        stamp = min(read_s, max(stamp, self._last_stamp))
        self._last_stamp = stamp
        return stamp

    def _fit(self) -> None:
        """Rate (least squares, clamped) and lower envelope over the window's samples."""
        self._since_fit = 0
        us = np.fromiter(self._u, float, len(self._u))
        os_ = np.fromiter(self._o, float, len(self._o))
        slope = 0.0
        if len(us) >= 3 and us[-1] - us[0] >= MIN_FIT_SPAN_S:
            du = us - us.mean()
            slope = float(du @ (os_ - os_.mean()) / (du @ du))
            slope = max(-MAX_SKEW, min(MAX_SKEW, slope))
        self._slope = slope
        self._env = float(np.min(os_ - slope * us))
