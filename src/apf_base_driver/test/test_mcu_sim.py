"""The simulated microcontroller follows PROTOCOL.md's behaviour section."""
from __future__ import annotations

import itertools

import pytest
from apf_base_driver.mcu_sim import McuConfig, McuSim, SetRatesEvent
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_base_driver import protocol as p


class Host:
    """Talks to a sim with explicit times."""

    def __init__(self, sim: McuSim) -> None:
        self.sim = sim
        self.seq = 0
        self.dec = p.Decoder()

    def send(self, msg: p.Message, t: float) -> list[p.Message]:
        self.sim.receive(p.encode(msg, self.seq), t)
        self.seq = (self.seq + 1) & 0xFF
        return self.replies()

    def replies(self) -> list[p.Message]:
        return [f.msg for f in self.dec.feed(self.sim.take_output())]


def test_hello_reply_and_power_up_state() -> None:
    sim = McuSim(McuConfig(max_step_rate=5000, max_step_accel=7000, watchdog_ms=250))
    h = Host(sim)
    assert h.send(p.Hello(), 0.001) == [p.HelloReply(p.PROTOCOL_VERSION, 4, 5000, 7000, 250)]
    s = sim.snapshot()
    assert (s.enabled, s.estop, s.position) == (False, False, (0, 0, 0, 0))


def test_set_rates_refused_while_disabled_and_ramps_when_enabled() -> None:
    sim = McuSim(McuConfig(max_step_accel=4000))
    h = Host(sim)
    assert h.send(p.SetRates((100, 0, 0, 0)), 0.0) == [p.Nak(0, 2, p.NakError.NOT_ENABLED)]
    assert h.send(p.SetRates((0, 0, 0, 0)), 0.0) == [p.Ack(1, 2)]
    assert h.send(p.Enable(1), 0.0) == [p.Ack(2, 6)]
    h.send(p.SetRates((2000, -2000, 1000, 0)), 0.0)
    sim.advance(0.25)  # 0.25 s at 4000 steps/s² → 1000 steps/s on the fast wheels
    s = sim.snapshot()
    assert s.rate == pytest.approx((1000.0, -1000.0, 1000.0, 0.0))
    # Position is the integral of the ramp: ½·a·t² = 125 steps; wheel 2 reached 1000 at 0.25 s.
    assert s.position == (125, -125, 125, 0)


def test_counters_independent_of_call_rate() -> None:
    def run(n: int) -> tuple[int, int, int, int]:
        sim = McuSim()
        h = Host(sim)
        h.send(p.Enable(1), 0.0)
        h.send(p.SetRates((3000, -1234, 77, 4000)), 0.0)
        for i in range(1, n + 1):
            sim.advance(0.2 * i / n)
        return sim.snapshot().position

    assert run(1) == run(7) == run(200)


def test_status_stream_at_50hz() -> None:
    sim = McuSim()
    h = Host(sim)
    sim.advance(1.0)
    statuses = [m for m in h.replies() if isinstance(m, p.Status)]
    assert len(statuses) == 50
    assert statuses[-1].uptime_ms == 1000


def test_rate_clamp_scales_all_and_flags() -> None:
    sim = McuSim(McuConfig(max_step_rate=1000, max_step_accel=10**6))
    h = Host(sim)
    h.send(p.Enable(1), 0.0)
    h.send(p.SetRates((4000, 2000, -1000, 0)), 0.0)
    sim.advance(0.1)
    s = sim.snapshot()
    assert s.target == pytest.approx((1000.0, 500.0, -250.0, 0.0))
    assert s.rate_clamped
    assert p.StatusFlag.RATE_CLAMPED in sim.status().status_flags


