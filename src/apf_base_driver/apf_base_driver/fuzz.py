"""Seeded fuzz campaign over the driver's inputs (``python -m apf_base_driver.bench --fuzz N``).

Each target gets ``n`` hostile inputs and counts what must never happen (``violations``) beside
what the input did (frames found, CRC errors, timeouts, refusals):

- ``decoder``: random frame streams with bit flips, cut frames, garbage rich in 0xA5 and gaps
  around the inter-byte timeout. Never an exception; every decoded frame is one that was sent
  (a corrupted frame or garbage that passes the CRC is reported, as ``crc_collisions``, not
  hidden).
- ``mcu_sim``: the same streams into the simulated microcontroller. Never an exception, never a
  rate above ``max_step_rate``, an ESTOP always stops at once, and a SET_RATES frame repeated
  byte for byte is never applied twice (the sequence rule of PROTOCOL.md).
- ``status_gate``: a wheel turning at full rate, its STATUS stream mixed with forged frames
  (random fields, bit flips of real ones, duplicates, replays). No accepted frame moves a counter
  further than ``max_step_rate`` allows since the previous accepted one.
- ``kinematics``: twists from the whole float range (subnormals to 1.8e308, NaN, inf). Never an
  exception, never a rate above the limit, and a saturated command keeps the direction of motion.
- ``params``: random values of random types for every driver parameter. A table is either built
  (every value finite and in range) or refused with :class:`ParamError`; nothing else.

Pure: no ROS, no I/O.
"""
from __future__ import annotations

import itertools
import math
import random
import struct
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from apf_common.params import ParamError

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p
from apf_base_driver.mcu_sim import McuConfig, McuSim, SetRatesEvent
from apf_base_driver.params import DriverTable
from apf_base_driver.status_check import GateLimits, StatusGate, Verdict


