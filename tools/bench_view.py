"""What watching the robot costs the control path: the stack with and without the live view.

    python tools/bench_view.py            # three runs of 30 trials (about 4 minutes)
    python tools/bench_view.py --quick    # three runs of 12 trials

Runs ``tools/bench_e2e.py --json`` (fake camera → detector → planner → driver → mock MCU, separate
processes) without the view, with view_node but nobody watching (``--view-idle``), and with
view_node watched by one Foxglove client subscribed to every channel, camera images included, and
one open page (``--view``, ``tools/view_load.py``), one after the other (``--rounds`` repeats
them, so slow drifts of the machine's load hit every column alike). Prints one table: the
planner's own tick time (its ``/diagnostics``), frame stamp → detections, frame stamp → SET_RATES
at the MCU (the whole chain), and what the view itself uses (CPU, traffic). ``make bench`` runs
it after ``tools/bench.py``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


FLAGS = {'off': [], 'idle': ['--view-idle'], 'watched': ['--view']}


def run_e2e(view: str, trials: int, camera_s: float) -> dict[str, Any]:
    """One ``bench_e2e.py --json`` run (the whole chain and the camera stage only)."""
    cmd = [sys.executable, str(REPO / 'tools' / 'bench_e2e.py'), '--json', '--no-synthetic',
           '--trials', str(trials), '--camera-s', str(camera_s), *FLAGS[view]]
    print(f'bench_view: {" ".join(cmd[1:])}', file=sys.stderr, flush=True)
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=False)
    if p.returncode != 0:
        raise SystemExit(f'bench_view: bench_e2e failed ({p.returncode}):\n{p.stderr[-2000:]}')
    return dict(json.loads(p.stdout.strip().splitlines()[-1]))


def _med(xs: list[float]) -> float:
    xs = [x for x in xs if isinstance(x, int | float) and math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def summarize(runs: list[dict[str, Any]]) -> dict[str, float]:
    """Medians over the runs of one side."""
    def col(path: tuple[str, ...]) -> float:
        vals = []
        for r in runs:
            v: Any = r
            for k in path:
                v = (v or {}).get(k, math.nan) if isinstance(v, dict) else math.nan
            vals.append(v)
        return _med(vals)
    return {
        'tick_p50': col(('planner_ms', 'tick_ms_p50')), 'tick_max': col(('planner_ms',
                                                                         'tick_ms_max')),
        'hop_p50': col(('planner_ms', 'detection_to_cmd_ms_p50')),
        'hop_p99': col(('planner_ms', 'detection_to_cmd_ms_p99')),
        'cam_p50': col(('camera_to_detections', 'p50_ms')),
        'cam_p99': col(('camera_to_detections', 'p99_ms')),
        'e2e_p50': col(('frame_to_serial', 'p50_ms')),
        'e2e_p99': col(('frame_to_serial', 'p99_ms')),
        'e2e_n': sum(r['frame_to_serial']['n'] for r in runs),
        'view_cpu': col(('view', 'view_node_cpu_pct')),
        'watchers_cpu': col(('view', 'watchers_cpu_pct')),
        'fox_mb_s': col(('view', 'foxglove_bytes')) / 1e6,
        'fox_msgs': col(('view', 'foxglove_msgs')),
        'page_jpeg': col(('view', 'page_jpeg_msgs')),
        'page_kb_s': (col(('view', 'page_state_bytes')) + col(('view', 'page_jpeg_bytes'))) / 1e3,
    }


def main() -> int:
    """Alternate the runs, print the table."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument('--quick', action='store_true', help='fewer trials')
    ap.add_argument('--rounds', type=int, default=1,
                    help='rounds of the three runs (default 1)')
    ns = ap.parse_args()
    trials, camera_s = (12, 5.0) if ns.quick else (30, 8.0)
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in FLAGS}
    for _ in range(ns.rounds):
        for kind in FLAGS:
            runs[kind].append(run_e2e(kind, trials, camera_s))
    a, i, b = (summarize(runs[k]) for k in FLAGS)
    load = os.getloadavg()[0]
    print(f'\n## Cost of the live view ({os.cpu_count()} CPUs, load {load:.1f} at the end, '
          f'{ns.rounds} round(s) of the three runs, {trials} trials each; medians)\n')
    print('| what | without view | view, nobody watching | view watched (1 Foxglove client on '
          'every topic + 1 page) |')
    print('|---|---|---|---|')
    rows = [
        ("planner tick, p50 / max of the planner's own [ms]", 'tick_p50', 'tick_max', 3),
        ("planner's detection → cmd_vel, p50 / p99 of its own [ms]", 'hop_p50', 'hop_p99', 2),
        ('frame stamp → /apf/detections, p50 / p99 [ms]', 'cam_p50', 'cam_p99', 1),
        ('**frame stamp → SET_RATES at the MCU**, p50 / p99 [ms]', 'e2e_p50', 'e2e_p99', 1),
    ]
    for label, k50, k99, d in rows:
        print(f'| {label} | ' + ' | '.join(f'{x[k50]:.{d}f} / {x[k99]:.{d}f}' for x in (a, i, b))
              + ' |')
    print('| whole chain p50 of each run [ms] | ' + ' | '.join(
        ', '.join(f"{r['frame_to_serial']['p50_ms']:.1f}" for r in runs[k]) for k in FLAGS)
        + ' |')
    print(f"| trials (whole chain) | {a['e2e_n']:.0f} | {i['e2e_n']:.0f} | {b['e2e_n']:.0f} |")
    print(f"| view_node CPU [% of one core] | – | {i['view_cpu']:.1f} | {b['view_cpu']:.1f} "
          f"(the watchers: {b['watchers_cpu']:.1f}) |")
    print(f"| sent to the Foxglove client | – | – | {b['fox_msgs']:.0f} msg/s, "
          f"{b['fox_mb_s']:.2f} MB/s (two image topics at image_rate_hz 5) |")
    print(f"| sent to the page | – | – | {b['page_jpeg']:.1f} JPEG/s, {b['page_kb_s']:.0f} kB/s |")
    return 0


if __name__ == '__main__':
    sys.exit(main())
