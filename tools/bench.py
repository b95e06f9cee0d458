"""``make bench``: one table for the whole stack, then each package's own tables.

Rows: the APF core on seeded random scenes (``python -m apf_planner_ros.bench``), the detector's
ms/frame (``python -m apf_vision.bench``), one planner tick (``Controller.tick`` with the world's
detections, timed here), the SET_RATES → ACK round trip over the pty (``python -m
apf_base_driver.bench``), and the end-to-end latency (``tools/bench_e2e.py``, separate processes).
Each package's full output is printed after the table, so every number can be traced.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

from apf_common.world import find_world, load_world
from apf_planner_ros.planner.controller import Controller
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.view_sim import ViewModel, detect

REPO = Path(__file__).resolve().parents[1]


def run(cmd: list[str], timeout_s: float) -> str:
    """Output of ``cmd`` (stdout; stderr appended when it fails)."""
    print(f'bench: {" ".join(cmd)}', file=sys.stderr, flush=True)
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False,
                           cwd=REPO / 'tools')
    except subprocess.TimeoutExpired:
        return f'(timed out after {timeout_s} s)'
    return p.stdout if p.returncode == 0 else p.stdout + f'\n(exit {p.returncode})\n' + p.stderr


def planner_tick_us(world: str, ticks: int) -> tuple[float, float]:
    """p50/p99 [µs] of ``Controller.tick`` with the detections the camera sees at the start."""
    w = load_world(find_world(world))
    params = PlannerParams(camera_x_m=0.16)
    ctl = Controller(params)
    cam = ViewModel(camera_x_m=0.16)
    dets = detect(w, w.start, cam)
    odom = w.odom_pose(w.start)
    dt = params.period_s
    times = []
    for k in range(ticks):
        t = k * dt
        ctl.on_odometry(t, t, odom)
        ctl.on_detections(t, t, dets)
        t0 = time.perf_counter()
        ctl.tick(t)
        times.append((time.perf_counter() - t0) * 1e6)
        if k % 200 == 199:
            ctl = Controller(params)   # a fresh run: keep the navigator out of "stuck" states
    times.sort()
    return statistics.median(times), times[round(0.99 * (len(times) - 1))]


def _cell(table: str, row_re: str, col: int) -> float:
    for line in table.splitlines():
        if re.search(row_re, line):
            cells = [c.strip() for c in line.strip().strip('|').split('|')]
            try:
                return float(cells[col])
            except (ValueError, IndexError):
                return math.nan
    return math.nan


def main() -> int:
    """Print the stack table and the packages' own outputs."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--quick', action='store_true', help='fewer scenes, trials and repetitions')
    ns = ap.parse_args()
    py = sys.executable
    scenes = '20' if ns.quick else '60'
    core_json = run([py, '-m', 'apf_planner_ros.bench', '--scenes', scenes, '--json',
                     '--no-progress'], 600)
    vision = run([py, '-m', 'apf_vision.bench', '--quick', '--no-nodes'], 300)
    driver = run([py, '-m', 'apf_base_driver.bench', '-n', '100' if ns.quick else '300',
                  '--sweep-s', '0.5' if ns.quick else '1.0',
                  '--fuzz', '2000' if ns.quick else '20000'], 600)
    driver_cpu = run([py, '-m', 'apf_base_driver.bench_cpu', '--windows', '1' if ns.quick
                      else '3'], 300)
    e2e_json = run([py, str(REPO / 'tools' / 'bench_e2e.py'), '--json',
                    '--trials', '15' if ns.quick else '40'], 400)
    tick50, tick99 = planner_tick_us('fig10', 1000 if ns.quick else 4000)
    many = run([py, '-m', 'apf_planner_ros.planner.bench_tick', '--obstacles', '200', '1000',
                '--methods', 'robust', '--ticks', '100' if ns.quick else '300'], 1200)

    rows: list[tuple[str, str, str]] = []
    try:
        core = json.loads(core_json)
        for method in ('robust', 'sun', 'khatib'):
            g, c = core['subsets']['general'][method], core['subsets']['collinear'][method]
            rows.append((f'APF core, {method}: one run to the goal (paper units)',
                         f"{(g['ms_per_run'] + c['ms_per_run']) / 2:.1f} ms/run",
                         f"success {g['success_pct']:.0f} % general, {c['success_pct']:.0f} % "
                         f"collinear ({core['scenes']} scenes)"))
    except (json.JSONDecodeError, KeyError, TypeError):
        rows.append(('APF core', 'n/a', core_json.strip().splitlines()[-1] if core_json else ''))
    det = _cell(vision, r'^\| 640x480 \| 1 target \+ 4 obstacles \| clean', 3)
    det1 = _cell(vision, r'^\| 640x480 \| 1 target \+ 1 obstacle \| clean', 3)
    rows.append(('detector core, 640x480, 1 target + 4 obstacles', f'{det:.2f} ms/frame',
                 f'1 obstacle: {det1:.2f} ms/frame (apf_vision.bench, median CPU time)'))
    rows.append(('planner tick (Controller.tick, fig10 start)', f'{tick50:.0f} µs p50',
                 f'p99 {tick99:.0f} µs; budget at 20 Hz: 50 000 µs'))
    for n in (200, 1000):   # issue 18: bounded work whatever arrives (bench_tick, hedge scene)
        for caps in ('default', f'raised to {n}'):
            row = rf'^\| robust \| {n} \| {caps} \|'
            rows.append((f'planner tick, {n} obstacles beside the path, track caps {caps}',
                         f'{_cell(many, row, 10):.1f} ms CPU p99',
                         f'p50 {_cell(many, row, 9):.1f} ms, tracked {_cell(many, row, 3):.0f}; '
                         'goal p99 ≤ 20 ms at 1000'))
    m = re.search(r'SET_RATES → ACK round trip.*?\n\n\|.*?\n\|.*?\n\| ([\d.]+) \| ([\d.]+) \|',
                  driver, re.S)
    rows.append(('command round trip SET_RATES → ACK (pty, 115200 baud modelled)',
                 f'{m.group(1)} ms p50' if m else 'n/a',
                 f'p99 {m.group(2)} ms' if m else driver[-200:]))
    try:
        e2e = json.loads(e2e_json)
        cam, ser = e2e['camera_to_detections'], e2e['detections_to_serial']
        rows.append(('frame stamp → detections received (fake camera → detector)',
                     f"{cam['p50_ms']:.1f} ms p50", f"p99 {cam['p99_ms']:.1f} ms, n={cam['n']}"))
        rows.append(('detection → SET_RATES received by the MCU (planner → driver → pty)',
                     f"{ser['p50_ms']:.1f} ms p50", f"p99 {ser['p99_ms']:.1f} ms, n={ser['n']}"))
        full = e2e['frame_to_serial']
        rows.append(('**end to end**, frame stamp → SET_RATES received by the MCU (whole chain)',
                     f"{full['p50_ms']:.1f} ms p50",
                     f"p99 {full['p99_ms']:.1f} ms, n={full['n']}; goal p50 ≤ 5, p99 ≤ 15"))
    except (json.JSONDecodeError, KeyError, TypeError):
        rows.append(('end to end', 'n/a', e2e_json.strip()[-300:]))

    load = os.getloadavg()[0]
    print(f'# APF stack benchmark ({os.cpu_count()} CPUs, load {load:.1f})\n')
    print('| what | result | notes |\n|---|---|---|')
    for r in rows:
        print(f'| {r[0]} | {r[1]} | {r[2]} |')
    print('\n## apf_vision.bench --quick --no-nodes\n')
    print(vision)
    print('## apf_base_driver.bench\n')
    print(driver)
    print(driver_cpu)
    print('\n## apf_planner_ros.planner.bench_tick --obstacles 200 1000 (hedge scene)\n')
    print(many)
    return 0


if __name__ == '__main__':
    sys.exit(main())
