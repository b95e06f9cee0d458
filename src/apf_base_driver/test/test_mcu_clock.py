"""McuClock: odometry stamped when the MCU measured it, without the host's read jitter."""
from __future__ import annotations

import numpy as np
import pytest
from apf_base_driver.mcu_clock import WRAP_MS, McuClock
from hypothesis import given, settings
from hypothesis import strategies as st


def stream(n: int, *, skew: float = 0.0, offset_s: float = 1000.0, jitter_s: float = 0.02,
           min_delay_s: float = 0.0024, start_ms: int = 0, seed: int = 0
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """STATUS at 50 Hz of MCU time: (uptime_ms, true host time, read time)."""
    rng = np.random.default_rng(seed)
    u_ms = start_ms + 20 * np.arange(n)
    true = offset_s + (u_ms - start_ms) * 1e-3 * (1.0 + skew)   # host time of each measurement
    read = true + min_delay_s + rng.uniform(0.0, jitter_s, n)
    read = np.maximum.accumulate(read)                          # reads are in order
    return u_ms, true, read


@pytest.mark.parametrize('skew', [0.0, 0.005, -0.005])
def test_stamps_lose_the_read_jitter_and_keep_only_the_smallest_delay(skew: float) -> None:
    u, true, read = stream(1500, skew=skew)
    c = McuClock()
    stamps = np.array([c.stamp(int(a), float(r)) for a, r in zip(u, read, strict=True)])
    err = (stamps - true)[250:]                   # after the first 5 s window
    raw = (read - true)[250:]
    assert raw.std() > 5e-3                      # stamping the read: ~6 ms jitter
    assert err.std() < 1e-3                      # stamped at measurement: under 1 ms
    assert err.min() >= -1e-3 and err.max() < 0.0024 + 2e-3   # the wire time, not the jitter
    assert np.all(np.diff(stamps) >= 0.0) and np.all(stamps <= read)


def test_never_after_the_read_and_never_back_in_time_from_the_first_sample() -> None:
    c = McuClock()
    assert c.stamp(0, 10.0) == 10.0              # one sample: the read itself
    s1 = c.stamp(20, 10.030)
    assert s1 <= 10.030 and s1 >= 10.0


def test_a_restarted_mcu_starts_again() -> None:
    c = McuClock()
    u, _, read = stream(300, start_ms=500_000)
    for a, r in zip(u, read, strict=True):
        c.stamp(int(a), float(r))
    last = c.stamp(int(u[-1]) + 20, float(read[-1]) + 0.02)
    s = c.stamp(40, float(read[-1]) + 0.04)      # uptime back to 40 ms: restarted
    assert c.restarts == 1 and last <= s <= float(read[-1]) + 0.04


def test_the_32_bit_counter_wrap_is_continued() -> None:
    c = McuClock()
    u, true, read = stream(600, start_ms=WRAP_MS - 6000)
    stamps = [c.stamp(int(a) % WRAP_MS, float(r)) for a, r in zip(u, read, strict=True)]
    assert c.restarts == 0 and c.jumps == 0
    assert np.all(np.diff(stamps) >= 0.0)
    assert abs(stamps[-1] - true[-1]) < 0.005


def test_a_host_clock_step_starts_again_and_stays_monotonic() -> None:
    c = McuClock()
    u, _, read = stream(200)
    for a, r in zip(u, read, strict=True):
        c.stamp(int(a), float(r))
    s = c.stamp(int(u[-1]) + 20, float(read[-1]) + 5.0)   # the host clock stepped 5 s
    assert c.jumps == 1 and s == pytest.approx(float(read[-1]) + 5.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, WRAP_MS - 1), st.floats(-1e6, 1e6)), min_size=1,
                max_size=60))
def test_hostile_uptimes_and_read_times_give_finite_stamps_not_after_the_read(
        pairs: list[tuple[int, float]]) -> None:
    c = McuClock()
    pairs.sort(key=lambda p: p[1])               # the host's clock only goes forward
    for up, read in pairs:
        s = c.stamp(up, read)
        assert np.isfinite(s) and s <= read
