"""The host state machine against the in-process simulator, on a fake clock (no sleeping)."""
from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from apf_base_driver.driver_core import DriverCore, DriverParams, Phase, check_params
from apf_base_driver.link import ByteLink, LinkError, SimLink
from apf_base_driver.mcu_sim import McuConfig, McuSim

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p

KIN = kin.KinematicsParams()


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class RecordingLink(SimLink):
    """A SimLink that remembers every SET_RATES the host wrote: (time [s], rates)."""

    def __init__(self, sim: McuSim, clock: Clock,
                 sent: list[tuple[float, tuple[int, ...]]]) -> None:
        super().__init__(sim, clock=clock, sleep=clock.sleep)
        self._clock_now = clock
        self._sent = sent
        self._dec = p.Decoder()

    def write(self, data: bytes) -> None:
        super().write(data)
        for frame in self._dec.feed(data):
            if isinstance(frame.msg, p.SetRates):
                self._sent.append((self._clock_now(), tuple(frame.msg.rate)))


class Rig:
    """A core, a sim and a pluggable link between them, all on one fake clock."""

    def __init__(self, config: McuConfig | None = None, params: DriverParams | None = None) -> None:
        self.clock = Clock()
        self.sim = McuSim(config, t0_s=self.clock.t, geometry=KIN)
        self.plugged = True
        self.opens = 0
        self.link: SimLink | None = None
        self.set_rates: list[tuple[float, tuple[int, ...]]] = []  # every SET_RATES written
        self.core = DriverCore(self.open, KIN, params)

    def open(self) -> ByteLink:
        if not self.plugged:
            raise LinkError('no such device /dev/apf_base')
        self.opens += 1
        self.link = RecordingLink(self.sim, self.clock, self.set_rates)
        return self.link

    def unplug(self) -> None:
        self.plugged = False
        if self.link is not None:
            self.link.close()

    def run(self, seconds: float, cmd: kin.Twist2D | None = None) -> None:
        period = 1.0 / self.core.params.send_rate_hz
        end = self.clock.t + seconds
        while self.clock.t < end - 1e-9:
            if cmd is not None:
                self.core.set_command(cmd, self.clock.t)
            self.core.tick(self.clock.t)
            self.clock.t += period
            self.sim.advance(self.clock.t)


def test_connects_enables_and_sends_kinematic_rates() -> None:
    rig = Rig()
    cmd = kin.Twist2D(0.2, -0.1, 0.3)
    rig.run(1.0, cmd)
    assert rig.core.phase is Phase.RUNNING and rig.core.link_up
    snap = rig.sim.snapshot()
    assert snap.enabled
    want = kin.twist_to_step_rates(KIN, cmd).rates
    assert snap.target == want
    assert snap.rate == pytest.approx(want)  # ramp finished
    assert rig.core.commanded == want


def test_command_timeout_zeroes_rates() -> None:
    rig = Rig(params=DriverParams(cmd_timeout_s=0.5))
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))
    assert rig.sim.snapshot().target != (0, 0, 0, 0)
    rig.run(0.48)
    assert rig.sim.snapshot().target != (0, 0, 0, 0)
    rig.run(0.06)
    assert rig.sim.snapshot().target == (0, 0, 0, 0)
    assert any('no cmd_vel' in e.text for e in rig.core.drain_events())


def test_nonfinite_command_is_zero_with_warning() -> None:
    rig = Rig()
    rig.run(0.5, kin.Twist2D(0.2, 0, 0))
    rig.run(0.2, kin.Twist2D(math.nan, 0, 0))
    assert rig.sim.snapshot().target == (0, 0, 0, 0)
    assert any('non-finite' in e.text for e in rig.core.drain_events())
    assert rig.core.phase is Phase.RUNNING


def test_version_mismatch_is_a_clear_fault_and_motors_stay_off() -> None:
    rig = Rig(config=McuConfig(protocol_version=1))
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))
    assert rig.core.phase is Phase.FAULT
    text = rig.core.fault_text
    assert 'protocol version 1' in text and f'needs version {p.PROTOCOL_VERSION}' in text
    assert 'make firmware' in text and 'speaks version 1' in text  # what to do, both ways
    assert not rig.sim.snapshot().enabled
    assert rig.sim.snapshot().target == (0, 0, 0, 0)


