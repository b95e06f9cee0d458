"""Implausible, duplicated and replayed STATUS frames never move the odometry."""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import replace

import pytest
from apf_base_driver.driver_core import DriverCore
from apf_base_driver.link import ByteLink, SimLink
from apf_base_driver.mcu_sim import McuSim
from apf_base_driver.status_check import GateLimits, StatusGate, Verdict
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p

KIN = kin.KinematicsParams()
I32 = st.integers(-(2**31), 2**31 - 1)


def status(pos: tuple[int, int, int, int], uptime_ms: int,
           rate: tuple[int, int, int, int] = (0, 0, 0, 0)) -> p.Status:
    return p.Status(pos, rate, int(p.StatusFlag.ENABLED), 0, 0, uptime_ms)


def test_first_is_baseline_then_plausible_motion_is_accepted() -> None:
    g = StatusGate(GateLimits(max_step_rate=4000))
    assert g.check(status((0, 0, 0, 0), 1000), 10.0) is Verdict.BASELINE
    assert g.check(status((80, -80, 80, -80), 1020), 10.02) is Verdict.ACCEPT  # 4000 steps/s


def test_counter_jump_duplicate_replay_future_and_rate_are_refused_with_reasons() -> None:
    g = StatusGate(GateLimits(max_step_rate=4000))
    g.check(status((0, 0, 0, 0), 1000), 10.0)
    g.check(status((80, 0, 0, 0), 1020), 10.02)
    assert g.check(status((80 + (1 << 20), 0, 0, 0), 1040), 10.04) is Verdict.JUMP
    assert 'at most 130 possible' in g.last_reason  # 4000 * 0.02 + 50 from the reference
    assert g.check(status((80, 0, 0, 0), 1020), 10.05) is Verdict.DUPLICATE
    assert g.check(status((0, 0, 0, 0), 1000), 10.06) is Verdict.STALE
    assert g.check(status((100, 0, 0, 0), 1020 + 5000), 10.07) is Verdict.FUTURE
    assert 'ahead of the host clock' in g.last_reason
    assert g.check(status((100, 0, 0, 0), 1060, (9000, 0, 0, 0)), 10.08) is Verdict.RATE
    assert g.check(status((240, 0, 0, 0), 1080), 10.1) is Verdict.ACCEPT  # the full motion
    assert g.refused == 5


def test_a_restarted_microcontroller_is_a_new_baseline_not_a_replay() -> None:
    g = StatusGate(GateLimits(max_step_rate=4000))
    g.check(status((5000, 0, 0, 0), 600_000), 10.0)
    # 0.3 s later an MCU that rebooted 0.04 s ago: counters near zero.
    assert g.check(status((3, 0, 0, 0), 40), 10.3) is Verdict.BASELINE
    assert 'restarted' in g.last_reason


def test_status_batched_in_one_read_is_accepted() -> None:
    """After a host stall 10 STATUS arrive in one read (same receive time): all are real."""
    g = StatusGate(GateLimits(max_step_rate=4000))
    g.check(status((0, 0, 0, 0), 1000), 10.0)
    verdicts = [g.check(status((80 * k, 0, 0, 0), 1000 + 20 * k), 10.2) for k in range(1, 11)]
    assert verdicts == [Verdict.ACCEPT] * 10


def test_a_stuck_reference_is_replaced_after_refusals_in_a_row() -> None:
    g = StatusGate(GateLimits(max_step_rate=4000, rebaseline_after=5))
    g.check(status((0, 0, 0, 0), 1000), 10.0)
    got = [g.check(status((1 << 24, 0, 0, 0), 1000 + 20 * k), 10.0 + 0.02 * k)
           for k in range(1, 6)]
    assert got == [Verdict.JUMP] * 4 + [Verdict.BASELINE]
    assert 're-referenced' in g.last_reason


@settings(max_examples=200)
@given(st.lists(st.tuples(I32, I32, I32, I32, st.integers(0, 2**32 - 1)), max_size=8),
       st.integers(1, 30))
def test_no_forged_status_moves_a_counter_further_than_the_wheels_can_turn(
        forged: list[tuple[int, int, int, int, int]], after: int) -> None:
    """Legit frames at 50 Hz from a wheel turning at 4000 steps/s, forged frames in between:
    whatever is accepted moved each counter at most max_step_rate * its uptime interval
    (+ margin) from the previous accepted frame, and the real frames are still accepted."""
    lim = GateLimits(max_step_rate=4000)
    g = StatusGate(lim)
    accepted: list[p.Status] = []
    t, up, pos = 10.0, 5000, 0
    frames: list[tuple[p.Status, float]] = []
    for k in range(after):
        t, up, pos = t + 0.02, up + 20, pos + 80
        frames.append((status((pos, pos, pos, pos), up), t))
        if k < len(forged):
            a, b, c, d, u = forged[k]
            frames.append((status((a, b, c, d), u), t))
    for s, now in frames:
        if g.check(s, now) is not Verdict.BASELINE and g.counts[Verdict.ACCEPT] and \
                g._ref is not None and g._ref.uptime_ms == s.uptime_ms:
            accepted.append(s)
    prev = None
    for s in accepted:
        if prev is not None:
            dt = ((s.uptime_ms - prev.uptime_ms) % 2**32) / 1000.0
            for n, o in zip(s.position, prev.position, strict=True):
                assert abs(kin.wrap_delta(n, o)) <= 4000 * dt + lim.margin_steps
        prev = s
    # The last real frame is believed again (at most a few refusals after a forgery).
    t, up, pos = t + 0.2, up + 200, pos + 800
    for k in range(12):
        v = g.check(status((pos + 80 * k,) * 4, up + 20 * k), t + 0.02 * k)
    assert v in (Verdict.ACCEPT, Verdict.BASELINE)


