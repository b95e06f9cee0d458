"""Plausibility of STATUS frames before their step counters reach the odometry.

The CRC lets one corrupted frame in 65 536 through, and a link can duplicate or replay frames.
Such a STATUS must not move the odometry: :class:`StatusGate` accepts a frame only if it is newer
than the last accepted one (``uptime_ms``), its rates are within the microcontroller's limit, and
its counters moved no further than the wheels can turn at ``max_step_rate`` in the time between
the two frames. That time is the microcontroller's (``uptime_ms``), which is itself checked
against the host's clock: a frame's lag (host receive time minus uptime) can never be much below
the smallest lag seen so far (the fastest delivery), so an uptime "from the future" is refused.
Pure: no clock, no I/O.

Counters are absolute, so refusing a good frame loses nothing: the next accepted one carries the
whole motion. A reference that was itself wrong (the first frame after a restart of the
microcontroller that did not lower its uptime, say) would make every later frame implausible;
after ``rebaseline_after`` refusals in a row that agree with each other (each newer than the one
before, counters within reach, arriving at the pace their uptimes say: not a replayed batch) the
gate takes the current frame as the new reference without integrating the jump, and says so.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

from apf_base_driver import protocol as p
from apf_base_driver.kinematics import wrap_delta

UINT32_MOD = 1 << 32


class Verdict(enum.Enum):
    """What to do with one STATUS."""

    BASELINE = 'baseline'  # first frame, restart or resync: new reference, integrate nothing
    ACCEPT = 'accept'  # integrate the counters' motion since the reference
    DUPLICATE = 'duplicate'  # the same uptime as the reference: already integrated
    STALE = 'stale'  # older than the reference: a replay
    FUTURE = 'future'  # uptime ahead of the host's clock: corrupted
    RATE = 'rate'  # a current rate beyond the microcontroller's limit
    JUMP = 'jump'  # counters moved further than the wheels can turn in the interval

    @property
    def integrate(self) -> bool:
        """Whether the frame's counters feed the odometry (as motion or as the new reference)."""
        return self in (Verdict.BASELINE, Verdict.ACCEPT)


@dataclass(frozen=True)
class GateLimits:
    """How much motion and clock disagreement a STATUS may show."""

    max_step_rate: float  # the microcontroller's limit [steps/s] (HELLO_REPLY)
    margin_steps: int = 50  # counter slack for rounding and a ramp in flight [steps]
    rate_margin: float = 1.02  # factor on max_step_rate for the reported rates
    lag_tolerance_s: float = 0.05  # a lag this far below the smallest seen is still real [s]
    lag_leak: float = 1e-3  # the smallest lag may rise this fast (MCU clock slower) [s/s]
    restart_margin_s: float = 0.5  # a restarted MCU's uptime is at most this over the gap [s]
    rebaseline_after: int = 10  # refusals in a row (0.2 s at 50 Hz) → take the frame as reference


@dataclass(frozen=True)
class _Ref:
    uptime_ms: int
    mcu_t_s: float  # uptime unwrapped (2^32 ms wrap) [s]
    position: tuple[int, int, int, int]
    t_s: float  # host receive time [s]


