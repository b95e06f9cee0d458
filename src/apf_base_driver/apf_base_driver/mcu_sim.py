"""Simulated stepper microcontroller: the firmware's behaviour (PROTOCOL.md), a pure state machine.

Bytes in, bytes out, time passed in (``now_s``, any monotonic clock): no I/O, no sleeping, so it
runs in-process (``port: mock``), behind a pseudo-terminal (``mock_mcu``) and in unit tests alike.

Physics is exact for any call rate: rates ramp linearly at ``max_step_accel`` (at ``stop_decel``
after a watchdog trip) and positions are the integral of the ramps, so a coarse ``advance`` gives
the same counters as a fine one. STATUS frames are produced at their exact 20 ms instants, the
watchdog trips at its exact instant, and an unfinished frame is dropped at the exact end of its
inter-byte timeout (the frames buffered behind it are then acted on at that instant).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p


@dataclass(frozen=True)
class McuConfig:
    """Limits and timing of the simulated microcontroller."""

    max_step_rate: int = 4000  # [steps/s]
    max_step_accel: int = 4000  # [steps/s^2]
    watchdog_ms: int = 300
    # Fault-stop deceleration after a watchdog trip [steps/s^2] (never below max_step_accel);
    # the firmware's STOP_DECEL. Not in HELLO_REPLY.
    stop_decel: int = 40000
    status_period_s: float = 0.02  # unsolicited STATUS stream period [s]
    # An unfinished frame is dropped after this long without a byte [s] (firmware:
    # APF_INTERBYTE_TIMEOUT_MS).
    interbyte_timeout_s: float = p.MCU_INTERBYTE_TIMEOUT_S
    protocol_version: int = p.PROTOCOL_VERSION
    wheel_count: int = p.WHEEL_COUNT

    def __post_init__(self) -> None:
        """Refuse limits the firmware could not have (a negative rate limit reverses commands)."""
        for name, lo, hi in (('max_step_rate', 1, 2**32 - 1), ('max_step_accel', 1, 2**32 - 1),
                             ('watchdog_ms', 1, 2**16 - 1), ('stop_decel', 1, 2**32 - 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f'McuConfig.{name} must be an integer in {lo}..{hi}, got {v!r}')
        for name in ('status_period_s', 'interbyte_timeout_s'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'McuConfig.{name} must be a finite number > 0, got {v!r}')


@dataclass(frozen=True)
class SetRatesEvent:
    """A SET_RATES frame the simulator received and what it did with it."""

    t_s: float  # receive time on the simulator's clock [s]
    seq: int
    rates: tuple[int, int, int, int]  # as received [steps/s]
    applied: bool  # False when NAKed (ESTOP active, not enabled, stale SEQ)


@dataclass(frozen=True)
class McuState:
    """Snapshot of the simulator, for logs and tests."""

    t_s: float
    position: tuple[int, int, int, int]  # [steps], int32 wrapped
    rate: tuple[float, float, float, float]  # current rates [steps/s]
    target: tuple[float, float, float, float]  # ramp targets [steps/s]
    enabled: bool
    estop: bool
    watchdog_tripped: bool
    rate_clamped: bool
    crc_errors: int
    frames_rx: int
    truth: kin.Pose2D | None  # ground-truth base pose when the sim knows the geometry


def _ramp(rate: float, target: float, accel: float, dt: float) -> tuple[float, float]:
    """Advance one channel by ``dt``: (new rate, steps moved), exact for a linear ramp."""
    diff = target - rate
    t_reach = abs(diff) / accel if accel > 0 else 0.0
    if t_reach >= dt:
        new = rate + math.copysign(accel * dt, diff)
        return new, (rate + new) / 2.0 * dt
    return target, (rate + target) / 2.0 * t_reach + target * (dt - t_reach)


@dataclass
class _Channels:
    rate: list[float] = field(default_factory=lambda: [0.0] * 4)
    target: list[float] = field(default_factory=lambda: [0.0] * 4)
    pos: list[float] = field(default_factory=lambda: [0.0] * 4)


class McuSim:
    """The microcontroller side of PROTOCOL.md.

    Args:
        config: limits and timing.
        t0_s: power-up time on the caller's clock [s].
        geometry: if given, the sim also integrates the true base pose from the wheel motion in
            sub-steps of at most 1 ms (ground truth for odometry tests).
        on_set_rates: called for every SET_RATES frame received (frame logging).
    """

    def __init__(self, config: McuConfig | None = None, t0_s: float = 0.0,
                 geometry: kin.KinematicsParams | None = None,
                 on_set_rates: Callable[[SetRatesEvent], None] | None = None) -> None:
        self.config = config or McuConfig()
        self._t0 = t0_s
        self._t = t0_s
        self._ch = _Channels()
        self._decoder = p.Decoder(self.config.interbyte_timeout_s)
        self._out = bytearray()
        self._seq = 0
        self.enabled = False
        self.estop = False
        self.watchdog_tripped = False
        self.watchdog_trip_t: float | None = None  # when it last tripped [s, sim clock]
        self.rate_clamped = False
        self.last_rx_seq = 0
        self.frames_rx = 0
        # SEQ of the newest state-changing frame (SET_RATES, ENABLE, CLEAR_ESTOP, ESTOP); one
        # that repeats it or is older is not applied. None after power-up, HELLO, a watchdog trip.
        self.cmd_seq: int | None = None
        self.stale_rx = 0  # state-changing frames refused as duplicates or stale
        self._last_rx_t = t0_s
        self._status_n = 1
        self._next_status_t = t0_s + self.config.status_period_s
        self._geometry = geometry
        self.truth = kin.Pose2D() if geometry else None
        self._on_set_rates = on_set_rates

    # --- time --------------------------------------------------------------------------------

    def _physics(self, t_end: float) -> None:
        """Integrate the channels from ``self._t`` to ``t_end``.

        The watchdog flag cannot change inside this interval (``advance`` stops at the trip and
        ``receive`` at each frame), so one ramp rate applies to all of it.
        """
        c = self.config
        accel = float(max(c.stop_decel, c.max_step_accel) if self.watchdog_tripped
                      else c.max_step_accel)
        while self._t < t_end:
            dt = t_end - self._t
            if self._geometry is not None:
                dt = min(dt, 1e-3)
            ch = self._ch
            moved = [0.0] * 4
            for i in range(4):
                ch.rate[i], moved[i] = _ramp(ch.rate[i], ch.target[i], accel, dt)
                ch.pos[i] += moved[i]
            if self._geometry is not None and self.truth is not None:
                g = self._geometry
                spr = g.steps_per_rad
                lg = kin.channel_to_logical(g, tuple(moved))
                d = kin.wheel_deltas_to_twist(g, (lg[0] / spr, lg[1] / spr, lg[2] / spr,
                                                  lg[3] / spr))
                self.truth = kin.integrate(self.truth, d)
            self._t += dt

    def advance(self, now_s: float) -> None:
        """Run the simulation up to ``now_s``: motion, watchdog, the 50 Hz STATUS stream."""
        while True:
            wd_t = self._last_rx_t + self.config.watchdog_ms / 1000.0
            events = [now_s, self._next_status_t]
            if not self.watchdog_tripped:
                events.append(wd_t)
            expire_t = self._decoder.expire_at_s
            if expire_t is not None:
                events.append(expire_t)
            t_next = min(events)
            if t_next > now_s:
                break
            self._physics(max(self._t, t_next))
            if expire_t is not None and expire_t <= self._t:
                # The line went quiet inside a frame: drop it, act on what was behind it.
                for frame in self._decoder.expire(self._t):
                    self._handle(frame)
                continue  # a frame handled here may have fed the watchdog
            if not self.watchdog_tripped and wd_t <= self._t:
                self.watchdog_tripped = True
                self.watchdog_trip_t = wd_t
                self.cmd_seq = None  # the host is gone: its successor starts a new sequence
                self._ch.target = [0.0] * 4  # ramp to rest, at stop_decel
            if self._next_status_t <= self._t:
                self._send(self.status())
                self._status_n += 1
                self._next_status_t = self._t0 + self._status_n * self.config.status_period_s
            if t_next >= now_s:
                break

    @property
    def next_event_s(self) -> float:
        """Time of the next STATUS frame or inter-byte timeout [s] (a caller can sleep until)."""
        expire_t = self._decoder.expire_at_s
        return self._next_status_t if expire_t is None else min(expire_t, self._next_status_t)

    # --- bytes -------------------------------------------------------------------------------

    def receive(self, data: bytes, now_s: float) -> None:
        """Bytes from the host arriving at ``now_s``; replies are queued for :meth:`take_output`."""
        self.advance(now_s)
        for frame in self._decoder.feed(data, now_s):
            self._handle(frame)

    def take_output(self) -> bytes:
        """The bytes sent since the last call."""
        out = bytes(self._out)
        self._out.clear()
        return out

    def _send(self, msg: p.Message) -> None:
        self._out += p.encode(msg, self._seq)
        self._seq = (self._seq + 1) & 0xFF

    # --- behaviour ---------------------------------------------------------------------------

    def status(self) -> p.Status:
        """The STATUS message for the current state."""
        flags = ((p.StatusFlag.ENABLED if self.enabled else 0)
                 | (p.StatusFlag.ESTOP if self.estop else 0)
                 | (p.StatusFlag.WATCHDOG_TRIPPED if self.watchdog_tripped else 0)
                 | (p.StatusFlag.RATE_CLAMPED if self.rate_clamped else 0))
        pos = tuple(_int32(math.floor(v + 1e-6)) for v in self._ch.pos)
        rate = tuple(round(v) for v in self._ch.rate)
        uptime = round((self._t - self._t0) * 1000.0) & 0xFFFFFFFF
        return p.Status((pos[0], pos[1], pos[2], pos[3]), (rate[0], rate[1], rate[2], rate[3]),
                        int(flags), self._decoder.crc_errors & 0xFFFF, self.last_rx_seq, uptime)

    def _handle(self, frame: p.Frame) -> None:
        msg = frame.msg
        self.frames_rx += 1
        self.last_rx_seq = frame.seq
        self._last_rx_t = self._t
        ack = p.Ack(frame.seq, int(msg.TYPE))
        if isinstance(msg, p.SetRates | p.Enable | p.ClearEstop) and not self._fresh(frame.seq):
            # A duplicated or replayed command is not applied twice (PROTOCOL.md, sequence).
            self.stale_rx += 1
            if isinstance(msg, p.SetRates) and self._on_set_rates is not None:
                self._on_set_rates(SetRatesEvent(self._t, frame.seq, msg.rate, False))
            self._send(p.Nak(frame.seq, int(msg.TYPE), p.NakError.STALE_SEQ))
            return
        if isinstance(msg, p.Hello):
            self.cmd_seq = None  # a new host session: its own sequence
            c = self.config
            self._send(p.HelloReply(c.protocol_version, c.wheel_count, c.max_step_rate,
                                    c.max_step_accel, c.watchdog_ms))
        elif isinstance(msg, p.GetStatus):
            self._send(self.status())
        elif isinstance(msg, p.Heartbeat):
            self._send(ack)
        elif isinstance(msg, p.Estop):
            self._fresh(frame.seq)  # always obeyed, even stale; a newer one moves the window
            self._estop()
            self._send(ack)
        elif isinstance(msg, p.ClearEstop):
            self.estop = False
            self._send(ack)
        elif isinstance(msg, p.Enable):
            if self.estop:
                self._send(p.Nak(frame.seq, int(msg.TYPE), p.NakError.ESTOP_ACTIVE))
            elif msg.enable not in (0, 1):
                self._send(p.Nak(frame.seq, int(msg.TYPE), p.NakError.BAD_PAYLOAD))
            else:
                self.enabled = bool(msg.enable)
                if not self.enabled:  # released drivers make no steps
                    self._ch.rate = [0.0] * 4
                    self._ch.target = [0.0] * 4
                self._send(ack)
        elif isinstance(msg, p.SetRates):
            self._set_rates(frame.seq, msg)
        # Replies (HELLO_REPLY, STATUS, ACK, NAK) sent to the MCU are ignored, as in the firmware.

    def _fresh(self, seq: int) -> bool:
        """Whether ``seq`` is newer than the last state-changing frame's; if so it becomes it.

        Newer: 1..127 ahead modulo 256. The same SEQ (a duplicate) or one up to 128 behind (a
        replay) is stale.
        """
        if self.cmd_seq is not None and not 0 < (seq - self.cmd_seq) & 0xFF < 128:
            return False
        self.cmd_seq = seq
        return True

    def _set_rates(self, seq: int, msg: p.SetRates) -> None:
        error = None
        if self.estop:
            error = p.NakError.ESTOP_ACTIVE
        elif not self.enabled and any(msg.rate):
            error = p.NakError.NOT_ENABLED
        if self._on_set_rates is not None:
            self._on_set_rates(SetRatesEvent(self._t, seq, msg.rate, error is None))
        if error is not None:
            self._send(p.Nak(seq, int(msg.TYPE), error))
            return
        peak = max(abs(r) for r in msg.rate)
        limit = self.config.max_step_rate
        scale = 1.0 if peak <= limit else limit / peak
        self.rate_clamped = scale < 1.0
        self._ch.target = [r * scale for r in msg.rate]
        self.watchdog_tripped = False
        self._send(p.Ack(seq, int(msg.TYPE)))

    def _estop(self) -> None:
        self.estop = True
        self.enabled = False
        self._ch.rate = [0.0] * 4
        self._ch.target = [0.0] * 4

    def snapshot(self) -> McuState:
        """Current state, for logs and tests."""
        c = self._ch
        pos = tuple(_int32(math.floor(v + 1e-6)) for v in c.pos)
        return McuState(self._t, (pos[0], pos[1], pos[2], pos[3]),
                        (c.rate[0], c.rate[1], c.rate[2], c.rate[3]),
                        (c.target[0], c.target[1], c.target[2], c.target[3]), self.enabled,
                        self.estop, self.watchdog_tripped, self.rate_clamped,
                        self._decoder.crc_errors, self.frames_rx, self.truth)


def _int32(v: int) -> int:
    return (v + 2**31) % 2**32 - 2**31
