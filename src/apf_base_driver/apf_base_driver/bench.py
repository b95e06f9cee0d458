"""``python -m apf_base_driver.bench``: link latency, command-rate limit, watchdog stop, CPU.

Starts ``mock_mcu`` (UART modelled at ``--baud``, see mock_mcu.py) on a pty and talks to it with
the driver's own :class:`SerialLink` and codec, so the numbers include pyserial, the pty and the
modelled wire time. Prints markdown tables.
"""
from __future__ import annotations

import json
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from apf_common.processes import ProcessGroup

from apf_base_driver import fuzz
from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p
from apf_base_driver.driver_core import DriverCore
from apf_base_driver.link import SerialLink, SimLink
from apf_common import cli

MOCK_UP_S = 30.0  # bound for mock_mcu to print its pty path [s]
CODEC_REPLY_S = 30.0  # bound for the C codec_cli to answer one request [s]


def _pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))]


class Client:
    """A minimal host: sends frames, waits for the ACK of a given SEQ."""

    def __init__(self, port: str) -> None:
        self.link = SerialLink(port)
        self.dec = p.Decoder()
        self.seq = 0
        self.acks: dict[int, float] = {}

    def send(self, msg: p.Message) -> int:
        """Send ``msg``; return its SEQ."""
        seq = self.seq
        self.seq = (self.seq + 1) & 0xFF
        self.link.write(p.encode(msg, seq))
        return seq

    def pump(self, timeout_s: float) -> None:
        """Read what arrives within ``timeout_s``; note ACK/NAK times."""
        data = self.link.read(timeout_s)
        t = time.perf_counter()
        for f in self.dec.feed(data):
            if isinstance(f.msg, p.Ack | p.Nak):
                self.acks[f.msg.seq] = t

    def wait_ack(self, seq: int, timeout_s: float = 1.0) -> float | None:
        """Time the ACK of ``seq`` arrived, or None."""
        end = time.perf_counter() + timeout_s
        while seq not in self.acks and time.perf_counter() < end:
            self.pump(max(0.0, end - time.perf_counter()))
        return self.acks.pop(seq, None)


def start_mock(group: ProcessGroup, *args: str) -> str:
    """Start ``mock_mcu ARGS`` in ``group``; return its pty path (its first line of output).

    Raises:
        WaitTimeoutError: it printed no pty path in time or exited first (with its log).
    """
    proc = group.start([sys.executable, '-m', 'apf_base_driver.mock_mcu', *args], 'mock_mcu')
    return group.wait_for_line(proc, lambda line: line.startswith('/dev/'), MOCK_UP_S,
                               'mock_mcu to print its pty path')


@contextmanager
def mock(baud: int, latency_ms: float) -> Iterator[str]:
    """Run mock_mcu; yield its pty path."""
    with tempfile.TemporaryDirectory(prefix='apf_bench_') as d, \
            ProcessGroup(log_dir=Path(d)) as group:
        yield start_mock(group, '--baud', str(baud), '--latency-ms', str(latency_ms),
                         '--max-step-rate', '100000')


def round_trip(port: str, n: int) -> list[float]:
    """SET_RATES → its ACK, one at a time, at 50 Hz like the driver [s]."""
    c = Client(port)
    c.wait_ack(c.send(p.Enable(1)))
    rtts = []
    for i in range(n):
        t0 = time.perf_counter()
        t_ack = c.wait_ack(c.send(p.SetRates((i, -i, 2 * i, 0))))
        if t_ack is not None:
            rtts.append(t_ack - t0)
        time.sleep(max(0.0, 0.02 - (time.perf_counter() - t0)))
    c.link.close()
    return rtts