class StatusGate:
    """Decides, frame by frame, whether a STATUS is believable (see the module docstring).

    Args:
        limits: the microcontroller's rate limit and the margins.
    """

    def __init__(self, limits: GateLimits) -> None:
        self.limits = limits
        self._ref: _Ref | None = None
        self._min_lag_s = 0.0  # smallest host time - MCU time of an accepted frame [s]
        self._mcu_t_s = 0.0  # the judged frame's unwrapped uptime [s]
        self.refused_in_row = 0  # refused frames in a row that agree with each other
        self._streak: tuple[p.Status, float, float] | None = None  # first: status, t, ...
        self._streak_last: tuple[p.Status, float] | None = None
        self.counts: dict[Verdict, int] = {v: 0 for v in Verdict}
        self.last_reason = ''

    def reset(self) -> None:
        """Forget the reference (the next frame is a baseline)."""
        self._ref = None
        self.refused_in_row = 0

    @property
    def refused(self) -> int:
        """Frames refused so far, all reasons."""
        return sum(n for v, n in self.counts.items() if not v.integrate)

    def check(self, st: p.Status, now_s: float) -> Verdict:
        """The verdict on ``st`` (received at ``now_s`` [s]); an integrated one is the reference."""
        verdict, why = self._judge(st, now_s)
        if not verdict.integrate:
            self._extend_streak(st, now_s)
            if self.refused_in_row >= self.limits.rebaseline_after and verdict in \
                    (Verdict.JUMP, Verdict.STALE, Verdict.FUTURE):
                verdict = Verdict.BASELINE
                why = (f'{self.refused_in_row} implausible STATUS in a row (last: {why}): '
                       'odometry re-referenced to the microcontroller\'s counters; the motion '
                       'in between is lost')
        self.counts[verdict] += 1
        self.last_reason = why
        if verdict.integrate:
            self.refused_in_row = 0
            self._streak = self._streak_last = None
            ref = self._ref
            lag = now_s - self._mcu_t_s
            if verdict is Verdict.BASELINE or ref is None:
                self._min_lag_s = lag
            else:
                self._min_lag_s = min(lag, self._min_lag_s
                                      + self.limits.lag_leak * max(0.0, now_s - ref.t_s))
            self._ref = _Ref(st.uptime_ms, self._mcu_t_s, st.position, now_s)
        return verdict

    def _judge(self, st: p.Status, now_s: float) -> tuple[Verdict, str]:
        lim = self.limits
        rate_cap = lim.max_step_rate * lim.rate_margin + 1.0
        if any(abs(r) > rate_cap for r in st.rate):
            return Verdict.RATE, f'rates {list(st.rate)} beyond {rate_cap:.0f} steps/s'
        ref = self._ref
        self._mcu_t_s = st.uptime_ms / 1000.0  # unwrapped below when there is a reference
        if ref is None:
            return Verdict.BASELINE, 'first STATUS'
        host_dt = max(0.0, now_s - ref.t_s)
        mcu_dt_ms = (st.uptime_ms - ref.uptime_ms) % UINT32_MOD
        if mcu_dt_ms == 0:
            return Verdict.DUPLICATE, f'uptime {st.uptime_ms} ms repeats the last STATUS'
        if mcu_dt_ms >= UINT32_MOD // 2:  # uptime went back: a restart, or a replay
            if st.uptime_ms / 1000.0 <= host_dt + lim.restart_margin_s and \
                    self._fresh_counters(st):
                return Verdict.BASELINE, (f'microcontroller restarted (uptime {st.uptime_ms} ms '
                                          f'after {ref.uptime_ms} ms)')
            return Verdict.STALE, f'uptime {st.uptime_ms} ms is older than {ref.uptime_ms} ms'
        mcu_dt = mcu_dt_ms / 1000.0
        self._mcu_t_s = ref.mcu_t_s + mcu_dt
        ahead = self._min_lag_s - (now_s - self._mcu_t_s)
        if ahead > lim.lag_tolerance_s:
            return Verdict.FUTURE, (f'uptime {st.uptime_ms} ms is {ahead:.3f} s ahead of the '
                                    'host clock')
        interval_s = mcu_dt
        cap = lim.max_step_rate * interval_s + lim.margin_steps
        deltas = [abs(wrap_delta(n, o)) for n, o in zip(st.position, ref.position, strict=True)]
        if max(deltas) > cap:
            return Verdict.JUMP, (f'counters moved {max(deltas)} steps in {interval_s:.3f} s, '
                                  f'at most {cap:.0f} possible at {lim.max_step_rate:.0f} steps/s')
        return Verdict.ACCEPT, ''

    def _extend_streak(self, st: p.Status, now_s: float) -> None:
        """Count ``st`` into the run of refused frames if it agrees with the run, else start one."""
        last, first = self._streak_last, self._streak
        agrees = False
        if last is not None and first is not None:
            prev = last[0]
            dt_ms = (st.uptime_ms - prev.uptime_ms) % UINT32_MOD
            span_mcu = ((st.uptime_ms - first[0].uptime_ms) % UINT32_MOD) / 1000.0
            cap = self.limits.max_step_rate * dt_ms / 1000.0 + self.limits.margin_steps
            agrees = (0 < dt_ms < UINT32_MOD // 2
                      and abs(span_mcu - (now_s - first[1])) <= 2 * self.limits.lag_tolerance_s
                      and all(abs(wrap_delta(n, o)) <= cap
                              for n, o in zip(st.position, prev.position, strict=True)))
        if agrees:
            self.refused_in_row += 1
        else:
            self._streak = (st, now_s, 0.0)
            self.refused_in_row = 1
        self._streak_last = (st, now_s)

    def _fresh_counters(self, st: p.Status) -> bool:
        """Counters a microcontroller ``uptime_ms`` after power-up can have reached."""
        cap = self.limits.max_step_rate * st.uptime_ms / 1000.0 + self.limits.margin_steps
        return all(abs(v) <= cap for v in st.position)