def test_watchdog_ramps_to_zero_and_set_rates_resumes() -> None:
    sim = McuSim(McuConfig(max_step_accel=10000, watchdog_ms=300, stop_decel=50000))
    h = Host(sim)
    h.send(p.Enable(1), 0.0)
    h.send(p.SetRates((2000, 2000, 2000, 2000)), 0.0)
    h.send(p.Heartbeat(), 0.2)  # any valid frame feeds the watchdog
    sim.advance(0.49)
    assert not sim.snapshot().watchdog_tripped
    sim.advance(0.51)  # trip at 0.5 s
    s = sim.snapshot()
    assert s.watchdog_tripped and s.target == (0, 0, 0, 0)
    assert s.rate[0] == pytest.approx(2000 - 50000 * 0.01)  # at stop_decel, not cut
    sim.advance(0.8)
    assert sim.snapshot().rate == (0, 0, 0, 0)
    h.send(p.Heartbeat(), 0.8)
    assert sim.snapshot().watchdog_tripped  # only SET_RATES clears it
    h.send(p.SetRates((500, 0, 0, 0)), 0.8)
    sim.advance(0.9)  # resumed at max_step_accel: 0.05 s to 500 steps/s
    assert not sim.snapshot().watchdog_tripped and sim.snapshot().rate[0] == 500


def _at_full_speed(config: McuConfig) -> tuple[McuSim, Host]:
    """A sim at 4000 steps/s on all wheels (reached at 1 s), last frame at t = 1.2 s."""
    sim = McuSim(config)
    h = Host(sim)
    h.send(p.Enable(1), 0.0)
    for t in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2):  # 1 s of ramp at 4000 steps/s², then cruise
        h.send(p.SetRates((4000, -4000, 4000, -4000)), t)
    assert sim.snapshot().rate == (4000, -4000, 4000, -4000)
    return sim, h


def test_watchdog_fault_stop_at_stop_decel_from_full_speed() -> None:
    sim, _ = _at_full_speed(McuConfig())  # max_step_accel 4000, stop_decel 40000 steps/s²
    p0 = sim.snapshot().position
    sim.advance(1.5)  # the trip instant: still at full speed
    assert sim.snapshot().watchdog_tripped and sim.snapshot().rate[0] == 4000
    sim.advance(1.5 + 0.05)
    assert sim.snapshot().rate == pytest.approx((2000, -2000, 2000, -2000))
    sim.advance(1.5 + 0.1 + 0.001)  # zero within 0.1 s (+ one 1 ms tick of slack)
    s = sim.snapshot()
    assert s.rate == (0, 0, 0, 0)
    # Exact integral: 0.3 s at 4000 steps/s, then v²/(2·a) = 4000² / 80000 = 200 steps.
    assert [s.position[i] - p0[i] for i in range(4)] == [1400, -1400, 1400, -1400]


def test_normal_zero_command_still_ramps_at_max_step_accel() -> None:
    sim, h = _at_full_speed(McuConfig())
    p0 = sim.snapshot().position
    h.send(p.SetRates((0, 0, 0, 0)), 1.2)
    for i in range(1, 10):  # HEARTBEATs every 0.1 s: no trip
        h.send(p.Heartbeat(), 1.2 + 0.1 * i)
    assert sim.snapshot().rate == pytest.approx((400, -400, 400, -400))  # 0.9 s at 4000 steps/s²
    sim.advance(2.2 + 1e-9)
    s = sim.snapshot()
    assert s.rate == (0, 0, 0, 0) and not s.watchdog_tripped
    assert [s.position[i] - p0[i] for i in range(4)] == [2000, -2000, 2000, -2000]  # v²/(2a)


def test_fault_stop_counters_independent_of_call_rate() -> None:
    def run(n: int) -> tuple[int, int, int, int]:
        sim, _ = _at_full_speed(McuConfig(stop_decel=30000))
        for i in range(1, n + 1):
            sim.advance(1.2 + 0.5 * i / n)  # across the trip at 1.5 s
        return sim.snapshot().position

    assert run(1) == run(7) == run(333)


