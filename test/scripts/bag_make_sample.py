"""Make the sample bag: a closed-loop simulated run recorded with ``apf_bag record``.

    source env.sh && python test/scripts/bag_make_sample.py src/apf_bag/test/data/sample_run

fake_camera_node renders the world (``--world``, default apf_bringup's fig4.yaml) at a small size
from the pose on /odom; detector_node and planner_node (method ``--method``) run with their
defaults; bag_kinematic_base.py integrates /cmd_vel into /odom. The recorder writes
/camera/image_raw, /camera/camera_info, /odom (the replay inputs) and /apf/detections, /cmd_vel,
/apf/status (the outputs the regression test compares) into a zstd-compressed MCAP bag, for
``--duration`` seconds after the first detection, or until the planner reports REACHED. The
processes run under the stack's harness (:mod:`apf_common.processes`), logging to ``--logs``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from apf_common.processes import ProcessGroup

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / 'tools'))

import ros_domain  # noqa: E402

INSTALL = REPO / 'install'
TOPICS = ['/camera/image_raw', '/camera/camera_info', '/odom', '/apf/detections', '/cmd_vel',
          '/apf/status']
# Frames stamped when their render starts (render_ahead_max_s 0): the replay runs on a 100 Hz
# /clock, and frames published at their stamp (rendered ahead) arrived 'at' a clock tick before
# it, which made replayed commands differ from the recorded ones (84-89 % within tolerance).
CAMERA = {'width': 320, 'height': 240, 'fps': 10.0, 'render_ahead_max_s': 0.0}
STOP_S = 10.0  # bound between SIGTERM and SIGKILL [s]


def node_cmd(pkg: str, exe: str, params: dict[str, object]) -> list[str]:
    cmd = [str(INSTALL / pkg / 'lib' / pkg / exe), '--ros-args']
    for k, v in params.items():
        cmd += ['-p', f'{k}:={v}']
    return cmd


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('out', type=Path)
    ap.add_argument('--world', type=Path,
                    default=INSTALL / 'apf_common' / 'share' / 'apf_common' / 'worlds'
                    / 'fig4.yaml')
    ap.add_argument('--method', default='robust')
    ap.add_argument('--duration', type=float, default=25.0, help='[s] after the first detection')
    ap.add_argument('--logs', type=Path, default=Path(tempfile.gettempdir()) / 'apf_sample_logs')
    ns = ap.parse_args()
    reservation = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(reservation.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    group = ProcessGroup(env, ns.logs)  # <logs>/<name>.log

    def start(name: str, cmd: list[str]) -> None:
        group.start(cmd, name)

    def log(name: str) -> str:
        return group.get(name).output()

    def stop(name: str) -> int:
        return group.stop(group.get(name), timeout_s=STOP_S)

    try:
        start('recorder', [sys.executable, '-m', 'apf_bag', 'record', '-o',
                           str(ns.out), '--storage-preset-profile', 'zstd_fast', *TOPICS])
        start('base', [sys.executable, str(REPO / 'test' / 'scripts' / 'bag_kinematic_base.py')])
        start('detector', node_cmd('apf_vision', 'detector_node', {}))
        start('planner', node_cmd('apf_planner_ros', 'planner_node', {'method': ns.method}))
        # The camera last: its first frame is then seen by detector, planner and recorder.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and log('recorder').count('recording /') < 4:
            time.sleep(0.1)
        start('camera', node_cmd('apf_vision', 'fake_camera_node',
                                 {'world_file': ns.world, **CAMERA}))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and 'recording /apf/detections' not in log('recorder'):
            time.sleep(0.1)
        end = time.monotonic() + ns.duration
        while time.monotonic() < end and 'state REACHED' not in log('planner'):
            time.sleep(0.1)
        reached = 'state REACHED' in log('planner')
        if reached:  # keep the stop (zero command, REACHED status) in the bag
            time.sleep(1.0)
        rc = stop('recorder')
    finally:
        group.stop_all(timeout_s=STOP_S)
        reservation.release()
    (ns.out / 'README.md').write_text(
        '# Sample run (made by test/scripts/bag_make_sample.py)\n\n'
        f'World `{ns.world.name}`, method `{ns.method}`, camera {CAMERA["width"]}x'
        f'{CAMERA["height"]} at {CAMERA["fps"]} fps, detector and planner defaults, kinematic '
        f'base (test/scripts/bag_kinematic_base.py). Planner reached the target: {reached}.\n'
        'Inputs for replay: /camera/image_raw, /camera/camera_info, /odom. Recorded outputs: '
        '/apf/detections, /cmd_vel, /apf/status.\n')
    (ns.out / 'sample.json').write_text(json.dumps(
        {'world': ns.world.name, 'method': ns.method, 'camera': CAMERA, 'reached': reached},
        indent=1) + '\n')
    print(log('recorder').strip().splitlines()[-1])
    return rc


if __name__ == '__main__':
    sys.exit(main())