# --- through the driver core ----------------------------------------------------------------


class InjectingLink(SimLink):
    """A SimLink that can corrupt the next STATUS (re-encoded: its CRC is valid) or append
    injected bytes (duplicates, replays) to the next read."""

    def __init__(self, sim: McuSim, clock: list[float]) -> None:
        super().__init__(sim, clock=lambda: clock[0], sleep=lambda dt: None)
        self.inject = b''
        self.mutate: Callable[[p.Status], p.Status] | None = None
        self.frames: list[bytes] = []  # every complete STATUS frame the sim sent
        self._dec = p.Decoder()

    def read(self, timeout_s: float) -> bytes:
        out = bytearray()
        for f in self._dec.feed(super().read(timeout_s)):  # the sim sends whole frames
            msg = f.msg
            if isinstance(msg, p.Status):
                self.frames.append(p.encode(msg, f.seq))
                if self.mutate is not None:
                    msg, self.mutate = self.mutate(msg), None
            out += p.encode(msg, f.seq)
        data, self.inject = bytes(out) + self.inject, b''
        return data


def drive(forge: object, seconds: float = 3.0) -> tuple[DriverCore, McuSim, list[float]]:
    """Turn on the spot; call ``forge(core, link, k)`` before tick k; return the yaw per tick."""
    clock = [100.0]
    sim = McuSim(t0_s=clock[0], geometry=KIN)
    links: list[InjectingLink] = []

    def open_link() -> ByteLink:
        links.append(InjectingLink(sim, clock))
        return links[-1]

    core = DriverCore(open_link, KIN)
    yaws = []
    for k in range(int(seconds * 50)):
        core.set_command(kin.Twist2D(0.0, 0.0, 1.0), clock[0])
        if links:
            forge(core, links[-1], k)  # type: ignore[operator]
        core.tick(clock[0])
        yaws.append(core.odometry.pose.yaw)
        clock[0] += 0.02
        sim.advance(clock[0])
    return core, sim, yaws


def _max_step(yaws: list[float]) -> float:
    return max(abs(math.remainder(b - a, 2 * math.pi)) for a, b in itertools.pairwise(yaws))


def test_one_corrupted_status_passing_the_crc_does_not_make_the_yaw_jump() -> None:
    def forge(core: DriverCore, link: InjectingLink, k: int) -> None:
        if k == 100:  # a counter's bit 16 flipped, and the CRC still checks out
            link.mutate = lambda s: replace(
                s, position=(s.position[0] ^ (1 << 16), *s.position[1:]))

    core, sim, yaws = drive(forge)
    assert core.status_gate.counts[Verdict.JUMP] == 1
    # 1 rad/s at 50 Hz: 0.02 rad per tick; a forged frame would have jumped by radians.
    assert _max_step(yaws) < 0.05
    assert sim.truth is not None
    assert abs(math.remainder(core.odometry.pose.yaw - sim.truth.yaw, 2 * math.pi)) < 0.05
    assert any('implausible STATUS refused (jump)' in e.text for e in core.drain_events())


def test_duplicated_and_replayed_status_are_not_integrated_twice() -> None:
    def forge(core: DriverCore, link: InjectingLink, k: int) -> None:
        if k in (60, 61, 62) and link.frames:
            link.inject = link.frames[-1] * 3  # the last STATUS three more times
        if k == 90 and len(link.frames) > 40:
            link.inject = b''.join(link.frames[-40:-20])  # a replay of older ones

    core, sim, yaws = drive(forge)
    gate = core.status_gate
    assert gate.counts[Verdict.DUPLICATE] + gate.counts[Verdict.STALE] >= 29  # 9 + 20 injected
    assert sim.truth is not None
    assert abs(math.remainder(core.odometry.pose.yaw - sim.truth.yaw, 2 * math.pi)) < 0.05
    assert _max_step(yaws) < 0.05


@pytest.mark.parametrize('bit', [3, 9, 17, 25, 31])
def test_a_bit_flip_in_uptime_never_costs_more_than_a_few_frames(bit: int) -> None:
    def forge(core: DriverCore, link: InjectingLink, k: int) -> None:
        if k == 100:
            link.mutate = lambda s: replace(s, uptime_ms=s.uptime_ms ^ (1 << bit))

    core, sim, yaws = drive(forge)
    assert sim.truth is not None
    assert abs(math.remainder(core.odometry.pose.yaw - sim.truth.yaw, 2 * math.pi)) < 0.05
    assert _max_step(yaws) < 0.05


def test_a_corrupted_frame_with_a_seq_far_ahead_does_not_lock_the_host_out() -> None:
    """A frame that passed the CRC with a SEQ 100 ahead moves the MCU's window: the host's next
    commands are NAKed STALE_SEQ. The host answers with HELLO (the window restarts) and its rates
    again, so a zero command still stops the wheels within a few ticks, not 128 frames later."""
    stop_at: list[int] = []

    def forge(core: DriverCore, link: InjectingLink, k: int) -> None:
        now = core._cmd_t or 0.0  # drive() has just set the command at this tick's time
        if k == 80:
            link.sim.receive(p.encode(p.Enable(1), (core._seq + 100) & 0xFF), now)
        if k >= 81:
            core.set_command(kin.Twist2D(), now)  # stop
            core.send_command(now)
        if k > 81 and not stop_at and link.sim.snapshot().target == (0.0,) * 4:
            stop_at.append(k)

    core, _, _ = drive(forge, seconds=2.5)
    assert core.stats.nak_stale >= 1
    assert stop_at and stop_at[0] - 81 <= 3, stop_at  # ≤ 3 ticks (60 ms), not ~1.8 s
    assert any('NAK STALE_SEQ' in e.text for e in core.drain_events())