def test_port_missing_at_start_keeps_retrying() -> None:
    rig = Rig()
    rig.plugged = False
    rig.run(3.0, kin.Twist2D(0.1, 0, 0))
    assert rig.core.phase is Phase.DISCONNECTED
    rig.plugged = True
    rig.run(0.6, kin.Twist2D(0.1, 0, 0))
    assert rig.core.link_up


def test_unplug_replug_resumes_within_1s_and_odometry_never_integrates_a_gap_as_zero() -> None:
    rig = Rig()
    cmd = kin.Twist2D(0.2, 0.0, 0.0)
    rig.run(1.0, cmd)
    rig.unplug()
    rig.run(2.0, cmd)  # the sim's watchdog stops the wheels; the link is down
    assert not rig.core.link_up
    assert rig.sim.snapshot().watchdog_tripped
    assert rig.sim.snapshot().rate == (0, 0, 0, 0)
    rig.plugged = True
    t_back = rig.clock.t
    while not rig.core.link_up:
        rig.run(0.02, cmd)
    assert rig.clock.t - t_back <= 1.0
    rig.run(0.5, cmd)
    assert rig.sim.snapshot().target == kin.twist_to_step_rates(KIN, cmd).rates
    assert rig.core.stats.reconnects == 1
    # The steps made while the link was down (the watchdog ramp) are in the odometry.
    rig.run(1.0, kin.Twist2D())
    truth = rig.sim.snapshot().truth
    assert truth is not None
    assert rig.core.odometry.pose.x == pytest.approx(truth.x, abs=2e-3)


def test_odometry_follows_a_square_within_1_percent() -> None:
    rig = Rig()
    side, speed = 0.5, 0.25
    legs = [kin.Twist2D(speed, 0, 0), kin.Twist2D(0, 0, math.pi / 2 / 2.0),
            kin.Twist2D(speed, 0, 0), kin.Twist2D(0, speed, 0)]
    for cmd in legs * 2:
        dur = side / speed if cmd.wz == 0 else 2.0
        rig.run(dur, cmd)
        rig.run(1.0, kin.Twist2D())
    truth = rig.sim.snapshot().truth
    assert truth is not None
    path = 6 * side
    odo = rig.core.odometry.pose
    assert math.hypot(odo.x - truth.x, odo.y - truth.y) < 0.01 * path
    assert abs(math.remainder(odo.yaw - truth.yaw, 2 * math.pi)) < 0.01


def test_odometry_is_stamped_when_the_mcu_measured_it_not_when_a_late_tick_read_it() -> None:
    """Ticks 0-30 ms late (a loaded host): report times jitter, measurement times do not."""
    rig = Rig()
    rng = np.random.default_rng(1)
    reports = []
    period = 1.0 / rig.core.params.send_rate_hz
    for _ in range(600):                       # 12 s of irregular ticks
        reports += rig.core.tick(rig.clock.t)
        rig.clock.t += period * 0.5 + float(rng.uniform(0.0, 0.03))
        rig.sim.advance(rig.clock.t)
    late = [r for r in reports if r.t_s > 108.0]          # after McuClock's 5 s window
    assert len(late) > 100
    truth = np.array([100.0 + r.status.uptime_ms * 1e-3 for r in late])   # the sim's clock
    read = np.array([r.t_s for r in late]) - truth
    measured = np.array([r.measured_s for r in late]) - truth
    assert read.std() > 4e-3                   # what stamping at the read would carry
    assert measured.std() < 1.5e-3 and np.all(measured <= read + 1e-12)
    assert np.all(np.diff([r.measured_s for r in late]) >= 0.0)


def test_estop_and_clear_estop() -> None:
    rig = Rig()
    cmd = kin.Twist2D(0.2, 0, 0)
    rig.run(1.0, cmd)
    rig.core.request_estop(rig.clock.t)
    rig.run(0.2, cmd)
    s = rig.sim.snapshot()
    assert s.estop and s.rate == (0, 0, 0, 0) and not s.enabled
    assert rig.core.link_up  # heartbeats keep the link alive
    assert rig.core.clear_estop(rig.clock.t) == ''
    rig.run(1.0, cmd)
    s = rig.sim.snapshot()
    assert not s.estop and s.enabled and s.target == kin.twist_to_step_rates(KIN, cmd).rates