def rate_sweep(port: str, rates_hz: list[float], seconds: float) -> list[tuple[float, ...]]:
    """Stream SET_RATES at each rate; (rate, ACKed/s, p50, p99 round trip [ms], lost)."""
    c = Client(port)
    c.wait_ack(c.send(p.Enable(1)))
    rows: list[tuple[float, ...]] = []
    for hz in rates_hz:
        sent: dict[int, float] = {}
        rtts: list[float] = []
        period = 1.0 / hz
        t_start = time.perf_counter()
        n = int(hz * seconds)
        for i in range(n):
            due = t_start + i * period
            while time.perf_counter() < due:
                c.pump(max(0.0, due - time.perf_counter()))
            seq = c.send(p.SetRates((i, 0, 0, 0)))
            sent[seq] = time.perf_counter()
            for s in [s for s in sent if s in c.acks]:
                rtts.append(c.acks.pop(s) - sent.pop(s))
        end = time.perf_counter() + 0.5
        while sent and time.perf_counter() < end:
            c.pump(0.01)
            for s in [s for s in sent if s in c.acks]:
                rtts.append(c.acks.pop(s) - sent.pop(s))
        elapsed = time.perf_counter() - t_start
        rows.append((hz, len(rtts) / elapsed, _pct(rtts, 0.5) * 1e3 if rtts else float('nan'),
                     _pct(rtts, 0.99) * 1e3 if rtts else float('nan'), float(len(sent))))
        time.sleep(0.3)  # let the modelled line drain
    c.link.close()
    return rows


def watchdog_stop(stop_decel: int, rate: int = 4000) -> tuple[float, float]:
    """Host silent at ``rate`` on all wheels: (trip, rates zero) after the last frame [s].

    mock_mcu prints its state every 1 ms and logs each SET_RATES with its wire arrival time; the
    host streams SET_RATES at 50 Hz for 1.5 s, then sends nothing.
    """
    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / 'frames.jsonl'
        with ProcessGroup(log_dir=Path(d)) as group:
            c = Client(start_mock(group, '--state-rate-hz', '1000', '--log-frames', str(log),
                                  '--stop-decel', str(stop_decel)))
            c.wait_ack(c.send(p.Enable(1)))
            end = time.perf_counter() + 1.5
            while time.perf_counter() < end:
                c.send(p.SetRates((rate, -rate, rate, -rate)))
                c.pump(0.02)
            time.sleep(0.5 + rate / stop_decel)
            c.link.close()
            mcu = group.get('mock_mcu')
            group.stop(mcu)
            states: list[dict[str, Any]] = [json.loads(x) for x in mcu.lines_since()[0]
                                            if x.startswith('{')]
        last_rx = json.loads(log.read_text().splitlines()[-1])['t']
    zero = next(s for s in states if 'rate' in s and s['t'] > last_rx and s['watchdog_tripped']
                and not any(s['rate']))
    return zero['watchdog_tripped_at'] - last_rx, zero['t'] - last_rx


