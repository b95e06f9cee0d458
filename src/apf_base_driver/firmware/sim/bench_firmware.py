"""Benchmark of the firmware in simavr (16 MHz ATmega328P): step-rate capacity and watchdog stop.

    source env.sh && python src/apf_base_driver/firmware/sim/bench_firmware.py

1. Step-rate capacity: the firmware is built with several step-tick rates (STEP_TICK_HZ; each
   motor's limit is half of it) and all four motors are commanded to their limit (+, -, +, -)
   with SET_RATES at 50 Hz. Over one simulated second at full speed it measures, from the
   simulator's cycle counter: the total step rate on the STEP pins, the step interrupt's share of
   the CPU (entry to reti), the CPU's idle (sleep) share, the STATUS period and the SET_RATES
   left unanswered. A build *sustains* its rate when the pins give the commanded rate (0.1 %),
   every STATUS comes 20 +- 1 ms after the last and every SET_RATES is ACKed.
2. Watchdog stop time: the host goes silent at a given rate; the time from the last byte fed to
   the firmware's UART to the last step edge, and from the watchdog trip (firmware ms, read off
   the STATUS stream) to the last step edge, in simulated time.
The bench builds use MAX_STEP_ACCEL=80000 to shorten the ramps; nothing else changes.
"""
from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from simavr_session import BUILD, SimMcu, build, p

F_CPU = 16_000_000  # [Hz]
STOP_DECEL = 40_000  # [steps/s^2], config.h (not in HELLO_REPLY): the ramp after a trip