@dataclass
class FuzzResult:
    """Counts of one target."""

    target: str
    inputs: int = 0
    violations: int = 0  # must be 0
    counts: dict[str, int] = field(default_factory=dict)
    first_violation: str = ''

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` to the counter ``key``."""
        self.counts[key] = self.counts.get(key, 0) + n

    def violate(self, what: str) -> None:
        """Record a violation (the first one's description is kept)."""
        self.violations += 1
        if not self.first_violation:
            self.first_violation = what[:300]


def _random_msg(rng: random.Random) -> p.Message:
    def i32() -> int:
        return rng.choice([0, 1, -1, 2**31 - 1, -(2**31), rng.randint(-(2**31), 2**31 - 1),
                           rng.randint(-5000, 5000)])

    def u8() -> int:
        return rng.randrange(256)

    makers: list[Callable[[], p.Message]] = [
        p.Hello, p.Heartbeat, p.Estop, p.ClearEstop, p.GetStatus,
        lambda: p.SetRates((i32(), i32(), i32(), i32())),
        lambda: p.SetRates((i32(), i32(), i32(), i32())),
        lambda: p.Enable(rng.choice([0, 1, 1, u8()])),
        lambda: p.HelloReply(u8(), u8(), rng.randrange(2**32), rng.randrange(2**32),
                             rng.randrange(2**16)),
        lambda: p.Status((i32(), i32(), i32(), i32()), (i32(), i32(), i32(), i32()), u8(),
                         rng.randrange(2**16), u8(), rng.randrange(2**32)),
        lambda: p.Ack(u8(), u8()),
        lambda: p.Nak(u8(), u8(), u8()),
    ]
    msg: p.Message = rng.choice(makers)()
    return msg


def random_chunks(rng: random.Random) -> tuple[list[tuple[float, bytes]], set[bytes]]:
    """A hostile stream as (arrival time [s], bytes) chunks, and the whole frames it holds."""
    out = bytearray()
    whole: set[bytes] = set()
    for _ in range(rng.randint(1, 10)):
        frame = bytearray(p.encode(_random_msg(rng), rng.randrange(256)))
        # A cut frame can be completed by the bytes after it (a CRC whose last byte is 0xA5,
        # the next frame's start): still the frame that was sent, so it counts as whole.
        whole.add(bytes(frame))
        kind = rng.random()
        if kind < 0.15:
            whole.discard(bytes(frame))
            for bit in rng.sample(range(len(frame) * 8), rng.randint(1, 3)):  # distinct bits
                frame[bit // 8] ^= 1 << (bit % 8)
        elif kind < 0.3:
            frame = frame[:rng.randrange(1, len(frame))]
        out += frame
        if rng.random() < 0.3:
            out += bytes(rng.choice([0xA5, rng.randrange(256)]) for _ in range(rng.randint(1, 12)))
    chunks: list[tuple[float, bytes]] = []
    t, i = 1.0, 0
    while i < len(out):
        n = rng.randint(1, 40)
        chunks.append((t, bytes(out[i:i + n])))
        i += n
        t += rng.choice([0.0, 0.0, 0.001, 0.009, 0.011, 0.05, 0.4])
    return chunks, whole


def fuzz_decoder(n: int, rng: random.Random) -> FuzzResult:
    """See the module docstring."""
    res = FuzzResult('decoder')
    for _ in range(n):
        chunks, whole = random_chunks(rng)
        dec = p.Decoder(p.MCU_INTERBYTE_TIMEOUT_S)
        frames: list[p.Frame] = []
        try:
            for t, data in chunks:
                frames += dec.expire(t)
                frames += dec.feed(data, t)
            frames += dec.expire(chunks[-1][0] + 1.0)
        except Exception as exc:  # counting is the point
            res.violate(f'{type(exc).__name__}: {exc} on {[c.hex() for _, c in chunks]}')
            continue
        stream = b''.join(c for _, c in chunks)
        for f in frames:
            raw = p.encode(f.msg, f.seq)
            if raw not in stream:
                res.violate(f'decoded a frame that is not in the stream: {raw.hex()}')
            elif raw not in whole:
                res.count('crc_collisions')
        res.inputs += 1
        res.count('frames', len(frames))
        res.count('crc_errors', dec.crc_errors)
        res.count('timeouts', dec.timeouts)
        res.count('bytes', len(stream))
    return res


def fuzz_mcu_sim(n: int, rng: random.Random) -> FuzzResult:
    """See the module docstring."""
    res = FuzzResult('mcu_sim')
    for _ in range(n):
        chunks, _ = random_chunks(rng)
        limit = rng.choice([1, 4000, 20000])
        if rng.random() < 0.3:  # a duplicated SET_RATES, as a line that repeats a frame would
            dup = p.encode(p.SetRates((rng.randint(-5000, 5000),) * 4), rng.randrange(256))
            chunks.append((chunks[-1][0], dup))
            chunks.append((chunks[-1][0] + 0.001, dup))
        events: list[SetRatesEvent] = []
        # STATUS once a second: the stream is not under test here and would dominate the time.
        sim = McuSim(McuConfig(max_step_rate=limit, status_period_s=1.0), t0_s=0.0,
                     on_set_rates=events.append)
        # Enabled first, as a driver leaves it, so that SET_RATES can be applied.
        sim.receive(p.encode(p.Enable(1), 0), 0.5)
        try:
            for t, data in chunks:
                sim.receive(data, t)
                s = sim.snapshot()
                if max(abs(r) for r in s.target) > limit + 1e-6:
                    res.violate(f'target {s.target} above max_step_rate {limit}')
                if s.estop and any(s.rate):
                    res.violate(f'ESTOP latched with rates {s.rate}')
            sim.advance(chunks[-1][0] + 1.0)
        except Exception as exc:
            res.violate(f'{type(exc).__name__}: {exc}')
            continue
        applied = [(e.seq, e.rates) for e in events if e.applied]
        if any(a == b for a, b in itertools.pairwise(applied)):
            res.violate(f'the same SET_RATES applied twice in a row: {applied}')
        res.inputs += 1
        res.count('set_rates_applied', sum(e.applied for e in events))
        res.count('stale_refused', sim.stale_rx)
        res.count('crc_errors', sim.snapshot().crc_errors)
    return res


def _gate_case(rng: random.Random, res: FuzzResult) -> None:
    lim = GateLimits(max_step_rate=4000)
    gate = StatusGate(lim)
    real: list[p.Status] = []
    t, up, pos = 10.0, rng.randrange(2**32), rng.randint(-(2**31), 2**31 - 1)
    prev: p.Status | None = None
    for _ in range(rng.randint(5, 60)):
        t += 0.02
        up = (up + 20) & 0xFFFFFFFF
        pos = (pos + 80 + 2**31) % 2**32 - 2**31
        frames = [p.Status((pos, pos, -pos, 0), (4000, 4000, -4000, 0), 1, 0, 0, up)]
        real.append(frames[0])
        if rng.random() < 0.3:
            kind = rng.random()
            if kind < 0.4:  # one field's bits flipped (a CRC collision)
                base = rng.choice(real)
                raw = bytearray(p.encode_payload(base))
                for _ in range(rng.randint(1, 3)):
                    raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
                frames.append(p.decode_payload(p.MsgType.STATUS, bytes(raw)))  # type: ignore[arg-type]
            elif kind < 0.7:  # duplicate or replay
                frames.append(rng.choice(real))
            else:  # random fields
                frames.append(replace(real[-1], position=tuple(
                    rng.randint(-(2**31), 2**31 - 1) for _ in range(4)),  # type: ignore[arg-type]
                    uptime_ms=rng.randrange(2**32)))
            if rng.random() < 0.5:
                frames.reverse()
        for st in frames:
            verdict = gate.check(st, t)
            res.count(verdict.value)
            if verdict is Verdict.ACCEPT and prev is not None:
                dt = ((st.uptime_ms - prev.uptime_ms) % 2**32) / 1000.0
                worst = max(abs(kin.wrap_delta(a, b))
                            for a, b in zip(st.position, prev.position, strict=True))
                if worst > lim.max_step_rate * dt + lim.margin_steps:
                    res.violate(f'accepted a {worst}-step move in {dt:.3f} s')
            if verdict.integrate:
                prev = st


def fuzz_status_gate(n: int, rng: random.Random) -> FuzzResult:
    """See the module docstring."""
    res = FuzzResult('status_gate')
    for _ in range(n):
        try:
            _gate_case(rng, res)
        except Exception as exc:
            res.violate(f'{type(exc).__name__}: {exc}')
            continue
        res.inputs += 1
    return res


def _wild_float(rng: random.Random) -> float:
    kind = rng.random()
    if kind < 0.05:
        return rng.choice([math.nan, math.inf, -math.inf])
    if kind < 0.1:
        return struct.unpack('<d', rng.randbytes(8))[0]  # any bit pattern
    if kind < 0.4:
        return rng.uniform(-2.0, 2.0)
    return math.copysign(10.0 ** rng.uniform(-320, 308.25), rng.random() - 0.5)


def fuzz_kinematics(n: int, rng: random.Random) -> FuzzResult:
    """See the module docstring."""
    res = FuzzResult('kinematics')
    params = [kin.KinematicsParams(), kin.KinematicsParams(drive=kin.DriveType.DIFFERENTIAL),
              kin.KinematicsParams(wheel_radius_m=0.005, max_step_rate=1e6)]
    for _ in range(n):
        t = kin.Twist2D(_wild_float(rng), _wild_float(rng), _wild_float(rng))
        kp = rng.choice(params)
        try:
            cmd = kin.twist_to_step_rates(kp, t)
        except Exception as exc:
            res.violate(f'{type(exc).__name__}: {exc} for {t}')
            continue
        res.inputs += 1
        res.count(cmd.limit.value)
        if max(abs(r) for r in cmd.rates) > kp.max_step_rate:
            res.violate(f'rates {cmd.rates} above {kp.max_step_rate} for {t}')
        if cmd.limit in (kin.CommandLimit.SATURATED, kin.CommandLimit.OUT_OF_RANGE):
            # The result is the request scaled down: it points the same way (in a metric that
            # weighs turning by the wheel lever arm k).
            vy = 0.0 if kp.drive is kin.DriveType.DIFFERENTIAL else t.vy
            k = (kp.wheel_separation_x_m + kp.wheel_separation_y_m) / 2.0
            big = max(abs(t.vx), abs(vy), abs(t.wz))
            req = (t.vx / big, vy / big, t.wz / big * k)
            got = (cmd.twist.vx, cmd.twist.vy, cmd.twist.wz * k)
            if sum(a * b for a, b in zip(req, got, strict=True)) <= 0:
                res.violate(f'saturated command {cmd.twist} reverses the request {t}')
    return res


def _wild_value(rng: random.Random) -> Any:
    return rng.choice([
        lambda: _wild_float(rng), lambda: rng.randint(-(2**40), 2**40), lambda: True,
        lambda: '', lambda: 'mecanum', lambda: 'x' * rng.randint(0, 50),
        lambda: [_wild_float(rng) for _ in range(rng.randint(0, 8))],
        lambda: [rng.choice(kin.WHEEL_NAMES) for _ in range(4)],
        lambda: [rng.random() < 0.5 for _ in range(rng.randint(0, 5))], lambda: None,
    ])()


def fuzz_params(n: int, rng: random.Random) -> FuzzResult:
    """See the module docstring."""
    res = FuzzResult('params')
    names = [s.name for s in DriverTable.specs()] + ['wheel_radius', 'baud_rate']
    for _ in range(n):
        values = {rng.choice(names): _wild_value(rng) for _ in range(rng.randint(1, 4))}
        try:
            table = DriverTable.from_mapping(values)
            table.kinematics()
            table.driver_params()
        except ParamError:
            res.count('refused')
        except Exception as exc:
            res.violate(f'{type(exc).__name__}: {exc} for {values!r}')
            continue
        else:
            res.count('accepted')
        res.inputs += 1
    return res


TARGETS: tuple[Callable[[int, random.Random], FuzzResult], ...] = (
    fuzz_decoder, fuzz_mcu_sim, fuzz_status_gate, fuzz_kinematics, fuzz_params)


SEED = 18


def run(n: int, seed: int = SEED) -> list[FuzzResult]:
    """Every target with ``n`` inputs, each from its own seeded RNG."""
    return [target(n, random.Random(seed * 1000 + i)) for i, target in enumerate(TARGETS)]