def test_unexpected_mcu_estop_latches() -> None:
    rig = Rig()
    rig.run(0.5, kin.Twist2D(0.2, 0, 0))
    rig.sim.receive(p.encode(p.Estop(), 0), rig.clock.t)  # e.g. a hardware button
    rig.run(0.5, kin.Twist2D(0.2, 0, 0))
    assert rig.core.estop_latched
    assert rig.sim.snapshot().estop


def test_shutdown_zeroes_then_estops() -> None:
    rig = Rig()
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))
    rig.core.shutdown(rig.clock.t)
    s = rig.sim.snapshot()
    assert s.estop and s.rate == (0, 0, 0, 0)


def test_mcu_lower_limit_wins() -> None:
    rig = Rig(config=McuConfig(max_step_rate=2000))
    rig.run(0.5, kin.Twist2D(1.0, 0, 0))
    assert rig.core.kin.max_step_rate == 2000
    assert max(abs(r) for r in rig.sim.snapshot().target) <= 2000
    assert rig.core.command_scale < 1.0


def test_silent_mcu_is_a_lost_link() -> None:
    rig = Rig(params=replace(DriverParams(), status_timeout_s=0.25))
    rig.run(0.5, kin.Twist2D(0.1, 0, 0))

    class Mute:
        def write(self, data: bytes) -> None: ...
        def read(self, timeout_s: float) -> bytes:
            return b''
        def reset_input(self) -> None: ...
        def close(self) -> None: ...

    rig.core._link = Mute()
    rig.run(0.4, kin.Twist2D(0.1, 0, 0))
    assert any('no STATUS' in e.text for e in rig.core.drain_events())


# --- a fresh command goes out at once; the heartbeat and the inter-frame gap -------------------

def _rates(cmd: kin.Twist2D) -> tuple[int, ...]:
    return tuple(kin.twist_to_step_rates(KIN, cmd).rates)


def test_changed_command_is_written_at_once_not_on_the_next_tick() -> None:
    rig = Rig()
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))  # link up, steady, last tick 20 ms ago at most
    rig.clock.t += 0.003                  # a command arrives between two ticks
    new = kin.Twist2D(0.1, 0.05, -0.2)
    rig.core.set_command(new, rig.clock.t)
    assert rig.core.send_command(rig.clock.t)
    assert rig.set_rates[-1] == (rig.clock.t, _rates(new))
    assert rig.sim.snapshot().target == _rates(new)
    # The same command again carries nothing new: left to the heartbeat.
    n = len(rig.set_rates)
    rig.clock.t += 0.006
    rig.core.set_command(new, rig.clock.t)
    assert not rig.core.send_command(rig.clock.t)
    assert len(rig.set_rates) == n


def _steady_second(rig: Rig, cmd: kin.Twist2D) -> list[tuple[float, tuple[int, ...]]]:
    """1 s of ticks at 50 Hz with the same command at 200 Hz; the SET_RATES written."""
    t0, n0 = rig.clock.t, len(rig.set_rates)
    for _ in range(50):
        for _ in range(4):
            rig.clock.t += 0.005
            rig.core.set_command(cmd, rig.clock.t)
            assert not rig.core.send_command(rig.clock.t)
        rig.core.tick(rig.clock.t)
        rig.sim.advance(rig.clock.t)
    assert rig.clock.t - t0 == pytest.approx(1.0)
    return rig.set_rates[n0:]


@pytest.mark.parametrize('heartbeat_s', [0.02, 0.05, 0.08, 0.1])
def test_steady_acked_commands_only_heartbeat_every_heartbeat_s(heartbeat_s: float) -> None:
    rig = Rig(params=DriverParams(heartbeat_s=heartbeat_s))
    cmd = kin.Twist2D(0.2, 0, 0.1)
    rig.run(1.0, cmd)
    sent = _steady_second(rig, cmd)
    assert all(r == _rates(cmd) for _, r in sent)
    gaps = np.diff([t for t, _ in sent])
    # On 20 ms ticks: the first tick at least heartbeat_s after the last frame.
    want = math.ceil(heartbeat_s / 0.02 - 1e-6) * 0.02
    assert gaps == pytest.approx(np.full(len(gaps), want)), gaps
    assert len(sent) == pytest.approx(1.0 / want, abs=1)
    assert rig.sim.snapshot().target == _rates(cmd)


