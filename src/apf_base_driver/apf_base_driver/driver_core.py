"""Host side of the base link: connect, HELLO check, enable, stream SET_RATES, integrate odometry.

No ROS and no threads: the node calls :meth:`DriverCore.tick` from a timer at ``send_rate_hz``
with the current monotonic time; everything else (reconnect backoff, the HELLO timeout, the
``cmd_vel`` watchdog, ESTOP) is decided from the times passed in.

Command latency: a fresh command that changes the step rates is written at once by
:meth:`DriverCore.send_command` (the node calls it from its ``cmd_vel`` callback), so it does not
wait for the next tick; the tick sends the heartbeat (and is the only sender while commands are
absent or steady): steady rates the MCU has ACKed are repeated every ``heartbeat_s`` (0.1 s, a
third of the firmware's 300 ms watchdog), unACKed or NAKed ones after two ticks, changed ones (the
``cmd_vel`` timeout's zero) at once. Immediate sends keep ``min_send_interval_s`` from the previous
immediate send: a command that arrives inside that gap is *pending* and goes out when the gap ends
(:meth:`DriverCore.pending_delay_s`, :meth:`DriverCore.flush`); a heartbeat within the gap after
any SET_RATES is skipped (it would repeat it). So at most ``1/min_send_interval_s +
send_rate_hz`` SET_RATES per second reach the line (225/s = 5000 B/s, 10 % of 500000 baud, with
the defaults; 10/s at rest, one per changed command while driving) however fast ``cmd_vel`` is
published, and no backlog builds up on the wire. Safety frames (zero + ESTOP on a fault,
shutdown or the ESTOP service) ignore the gap.

Phases::

    DISCONNECTED --open ok--> HELLO --HELLO_REPLY v1--> RUNNING
         ^  (backoff)           |  version mismatch --> FAULT (stays stopped, error says why)
         +---- link error / no STATUS for status_timeout_s / HELLO unanswered 3x ----+

In RUNNING the core reconciles the microcontroller with what the host wants (it reads the flags of
every STATUS): drivers disabled → ``ENABLE 1``; an ESTOP the host did not ask for latches the host
ESTOP (cleared only by :meth:`clear_estop`). A link that drops is a fault: zero, then ESTOP
(best effort), then reconnect; the handshake of the new link clears that ESTOP itself, because the
driver sent it, so motion resumes without a restart.

Hostile input: a command too large for the arithmetic is scaled (direction kept) and a NaN one
is zero (:class:`~apf_base_driver.kinematics.CommandLimit`, with an event saying why); a STATUS
that repeats, is older than, or moved further than the wheels can turn since the last accepted
one is refused before it reaches the odometry (:mod:`apf_base_driver.status_check`); an
unfinished frame is dropped after ``HOST_INTERBYTE_TIMEOUT_S`` of silence.
"""
from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p
from apf_base_driver.link import ByteLink, LinkError
from apf_base_driver.mcu_clock import McuClock
from apf_base_driver.status_check import GateLimits, StatusGate, Verdict


class Phase(enum.Enum):
    """Connection phase of the driver."""

    DISCONNECTED = 'disconnected'
    HELLO = 'hello'
    RUNNING = 'running'
    FAULT = 'fault'