def command_latency(immediate: bool, n: int, send_rate_hz: float = 50.0) -> list[float]:
    """New command → the SET_RATES carrying it at the MCU (wire time modelled) [s].

    A :class:`DriverCore` on the real pty of ``mock_mcu --log-frames`` ticks at ``send_rate_hz``;
    ``n`` commands (alternating between two twists) arrive at random phases of the tick. With
    ``immediate`` the core's :meth:`DriverCore.send_command` runs at once, as the node's
    ``cmd_vel`` callback does; without it only the tick sends (the behaviour before).
    """
    rng = random.Random(1)
    k = kin.KinematicsParams()
    twists = (kin.Twist2D(0.2, 0.0, 0.1), kin.Twist2D(0.1, 0.05, -0.2))
    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / 'frames.jsonl'
        sent: list[tuple[float, list[int]]] = []
        with ProcessGroup(log_dir=Path(d)) as group:
            port = start_mock(group, '--log-frames', str(log))
            core = DriverCore(lambda: SerialLink(port), k)
            period = 1.0 / send_rate_hz
            next_tick = time.monotonic()
            end = time.monotonic() + 5.0
            while not core.link_up and time.monotonic() < end:  # HELLO, ENABLE
                core.tick(time.monotonic())
                time.sleep(period)
            next_cmd = time.monotonic() + 0.2
            for i in range(n):
                while True:
                    due = min(next_tick, next_cmd)
                    time.sleep(max(0.0, due - time.monotonic()))
                    now = time.monotonic()
                    if now >= next_cmd:
                        break
                    core.tick(now)
                    next_tick += period
                    wait = core.pending_delay_s(now)
                    if wait is not None:  # what the node's one-shot flush timer does
                        time.sleep(wait)
                        core.flush(time.monotonic())
                tw = twists[i % 2]
                t_wall = time.time()
                core.set_command(tw, now)
                if immediate:
                    core.send_command(now)
                sent.append((t_wall, list(kin.twist_to_step_rates(k, tw).rates)))
                next_cmd = now + 0.1 + rng.uniform(0.0, period)  # random tick phase
            t_end = time.monotonic() + 0.1
            while time.monotonic() < t_end:
                core.tick(time.monotonic())
                time.sleep(period)
            core.shutdown(time.monotonic())
        frames = [json.loads(x) for x in log.read_text().splitlines()]
    out = []
    for t_cmd, rates in sent:
        t_rx = next((f['t'] for f in frames if f['t'] >= t_cmd and f['rates'] == rates), None)
        if t_rx is not None:
            out.append(t_rx - t_cmd)
    return out


def cpu_costs() -> list[tuple[str, float]]:
    """Per-call costs of the pure parts [µs]."""
    k = kin.KinematicsParams()
    out = []
    n = 20000
    t = time.perf_counter()
    for i in range(n):
        kin.twist_to_step_rates(k, kin.Twist2D(0.2, 0.01 * (i % 7), 0.3))
    out.append(('twist_to_step_rates', (time.perf_counter() - t) / n * 1e6))
    frame = p.encode(p.Status((1, 2, 3, 4), (5, 6, 7, 8), 1, 0, 3, 99), 7)
    dec = p.Decoder()
    t = time.perf_counter()
    for _ in range(n):
        dec.feed(frame)
    out.append(('Decoder.feed (one 46-byte STATUS)', (time.perf_counter() - t) / n * 1e6))
    t = time.perf_counter()
    for i in range(n):
        p.encode(p.SetRates((i, -i, i, -i)), i & 0xFF)
    out.append(('encode SET_RATES', (time.perf_counter() - t) / n * 1e6))
    clock = [0.0]
    link = SimLink(clock=lambda: clock[0], sleep=lambda s: None)
    core = DriverCore(lambda: link, k)
    for _ in range(100):
        clock[0] += 0.02
        core.set_command(kin.Twist2D(0.2, 0, 0.1), clock[0])
        core.tick(clock[0])
    m = 2000
    t = time.perf_counter()
    for _ in range(m):
        clock[0] += 0.02
        core.set_command(kin.Twist2D(0.2, 0, 0.1), clock[0])
        core.tick(clock[0])
    out.append(('DriverCore.tick incl. in-process sim', (time.perf_counter() - t) / m * 1e6))
    return out