def test_heartbeat_is_at_most_a_third_of_the_mcu_watchdog() -> None:
    """A firmware with a short watchdog (HELLO) is fed often enough whatever heartbeat_s says."""
    for watchdog_ms, period in ((300, 0.1), (150, 0.06), (90, 0.04)):
        rig = Rig(McuConfig(watchdog_ms=watchdog_ms), DriverParams(heartbeat_s=1.0))
        cmd = kin.Twist2D(0.1, 0, 0)
        rig.run(1.0, cmd)
        sent = _steady_second(rig, cmd)
        assert np.diff([t for t, _ in sent]) == pytest.approx(period), watchdog_ms
        assert not rig.sim.snapshot().watchdog_tripped and rig.sim.snapshot().target == _rates(cmd)


class InterceptingLink(RecordingLink):
    """Keeps the next ``count`` SET_RATES from the MCU (recorded as written): lost on the way,
    or (``nak``) answered with a NAK NOT_ENABLED, as a microcontroller refusing them does."""

    count = 0
    nak = False

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self._reply = b''

    def write(self, data: bytes) -> None:
        frames = p.Decoder().feed(data)
        if InterceptingLink.count and any(isinstance(f.msg, p.SetRates) for f in frames):
            InterceptingLink.count -= 1
            for frame in self._dec.feed(data):
                self._sent.append((self._clock_now(), tuple(frame.msg.rate)))
                if InterceptingLink.nak:
                    self._reply += p.encode(p.Nak(frame.seq, int(p.MsgType.SET_RATES),
                                                  int(p.NakError.NOT_ENABLED)), 0)
            return
        super().write(data)

    def read(self, timeout_s: float) -> bytes:
        out, self._reply = self._reply, b''
        return out + super().read(timeout_s)


@pytest.mark.parametrize('nak', [False, True], ids=['lost', 'refused'])
def test_a_lost_or_refused_set_rates_is_sent_again_two_ticks_later_not_a_heartbeat_later(
        nak: bool) -> None:
    """1, 2, 3 SET_RATES in a row lost (or NAKed: not running on the MCU either): each is
    repeated after two ticks; once ACKed, the heartbeat is back at ``heartbeat_s``."""
    rig = Rig()

    def intercepting() -> ByteLink:
        rig.opens += 1
        rig.link = InterceptingLink(rig.sim, rig.clock, rig.set_rates)
        return rig.link

    rig.open = intercepting  # type: ignore[method-assign]
    rig.core = DriverCore(rig.open, KIN, DriverParams(send_rate_hz=50.0))  # 2 ticks < heartbeat
    rig.run(1.0, kin.Twist2D(0.1, 0, 0))
    InterceptingLink.nak = nak
    for count in (1, 2, 3):
        new = kin.Twist2D(0.05 * count, 0.05, 0)
        InterceptingLink.count = count
        rig.clock.t += 0.006
        rig.core.set_command(new, rig.clock.t)
        assert rig.core.send_command(rig.clock.t)
        t_cmd = rig.clock.t
        while rig.sim.snapshot().target != _rates(new):
            rig.run(0.02, new)
            assert rig.clock.t - t_cmd < 0.05 * count + 0.03, 'the command was not resent'
        assert InterceptingLink.count == 0
        assert (rig.core.stats.nak > 0) == nak
        sent = _steady_second(rig, new)
        assert len(sent) == pytest.approx(10, abs=1)