def drive_to(m: SimMcu, rates: tuple[int, int, int, int], timeout_s: float = 60.0) -> p.Status:
    """SET_RATES at 50 Hz until STATUS shows the rates reached."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        n = len(m.statuses)
        m.drive(rates, 0.02)
        for s in m.statuses[n:]:
            if s.rate == rates:
                return s
    raise RuntimeError(f'rates {rates} not reached; last STATUS {m.statuses[-1:]}')


def capacity(tick_hz: int, tmp: Path) -> dict[str, Any]:
    """Run all four motors at STEP_TICK_HZ / 2 for one simulated second."""
    elf = build('uno', f'-DSTEP_TICK_HZ={tick_hz}UL -DMAX_STEP_ACCEL=80000UL',
                BUILD / f'bench_{tick_hz}')
    r = tick_hz // 2
    rates = (r, -r, r, -r)
    with SimMcu(elf, tmp / f'stats_{tick_hz}.json') as m:
        m.request(p.Enable(1))
        try:
            a = drive_to(m, rates)
        except RuntimeError:
            return {'tick_hz': tick_hz, 'commanded': 4 * r, 'sustained': False}
        sa, wall_a = m.stats(), time.monotonic()
        n_frames = len(m.frames)
        sent_seqs = []
        deadline = wall_a + 120.0
        while m.statuses[-1].uptime_ms < a.uptime_ms + 1000:
            if time.monotonic() > deadline:  # main loop starved: STATUS stopped
                return {'tick_hz': tick_hz, 'commanded': 4 * r, 'sustained': False}
            sent_seqs.append(m.send(p.SetRates(rates)))
            m.pump(0.02)
        sb, wall_b = m.stats(), time.monotonic()
        m.pump(0.1)
        acked = {f.msg.seq for f in m.frames[n_frames:] if isinstance(f.msg, p.Ack)}
        ups = [s.uptime_ms for s in m.statuses if s.uptime_ms >= a.uptime_ms]
    dc = sb['cycle'] - sa['cycle']
    edges = sum(mb['rising'] - ma['rising'] for ma, mb in zip(sa['motors'], sb['motors'],
                                                               strict=True))
    total = edges * F_CPU / dc
    gaps = [b - a for a, b in itertools.pairwise(ups)]
    isr_n = sb['step_isr']['count'] - sa['step_isr']['count']
    isr_c = sb['step_isr']['cycles'] - sa['step_isr']['cycles']
    lost = sum(1 for s in sent_seqs if s not in acked)
    ok = abs(total - 4 * r) <= 0.001 * 4 * r and all(19 <= g <= 21 for g in gaps) and lost == 0
    return {'tick_hz': tick_hz, 'commanded': 4 * r, 'measured': total,
            'isr_load': isr_c / dc, 'isr_avg': isr_c / max(isr_n, 1),
            'isr_max': sb['step_isr']['max_cycles'], 'idle': (sb['sleep_cycles']
                                                              - sa['sleep_cycles']) / dc,
            'status_gap_min': min(gaps), 'status_gap_max': max(gaps), 'lost_acks': lost,
            'sim_speed': dc / F_CPU / (wall_b - wall_a), 'sustained': ok,
            'min_high_us': min(mo['min_high_cycles'] for mo in sb['motors']) / 16,
            'min_dir_setup_us': min(mo['min_dir_setup_cycles'] for mo in sb['motors']
                                    if mo['min_dir_setup_cycles'] >= 0) / 16}


def watchdog_stop(rate: int, tmp: Path) -> dict[str, float]:
    """Silence at ``rate`` on all motors (default firmware): watchdog stop time [s]."""
    with SimMcu(build('uno'), tmp / f'stats_wd_{rate}.json') as m:
        hello = m.request(p.Hello()).msg
        assert isinstance(hello, p.HelloReply)
        m.request(p.Enable(1))
        drive_to(m, (rate, -rate, rate, -rate))
        n = len(m.statuses)
        tripped = m.wait_for(lambda f: isinstance(f.msg, p.Status) and f.msg.rate == (0, 0, 0, 0),
                             120.0, 'the watchdog stop')
        assert isinstance(tripped.msg, p.Status)
        m.pump(0.3)
        st = m.stats()
        first = next(s for s in m.statuses[n:]
                     if s.status_flags & p.StatusFlag.WATCHDOG_TRIPPED and s.rate[0] != 0)
    # the trip's ms: the ramp has run (its tick included) for (rate - now) / (stop_decel/1000) ms
    trip_ms = first.uptime_ms + 1 - (rate - first.rate[0]) * 1000 // STOP_DECEL
    last_step = max(mo['last_edge_cycle'] for mo in st['motors'])
    return {'rate': rate, 'stop_s': (last_step - st['uart']['last_rx_cycle']) / F_CPU,
            'after_trip_s': last_step / F_CPU - trip_ms / 1000,
            'expected_s': hello.watchdog_ms / 1000 + rate / max(STOP_DECEL,
                                                                 hello.max_step_accel)}


def main() -> None:
    """Print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--ticks', type=int, nargs='*', default=[40000, 50000, 64000, 80000],
                    help='STEP_TICK_HZ values to build and run [Hz]')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print('| STEP_TICK_HZ | commanded total [steps/s] | measured on pins [steps/s] | '
              'step ISR CPU | ISR avg / max [cycles] | CPU idle | STATUS gap [ms] | '
              'SET_RATES not ACKed | min STEP high [us] | sustained | sim speed |')
        print('|---|---|---|---|---|---|---|---|---|---|---|')
        for tick in args.ticks:
            c = capacity(tick, tmp)
            if 'measured' not in c:
                print(f"| {tick} | {c['commanded']} | - | - | - | - | STATUS stopped | - | - | "
                      'NO (main loop starved) | - |', flush=True)
                continue
            print(f"| {c['tick_hz']} | {c['commanded']} | {c['measured']:.0f} | "
                  f"{100 * c['isr_load']:.1f} % | {c['isr_avg']:.0f} / {c['isr_max']} | "
                  f"{100 * c['idle']:.1f} % | {c['status_gap_min']}..{c['status_gap_max']} | "
                  f"{c['lost_acks']} | {c['min_high_us']:.1f} | "
                  f"{'yes' if c['sustained'] else 'NO'} | {c['sim_speed']:.2f}x |", flush=True)
        print()
        print('| rate per motor [steps/s] | watchdog stop time [s] | last STEP edge after the '
              'trip [s] | watchdog_ms + rate/stop_decel [s] |')
        print('|---|---|---|---|')
        for rate in (1000, 4000):
            w = watchdog_stop(rate, tmp)
            print(f"| {w['rate']} | {w['stop_s']:.4f} | {w['after_trip_s']:.4f} | "
                  f"{w['expected_s']:.3f} |", flush=True)


if __name__ == '__main__':
    main()
