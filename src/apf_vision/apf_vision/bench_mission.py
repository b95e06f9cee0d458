"""CPU per node and the detector's latency share during a launched simulated mission.

``python -m apf_vision.bench_mission [--world fig10] [--runs 2] [--windows 2] [--window-s 5]``

Starts ``python -m apf_bringup.launch sim`` (fake camera at its config's 15 fps 640×480, detector,
planner, driver, mock MCU: separate processes) in a private ROS domain, waits for the first
detections, then measures each node process's CPU time from ``/proc/<pid>/stat`` (utime + stime)
over ``--windows`` windows of ``--window-s`` seconds (mid-mission: the fig10 mission takes ~12 s).
This process subscribes only ``apf/detections`` (small) and ``/diagnostics``, never the images.

Latency (wall clock, one machine): for every detections message, its receive time here minus its
stamp (= the image's stamp, the capture time); and, from the detector's ``/diagnostics``, its own
callback time and (when the detector reports it) stamp → publish.
"""
from __future__ import annotations

import os
import random
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from apf_common.processes import ProcessGroup
from apf_common.world import find_world, load_world

from apf_common import cli

PROG = 'python -m apf_vision.bench_mission'
NODES = ('fake_camera_node', 'detector_node', 'planner_node', 'driver_node', 'mock_mcu')


@dataclass
class Run:
    """Results of one launched mission."""

    cpu: dict[str, list[float]] = field(default_factory=dict)  # node -> % of one core per window
    latency_ms: list[float] = field(default_factory=list)  # stamp -> detections received here
    diag: dict[str, list[float]] = field(default_factory=dict)  # detector diagnostics values


def _cpu_ticks(pid: int) -> int | None:
    try:
        text = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = text[text.rindex(')') + 2:].split()
    return int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of stat)


def _world_path(world: str) -> str:
    return str(find_world(world))


def run_mission(world: str, windows: int, window_s: float, warmup_s: float,
                profile_dir: Path | None = None) -> Run:
    """One launched mission; CPU windows start ``warmup_s`` after the first detections.

    With ``profile_dir``, py-spy samples the two vision nodes during the windows (collapsed
    stacks in ``<profile_dir>/<node>.txt``; py-spy must be installed: ``pip install py-spy``).
    """
    import rclpy  # noqa: PLC0415
    from diagnostic_msgs.msg import DiagnosticArray  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415
    from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415

    from apf_msgs.msg import Detections  # noqa: PLC0415

    domain = int(os.environ.get('APF_BENCH_DOMAIN_ID', random.randint(150, 199)))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    tmp = Path(tempfile.mkdtemp(prefix='apf-vision-bench-'))
    group = ProcessGroup(env, tmp)  # the launch runner's output in tmp/launch.log
    launch = group.start_launch(['sim', f'world:={_world_path(world)}',
                                 f'mcu_link:={tmp / "mcu"}'])
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('vision_mission_bench', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    out = Run()
    measuring = [False]

    def on_det(msg: Detections) -> None:
        now = time.time()
        if measuring[0]:
            out.latency_ms.append(1e3 * (now - msg.header.stamp.sec
                                         - msg.header.stamp.nanosec * 1e-9))

    def on_diag(msg: DiagnosticArray) -> None:
        if not measuring[0]:
            return
        for st in msg.status:
            if st.hardware_id == 'detector_node':
                for kv in st.values:
                    try:
                        out.diag.setdefault(kv.key, []).append(float(kv.value))
                    except ValueError:
                        pass

    node.create_subscription(Detections, 'apf/detections', on_det, 10)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    got_first = [False]
    first_sub = node.create_subscription(Detections, 'apf/detections',
                                         lambda _m: got_first.__setitem__(0, True), 10)
    try:
        deadline = time.monotonic() + 60.0
        while not got_first[0] and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if not launch.alive():
                raise RuntimeError(f'launch ended: {launch.output()[-2000:]}')
        if not got_first[0]:
            raise RuntimeError('no detections within 60 s')
        node.destroy_subscription(first_sub)
        t_end = time.monotonic() + warmup_s
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        pids = {n: p for n, p in ProcessGroup.launched_pids(launch).items() if n in NODES}
        measuring[0] = True
        spies = []
        if profile_dir is not None:
            profile_dir.mkdir(parents=True, exist_ok=True)
            for n in ('fake_camera_node', 'detector_node'):
                if n in pids:
                    spies.append(group.start(
                        ['py-spy', 'record', '-p', str(pids[n]), '-d',
                         str(int(windows * window_s)), '-r', '200', '-f', 'raw', '--nonblocking',
                         '-o', str(profile_dir / f'{n}.txt')], f'py-spy-{n}'))
        tick = os.sysconf('SC_CLK_TCK')
        for _ in range(windows):
            before = {n: _cpu_ticks(p) for n, p in pids.items()}
            t0 = time.monotonic()
            while time.monotonic() - t0 < window_s:
                ex.spin_once(timeout_sec=0.05)
            dt = time.monotonic() - t0
            for n, p in pids.items():
                a, b = before[n], _cpu_ticks(p)
                if a is not None and b is not None:
                    out.cpu.setdefault(n, []).append(100.0 * (b - a) / tick / dt)
        for spy in spies:
            group.wait_exit(spy, 30.0)
        return out
    finally:
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
        group.stop_all(timeout_s=15.0)  # SIGTERM to each process group, SIGKILL after 15 s


def _pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))] if s else float('nan')