def c_decoder_agreement(n: int, seed: int = 18) -> tuple[int, int, str]:
    """The firmware's C decoder against the Python one on ``n`` timed hostile streams.

    Returns (streams compared, disagreements, note); (0, 0, why) when no C compiler or firmware
    source is at hand.
    """
    cc = shutil.which('cc') or shutil.which('gcc')
    fw = Path(__file__).resolve().parents[1] / 'firmware'
    if cc is None or not (fw / 'protocol.c').exists():
        return 0, 0, 'skipped: no C compiler or firmware source'
    with tempfile.TemporaryDirectory() as tmp, ProcessGroup() as group:
        exe = Path(tmp) / 'codec_cli'
        subprocess.run([cc, '-std=c99', '-O2', '-o', str(exe), str(fw / 'test' / 'codec_cli.c'),
                        str(fw / 'protocol.c')], check=True)
        codec = group.start_coprocess([exe], 'codec_cli')
        rng = random.Random(seed)
        bad = 0
        for _ in range(n):
            chunks, _ = fuzz.random_chunks(rng)
            ms = [(round(t * 1000), data) for t, data in chunks]
            end = ms[-1][0] + 1000
            c_out = codec.request(f'timed {end} ' + ' '.join(f'{t} {d.hex()}' for t, d in ms),
                                  CODEC_REPLY_S).strip()
            dec = p.Decoder(p.MCU_INTERBYTE_TIMEOUT_S)
            frames: list[p.Frame] = []
            for t, data in ms:
                frames += dec.expire(t / 1000.0)
                frames += dec.feed(data, t / 1000.0)
            frames += dec.expire(end / 1000.0)
            py = ''.join(f'frame {int(f.msg.TYPE)} {f.seq}' + ''.join(
                f' {v}' for v in _flat(f.msg)) + ' |' for f in frames)
            py += f'end {dec.crc_errors} {dec.timeouts}'
            bad += py != c_out
        codec.close(5.0)
    return n, bad, ''


def _flat(msg: p.Message) -> list[int]:
    out: list[int] = []
    for name, count in p.FIELD_ARITY[type(msg)]:
        v = getattr(msg, name)
        out.extend([v] if count is None else v)
    return out


