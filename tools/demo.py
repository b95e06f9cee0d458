"""The simulated mission of ``make demo``: launch ``sim``, record it, judge it, draw it.

    tools/demo.sh                         # WORLD=fig10 METHOD=robust by default
    make demo WORLD=fig9 METHOD=sun       # a world name (apf_common/worlds) or a world file path
    make demo VIEW=1                      # watch it: live page :8080, Foxglove WebSocket :8765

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
import socket
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import ros_domain
from apf_common.processes import Managed, ProcessGroup, WaitTimeoutError
from apf_common.world import load_world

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


MONITOR = REPO / 'install' / 'apf_bringup' / 'lib' / 'apf_bringup' / 'mission_monitor'


@dataclass
class Mission:
    """One started simulated mission: the launch, the monitor and (optionally) the recorder."""

    launch: Managed
    monitor: Managed
    recorder: Managed | None


def start_mission(group: ProcessGroup, world: Path, method: str, out: Path, link_dir: Path, *,
                  timeout_s: float, record: Sequence[str] = (), container: bool = False,
                  launch_args: Sequence[str] = ()) -> Mission:
    """Start the recorder (``record`` topics, if any), ``sim.launch.yaml`` and the monitor.

    ``launch_args``: more ``name:=value`` arguments of the launch (e.g. ``view:=true``).
    """
    recorder = None
    if record:
        recorder = group.start([sys.executable, '-m', 'apf_bag', 'record', '-o', str(out / 'bag'),
                                '-s', 'mcap', '-t', *record], 'record')
    launch = group.start_launch(['sim', f'world:={world}', f'method:={method}',
                                 f'mcu_link:={link_dir / "mcu"}',
                                 f'container:={str(container).lower()}', *launch_args])
    # A moving world (issue 17): its clock starts once the camera renders, and the monitor gets
    # the same origin (docs/CONTRACTS.md), so the objects wait at rest while the stack comes up.
    world_start = start_world_clock(group) if not load_world(world).is_static else 0.0
    monitor = group.start([str(MONITOR), '--ros-args', '-p', f'world_file:={world}',
                           '-p', f'output_dir:={out}', '-p', f'timeout_s:={timeout_s}',
                           '-p', f'world_start_s:={world_start:.6f}'], 'monitor')
    return Mission(launch, monitor, recorder)


def start_world_clock(group: ProcessGroup, timeout_s: float = 60.0) -> float:
    """Set the fake camera's ``world_start_s`` to now once it renders; returns the value [s].

    0 when it could not be set: then each node takes its first /odom stamp.
    """
    setter = group.start([sys.executable, str(REPO / 'tools' / 'set_world_start.py'), '0.0',
                          str(timeout_s)], 'set_world_start')
    try:
        group.wait_for(lambda: not setter.alive(), timeout_s + 5.0, 'the world clock', poll_s=0.1)
    except WaitTimeoutError:
        return 0.0
    for line in reversed(setter.output().splitlines()):
        if line.startswith('{'):
            value = json.loads(line)
            return float(value['world_start_s']) if value.get('ok') else 0.0
    return 0.0


def wait_mission(group: ProcessGroup, mission: Mission, bound_s: float) -> str | None:
    """Wait until the monitor ends the mission; a reason when it did not (None: it did)."""
    try:
        group.wait_for(lambda: not mission.monitor.alive() or not mission.launch.alive(),
                       bound_s, 'the mission to end', poll_s=0.1)
    except WaitTimeoutError:
        return 'mission_monitor did not finish'
    if mission.monitor.alive():
        return (f'the launch ended early (status {mission.launch.returncode}):\n'
                f'{mission.launch.output()[-3000:]}')
    return None


def print_view_addresses(address: str, page_port: int, foxglove_port: int, token: str) -> None:
    """Where to watch the mission (view_node prints the same once it is up)."""
    host = socket.gethostname() if address in ('0.0.0.0', '::') else address
    query = f'?token={token}' if token else ''
    print(f'demo: live page        http://{host}:{page_port}/{query}')
    print(f'demo: Foxglove         ws://{host}:{foxglove_port}  (Foxglove app: Open connection → '
          'Foxglove WebSocket; layout: install/apf_view/share/apf_view/foxglove/'
          'apf_view_layout.json)')


def hold_view() -> None:
    """Keep the stack (and the view) up after the mission until Enter or Ctrl-C."""
    print('demo: the mission is over; the view stays up: press Enter to stop', flush=True)
    try:
        input()
    except (EOFError, KeyboardInterrupt):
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
    ap.add_argument('--container', action='store_true',
                    help='detector, planner and driver in one process (container:=true)')
    ap.add_argument('--view', action='store_true',
                    default=os.environ.get('VIEW', '').lower() in ('1', 'true', 'yes'),
                    help='also start the live view (Foxglove WebSocket + page; make demo VIEW=1)')
    ap.add_argument('--view-address', default=os.environ.get('VIEW_ADDRESS') or '127.0.0.1',
                    help='address the view binds to (0.0.0.0: the network; then give a token)')
    ap.add_argument('--view-token', default=os.environ.get('VIEW_TOKEN') or '',
                    help="token the page's buttons need")
    ap.add_argument('--view-port', type=int, default=8080)
    ap.add_argument('--foxglove-port', type=int, default=8765)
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
    print(f'demo: world {world.stem} ({world}), method {ns.method}, domain {domain.domain_id}')
    print(f'demo: logs and results in {out}')
    status = 1
    try:
        with ProcessGroup(env, out) as group:
            topics = [t for t in RECORDED if not (ns.no_images and t == '/camera/image_raw')]
            view_args = [f'view:={str(ns.view).lower()}', f'view_address:={ns.view_address}',
                         f'view_token:={ns.view_token}', f'view_port:={ns.view_port}',
                         f'foxglove_port:={ns.foxglove_port}'] if ns.view else []
            mission = start_mission(group, world, ns.method, out, tmp, timeout_s=ns.timeout,
                                    record=topics, container=ns.container, launch_args=view_args)
            if ns.view:
                print_view_addresses(ns.view_address, ns.view_port, ns.foxglove_port,
                                     ns.view_token)
            problem = wait_mission(group, mission, ns.timeout + 30.0)
            if problem:
                print(f'demo: {problem}')
            if ns.view and sys.stdin.isatty():
                hold_view()
            status = group.stop(mission.monitor)
            if mission.recorder is not None:
                group.stop(mission.recorder, signal.SIGINT, timeout_s=8.0)
            group.stop(mission.launch, timeout_s=8.0)
    finally:
        domain.release()
        shutil.rmtree(tmp, ignore_errors=True)

    summary_file = out / 'summary.json'
    if not summary_file.is_file():
        print(f'demo: FAILED, no summary (see {out}/monitor.log and launch.log)')
        return 1
    s = json.loads(summary_file.read_text())
    subprocess.run([sys.executable, '-m', 'apf_bringup.plot', str(world), str(out)], check=False,
                   env=env)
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