@dataclass(frozen=True)
class DriverParams:
    """Host-side timing and limits."""

    send_rate_hz: float = 25.0  # the loop: read STATUS (50/s: two a loop), watchdogs [Hz]
    # Steady rates the MCU has ACKed are repeated after this long without a SET_RATES [s]; an
    # unACKed one after two loop periods. Changed rates go out at once. At most a third of the
    # MCU's watchdog (HELLO watchdog_ms) is used, so two lost heartbeats do not stop the robot.
    heartbeat_s: float = 0.1
    # Minimum gap between two immediate (command-driven) SET_RATES [s]. With the 25 Hz loop
    # at most 225 frames/s x 22 B = 5000 B/s, 10 % of the 50000 B/s of 500000 baud 8N1 (back:
    # ACKs 2000 B/s + STATUS 2300 B/s = 9 %); the line's own limit is 2272 SET_RATES/s.
    min_send_interval_s: float = 0.005
    cmd_timeout_s: float = 0.5  # no /cmd_vel for this long → zero
    hello_timeout_s: float = 0.5  # wait for HELLO_REPLY [s]
    hello_retries: int = 3
    status_timeout_s: float = 0.25  # no STATUS for this long while connected → link lost [s]
    reconnect_min_s: float = 0.05  # first reconnect delay [s], doubled per failure
    reconnect_max_s: float = 0.4  # backoff cap [s]: keeps "link back within 1 s" true
    resend_s: float = 0.1  # minimum interval between ENABLE/CLEAR_ESTOP retries [s]


def check_params(params: DriverParams, baud: int) -> str:
    """Cross-field check of the host timing; returns why it is unusable, or '' when it is fine.

    Args:
        params: the timing to check.
        baud: the UART speed [bit/s] (8N1: 10 bit times per byte).
    """
    frame_s = (p.PAYLOAD_SIZE[p.MsgType.SET_RATES] + p.OVERHEAD) * 10.0 / baud
    if params.min_send_interval_s < frame_s:
        return (f'min_send_interval_s {params.min_send_interval_s} s is shorter than one SET_RATES '
                f'on the wire ({frame_s * 1e3:.2f} ms at {baud} baud): the line would back up')
    period_s = 1.0 / params.send_rate_hz
    if params.min_send_interval_s > period_s:
        return (f'min_send_interval_s {params.min_send_interval_s} s exceeds the heartbeat period '
                f'1/send_rate_hz = {period_s:.4f} s: lower it or send_rate_hz')
    return ''


@dataclass(frozen=True)
class Event:
    """Something the node should log."""

    level: str  # 'info' | 'warn' | 'error'
    text: str


@dataclass(frozen=True)
class McuReport:
    """The last STATUS as the host saw it."""

    t_s: float  # host receive time [s]
    status: p.Status
    measured_s: float  # when the MCU measured it, host clock (McuClock) [s]


@dataclass
class _Stats:
    crc_errors_mcu: int = 0
    reconnects: int = 0
    nak: int = 0
    nak_stale: int = 0  # SET_RATES/ENABLE/CLEAR_ESTOP the MCU refused as stale (NAK STALE_SEQ)
    acks: int = 0
    status_frames: int = 0
    commands_limited: int = 0  # cmd_vel scaled beyond representable, or NaN/inf replaced
    rtt_s: deque[float] = field(default_factory=lambda: deque(maxlen=500))