def print_fuzz(n: int) -> None:
    """The fuzz campaign's table (module :mod:`apf_base_driver.fuzz`)."""
    print(f'## Fuzz ({n} inputs per target, seed 18)\n')
    print('| target | inputs | violations | what happened | time [s] |\n|---|---|---|---|---|')
    t0 = time.perf_counter()
    for i, target in enumerate(fuzz.TARGETS):
        res = target(n, random.Random(fuzz.SEED * 1000 + i))
        t1 = time.perf_counter()
        counts = ', '.join(f'{k} {v}' for k, v in sorted(res.counts.items()))
        print(f'| {res.target} | {res.inputs} | {res.violations} | {counts} | {t1 - t0:.1f} |')
        if res.violations:
            print(f'\nFIRST VIOLATION ({res.target}): {res.first_violation}\n')
        t0 = t1
    compared, bad, note = c_decoder_agreement(max(1, n // 4))
    what = note or 'frame for frame, CRC errors and timeouts'
    print(f'| C decoder == Python decoder | {compared} | {bad} | {what} | '
          f'{time.perf_counter() - t0:.1f} |\n')


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the tables."""
    ap = cli.Parser(prog='python -m apf_base_driver.bench', description=__doc__)
    ap.add_argument('--baud', type=cli.int_in(300, 4_000_000), default=p.BAUD)
    ap.add_argument('--latency-ms', type=cli.float_in(0.0, 1000.0), default=0.0,
                    help='extra one-way USB latency')
    ap.add_argument('-n', type=cli.int_in(1, 100_000), default=300, help='round trips to time')
    ap.add_argument('--sweep-s', type=cli.float_in(0.1, 60.0), default=1.0,
                    help='seconds per sweep rate')
    ap.add_argument('--n-cmd', type=cli.int_in(1, 10_000), default=60,
                    help='commands per command-latency mode')
    ap.add_argument('--fuzz', type=cli.int_in(0, 100_000_000), default=0, metavar='N',
                    help='also fuzz the codecs, the status gate, the simulated MCU and the '
                         'kinematics with N inputs each (0 = skip)')
    args = ap.parse_args(argv)

    if args.fuzz:
        print_fuzz(args.fuzz)
    byte_ms = 10.0 / args.baud * 1e3
    print(f'## Frame sizes ({args.baud} baud, 8N1: {byte_ms * 1e3:.1f} µs per byte)\n')
    print('| message | bytes | wire time [ms] |\n|---|---|---|')
    for t in p.MsgType:
        size = p.PAYLOAD_SIZE[t] + p.OVERHEAD
        print(f'| {t.name} | {size} | {size * byte_ms:.2f} |')
    bps = args.baud / 10.0
    sr = p.PAYLOAD_SIZE[p.MsgType.SET_RATES] + p.OVERHEAD
    st = p.PAYLOAD_SIZE[p.MsgType.STATUS] + p.OVERHEAD
    ack = p.PAYLOAD_SIZE[p.MsgType.ACK] + p.OVERHEAD
    print(f'\nAt 50 Hz: host → MCU {50 * sr} B/s ({50 * sr / bps:.0%} of the line), '
          f'MCU → host {50 * (st + ack)} B/s ({50 * (st + ack) / bps:.0%}).')
    down = bps / sr
    up = (bps - 50 * st) / ack
    print(f'Theoretical SET_RATES limit: host → MCU {down:.0f}/s, ACK return path {up:.0f}/s '
          f'→ {min(down, up):.0f}/s.\n')

    with mock(args.baud, args.latency_ms) as port:
        rtts = round_trip(port, args.n)
        print(f'## SET_RATES → ACK round trip over the pty ({len(rtts)} of {args.n} at 50 Hz, '
              f'extra latency {args.latency_ms} ms each way)\n')
        print('| p50 [ms] | p99 [ms] | max [ms] | wire time alone [ms] |\n|---|---|---|---|')
        print(f'| {statistics.median(rtts) * 1e3:.2f} | {_pct(rtts, 0.99) * 1e3:.2f} | '
              f'{max(rtts) * 1e3:.2f} | {(sr + ack) * byte_ms + 2 * args.latency_ms:.2f} |\n')
        rows = rate_sweep(port, [50, 100, 200, 400, 500, 550, 700], args.sweep_s)
    print('## Command-rate sweep (SET_RATES streamed, ACKs counted)\n')
    print('| sent [Hz] | ACKed [Hz] | p50 RTT [ms] | p99 RTT [ms] | unACKed |')
    print('|---|---|---|---|---|')
    best = 0.0
    for hz, acked, p50, p99, lost in rows:
        print(f'| {hz:.0f} | {acked:.0f} | {p50:.1f} | {p99:.1f} | {lost:.0f} |')
        if acked >= 0.95 * hz and p99 < 20.0:
            best = max(best, hz)
    print(f'\nMax sustainable (≥ 95 % ACKed, p99 < 20 ms): {best:.0f} Hz '
          f'(theory {min(down, up):.0f} Hz).\n')
    print('## Command → SET_RATES at the MCU (DriverCore on the pty, tick 50 Hz, wire modelled)\n')
    print('| mode | n | p50 [ms] | p99 [ms] | max [ms] |\n|---|---|---|---|---|')
    for label, immediate in (('immediate send_command (the node now)', True),
                             ('tick only (before)', False)):
        lat = command_latency(immediate, args.n_cmd)
        print(f'| {label} | {len(lat)} | {statistics.median(lat) * 1e3:.2f} | '
              f'{_pct(lat, 0.99) * 1e3:.2f} | {max(lat) * 1e3:.2f} |')
    print()
    print('## Watchdog stop over the pty (host silent at 4000 steps/s; state lines every 1 ms)\n')
    print('| stop_decel [steps/s²] | trip after the last frame [s] | rates zero after it [s] |')
    print('|---|---|---|')
    for decel in (40000, 4000):
        trip_s, zero_s = watchdog_stop(decel)
        print(f'| {decel} | {trip_s:.4f} | {zero_s:.4f} |')
    print()
    print('## CPU per call (this machine)\n')
    print('| operation | µs |\n|---|---|')
    for name, us in cpu_costs():
        print(f'| {name} | {us:.1f} |')


if __name__ == '__main__':
    main()
