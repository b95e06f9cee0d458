"""The simulated mission of ``make demo``: launch ``sim``, record it, judge it, draw it.

    tools/demo.sh                         # WORLD=fig10 METHOD=robust by default
    make demo WORLD=fig9 METHOD=sun       # a world name (apf_bringup/worlds) or a world file path

Starts ``python -m apf_bringup.launch sim`` (fake camera, detector, planner, driver, mock MCU as
separate processes), records the run to ``artifacts/demo/bag`` (MCAP) with
``python -m apf_bag record``, and runs ``mission_monitor`` until the planner says
REACHED (or TRAPPED / FAULT, a collision, or the timeout). Writes ``artifacts/demo/summary.json``,
``track.json``, ``run.png`` and the logs; exit status 0 only if the target was reached without a
collision.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ros_domain

REPO = Path(__file__).resolve().parents[1]
WORLDS = REPO / 'install' / 'apf_common' / 'share' / 'apf_common' / 'worlds'
RECORDED = ['/odom', '/cmd_vel', '/apf/status', '/apf/detections', '/apf/markers', '/base/state',
            '/diagnostics', '/camera/camera_info', '/camera/image_raw']


def world_path(world: str) -> Path:
    """A world name (``fig9``) or a path, as a path to an existing file."""
    p = Path(world)
    if p.is_file():
        return p.resolve()
    named = WORLDS / f'{world}.yaml'
    if named.is_file():
        return named
    names = sorted(f.stem for f in WORLDS.glob('*.yaml'))
    raise SystemExit(f'demo: no world {world!r}: not a file, and not one of {names}')


def stop(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM, timeout_s: float = 8.0) -> None:
    """Signal ``proc``'s process group, SIGKILL it after ``timeout_s``."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, sig)
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    except ProcessLookupError:
        pass


def main() -> int:
    """Run the demo; the exit status is the mission's."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument('--world', default=os.environ.get('WORLD') or 'fig10')
    ap.add_argument('--method', default=os.environ.get('METHOD') or 'robust')
    ap.add_argument('--out', type=Path, default=REPO / 'artifacts' / 'demo')
    ap.add_argument('--timeout', type=float, default=float(os.environ.get('TIMEOUT') or 90.0),
                    help='mission time bound [s] (default 90)')
    ap.add_argument('--no-images', action='store_true', help='do not record /camera/image_raw')
    ns = ap.parse_args()
    world = world_path(ns.world)
    out: Path = ns.out
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    domain = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain.domain_id), PYTHONUNBUFFERED='1',
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    tmp = Path(tempfile.mkdtemp(prefix='apf-demo-'))
    py = sys.executable
    procs: list[subprocess.Popen[bytes]] = []

    def start(cmd: list[str], log: str) -> subprocess.Popen[bytes]:
        with (out / log).open('wb') as f:
            p = subprocess.Popen(cmd, env=env, stdout=f, stderr=subprocess.STDOUT,
                                 start_new_session=True)
        procs.append(p)
        return p

    print(f'demo: world {world.stem} ({world}), method {ns.method}, domain {domain.domain_id}')
    print(f'demo: logs and results in {out}')
    t0 = time.monotonic()
    status = 1
    try:
        topics = [t for t in RECORDED if not (ns.no_images and t == '/camera/image_raw')]
        recorder = start([py, '-m', 'apf_bag', 'record', '-o', str(out / 'bag'),
                          '-s', 'mcap', '-t', *topics], 'record.log')
        launch = start([py, '-m', 'apf_bringup.launch', 'sim', f'world:={world}',
                        f'method:={ns.method}', f'mcu_link:={tmp / "mcu"}'], 'launch.log')
        monitor_exe = REPO / 'install' / 'apf_bringup' / 'lib' / 'apf_bringup' / 'mission_monitor'
        monitor = start([str(monitor_exe), '--ros-args', '-p', f'world_file:={world}',
                         '-p', f'output_dir:={out}', '-p', f'timeout_s:={ns.timeout}'],
                        'monitor.log')
        deadline = t0 + ns.timeout + 30.0
        while monitor.poll() is None and time.monotonic() < deadline:
            if launch.poll() is not None:
                print(f'demo: the launch ended early (status {launch.returncode}); see '
                      f'{out / "launch.log"}:\n'
                      + (out / 'launch.log').read_text(errors='replace')[-3000:])
                break
            time.sleep(0.1)
        if monitor.poll() is None:
            print('demo: mission_monitor did not finish; stopping')
        stop(monitor)
        status = monitor.returncode if monitor.returncode is not None else 1
        stop(recorder, signal.SIGINT)
        stop(launch)
    finally:
        for p in reversed(procs):
            stop(p)
        domain.release()
        shutil.rmtree(tmp, ignore_errors=True)

    summary_file = out / 'summary.json'
    if not summary_file.is_file():
        print(f'demo: FAILED, no summary (see {out}/monitor.log and launch.log)')
        return 1
    s = json.loads(summary_file.read_text())
    subprocess.run([py, '-m', 'apf_bringup.plot', str(world), str(out)], check=False, env=env)
    clearance = s['min_clearance_m']
    rows = [('outcome', s['outcome']), ('world / method', f"{s['world']} / {s['method']}"),
            ('time to goal [s]', f"{s['time_s']:.2f}"),
            ('path length [m]', f"{s['path_length_m']:.3f}"),
            ('min clearance [m]', 'n/a' if clearance is None else f'{clearance:.3f}'),
            ('final distance to target centre [m]', f"{s['final_distance_m']:.3f}"),
            ('planner states', ' -> '.join(s['states_seen'])),
            ('bag', str(out / 'bag')), ('plot', str(out / 'run.png'))]
    width = max(len(k) for k, _ in rows)
    print('\n'.join(f'  {k:<{width}}  {v}' for k, v in rows))
    ok = status == 0 and s['success']
    print(f"demo: {'SUCCESS' if ok else 'FAILED'}: {s['outcome']} "
          f"({s['planner_detail'] or s['planner_state']})")
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
