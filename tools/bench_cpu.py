"""CPU of one core per process during the standard simulated mission (part of ``make bench``).

The mission of ``tools/demo.sh --no-images``: ``sim.launch.yaml`` on fig10 (fake camera 640x480
at 15 fps → detector → planner → driver → mock MCU on a pty), the recorder without images, and
the mission monitor. Every process's CPU time is read from ``/proc/<pid>/stat`` (utime + stime,
all threads) at the start and end of 5 s windows from 1 s after the planner first says MOVING
until the mission ends; CPU of one core = CPU seconds / wall seconds. Each mode runs ``--runs``
missions: separate processes, and ``container:=true`` (detector + planner + driver in one
``robot_container`` process, one executor).

    python tools/bench_cpu.py [--runs 2] [--window 5] [--modes separate container] [--json]
    python tools/bench_cpu.py --workspace /path/to/other/checkout --recorder apf_planner_ros.bag
        # the same measurement of another checkout (e.g. the previous design), separate only
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import ros_domain
from apf_common.processes import Managed, ProcessGroup, WaitTimeoutError
from demo import RECORDED

REPO = Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf('SC_CLK_TCK')
ROBOT_SIDE = ('detector_node', 'planner_node', 'driver_node')
ORDER = ('fake_camera_node', 'detector_node', 'planner_node', 'driver_node', 'robot_container',
         'mock_mcu', 'record', 'launch', 'monitor')


def cpu_seconds(pid: int) -> float | None:
    """CPU time (utime + stime) of a process, all its threads [s]; None once it is gone."""
    try:
        text = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = text[text.rindex(')') + 2:].split()  # the name may hold spaces and parentheses
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def sample(pids: Mapping[str, int]) -> dict[str, float]:
    """CPU seconds of each named process that is still there."""
    out = {}
    for name, pid in pids.items():
        t = cpu_seconds(pid)
        if t is not None:
            out[name] = t
    return out


@dataclass
class Run:
    """The windows of one mission: per window, process → CPU of one core [%]."""

    mode: str
    windows: list[dict[str, float]] = field(default_factory=list)
    outcome: str = ''


def workspace_env(workspace: Path, base: Mapping[str, str]) -> dict[str, str]:
    """The environment ``source WORKSPACE/env.sh`` gives, on top of ``base``."""
    p = subprocess.run(['bash', '-c', f'source {workspace}/env.sh >/dev/null && env -0'],
                       capture_output=True, env=dict(base), check=True, timeout=60)
    return dict(line.split('=', 1) for line in p.stdout.decode().split('\0') if '=' in line)


_STATE = re.compile(r'\[planner_node\]: state (\w+)')


def planner_state(launch_output: str) -> str:
    """The planner's last logged state (``MOVING``, ``REACHED``, ...), '' before the first."""
    states = _STATE.findall(launch_output)
    return states[-1] if states else ''


def mission_windows(group: ProcessGroup, mission_procs: dict[str, Managed], window_s: float,
                    bound_s: float, max_windows: int = 3) -> list[dict[str, float]]:
    """Windows from 1 s after MOVING while the planner stays MOVING; process → CPU [%]."""
    launch, monitor = mission_procs['launch'], mission_procs['monitor']
    group.wait_for(lambda: planner_state(launch.output()) == 'MOVING' or not monitor.alive(),
                   bound_s, 'the planner to start moving', poll_s=0.05)
    time.sleep(1.0)  # the window starts mid-mission, not at the first command

    def moving() -> bool:
        return monitor.alive() and planner_state(launch.output()) == 'MOVING'

    pids = {n: p.pid for n, p in mission_procs.items()}
    pids.update(ProcessGroup.launched_pids(launch))
    windows: list[dict[str, float]] = []
    while moving() and len(windows) < max_windows:
        t0, c0 = time.monotonic(), sample(pids)
        while moving() and time.monotonic() < t0 + window_s:
            time.sleep(0.05)
        dt, c1 = time.monotonic() - t0, sample(pids)
        if not moving() or set(c1) != set(pids):
            break  # the mission ended (or a process died) inside the window: not mid-mission
        windows.append({n: 100.0 * (c1[n] - c0[n]) / dt for n in c1})
    return windows