def test_stop_decel_below_max_step_accel_uses_max_step_accel() -> None:
    sim, _ = _at_full_speed(McuConfig(max_step_accel=8000, stop_decel=1000))
    sim.advance(1.5 + 0.25)
    assert sim.snapshot().rate == pytest.approx((2000, -2000, 2000, -2000))


def test_estop_latches_until_clear_then_needs_enable() -> None:
    sim = McuSim()
    h = Host(sim)
    h.send(p.Enable(1), 0.0)
    h.send(p.SetRates((1000, 0, 0, 0)), 0.0)
    sim.advance(0.5)
    assert h.send(p.Estop(), 0.5)[-1] == p.Ack(2, 4)
    s = sim.snapshot()
    assert s.rate == (0, 0, 0, 0) and s.estop and not s.enabled  # at once, no ramp
    assert h.send(p.SetRates((1000, 0, 0, 0)), 0.5) == [p.Nak(3, 2, p.NakError.ESTOP_ACTIVE)]
    assert h.send(p.Enable(1), 0.5) == [p.Nak(4, 6, p.NakError.ESTOP_ACTIVE)]
    assert h.send(p.ClearEstop(), 0.5) == [p.Ack(5, 5)]
    assert h.send(p.SetRates((1000, 0, 0, 0)), 0.5) == [p.Nak(6, 2, p.NakError.NOT_ENABLED)]
    assert h.send(p.Enable(2), 0.5) == [p.Nak(7, 6, p.NakError.BAD_PAYLOAD)]
    assert h.send(p.Enable(1), 0.5) == [p.Ack(8, 6)]


def test_corrupted_frame_never_applied_and_counted() -> None:
    events: list[SetRatesEvent] = []
    sim = McuSim(on_set_rates=events.append)
    h = Host(sim)
    h.send(p.Enable(1), 0.0)
    raw = bytearray(p.encode(p.SetRates((999, 0, 0, 0)), 50))
    raw[6] ^= 0x10
    sim.receive(bytes(raw), 0.01)
    assert events == [] and sim.snapshot().target == (0, 0, 0, 0)
    assert sim.status().crc_errors == 1
    h.send(p.SetRates((5, 6, 7, 8)), 0.02)
    assert events == [SetRatesEvent(0.02, 1, (5, 6, 7, 8), True)]


@settings(max_examples=150)
@given(st.lists(st.tuples(st.tuples(*[st.integers(-5000, 5000)] * 4), st.binary(max_size=12),
                          st.integers(-1, 200)), min_size=1, max_size=8))
