"""CPU use of ``apf_bag record`` during the standard simulated mission (``make demo``, no images).

    source env.sh && python test/scripts/bag_cpu.py [--world fig10] [--runs 2] [--images]

Starts what ``tools/demo.py`` starts (the sim launch, ``mission_monitor``, and the recorder on
the demo's topics, without ``/camera/image_raw`` unless ``--images``), on a private ROS domain.
The recorder's CPU time is read from ``/proc/PID/stat`` (utime + stime) at the moment it has
subscribed to every topic and when the mission ends; the table gives CPU seconds per wall second
of that window as a percentage of one core, the messages it recorded per second, and the same
share over the recorder's whole life up to the end of the mission (start-up included). The
processes run under the stack's harness (:mod:`apf_common.processes`).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

from apf_common.processes import ProcessGroup, WaitTimeoutError

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / 'tools'))

import demo  # noqa: E402
import ros_domain  # noqa: E402

TICK = os.sysconf('SC_CLK_TCK')
STOP_S = 8.0  # bound between the stop signal and SIGKILL [s]


def cpu_s(pid: int) -> float:
    """utime + stime of ``pid`` [s]."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def run_once(world: Path, images: bool, timeout_s: float,
             profile: Path | None = None) -> tuple[float, float, int, float, float, float]:
    """One mission: (window [s], recorder CPU in it [s], messages recorded, load average,
    recorder lifetime up to the end of the mission [s], its CPU over that lifetime [s])."""
    domain = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain.domain_id), PYTHONUNBUFFERED='1')
    tmp = Path(tempfile.mkdtemp(prefix='apf-bagcpu-'))
    topics = [t for t in demo.RECORDED if images or t != '/camera/image_raw']
    group = ProcessGroup(env, tmp)  # logs: record.log, launch.log, monitor.log
    try:
        t_start = time.monotonic()
        prof = ['-m', 'cProfile', '-o', str(profile)] if profile else []
        rec = group.start([sys.executable, *prof, '-m', 'apf_bag', 'record', '-o', tmp / 'bag',
                           '-s', 'mcap', '-t', *topics], 'record')
        launch = group.start_launch(['sim', f'world:={world}', 'method:=robust',
                                     f'mcu_link:={tmp / "mcu"}'], 'launch')

        def subscribed() -> bool:
            log = rec.output()
            return sum(f'recording {t} ' in log for t in topics) == len(topics)
        try:
            group.wait_for(subscribed, 60, 'the recorder to subscribe to every topic',
                           poll_s=0.05, needs=[launch, rec])
        except WaitTimeoutError as e:
            raise SystemExit(f'bag_cpu: {e}') from None
        monitor_exe = REPO / 'install' / 'apf_bringup' / 'lib' / 'apf_bringup' / 'mission_monitor'
        t0, c0 = time.monotonic(), cpu_s(rec.pid)
        monitor = group.start([monitor_exe, '--ros-args', '-p', f'world_file:={world}',
                               '-p', f'output_dir:={tmp}', '-p', f'timeout_s:={timeout_s}'],
                              'monitor')
        group.wait_exit(monitor, timeout_s + 30)
        t1, c1 = time.monotonic(), cpu_s(rec.pid)
        load = os.getloadavg()[0]
        life = t1 - t_start
        group.stop(rec, signal.SIGINT, STOP_S)
        m = re.search(r'recorded (\d+) messages', rec.output())
        return t1 - t0, c1 - c0, int(m.group(1)) if m else -1, load, life, c1
    finally:
        group.stop_all(timeout_s=STOP_S)
        domain.release()
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    """Run the missions and print the table."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument('--world', default='fig10')
    ap.add_argument('--runs', type=int, default=2)
    ap.add_argument('--timeout', type=float, default=90.0)
    ap.add_argument('--images', action='store_true', help='also record /camera/image_raw')
    ap.add_argument('--profile', type=Path, help='run the recorder under cProfile, stats here')
    ns = ap.parse_args()
    world = demo.world_path(ns.world)
    rows = []
    for k in range(ns.runs):
        window, cpu, n, load, life, life_cpu = run_once(world, ns.images, ns.timeout, ns.profile)
        rows.append((k + 1, window, cpu, n, load, life, life_cpu))
        print(f'run {k + 1}: {window:.1f} s, recorder CPU {cpu:.2f} s ({100 * cpu / window:.1f} %'
              f' of a core), {n} messages, load {load:.1f}', file=sys.stderr, flush=True)
    print(f'\n`apf_bag record` during the {world.stem} mission '
          f'({"with" if ns.images else "without"} images), {os.cpu_count()} CPUs\n')
    print('| run | mission [s] | CPU in the mission [s] | [% of one core] | messages/s | '
          'with start-up: CPU [s] / lifetime [s] | [% of one core] | load |')
    print('|---|---|---|---|---|---|---|---|')
    for k, window, cpu, n, load, life, life_cpu in rows:
        print(f'| {k} | {window:.1f} | {cpu:.2f} | {100 * cpu / window:.1f} | '
              f'{n / window:.0f} | {life_cpu:.2f} / {life:.1f} | {100 * life_cpu / life:.1f} | '
              f'{load:.1f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