def one_mission(env: dict[str, str], log_dir: Path, mode: str, world: Path, *, window_s: float,
                recorder: str, workspace: Path) -> Run:
    """Run one standard mission and measure it."""
    run = Run(mode)
    with tempfile.TemporaryDirectory(prefix='apf-cpu-') as tmp, \
            ProcessGroup(env, log_dir) as group:
        record = group.start([sys.executable, '-m', recorder, 'record', '-o', f'{tmp}/bag', '-s',
                              'mcap', '-t', *[t for t in RECORDED if t != '/camera/image_raw']],
                             'record')
        args = ['sim', f'world:={world}', 'method:=robust', f'mcu_link:={tmp}/mcu']
        if mode == 'container':
            args.append('container:=true')
        launch = group.start_launch(args)
        monitor_exe = workspace / 'install' / 'apf_bringup' / 'lib' / 'apf_bringup' / \
            'mission_monitor'
        monitor = group.start([str(monitor_exe), '--ros-args', '-p', f'world_file:={world}',
                               '-p', f'output_dir:={tmp}', '-p', 'timeout_s:=60.0'], 'monitor')
        run.windows = mission_windows(group, {'launch': launch, 'monitor': monitor,
                                              'record': record}, window_s, 60.0)
        try:
            group.wait_exit(monitor, 70.0)  # the monitor's own timeout is 60 s
        except WaitTimeoutError:
            pass  # the windows are measured; the outcome stays unknown
        summary = Path(tmp) / 'summary.json'
        run.outcome = json.loads(summary.read_text())['outcome'] if summary.is_file() else '?'
    return run


def table(runs: Sequence[Run]) -> dict[str, dict[str, list[float]]]:
    """Mode → process → every window's CPU [%]; the robot side also as detector+planner+driver."""
    out: dict[str, dict[str, list[float]]] = {}
    for r in runs:
        per = out.setdefault(r.mode, {})
        for w in r.windows:
            for name, pct in w.items():
                per.setdefault(name, []).append(pct)
            robot = (w.get('robot_container', 0.0) if 'robot_container' in w
                     else sum(w.get(n, 0.0) for n in ROBOT_SIDE))
            per.setdefault('detector+planner+driver', []).append(robot)
    return out


def fmt(xs: list[float]) -> str:
    """``median (min–max)`` of the windows [%]."""
    if not xs:
        return 'n/a'
    return f'{statistics.median(xs):.1f} ({min(xs):.1f}–{max(xs):.1f})'


def main(argv: Sequence[str] | None = None) -> int:
    """Print the CPU table (markdown, or JSON with ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=int, default=2, help='missions per mode (default 2)')
    ap.add_argument('--window', type=float, default=5.0, help='window length [s] (default 5)')
    ap.add_argument('--modes', nargs='+', default=['separate', 'container'],
                    choices=['separate', 'container'])
    ap.add_argument('--world', default='fig10')
    ap.add_argument('--workspace', type=Path, default=REPO,
                    help='checkout whose install is measured (default: this one)')
    ap.add_argument('--recorder', default='apf_bag', help='module of the bag tool (apf_bag)')
    ap.add_argument('--json', action='store_true')
    ns = ap.parse_args(argv)
    workspace = ns.workspace.resolve()
    world = workspace / 'install' / 'apf_common' / 'share' / 'apf_common' / 'worlds' / \
        f'{ns.world}.yaml'
    domain = ros_domain.reserve()
    base = dict(os.environ, ROS_DOMAIN_ID=str(domain.domain_id),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env = base if workspace == REPO else workspace_env(workspace, base)
    runs: list[Run] = []
    try:
        with tempfile.TemporaryDirectory(prefix='apf-bench-cpu-') as logs:
            for mode in ns.modes:
                for k in range(ns.runs):
                    run = one_mission(env, Path(logs) / f'{mode}{k}', mode, world,
                                      window_s=ns.window, recorder=ns.recorder,
                                      workspace=workspace)
                    print(f'bench_cpu: {mode} run {k + 1}: {run.outcome}, '
                          f'{len(run.windows)} windows', file=sys.stderr)
                    runs.append(run)
    finally:
        domain.release()
    result = table(runs)
    if ns.json:
        print(json.dumps({'conditions': {'world': ns.world, 'window_s': ns.window,
                                         'runs': ns.runs, 'cpus': os.cpu_count(),
                                         'load': os.getloadavg()[0]},
                          'outcomes': {r.mode: [x.outcome for x in runs if x.mode == r.mode]
                                       for r in runs},
                          'cpu_pct': result}))
        return 0
    modes = list(result)
    names = [n for n in (*ORDER, 'detector+planner+driver') if any(n in result[m] for m in modes)]
    print('| process | ' + ' | '.join(f'{m} [% of one core]' for m in modes) + ' |')
    print('|---|' + '---|' * len(modes))
    for n in names:
        print(f'| {n} | ' + ' | '.join(fmt(result[m].get(n, [])) for m in modes) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
