"""``mock_mcu``: the simulated microcontroller behind a real pseudo-terminal.

The driver opens the pty's slave with pyserial exactly as it opens a USB-serial adapter, so its real
serial code path runs. stdout: the first line is the slave path; then one JSON state line per
``1/--state-rate-hz`` (default 20 Hz); events (disconnect, reconnect) are JSON lines with
``"event"``.

The UART is modelled: a chunk of bytes is handed to the simulator (or to the pty) only when its last
byte would have finished on the wire at ``--baud`` (10 bit times per byte, 8N1), and each direction
queues behind the previous chunk, so round trips and the sustainable command rate are those of a
real link at that speed (default: the protocol's 500000 baud). ``--latency-ms`` adds a fixed
one-way delay on top (USB-serial adapters buffer for 1-16 ms).

Fault injection: ``--corrupt-rate`` flips one random bit in each byte with that probability (both
directions); ``--drop-rate`` loses each chunk (usually one frame) with that probability (both
directions); ``--disconnect-after-s`` closes the pty (the driver sees an unplugged device: EIO,
and the ``--link`` symlink disappears) and ``--reconnect-after-s`` later opens a new pty behind the
same ``--link`` path. The simulated microcontroller keeps running meanwhile (its watchdog stops the
motors), as a battery-powered board does when its USB cable is pulled.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import select
import signal
import sys
import time
import tty
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from apf_base_driver.config import kinematics_from_params, load_ros_params
from apf_base_driver.mcu_sim import McuConfig, McuSim, SetRatesEvent
from apf_base_driver.protocol import BAUD
from apf_common import cli


@dataclass(frozen=True)
class WireModel:
    """Timing and faults of the simulated UART."""

    baud: int = BAUD
    latency_s: float = 0.0  # extra one-way delay [s]
    corrupt_rate: float = 0.0  # probability per byte of one flipped bit
    drop_rate: float = 0.0  # probability per chunk of losing it

    @property
    def byte_time_s(self) -> float:
        """Time on the wire of one 8N1 byte [s]: 10 bit times."""
        return 10.0 / self.baud


class Wire:
    """One direction of the UART: bytes go in at once, come out when the line has carried them."""

    def __init__(self, model: WireModel, rng: random.Random) -> None:
        self.model = model
        self.rng = rng
        self._queue: deque[tuple[float, bytes, float]] = deque()  # (due, bytes, t_in)
        self._line_free_t = 0.0

    def push(self, data: bytes, now_s: float) -> None:
        """Queue ``data`` that entered the line at ``now_s``."""
        if not data:
            return
        m = self.model
        start = max(now_s, self._line_free_t)
        self._line_free_t = start + len(data) * m.byte_time_s
        if m.drop_rate and self.rng.random() < m.drop_rate:
            return
        if m.corrupt_rate:
            b = bytearray(data)
            for i in range(len(b)):
                if self.rng.random() < m.corrupt_rate:
                    b[i] ^= 1 << self.rng.randrange(8)
            data = bytes(b)
        self._queue.append((self._line_free_t + m.latency_s, data, now_s))

    def pop_due(self, now_s: float) -> list[tuple[float, bytes, float]]:
        """Chunks whose last byte has arrived by ``now_s``: (arrival time, bytes, entry time)."""
        out = []
        while self._queue and self._queue[0][0] <= now_s:
            out.append(self._queue.popleft())
        return out

    @property
    def next_due_s(self) -> float | None:
        """When the next chunk arrives, or None."""
        return self._queue[0][0] if self._queue else None

    def clear(self) -> None:
        """Lose everything in flight (cable pulled)."""
        self._queue.clear()


class Pty:
    """A pseudo-terminal in raw mode, optionally published through a fixed symlink."""

    def __init__(self, link: str | None) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.link = link
        if link:
            tmp = f'{link}.tmp{os.getpid()}'
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            os.symlink(self.path, tmp)
            os.replace(tmp, link)  # atomic: the driver never sees a half-made link

    def close(self) -> None:
        """Unplug: remove the symlink, close both ends (the driver's reads fail with EIO)."""
        if self.link:
            try:
                if os.readlink(self.link) == self.path:
                    os.unlink(self.link)
            except OSError:
                pass
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class MockMcu:
    """The event loop: pty ↔ wires ↔ simulator, state lines, frame log, unplug schedule."""

    def __init__(self, args: argparse.Namespace, out: TextIO = sys.stdout) -> None:
        self.args = args
        self.out = out
        self.rng = random.Random(args.seed)
        model = WireModel(args.baud, args.latency_ms / 1000.0, args.corrupt_rate, args.drop_rate)
        self.rx = Wire(model, self.rng)  # host → MCU
        self.tx = Wire(model, self.rng)  # MCU → host
        geometry = getattr(args, 'geometry_params', None)
        self.t0 = time.monotonic()
        config = McuConfig(max_step_rate=args.max_step_rate, max_step_accel=args.max_step_accel,
                           watchdog_ms=args.watchdog_ms, stop_decel=args.stop_decel)
        self.sim = McuSim(config, t0_s=self.t0, geometry=geometry,
                          on_set_rates=self._on_set_rates)
        self.frame_log: TextIO | None = open(args.log_frames, 'a', buffering=1) if args.log_frames \
            else None
        self._wall_minus_mono = time.time() - time.monotonic()
        self.last_set_rates: dict[str, Any] | None = None
        self.set_rates_count = 0
        self.pty: Pty | None = Pty(args.link)
        self.running = True
        self.disconnects = 0

    def _on_set_rates(self, ev: SetRatesEvent) -> None:
        rec = {'t': ev.t_s + self._wall_minus_mono, 'seq': ev.seq, 'rates': list(ev.rates),
               'applied': ev.applied}
        self.last_set_rates = rec
        self.set_rates_count += 1
        if self.frame_log is not None:
            self.frame_log.write(json.dumps(rec) + '\n')

    def _print(self, obj: dict[str, Any]) -> None:
        self.out.write(json.dumps(obj) + '\n')
        self.out.flush()

    def state_line(self, now: float) -> dict[str, Any]:
        """The JSON state line."""
        s = self.sim.snapshot()
        return {
            't': now + self._wall_minus_mono, 'uptime_s': round(now - self.t0, 4),
            'link': self.pty is not None, 'pty': self.pty.path if self.pty else None,
            'position': list(s.position), 'rate': [round(r, 1) for r in s.rate],
            'target': [round(r, 1) for r in s.target], 'enabled': s.enabled, 'estop': s.estop,
            'watchdog_tripped': s.watchdog_tripped, 'rate_clamped': s.rate_clamped,
            'crc_errors': s.crc_errors, 'frames_rx': s.frames_rx,
            'set_rates_rx': self.set_rates_count, 'last_set_rates': self.last_set_rates,
            'truth': None if s.truth is None else [s.truth.x, s.truth.y, s.truth.yaw],
            'disconnects': self.disconnects,
            'watchdog_tripped_at': None if self.sim.watchdog_trip_t is None
            else self.sim.watchdog_trip_t + self._wall_minus_mono,
        }

    def run(self) -> None:
        """Serve until SIGTERM/SIGINT."""
        a = self.args
        assert self.pty is not None
        self.out.write(self.pty.path + '\n')
        self.out.flush()
        period = 1.0 / a.state_rate_hz
        next_state = self.t0
        disconnect_at = self.t0 + a.disconnect_after_s if a.disconnect_after_s > 0 else None
        reconnect_at: float | None = None
        while self.running:
            now = time.monotonic()
            if disconnect_at is not None and now >= disconnect_at and self.pty is not None:
                self.pty.close()
                self.pty = None
                self.rx.clear()
                self.tx.clear()
                self.disconnects += 1
                disconnect_at = None
                reconnect_at = now + a.reconnect_after_s if a.reconnect_after_s > 0 else None
                self._print({'event': 'disconnected', 't': now + self._wall_minus_mono})
            if reconnect_at is not None and now >= reconnect_at:
                self.pty = Pty(a.link)
                reconnect_at = None
                self._print({'event': 'reconnected', 'pty': self.pty.path,
                             't': now + self._wall_minus_mono})
            # Host → MCU: bytes that finished on the wire go to the simulator.
            for due, data, _ in self.rx.pop_due(now):
                self.sim.receive(data, due)
            self.sim.advance(now)
            out = self.sim.take_output()
            if self.pty is not None:
                self.tx.push(out, now)
                for _, data, _ in self.tx.pop_due(now):
                    try:
                        os.write(self.pty.master, data)
                    except BlockingIOError:
                        pass  # host not reading: a real UART would overrun too
                    except OSError:
                        pass
            if now >= next_state:
                self._print(self.state_line(now))
                next_state += period
                if next_state < now:
                    next_state = now + period
            # Sleep until something is due.
            due_times = [next_state, self.sim.next_event_s]
            for t in (self.rx.next_due_s, self.tx.next_due_s, disconnect_at, reconnect_at):
                if t is not None:
                    due_times.append(t)
            timeout = max(0.0, min(due_times) - time.monotonic())
            if self.pty is None:
                time.sleep(timeout)
                continue
            if select.select([self.pty.master], [], [], timeout)[0]:
                t_in = time.monotonic()
                try:
                    data = os.read(self.pty.master, 4096)
                except BlockingIOError:
                    data = b''
                except OSError:
                    # EIO: no process has the slave open (driver gone): nothing to read.
                    data = b''
                    time.sleep(min(0.005, timeout))
                self.rx.push(data, t_in)
        self.close()

    def close(self) -> None:
        """Remove the pty and the symlink."""
        if self.pty is not None:
            self.pty.close()
            self.pty = None
        if self.frame_log is not None:
            self.frame_log.close()
            self.frame_log = None


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options of ``mock_mcu``; a bad value exits 2 with one line saying why."""
    ap = cli.Parser(prog='mock_mcu', description=__doc__.split('\n\n')[0],
                    formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--link', type=cli.nonempty, help='make a symlink at this path to the pty')
    ap.add_argument('--baud', type=cli.int_in(300, 4_000_000), default=BAUD,
                    help='modelled UART speed [bit/s]')
    ap.add_argument('--corrupt-rate', type=cli.float_in(0.0, 1.0), default=0.0,
                    help='probability per byte of one flipped bit (both directions)')
    ap.add_argument('--drop-rate', type=cli.float_in(0.0, 1.0), default=0.0,
                    help='probability per chunk (≈ frame) of losing it (both directions)')
    ap.add_argument('--latency-ms', type=cli.float_in(0.0, 1000.0), default=0.0,
                    help='extra one-way delay [ms]')
    ap.add_argument('--disconnect-after-s', type=cli.float_in(0.0, 1e6), default=0.0,
                    help='close the pty (unplug) this long after start; 0 = never')
    ap.add_argument('--reconnect-after-s', type=cli.float_in(0.0, 1e6), default=0.0,
                    help='open a new pty behind --link this long after the unplug; 0 = never')
    ap.add_argument('--max-step-rate', type=cli.int_in(1, 1_000_000), default=4000,
                    help='[steps/s]')
    ap.add_argument('--max-step-accel', type=cli.int_in(1, 10_000_000), default=4000,
                    help='[steps/s^2]')
    ap.add_argument('--watchdog-ms', type=cli.int_in(10, 65535), default=300, help='[ms]')
    ap.add_argument('--stop-decel', type=cli.int_in(1, 100_000_000), default=40000,
                    help='ramp-down after a watchdog trip [steps/s^2] (not in HELLO_REPLY)')
    ap.add_argument('--state-rate-hz', type=cli.float_in(20.0, 1000.0), default=20.0,
                    help='JSON state lines [Hz]')
    ap.add_argument('--log-frames', type=cli.nonempty,
                    help='append one JSON line per SET_RATES received to FILE')
    ap.add_argument('--geometry', type=cli.nonempty,
                    help='driver.yaml: also print the true base pose ("truth")')
    ap.add_argument('--seed', type=cli.int_in(0, 2**63 - 1), default=0,
                    help='fault-injection RNG seed')
    args = ap.parse_args(argv)
    if args.geometry:
        try:
            args.geometry_params = kinematics_from_params(load_ros_params(args.geometry))
        except (OSError, ValueError) as exc:
            ap.error(f'argument --geometry: {exc}')
    else:
        args.geometry_params = None
    return args


def main(argv: list[str] | None = None) -> None:
    """Console script ``mock_mcu``."""
    args = parse_args(argv)
    if args.link:
        Path(args.link).parent.mkdir(parents=True, exist_ok=True)
    mcu = MockMcu(args)

    def stop(signum: int, frame: FrameType | None) -> None:
        mcu.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        mcu.run()
    except BrokenPipeError:
        pass
    finally:
        mcu.close()


if __name__ == '__main__':
    main()