@cli.guard_main(PROG)
def main(argv: list[str] | None = None) -> int:
    """Run the missions and print the tables."""
    ap = cli.Parser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('--world', type=cli.nonempty, default='fig10')
    ap.add_argument('--runs', type=cli.int_in(1, 100), default=2)
    ap.add_argument('--windows', type=cli.int_in(1, 100), default=2)
    ap.add_argument('--window-s', type=cli.float_in(0.1, 600.0), default=5.0)
    ap.add_argument('--warmup-s', type=cli.float_in(0.0, 600.0), default=1.0)
    ap.add_argument('--profile', type=Path, help='py-spy the vision nodes into this directory')
    args = ap.parse_args(argv)
    # Everything a mission needs is checked before the first one is launched.
    load_world(find_world(args.world))
    if args.profile is not None:
        if shutil.which('py-spy') is None:
            ap.error('argument --profile: py-spy not found (pip install py-spy)')
        try:
            args.profile.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            ap.error(f'argument --profile: cannot make directory {args.profile}: {err.strerror}')
    runs = [run_mission(args.world, args.windows, args.window_s, args.warmup_s, args.profile)
            for _ in range(args.runs)]
    print(f'# launched sim mission, world {args.world}: {args.runs} runs x {args.windows} '
          f'windows of {args.window_s:g} s; {os.cpu_count()} CPUs, load '
          f'{os.getloadavg()[0]:.1f}')
    print('\n| process | CPU of one core, per window [%] | median |')
    print('|---|---|---|')
    for name in NODES:
        xs = [x for r in runs for x in r.cpu.get(name, [])]
        if xs:
            print(f'| {name} | {", ".join(f"{x:.1f}" for x in xs)} | {statistics.median(xs):.1f} |')
    lat = [x for r in runs for x in r.latency_ms]
    print('\n| latency | n | p50 [ms] | p99 [ms] |')
    print('|---|---|---|---|')
    print(f'| frame stamp -> detections received here | {len(lat)} | {_pct(lat, 0.5):.1f} | '
          f'{_pct(lat, 0.99):.1f} |')
    for key in sorted({k for r in runs for k in r.diag}):
        vals = [x for r in runs for x in r.diag.get(key, [])]
        if key.endswith('_ms') or key.startswith('ms_') or '_ms_' in key:
            print(f'| detector diagnostics {key} (1 Hz values) | {len(vals)} | '
                  f'{statistics.median(vals):.2f} | {max(vals):.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
