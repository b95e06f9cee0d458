"""Talk to the firmware running in simavr (``apf_simavr``) over its pseudo-terminal.

Used by the simulator test (``test/test_firmware_simavr.py``) and the benchmark
(``bench_firmware.py``). Times that matter are the firmware's own (``STATUS.uptime_ms``) or the
simulator's CPU cycles (the stats file), never the host's wall clock, so the checks hold on a
loaded machine where the simulation runs slower than real time. The runner is a process of the
stack's harness (:mod:`apf_common.processes`); its output goes to ``<stats file>.simavr.log``.
"""
from __future__ import annotations

import json
import re
import select
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import serial
from apf_common.processes import ProcessGroup, WaitTimeoutError

from apf_base_driver import protocol as p

FIRMWARE_DIR = Path(__file__).resolve().parents[1]
REPO = FIRMWARE_DIR.parents[2]
BUILD = FIRMWARE_DIR / 'build'
RUNNER = BUILD / 'sim' / 'apf_simavr'
PTY_UP_S = 10.0  # bound for the runner to print its pty [s]
STOP_S = 5.0  # bound between SIGTERM and SIGKILL [s]
_PTY = re.compile(r'^PTY (\S+)$')


class SimError(RuntimeError):
    """The simulator did not start or did not answer in time."""


def build(board: str = 'uno', extra_cflags: str = '', build_dir: Path = BUILD) -> Path:
    """Build the firmware for ``board`` and the simavr runner; return the firmware's .elf."""
    cmd = ['make', '-s', '-C', str(FIRMWARE_DIR), f'BUILD={build_dir}', board, 'sim']
    if extra_cflags:
        cmd.append(f'EXTRA_CFLAGS={extra_cflags}')
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise SimError(f'firmware build failed ({" ".join(cmd)}):\n{res.stdout}\n{res.stderr}')
    return build_dir / board / 'apf_firmware.elf'


