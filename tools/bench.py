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

# The previous design (commit 0598886: before the one-home/one-main migrations and the launched
# container), measured on this machine; shown beside today's numbers.
PREVIOUS = {  # README at 0598886: p50, p99 [ms], separate processes
    'e2e_separate_ms': (30.4, 88.1),
    'detections_to_serial_ms': (5.2, 55.9),
    'camera_to_detections_ms': (12.2, 16.3),
}
# tools/bench_cpu.py --workspace <0598886 checkout> --recorder apf_planner_ros.bag, 2 runs of
# fig10, 4 windows of 5 s, 19:25-19:28 (load 9-13: other work on the machine): median (min–max).
PREVIOUS_CPU = {
    'fake_camera_node': '11.6 (10.8–12.3)', 'detector_node': '9.9 (9.2–9.9)',
    'planner_node': '12.3 (11.6–12.5)', 'driver_node': '10.9 (10.4–11.9)',
    'mock_mcu': '4.0 (3.8–4.0)', 'record': '10.9 (10.3–11.7)', 'launch': '0.4 (0.2–0.4)',
    'monitor': '7.1 (6.8–7.5)', 'detector+planner+driver': '33.1 (31.1–34.2)',
}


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


def _ms(d: dict[str, float]) -> str:
    return f"{d['p50_ms']:.1f} / {d['p99_ms']:.1f} ms (n={d['n']})"


def e2e_rows(outputs: dict[str, str]) -> list[tuple[str, str, str]]:
    """Latency rows, separate processes and one process, beside the previous design."""
    rows = []
    parsed = {}
    for mode, text in outputs.items():
        try:
            parsed[mode] = json.loads(text)
        except json.JSONDecodeError:
            rows.append((f'end to end ({mode})', 'n/a', text.strip()[-300:]))
    sep, one = parsed.get('separate'), parsed.get('container')
    for key, label, prev in (
            ('camera_to_detections', 'frame stamp → detections received (camera → detector)',
             PREVIOUS['camera_to_detections_ms']),
            ('detections_to_serial', 'detection → SET_RATES at the MCU (planner → driver → pty)',
             PREVIOUS['detections_to_serial_ms']),
            ('frame_to_serial', '**end to end**, frame stamp → SET_RATES at the MCU, p50 / p99',
             PREVIOUS['e2e_separate_ms'])):
        rows.append((label,
                     f"separate {_ms(sep[key]) if sep else 'n/a'}; "
                     f"one process {_ms(one[key]) if one else 'n/a'}",
                     f'previous design (separate): {prev[0]:.1f} / {prev[1]:.1f} ms'
                     + ('; goal p50 ≤ 5, p99 ≤ 15 ms' if key == 'frame_to_serial' else '')))
    return rows


def cpu_table(text: str) -> str:
    """The CPU table of ``tools/bench_cpu.py --json``, beside the previous design."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        return f'CPU table: n/a ({text.strip()[-300:]})'
    cpu = data['cpu_pct']
    c = data['conditions']
    lines = [f"## CPU of one core per process, standard mission ({c['world']}, 640x480 at 15 fps, "
             f"recorder without images; median (min–max) of {c['window_s']:.0f} s windows "
             f"mid-mission, {c['runs']} run(s) per mode; outcomes {data['outcomes']})", '',
             '| process | previous design | separate processes | one process (container) |',
             '|---|---|---|---|']
    names = [n for n in ('fake_camera_node', 'detector_node', 'planner_node', 'driver_node',
                         'robot_container', 'mock_mcu', 'record', 'launch', 'monitor',
                         'detector+planner+driver') if any(n in cpu[m] for m in cpu)]
    for n in names:
        cells = []
        for m in ('separate', 'container'):
            xs = cpu.get(m, {}).get(n, [])
            cells.append(f'{statistics.median(xs):.1f} ({min(xs):.1f}–{max(xs):.1f})'
                         if xs else '—')
        lines.append(f'| {n} | {PREVIOUS_CPU.get(n, "—")} | {cells[0]} | {cells[1]} |')
    return '\n'.join(lines)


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
    trials = '15' if ns.quick else '40'
    e2e = {mode: run([py, str(REPO / 'tools' / 'bench_e2e.py'), '--json', '--trials', trials,
                      *(['--container'] if mode == 'container' else [])], 600)
           for mode in ('separate', 'container')}
    cpu_json = run([py, str(REPO / 'tools' / 'bench_cpu.py'), '--json',
                    '--runs', '1' if ns.quick else '2'], 900)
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
    rows.append(('command round trip SET_RATES → ACK (pty, 500000 baud modelled)',
                 f'{m.group(1)} ms p50' if m else 'n/a',
                 f'p99 {m.group(2)} ms' if m else driver[-200:]))
    rows += e2e_rows(e2e)

    load = os.getloadavg()[0]
    print(f'# APF stack benchmark ({os.cpu_count()} CPUs, load {load:.1f})\n')
    print('| what | result | notes |\n|---|---|---|')
    for r in rows:
        print(f'| {r[0]} | {r[1]} | {r[2]} |')
    print()
    print(cpu_table(cpu_json))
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