def test_command_flood_keeps_the_minimum_gap_and_the_last_command_still_goes_out() -> None:
    gap = DriverParams().min_send_interval_s
    rig = Rig()
    rig.run(1.0, kin.Twist2D(0.1, 0, 0))
    n0 = len(rig.set_rates)
    next_tick = rig.clock.t
    last = kin.Twist2D()
    for i in range(1000):                 # a new command every 1 ms for 1 s
        rig.clock.t += 0.001
        last = kin.Twist2D(0.1 + 0.0002 * i, 0, 0)
        rig.core.set_command(last, rig.clock.t)
        rig.core.send_command(rig.clock.t)
        delay = rig.core.pending_delay_s(rig.clock.t)
        if delay == 0.0:                  # what the node's one-shot flush timer does
            rig.core.flush(rig.clock.t)
        if rig.clock.t >= next_tick - 1e-9:
            rig.core.tick(rig.clock.t)
            next_tick += 0.02
        rig.sim.advance(rig.clock.t)
    t_last = rig.clock.t
    while rig.core.pending_delay_s(rig.clock.t) is not None:
        rig.clock.t += rig.core.pending_delay_s(rig.clock.t) or 0.0
        rig.core.flush(rig.clock.t)
    sent = rig.set_rates[n0:]
    # ≤ 1/gap immediate + send_rate_hz heartbeats per second, not 1000: the line never backs up.
    assert len(sent) <= 1.0 / gap + DriverParams().send_rate_hz + 2
    assert len(sent) >= 0.9 / gap         # but the gap is the only limit
    times = [t for t, _ in sent]
    # Heartbeats only where no frame went out within the gap, so frames closer than the gap are
    # a heartbeat followed by a fresh command.
    assert sum(b - a < gap - 1e-9 for a, b in itertools.pairwise(times)) <= 50 + 1
    assert sent[-1][1] == _rates(last) and sent[-1][0] - t_last <= gap + 1e-9


def test_nonfinite_command_is_written_as_zero_at_once() -> None:
    rig = Rig()
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))
    rig.clock.t += 0.007
    rig.core.set_command(kin.Twist2D(math.inf, 0, 0), rig.clock.t)
    assert rig.core.send_command(rig.clock.t)
    assert rig.set_rates[-1] == (rig.clock.t, (0, 0, 0, 0))


def test_no_immediate_send_while_estopped_or_disconnected() -> None:
    rig = Rig()
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))
    rig.core.request_estop(rig.clock.t)
    n = len(rig.set_rates)
    rig.clock.t += 0.01
    rig.core.set_command(kin.Twist2D(0.3, 0, 0), rig.clock.t)
    assert not rig.core.send_command(rig.clock.t)
    assert len(rig.set_rates) == n and rig.core.pending_delay_s(rig.clock.t) is None
    rig.core.shutdown(rig.clock.t)
    rig.clock.t += 0.01
    rig.core.set_command(kin.Twist2D(0.3, 0, 0), rig.clock.t)
    assert not rig.core.send_command(rig.clock.t)


def test_rates_changed_at_a_tick_inside_the_gap_go_out_when_it_ends() -> None:
    params = DriverParams()
    rig = Rig(params=params)
    cmd = kin.Twist2D(0.5, 0, 0)
    rig.run(1.0, cmd)
    t_cmd = rig.clock.t + 0.001
    rig.clock.t = t_cmd
    rig.core.set_command(kin.Twist2D(0.55, 0, 0), t_cmd)
    assert rig.core.send_command(t_cmd)
    n = len(rig.set_rates)
    # A live max_step_rate change, then a tick 2 ms after that frame: inside the gap.
    rig.core.set_kinematics(replace(KIN, max_step_rate=1000.0))
    rig.clock.t = t_cmd + 0.002
    rig.core.tick(rig.clock.t)
    assert len(rig.set_rates) == n        # held back
    delay = rig.core.pending_delay_s(rig.clock.t)
    assert delay == pytest.approx(params.min_send_interval_s - 0.002)
    rig.clock.t += delay or 0.0
    assert rig.core.flush(rig.clock.t)
    assert rig.set_rates[-1][0] == rig.clock.t
    assert max(abs(r) for r in rig.set_rates[-1][1]) == 1000
    assert rig.core.pending_delay_s(rig.clock.t) is None


def test_timing_parameters_checked_against_the_line() -> None:
    assert check_params(DriverParams(), 115200) == ''
    assert 'on the wire' in check_params(replace(DriverParams(), min_send_interval_s=0.001),
                                         115200)
    assert 'heartbeat period' in check_params(
        replace(DriverParams(), send_rate_hz=200.0, min_send_interval_s=0.006), 115200)