class SimMcu:
    """One simulated board: the runner process, its pty and a protocol Decoder."""

    def __init__(self, elf: Path, stats_path: Path, *, board: str = 'uno',
                 runner: Path = RUNNER, link: Path | None = None, connect: bool = True) -> None:
        self.stats_path = stats_path
        args: list[str | Path] = [runner, '-b', board, '-s', stats_path]
        if link is not None:
            args += ['-l', link]
        self.port: serial.Serial | None = None
        self.group = ProcessGroup(log_dir=stats_path.parent)
        self.proc = self.group.start([*args, elf], f'{stats_path.stem}.simavr')
        try:
            self.port_name = self._wait_for_pty(PTY_UP_S)
            if connect:
                self.connect()
        except BaseException:
            self.close()
            raise
        self.decoder = p.Decoder()
        self.seq = 0
        self.frames: list[p.Frame] = []  # everything received, in order
        self.statuses: list[p.Status] = []

    def __enter__(self) -> SimMcu:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def log(self) -> str:
        """What the runner printed so far."""
        return self.proc.output()

    def _wait_for_pty(self, timeout_s: float) -> str:
        try:
            line = self.group.wait_for_line(self.proc, lambda s: bool(_PTY.match(s)), timeout_s,
                                            'its pty')
        except WaitTimeoutError as e:
            raise SimError(f'apf_simavr did not open its pty: {e}') from None
        m = _PTY.match(line)
        assert m is not None
        return m.group(1)

    def connect(self) -> None:
        """Open the pty (when another program, e.g. driver_node, is done with it)."""
        self.port = serial.Serial(self.port_name, 115200, timeout=0, write_timeout=5.0)
        self.port.reset_input_buffer()

    def write_raw(self, data: bytes) -> None:
        """Put ``data`` on the line as it is (garbage, corrupted frames)."""
        assert self.port is not None, 'connect() first'
        self.port.write(data)

    def send(self, msg: p.Message) -> int:
        """Send ``msg``; return the SEQ it went with."""
        assert self.port is not None, 'connect() first'
        seq = self.seq
        self.port.write(p.encode(msg, seq))
        self.seq = (seq + 1) & 0xFF
        return seq

    def send_raw_frame(self, msg: p.Message, prefix: bytes = b'') -> int:
        """Send ``prefix`` (e.g. a cut frame) and ``msg`` in one write; return ``msg``'s SEQ."""
        assert self.port is not None, 'connect() first'
        seq = self.seq
        self.port.write(prefix + p.encode(msg, seq))
        self.seq = (seq + 1) & 0xFF
        return seq

    def pump(self, duration_s: float = 0.0) -> list[p.Frame]:
        """Read for ``duration_s`` (at least once); return and record the frames received."""
        out: list[p.Frame] = []
        assert self.port is not None, 'connect() first'
        deadline = time.monotonic() + duration_s
        while True:
            data = self.port.read(4096)
            if data:
                frames = self.decoder.feed(data)
                out += frames
                self.frames += frames
                self.statuses += [f.msg for f in frames if isinstance(f.msg, p.Status)]
            if time.monotonic() >= deadline:
                return out
            select.select([self.port.fileno()], [], [], min(0.01, duration_s))

    def wait_for(self, pred: Callable[[p.Frame], bool], timeout_s: float, what: str) -> p.Frame:
        """Pump until a frame satisfying ``pred`` arrives; fail after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for f in self.pump(0.01):
                if pred(f):
                    return f
        raise SimError(f'timed out after {timeout_s} s waiting for {what}; last frames: '
                       f'{self.frames[-3:]}')

    def request(self, msg: p.Message, timeout_s: float = 5.0) -> p.Frame:
        """Send ``msg`` and wait for its ACK, NAK or (HELLO, GET_STATUS) reply."""
        seq = self.send(msg)
        reply = {p.MsgType.HELLO: p.HelloReply, p.MsgType.GET_STATUS: p.Status}.get(msg.TYPE)

        def answers(f: p.Frame) -> bool:
            if reply is not None:
                return isinstance(f.msg, reply)
            return isinstance(f.msg, p.Ack | p.Nak) and f.msg.seq == seq
        return self.wait_for(answers, timeout_s, f'the reply to {msg}')

    def status(self, timeout_s: float = 5.0) -> p.Status:
        """The next STATUS from the 50 Hz stream."""
        f = self.wait_for(lambda f: isinstance(f.msg, p.Status), timeout_s, 'a STATUS')
        assert isinstance(f.msg, p.Status)
        return f.msg

    def drive(self, rates: tuple[int, int, int, int], duration_s: float,
              period_s: float = 0.02) -> None:
        """Send SET_RATES every ``period_s`` for ``duration_s`` (the driver's 50 Hz heartbeat)."""
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.send(p.SetRates(rates))
            self.pump(period_s)

    def stats(self, sig: int = signal.SIGUSR1) -> dict[str, Any]:
        """The runner's latest statistics (pins, interrupt load, UART; in CPU cycles).

        ``sig=signal.SIGUSR2`` also restarts the step-period minimum/maximum.
        """
        before = self.stats_path.stat().st_mtime_ns if self.stats_path.exists() else 0
        if self.proc.alive():
            self.proc.signal(sig)
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                if self.stats_path.exists() and self.stats_path.stat().st_mtime_ns != before:
                    break
                time.sleep(0.005)
        data: dict[str, Any] = json.loads(self.stats_path.read_text())
        return data

    def close(self) -> dict[str, Any]:
        """Stop the simulator (SIGTERM); return its final statistics. Safe to call twice."""
        if self.port is not None:
            self.port.close()
            self.port = None
        self.group.stop_all(timeout_s=STOP_S)
        if not self.stats_path.exists():
            return {}
        data: dict[str, Any] = json.loads(self.stats_path.read_text())
        return data