class DriverCore:
    """The host state machine; see the module docstring.

    Args:
        open_link: opens the byte link, raising :class:`LinkError` when it cannot (yet).
        kinematics: geometry and motor parameters.
        params: host timing.
    """

    def __init__(self, open_link: Callable[[], ByteLink], kinematics: kin.KinematicsParams,
                 params: DriverParams | None = None) -> None:
        self._open_link = open_link
        self.kin = kinematics
        self.params = params or DriverParams()
        self.phase = Phase.DISCONNECTED
        self.odometry = kin.Odometry(kinematics)
        self.clock = McuClock()  # STATUS uptime → host time of the measurement
        self.stats = _Stats()
        self.events: list[Event] = []
        self.last_report: McuReport | None = None
        self.hello: p.HelloReply | None = None
        self.fault_text = ''
        self.estop_latched = False  # host-side ESTOP: service or unexpected MCU ESTOP
        self.commanded: tuple[int, int, int, int] = (0, 0, 0, 0)  # last rates sent [steps/s]
        self.command_scale = 1.0
        self._link: ByteLink | None = None
        self._decoder = p.Decoder(p.HOST_INTERBYTE_TIMEOUT_S)
        self.status_gate = StatusGate(GateLimits(max_step_rate=kinematics.max_step_rate))
        self._seq = 0
        self._cmd = kin.Twist2D()
        self._cmd_t: float | None = None
        self._next_open_t = -math.inf
        self._backoff_s = self.params.reconnect_min_s
        self._hello_sent_t = 0.0
        self._hello_tries = 0
        self._last_status_t = 0.0
        self._last_enable_t = -math.inf
        self._last_resync_t = -math.inf  # last HELLO sent to restart the MCU's SEQ window [s]
        # An MCU ESTOP we caused: on a previous link, or by the previous driver's shutdown (which
        # ends with ESTOP by design), hence True at start. Anything else latches the host ESTOP.
        self._expect_estop = True
        self._write_error = ''
        self._sent: dict[int, float] = {}  # SET_RATES seq → send time, for the ACK round trip
        self._timed_out = False
        self._last_rates_t = -math.inf  # when the last SET_RATES was written [s]
        self._rates_seq = -1  # SEQ of the last SET_RATES written (in _sent until ACKed)
        self._rates_refused = False  # the MCU NAKed that SET_RATES: its rates are not applied
        self._last_immediate_t = -math.inf  # when send_command last wrote one [s]
        self._pending = False  # a command changed the rates inside min_send_interval_s

    # --- inputs ------------------------------------------------------------------------------

    def set_command(self, twist: kin.Twist2D, now_s: float) -> bool:
        """Store the latest velocity command; False when it had to be changed (event says why).

        A non-finite command becomes zero; one beyond :data:`~kinematics.MAX_TWIST` is kept and
        scaled down (direction kept) when converted. The node calls :meth:`send_command` next, so
        a changed command goes out at once.
        """
        ok = twist.is_finite()
        self._cmd = twist if ok else kin.Twist2D()
        self._cmd_t = now_s
        if not ok:
            self.stats.commands_limited += 1
            self._event('warn', f'non-finite cmd_vel ({twist.vx}, {twist.vy}, {twist.wz}) '
                                'replaced by zero; fix the publisher')
            return False
        big = max(abs(twist.vx), abs(twist.vy), abs(twist.wz))
        if big > kin.MAX_TWIST:
            self.stats.commands_limited += 1
            self._event('warn', f'cmd_vel ({twist.vx:g}, {twist.vy:g}, {twist.wz:g}) beyond '
                                f'{kin.MAX_TWIST:g} m/s or rad/s: scaled to max_step_rate, '
                                'direction kept; fix the publisher')
            return False
        return True

    def send_command(self, now_s: float) -> bool:
        """Write the stored command now if it changes the step rates (call after set_command).

        Returns True if a SET_RATES was written. Nothing is sent while the link is not RUNNING or
        the host ESTOP is latched (the tick handles those), nor when the rates equal the last ones
        sent (the heartbeat repeats them). Within ``min_send_interval_s`` of the previous
        immediate send the command is only marked pending: see :meth:`pending_delay_s`.
        """
        if self._link is None or self.phase is not Phase.RUNNING or self.estop_latched:
            self._pending = False
            return False
        cmd = self._wanted(now_s)
        if cmd.rates == self.commanded:
            self._pending = False
            return False
        if self._in_gap(now_s, self._last_immediate_t):
            self._pending = True
            return False
        self._write_rates(cmd, now_s)
        self._last_immediate_t = now_s
        if self._write_error:
            self._lose_link(now_s, self._write_error)
        return True

    def zero_command(self, now_s: float) -> None:
        """Forget the command and write zero rates now (the safe output after a fault)."""
        self._cmd = kin.Twist2D()
        self._cmd_t = now_s
        self._pending = False
        if self._link is not None and self.phase is Phase.RUNNING and not self.estop_latched:
            self._write_rates(kin.twist_to_step_rates(self.kin, self._cmd), now_s)
            self._last_immediate_t = now_s

    def pending_delay_s(self, now_s: float) -> float | None:
        """Seconds until a pending command may be sent (call :meth:`flush` then), or None."""
        if not self._pending:
            return None
        return max(0.0, self._last_immediate_t + self.params.min_send_interval_s - now_s)

    def flush(self, now_s: float) -> bool:
        """Send a pending command if its gap has passed; True if a SET_RATES was written."""
        if not self._pending:
            return False
        return self.send_command(now_s)

    def set_kinematics(self, kinematics: kin.KinematicsParams) -> None:
        """Use new geometry from now on (the pose so far is kept)."""
        self.kin = kinematics
        self.odometry.params = kinematics

    def set_params(self, params: DriverParams) -> None:
        """Use new host timing from now on."""
        self.params = params

    def request_estop(self, now_s: float) -> None:
        """Latch the host ESTOP: zero, then ESTOP to the microcontroller."""
        self.estop_latched = True
        self._event('warn', 'ESTOP requested: motors stopped, call ~/clear_estop to resume')
        self._stop_motors(now_s)

    def clear_estop(self, now_s: float) -> str:
        """Release the host ESTOP; returns why it cannot be cleared, or '' when it was."""
        if self.phase is Phase.FAULT:
            return f'driver is in FAULT: {self.fault_text}'
        self.estop_latched = False
        if self._link is not None and self.phase is Phase.RUNNING:
            self._send(p.ClearEstop(), now_s)
            self._send(p.Enable(1), now_s)
            self._last_enable_t = now_s
        self._event('info', 'ESTOP cleared')
        return ''

    # --- the loop ----------------------------------------------------------------------------

    def tick(self, now_s: float) -> list[McuReport]:
        """One cycle: (re)connect, read and handle frames, send the rates. Returns new STATUSes."""
        reports: list[McuReport] = []
        if self.phase is Phase.FAULT:
            return reports
        if self._link is None:
            if now_s >= self._next_open_t:
                self._try_open(now_s)
            return reports
        try:
            data = self._link.read(0.0)
        except LinkError as exc:
            self._lose_link(now_s, str(exc))
            return reports
        # Only a read that brought nothing can prove the line went quiet inside a frame.
        frames = self._decoder.feed(data, now_s) if data else self._decoder.expire(now_s)
        for frame in frames:
            report = self._handle(frame, now_s)
            if report is not None:
                reports.append(report)
        if self._write_error:
            self._lose_link(now_s, self._write_error)
        if self._link is None or self.phase is Phase.FAULT:
            return reports
        if self.phase is Phase.HELLO:
            if now_s - self._hello_sent_t >= self.params.hello_timeout_s:
                if self._hello_tries >= self.params.hello_retries:
                    self._lose_link(now_s, f'no HELLO_REPLY after {self._hello_tries} tries of '
                                           f'{self.params.hello_timeout_s} s: is a '
                                           'microcontroller with this protocol on the port?')
                else:
                    self._send_hello(now_s)
            return reports
        if now_s - self._last_status_t > self.params.status_timeout_s:
            self._lose_link(now_s, f'no STATUS for {now_s - self._last_status_t:.2f} s '
                                   f'(> status_timeout_s {self.params.status_timeout_s})')
            return reports
        self._send_rates(now_s)
        if self._write_error:
            self._lose_link(now_s, self._write_error)
        return reports

    def shutdown(self, now_s: float) -> None:
        """Zero, then ESTOP, then close the link (node shutdown)."""
        self._stop_motors(now_s)
        if self._link is not None:
            self._link.close()
            self._link = None
        self.phase = Phase.DISCONNECTED

    # --- state for the node ------------------------------------------------------------------

    @property
    def link_up(self) -> bool:
        """HELLO accepted and STATUS frames arriving."""
        return self.phase is Phase.RUNNING

    @property
    def crc_errors(self) -> int:
        """Bad-CRC frames: host receiver plus the microcontroller's own count."""
        return self._decoder.crc_errors + self.stats.crc_errors_mcu

    @property
    def decoder_timeouts(self) -> int:
        """Unfinished frames from the MCU dropped by the host's inter-byte timeout."""
        return self._decoder.timeouts

    def command_age_s(self, now_s: float) -> float:
        """Age of the latest /cmd_vel [s] (inf if none yet)."""
        return math.inf if self._cmd_t is None else now_s - self._cmd_t

    def drain_events(self) -> list[Event]:
        """Return and forget the pending log events."""
        ev, self.events = self.events, []
        return ev

    # --- internals ---------------------------------------------------------------------------

    def _event(self, level: str, text: str) -> None:
        self.events.append(Event(level, text))

    def _try_open(self, now_s: float) -> None:
        try:
            self._link = self._open_link()
            self._link.reset_input()
        except LinkError as exc:
            self._link = None
            self._next_open_t = now_s + self._backoff_s
            if self._backoff_s == self.params.reconnect_min_s:
                self._event('warn', f'{exc}; retrying with backoff up to '
                                    f'{self.params.reconnect_max_s} s')
            self._backoff_s = min(self._backoff_s * 2.0, self.params.reconnect_max_s)
            return
        self._decoder.reset()
        self._hello_tries = 0
        self._write_error = ''
        self._sent.clear()
        self.phase = Phase.HELLO
        self._send_hello(now_s)

    def _send_hello(self, now_s: float) -> None:
        self._hello_tries += 1
        self._hello_sent_t = now_s
        self._send(p.Hello(), now_s)

    def _lose_link(self, now_s: float, why: str) -> None:
        was_up = self.phase is Phase.RUNNING
        if self._link is not None:
            # Best effort: zero then ESTOP; the MCU's own watchdog stops it if these are lost.
            self._stop_motors(now_s)
            self._link.close()
            self._link = None
        self._write_error = ''
        self.phase = Phase.DISCONNECTED
        self.odometry.twist = kin.Twist2D()
        self._backoff_s = self.params.reconnect_min_s
        self._next_open_t = now_s + self._backoff_s
        self._event('error' if was_up else 'warn', f'base link lost: {why}; reconnecting')

    def _stop_motors(self, now_s: float) -> None:
        if self._link is None:
            return
        # Safety frames: not held back by min_send_interval_s.
        self._send(p.SetRates((0, 0, 0, 0)), now_s)
        self._send(p.Estop(), now_s)
        self._expect_estop = True
        self.commanded = (0, 0, 0, 0)
        self._last_rates_t = now_s
        self._pending = False

    def _send(self, msg: p.Message, now_s: float) -> None:
        if self._link is None or self._write_error:
            return
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFF
        if isinstance(msg, p.SetRates):
            self._sent[seq] = now_s
            self._rates_seq = seq
            self._rates_refused = False
        try:
            self._link.write(p.encode(msg, seq))
        except LinkError as exc:
            self._write_error = str(exc)  # handled by tick(): the link is closed and reopened

    def _send_rates(self, now_s: float) -> None:
        if self.estop_latched:
            self._send(p.Heartbeat(), now_s)
            return
        stale = self.command_age_s(now_s) > self.params.cmd_timeout_s
        if stale and not self._timed_out and self._cmd_t is not None:
            self._event('warn', f'no cmd_vel for {self.params.cmd_timeout_s} s: stopping')
        self._timed_out = stale
        cmd = self._wanted(now_s)
        if self._in_gap(now_s, self._last_rates_t):
            # A fresh command went out a moment ago: this heartbeat would only crowd the line.
            # If the rates changed since (e.g. the watchdog zeroed them) they are sent when the
            # gap ends.
            self._pending = cmd.rates != self.commanded
            return
        if cmd.rates == self.commanded and now_s - self._last_rates_t < self._repeat_after_s():
            return  # steady: the MCU has these rates and hears from us in time
        self._write_rates(cmd, now_s)

    def _repeat_after_s(self) -> float:
        """How long steady rates may go unrepeated [s] (1 µs of float slack)."""
        if self._rates_seq in self._sent or self._rates_refused:
            # Not ACKed yet (lost, or the ACK is on its way), or NAKed (ESTOP, not enabled, a
            # stale SEQ): the MCU may not run these rates, so they go again after two ticks.
            return 2.0 / self.params.send_rate_hz - 1e-6
        limit = self.params.heartbeat_s
        if self.hello is not None and self.hello.watchdog_ms > 0:
            limit = min(limit, self.hello.watchdog_ms / 3000.0)
        return limit - 1e-6

    def _in_gap(self, now_s: float, since_s: float) -> bool:
        """Less than ``min_send_interval_s`` after ``since_s`` (1 µs of float slack)."""
        return now_s - since_s < self.params.min_send_interval_s - 1e-6

    def _wanted(self, now_s: float) -> kin.StepCommand:
        """The rates for the stored command, zero once it is older than ``cmd_timeout_s``."""
        stale = self.command_age_s(now_s) > self.params.cmd_timeout_s
        return kin.twist_to_step_rates(self.kin, kin.Twist2D() if stale else self._cmd)

    def _write_rates(self, cmd: kin.StepCommand, now_s: float) -> None:
        self.commanded = cmd.rates
        self.command_scale = cmd.scale
        self._last_rates_t = now_s
        self._pending = False
        self._send(p.SetRates(cmd.rates), now_s)
        if len(self._sent) > 64:  # unacknowledged (lost) frames
            for seq in sorted(self._sent, key=self._sent.__getitem__)[:32]:
                del self._sent[seq]

    def _handle(self, frame: p.Frame, now_s: float) -> McuReport | None:
        msg = frame.msg
        if isinstance(msg, p.HelloReply):
            if self.phase is Phase.HELLO:
                self._on_hello(msg, now_s)
            return None
        if self.phase is not Phase.RUNNING:
            return None
        if isinstance(msg, p.Ack):
            self.stats.acks += 1
            sent = self._sent.pop(msg.seq, None)
            if sent is not None and msg.type == p.MsgType.SET_RATES:
                self.stats.rtt_s.append(now_s - sent)
        elif isinstance(msg, p.Nak):
            self.stats.nak += 1
            self._sent.pop(msg.seq, None)
            if msg.seq == self._rates_seq:
                self._rates_refused = True
            if msg.error == p.NakError.STALE_SEQ:
                self.stats.nak_stale += 1
                self._resync_sequence(now_s)
        elif isinstance(msg, p.Status):
            return self._on_status(msg, now_s)
        return None

    def _resync_sequence(self, now_s: float) -> None:
        """Restart the MCU's sequence window: HELLO, then the current rates again.

        The window is ahead of ours after a corrupted frame with a SEQ far ahead passed the CRC,
        say: the MCU would ignore our commands, zero included, for up to 128 frames.
        """
        if now_s - self._last_resync_t < self.params.resend_s:
            return
        self._last_resync_t = now_s
        self._event('warn', 'microcontroller refused a command as stale (NAK STALE_SEQ): '
                            'HELLO to restart its sequence window, rates sent again')
        self._send(p.Hello(), now_s)  # its HELLO_REPLY is ignored while RUNNING
        if not self.estop_latched:  # a refused ENABLE/CLEAR_ESTOP is resent by _reconcile
            self._write_rates(self._wanted(now_s), now_s)

    def _on_hello(self, msg: p.HelloReply, now_s: float) -> None:
        if msg.protocol_version != p.PROTOCOL_VERSION or msg.wheel_count != p.WHEEL_COUNT:
            self.fault_text = (f'microcontroller speaks protocol version {msg.protocol_version} '
                               f'with {msg.wheel_count} wheels, this driver needs version '
                               f'{p.PROTOCOL_VERSION} with {p.WHEEL_COUNT}: flash the firmware '
                               'of this driver\'s source tree (make firmware, then upload '
                               'src/apf_base_driver/firmware/build/<board>/apf_firmware.hex as '
                               'firmware/README.md says) or run a driver that speaks version '
                               f'{msg.protocol_version}; motors stay stopped')
            self._stop_motors(now_s)
            self.phase = Phase.FAULT
            self._event('error', self.fault_text)
            return
        self.hello = msg
        self.status_gate.limits = replace(self.status_gate.limits,
                                          max_step_rate=float(msg.max_step_rate))
        if msg.max_step_rate < self.kin.max_step_rate:
            self._event('warn', f'microcontroller max_step_rate {msg.max_step_rate} < configured '
                                f'{self.kin.max_step_rate:g} steps/s: using the smaller')
            self.set_kinematics(replace(self.kin, max_step_rate=float(msg.max_step_rate)))
        self.phase = Phase.RUNNING
        self._last_status_t = now_s
        self._backoff_s = self.params.reconnect_min_s
        if not self.estop_latched:
            # CLEAR_ESTOP first: a previous shutdown or link fault of ours may have latched it.
            self._send(p.ClearEstop(), now_s)
            self._send(p.Enable(1), now_s)
            self._last_enable_t = now_s
        if self.stats.status_frames:
            self.stats.reconnects += 1
        self._event('info', f'base link up: protocol v{msg.protocol_version}, '
                            f'max {msg.max_step_rate} steps/s, {msg.max_step_accel} steps/s², '
                            f'watchdog {msg.watchdog_ms} ms')

    def _on_status(self, st: p.Status, now_s: float) -> McuReport | None:
        self.stats.status_frames += 1
        self._last_status_t = now_s  # a CRC-good frame: the link is alive, believable or not
        verdict = self.status_gate.check(st, now_s)
        if not verdict.integrate:
            # Not believed: neither its counters, rates nor flags are acted on.
            self._event('warn', f'implausible STATUS refused ({verdict.value}): '
                                f'{self.status_gate.last_reason}')
            return None
        self.stats.crc_errors_mcu = st.crc_errors
        # Odometry from the counters the MCU really made. A baseline (first STATUS, a restarted
        # MCU, a resync) only sets the reference; across a reconnect the motion is kept.
        if verdict is Verdict.BASELINE:
            if self.odometry.has_reference:
                self._event('warn', f'odometry baseline: {self.status_gate.last_reason}')
            self.odometry.reset_counters()
            self.clock.reset()
        # Stamped when measured, not when this tick read it (0-20 ms later, more under load).
        measured = self.clock.stamp(st.uptime_ms, now_s)
        self.odometry.update(st.position, measured)
        self.odometry.twist = kin.step_rates_to_twist(self.kin, st.rate)
        self._reconcile(st.status_flags, now_s)
        report = McuReport(now_s, st, measured)
        self.last_report = report
        return report

    def _reconcile(self, flags: p.StatusFlag, now_s: float) -> None:
        """Bring the MCU to the state the host wants; frames lost to noise are sent again."""
        retry = now_s - self._last_enable_t >= self.params.resend_s
        if p.StatusFlag.ESTOP in flags:
            if self.estop_latched:
                return
            if not self._expect_estop:
                self.estop_latched = True
                self._event('error', 'microcontroller reports an ESTOP the driver did not send: '
                                     'motors stopped, call ~/clear_estop to resume')
            elif retry:  # our CLEAR_ESTOP was lost
                self._send(p.ClearEstop(), now_s)
                self._send(p.Enable(1), now_s)
                self._last_enable_t = now_s
            return
        if self.estop_latched:
            if retry:  # our ESTOP was lost
                self._send(p.Estop(), now_s)
                self._last_enable_t = now_s
            return
        self._expect_estop = False
        if p.StatusFlag.ENABLED not in flags and retry:
            self._send(p.Enable(1), now_s)
            self._last_enable_t = now_s