def test_only_rates_of_intact_frames_are_ever_applied(
        items: list[tuple[tuple[int, int, int, int], bytes, int]]) -> None:
    # Frames interleaved with garbage, some with one flipped bit (index >= frame length: intact).
    events: list[SetRatesEvent] = []
    sim = McuSim(on_set_rates=events.append)
    Host(sim).send(p.Enable(1), 0.0)
    intact = set()
    stream = bytearray()
    for seq, (rates, junk, flip_at) in enumerate(items):
        raw = bytearray(p.encode(p.SetRates(rates), seq))
        if 0 <= flip_at < len(raw) * 8:
            raw[flip_at // 8] ^= 1 << (flip_at % 8)
        else:
            intact.add(rates)
        stream += junk + raw
    sim.receive(bytes(stream), 0.01)
    assert {e.rates for e in events if e.applied} <= intact


def _enabled_sim() -> tuple[McuSim, Host]:
    sim = McuSim()
    h = Host(sim)
    h.send(p.Hello(), 0.001)
    h.send(p.Enable(1), 0.002)
    return sim, h


def test_duplicated_or_stale_set_rates_is_not_applied_twice() -> None:
    sim, h = _enabled_sim()
    h.replies()
    fast, slow = p.encode(p.SetRates((3000,) * 4), 10), p.encode(p.SetRates((100,) * 4), 11)
    sim.receive(fast, 0.010)
    sim.receive(slow, 0.011)
    assert sim.snapshot().target == (100,) * 4
    sim.receive(fast, 0.012)  # replay of the older frame
    sim.receive(slow, 0.013)  # duplicate of the newest
    assert sim.snapshot().target == (100,) * 4
    naks = [m for m in h.replies() if isinstance(m, p.Nak)]
    assert [(n.seq, n.error) for n in naks] == [(10, p.NakError.STALE_SEQ),
                                                (11, p.NakError.STALE_SEQ)]
    assert sim.stale_rx == 2


def test_an_old_clear_estop_cannot_undo_a_newer_estop_but_an_old_estop_still_stops() -> None:
    sim, _ = _enabled_sim()
    sim.receive(p.encode(p.ClearEstop(), 20), 0.01)
    sim.receive(p.encode(p.Estop(), 21), 0.02)
    sim.receive(p.encode(p.ClearEstop(), 20), 0.03)  # replayed
    assert sim.estop
    sim.receive(p.encode(p.ClearEstop(), 22), 0.04)
    sim.receive(p.encode(p.Estop(), 3), 0.05)  # stale, obeyed anyway
    assert sim.estop


def test_hello_and_watchdog_start_a_new_sequence() -> None:
    sim, h = _enabled_sim()
    sim.receive(p.encode(p.SetRates((100,) * 4), 200), 0.01)
    h.seq = 5  # a restarted host
    h.send(p.Hello(), 0.02)
    h.send(p.Enable(1), 0.03)
    h.send(p.SetRates((200,) * 4), 0.04)
    assert sim.snapshot().target == (200,) * 4
    sim.advance(0.5)  # watchdog trips
    sim.receive(p.encode(p.SetRates((300,) * 4), 0), 0.51)
    assert sim.snapshot().target == (300,) * 4


@given(st.lists(st.integers(0, 255), min_size=1, max_size=60))
def test_no_set_rates_seq_is_applied_twice_without_a_new_session(seqs: list[int]) -> None:
    applied: list[int] = []
    sim = McuSim(on_set_rates=lambda ev: applied.append(ev.seq) if ev.applied else None)
    sim.receive(p.encode(p.Enable(1), (seqs[0] - 1) & 0xFF), 0.001)
    for i, seq in enumerate(seqs):
        sim.receive(p.encode(p.SetRates((i, 0, 0, 0)), seq), 0.002 + i * 1e-3)
    # Each applied SEQ is newer (1..127 ahead) than the one applied before it: no duplicate or
    # older frame gets in. (After 128+ frames an 8-bit SEQ comes round again: not a replay.)
    assert all(0 < (b - a) & 0xFF < 128 for a, b in itertools.pairwise(applied))
    assert applied and applied[0] == seqs[0]


def test_set_rates_cut_to_its_header_then_estop_then_silence_stops_at_the_timeout() -> None:
    sim, h = _enabled_sim()
    h.send(p.SetRates((3000,) * 4), 0.01)
    sim.advance(0.5 - 0.2)  # keep it fed
    h.send(p.SetRates((3000,) * 4), 0.3)
    sim.advance(1.0)
    h.send(p.SetRates((3000,) * 4), 1.0)
    assert not sim.estop
    cut = p.encode(p.SetRates((0,) * 4), h.seq)[:4]
    sim.receive(cut + p.encode(p.Estop(), (h.seq + 1) & 0xFF), 1.05)
    sim.advance(1.05 + p.MCU_INTERBYTE_TIMEOUT_S * 0.9)
    assert not sim.estop  # still waiting for the rest of the frame
    assert sim.next_event_s == pytest.approx(1.05 + p.MCU_INTERBYTE_TIMEOUT_S)
    sim.advance(1.05 + p.MCU_INTERBYTE_TIMEOUT_S)
    assert sim.estop and sim.snapshot().rate == (0.0,) * 4  # long before the 300 ms watchdog
    assert not sim.watchdog_tripped
