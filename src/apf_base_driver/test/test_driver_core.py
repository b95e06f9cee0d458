"""The host state machine against the in-process simulator, on a fake clock (no sleeping)."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest
from apf_base_driver.driver_core import DriverCore, DriverParams, Phase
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


class Rig:
    """A core, a sim and a pluggable link between them, all on one fake clock."""

    def __init__(self, config: McuConfig | None = None, params: DriverParams | None = None) -> None:
        self.clock = Clock()
        self.sim = McuSim(config, t0_s=self.clock.t, geometry=KIN)
        self.plugged = True
        self.opens = 0
        self.link: SimLink | None = None
        self.core = DriverCore(self.open, KIN, params)

    def open(self) -> ByteLink:
        if not self.plugged:
            raise LinkError('no such device /dev/apf_base')
        self.opens += 1
        self.link = SimLink(self.sim, clock=self.clock, sleep=self.clock.sleep)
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
    assert any('no /cmd_vel' in e.text for e in rig.core.drain_events())


def test_nonfinite_command_is_zero_with_warning() -> None:
    rig = Rig()
    rig.run(0.5, kin.Twist2D(0.2, 0, 0))
    rig.run(0.2, kin.Twist2D(math.nan, 0, 0))
    assert rig.sim.snapshot().target == (0, 0, 0, 0)
    assert any('non-finite' in e.text for e in rig.core.drain_events())
    assert rig.core.phase is Phase.RUNNING


def test_version_mismatch_is_a_clear_fault_and_motors_stay_off() -> None:
    rig = Rig(config=McuConfig(protocol_version=2))
    rig.run(1.0, kin.Twist2D(0.2, 0, 0))
    assert rig.core.phase is Phase.FAULT
    assert 'protocol version 2' in rig.core.fault_text and 'version 1' in rig.core.fault_text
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
