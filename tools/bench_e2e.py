"""End-to-end latency of the stack, in separate processes over DDS and the (pty) serial line.

Three measurements, all on the wall clock of this machine:

1. **frame stamp → detections** (``fake_camera_node`` → ``detector_node`` → this process): for every
   ``/apf/detections`` message, receive time minus its header stamp (= the image's stamp).
2. **detections → serial frame** (this process → ``planner_node`` → ``driver_node`` → ``mock_mcu``):
   this process publishes the target's detection at ``(1.5, +0.1)`` m in base_link (15 Hz, stamped
   at publication) with a constant ``/odom``, waits until the SET_RATES frames the mock MCU receives
   are constant, then moves the target to ``(1.5, -0.1)`` m. The latency of one trial is the mock's
   receive time of the first SET_RATES whose rates differ from the settled ones, minus the stamp of
   the first moved detection: it contains DDS, the planner's timer phase and tick, the driver's
   timer phase, pyserial, the pty and the modelled 115200-baud wire time.

3. **frame stamp → serial frame** (the whole chain, ``fake_camera_node`` → ``detector_node`` →
   ``planner_node`` → ``driver_node`` → ``mock_mcu``): as 2., but the target moves in the camera's
   world (its ``world_file`` parameter switches between two worlds); the start is the stamp of the
   first detection that shows the moved target, i.e. the stamp of the image it came from.

The driver's own odom is remapped away (``/bench/driver_odom``) so the robot's pose, and hence the
settled command, stays constant between trials.

Stage breakdowns (``--stages``, printed as a second table):

* of 1.: a second run in which this process also subscribes ``/camera/image_raw`` (sensor QoS):
  image stamp → image received here (the fake camera stamps with ``now()`` before it renders when
  no odom is published, so this is render + serialisation + DDS transport of the 0.9 MB image +
  deserialisation), plus the nodes' own means from ``/diagnostics`` (``render_ms_mean`` of the fake
  camera; ``ms_per_frame`` of the detector = its whole image callback: conversion, detection,
  publishing). The probe is an extra subscriber of the image, so that run's total is shown too.
* of 2. and 3.: this process also subscribes ``cmd_vel``; per trial, detection stamp → the first
  changed ``cmd_vel`` received here (the planner hop), and that receive time → the SET_RATES at
  the MCU (the driver hop: the driver receives the same message in parallel, so this is its
  callback, pyserial, the pty and the 1.9 ms of wire time).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
import ros_domain
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from apf_msgs.msg import DetectedObject, Detections

REPO = Path(__file__).resolve().parents[1]
INSTALL = REPO / 'install'


@dataclass(frozen=True)
class Stats:
    """Percentiles of one latency [ms]."""

    n: int
    p50_ms: float
    p99_ms: float
    max_ms: float


def stats(xs_s: list[float]) -> Stats:
    """p50/p99/max of latencies given in seconds, in milliseconds."""
    if not xs_s:
        return Stats(0, float('nan'), float('nan'), float('nan'))
    s = sorted(x * 1e3 for x in xs_s)
    return Stats(len(s), statistics.median(s), s[min(len(s) - 1, round(0.99 * (len(s) - 1)))],
                 s[-1])


def _exe(pkg: str, name: str) -> str:
    return str(INSTALL / pkg / 'lib' / pkg / name)


def _cfg(pkg: str, name: str) -> str:
    return str(INSTALL / pkg / 'share' / pkg / 'config' / name)


class Procs:
    """Background processes of one measurement, stopped with SIGTERM (then SIGKILL)."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env, self.log_dir = env, log_dir
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self, cmd: list[str], name: str) -> subprocess.Popen[bytes]:
        """Start ``cmd`` with output to ``<log_dir>/<name>.log``."""
        with (self.log_dir / f'{name}.log').open('wb') as f:
            p = subprocess.Popen(cmd, env=self.env, stdout=f, stderr=subprocess.STDOUT,
                                 start_new_session=True)
        self.procs.append(p)
        return p

    def stop(self) -> None:
        """Stop every process, newest first."""
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def _cpu_s(pid: int) -> float:
    """CPU time [s] (user + system) a running process used so far (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


@dataclass
class ViewRun:
    """``--view``: view_node with one Foxglove client (every channel) and one open page."""

    node: subprocess.Popen[bytes]
    load: subprocess.Popen[bytes]
    log_dir: Path
    t0: float

    @classmethod
    def start(cls, procs: Procs, log_dir: Path, watchers: bool = True) -> ViewRun:
        """Start view_node and (``watchers``) tools/view_load.py on free ports."""
        fox, page = _free_port(), _free_port()
        node = procs.start([_exe('apf_view', 'view_node'), '--ros-args', '--params-file',
                            _cfg('apf_view', 'view.yaml'), '-p', f'foxglove_port:={fox}',
                            '-p', f'page_port:={page}',
                            # the detector's debug image is off here: the page shows the camera
                            '-p', 'page_image_topic:=camera/image_raw'], 'view_node')
        load = procs.start([sys.executable, str(REPO / 'tools' / 'view_load.py'),
                            '--foxglove-port', str(fox), '--page-port', str(page),
                            '--foxglove', str(int(watchers)), '--pages', str(int(watchers))],
                           'view_load')
        return cls(node, load, log_dir, time.monotonic())

    def cpu(self) -> dict[str, float]:
        """CPU use of view_node and of the watchers so far [% of one core]."""
        wall = max(1e-3, time.monotonic() - self.t0)
        out = {}
        for name, p in (('view_node_cpu_pct', self.node), ('watchers_cpu_pct', self.load)):
            try:
                out[name] = round(100.0 * _cpu_s(p.pid) / wall, 1)
            except (OSError, IndexError, ValueError):
                out[name] = float('nan')
        return out

    def traffic(self) -> dict[str, float]:
        """What the watchers received per second (their JSON line, after they stopped)."""
        for line in (self.log_dir / 'view_load.log').read_text().splitlines()[::-1]:
            if line.startswith('{'):
                return dict(json.loads(line))
        return {}


@dataclass
class CameraRun:
    """Measurement 1: detection latencies [s]; with the image probe also the stages."""

    detections_s: list[float]
    image_s: list[float]                  # stamp → image received here (probe only)
    diag_ms: dict[str, float]             # last render_ms_mean / ms_per_frame from /diagnostics
    view: dict[str, float] = field(default_factory=dict)   # --view: CPU and traffic


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def camera_to_detections(env: dict[str, str], log_dir: Path, seconds: float,
                         image_probe: bool = False, view: str = 'off') -> CameraRun:
    """Latencies [s] from image stamp to detections received, fake camera + detector running.

    ``image_probe``: also subscribe the image (stamp → image received here) and read the nodes'
    render and detection times from ``/diagnostics``. ``view``: ``off``, ``idle`` (view_node
    runs, nobody watches) or ``watched`` (view_node and tools/view_load.py).
    """
    world = INSTALL / 'apf_common' / 'share' / 'apf_common' / 'worlds' / 'fig4.yaml'
    log_dir = log_dir / ('detector_probe' if image_probe else f'detector_view_{view}'
                         if view != 'off' else 'detector')
    log_dir.mkdir()
    procs = Procs(env, log_dir)
    view_run: ViewRun | None = None
    view_stats: dict[str, float] = {}
    lat: list[float] = []
    img_lat: list[float] = []
    diag: dict[str, float] = {}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('bench_detections', context=ctx)
    try:
        procs.start([_exe('apf_vision', 'fake_camera_node'), '--ros-args', '--params-file',
                     _cfg('apf_vision', 'fake_camera.yaml'), '-p', f'world_file:={world}'],
                    'fake_camera')
        procs.start([_exe('apf_vision', 'detector_node'), '--ros-args', '--params-file',
                     _cfg('apf_vision', 'detector.yaml'), '-p', 'publish_debug_image:=false'],
                    'detector')
        if view != 'off':
            view_run = ViewRun.start(procs, log_dir, watchers=view == 'watched')

        def on_det(msg: Detections) -> None:
            now = time.time()
            st = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            lat.append(now - st)

        node.create_subscription(Detections, 'apf/detections', on_det, 10)
        if image_probe:
            def on_image(msg: Image) -> None:
                img_lat.append(time.time() - _stamp(msg))

            def on_diag(msg: DiagnosticArray) -> None:
                for st in msg.status:
                    for kv in st.values:
                        if kv.key in ('render_ms_mean', 'ms_per_frame'):
                            diag[kv.key] = float(kv.value)

            node.create_subscription(Image, 'camera/image_raw', on_image, qos_profile_sensor_data)
            node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 30.0
        while not lat and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        lat.clear()                      # the first frames include discovery and warm-up
        img_lat.clear()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
        if view_run is not None:
            view_stats = view_run.cpu()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        procs.stop()
    if view_run is not None:
        view_stats.update(view_run.traffic())
    return CameraRun(lat, img_lat, diag, view_stats)


WORLD_TEMPLATE = '''arena: {{x_min: -1.0, x_max: 3.0, y_min: -2.0, y_max: 2.0}}
start: [0.0, 0.0, 0.0]
target: [1.5, {y}, 0.10, 0.30]
obstacles: []
'''


@dataclass
class SerialRun:
    """Measurements 2 and 3, per trial [s]: total, and split at the cmd_vel seen here."""

    total_s: list[float]
    planner_s: list[float]    # moved stamp → first changed cmd_vel received here
    driver_s: list[float]     # that receive → SET_RATES at the MCU
    tick_p50_ms: list[float] = field(default_factory=list)  # planner's /diagnostics, each 1 s
    tick_max_ms: list[float] = field(default_factory=list)
    view: dict[str, float] = field(default_factory=dict)     # --view: CPU and traffic


def detections_to_serial(env: dict[str, str], log_dir: Path, trials: int, settle_s: float, *,
                         rates: tuple[float, float] | None = None,
                         camera: bool = False, view: str = 'off') -> SerialRun:
    """Latencies [s] from a moved target's stamp to the first changed SET_RATES frame.

    ``camera=False``: this process publishes the detections. ``camera=True``: ``fake_camera_node``
    and ``detector_node`` run and the target moves by switching the camera's ``world_file``
    parameter; the stamp is the one of the first detection (= image stamp) that shows it moved.
    """
    log_dir = log_dir / (('camera' if camera else 'synthetic')
                         + (f'_view_{view}' if view != 'off' else ''))
    log_dir.mkdir()
    view_run: ViewRun | None = None
    frames = log_dir / 'set_rates.jsonl'
    link = log_dir / 'mcu'
    procs = Procs(env, log_dir)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('bench_e2e', context=ctx)
    out = SerialRun([], [], [])
    cmds: list[tuple[float, tuple[float, float, float]]] = []  # (receive time, command)
    try:
        procs.start([_exe('apf_base_driver', 'mock_mcu'), '--link', str(link),
                     '--log-frames', str(frames)], 'mock_mcu')
        sim_yaml = str(INSTALL / 'apf_bringup' / 'share' / 'apf_bringup' / 'config' / 'sim.yaml')
        planner_rate = ['-p', f'rate_hz:={rates[0]}'] if rates else []
        driver_rate = ['-p', f'send_rate_hz:={rates[1]}'] if rates else []
        procs.start([_exe('apf_planner_ros', 'planner_node'), '--ros-args', '--params-file',
                     _cfg('apf_planner_ros', 'planner.yaml'), '--params-file', sim_yaml,
                     *planner_rate], 'planner')
        procs.start([_exe('apf_base_driver', 'driver_node'), '--ros-args', '--params-file',
                     _cfg('apf_base_driver', 'driver.yaml'), '--params-file', sim_yaml,
                     '-p', f'port:={link}', '-r', 'odom:=/bench/driver_odom', *driver_rate],
                    'driver')
        det_pub = node.create_publisher(Detections, 'apf/detections', 5)
        odom_pub = node.create_publisher(Odometry, 'odom', 10)
        target_y = [0.1]
        lock = threading.Lock()
        first_moved_stamp: list[float | None] = [None]
        worlds = {}
        if camera:
            for y in (0.1, -0.1):
                worlds[y] = log_dir / f'world_{y:+.1f}.yaml'
                worlds[y].write_text(WORLD_TEMPLATE.format(y=y))
            procs.start([_exe('apf_vision', 'fake_camera_node'), '--ros-args', '--params-file',
                         _cfg('apf_vision', 'fake_camera.yaml'), '-p',
                         f'world_file:={worlds[0.1]}'], 'fake_camera')
            procs.start([_exe('apf_vision', 'detector_node'), '--ros-args', '--params-file',
                         _cfg('apf_vision', 'detector.yaml'), '-p', 'publish_debug_image:=false'],
                        'detector')
            set_params = node.create_client(SetParameters, '/fake_camera_node/set_parameters')

            def on_det(msg: Detections) -> None:
                with lock:
                    if target_y[0] > 0.0 or first_moved_stamp[0] is not None:
                        return
                    if any(o.kind == DetectedObject.TARGET and o.position.y < -0.03
                           for o in msg.objects):
                        first_moved_stamp[0] = (msg.header.stamp.sec
                                                + msg.header.stamp.nanosec * 1e-9)

            node.create_subscription(Detections, 'apf/detections', on_det, 10)
        if view != 'off':
            view_run = ViewRun.start(procs, log_dir, watchers=view == 'watched')

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                kv = {k.key: k.value for k in st.values}
                if st.name.startswith('planner_node') and 'tick_ms_p50' in kv:
                    try:
                        out.tick_p50_ms.append(float(kv['tick_ms_p50']))
                        out.tick_max_ms.append(float(kv['tick_ms_max']))
                    except ValueError:
                        pass   # 'nan' before the first tick

        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)

        def move_target(y: float) -> None:
            with lock:
                first_moved_stamp[0] = None
                target_y[0] = y
            if camera:
                req = SetParameters.Request()
                req.parameters = [Parameter('world_file', value=str(worlds[y])).to_parameter_msg()]
                set_params.call_async(req)

        def publish_detection() -> None:
            now = time.time()
            msg = Detections()
            msg.header.frame_id = 'base_link'
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(now), int((now % 1.0) * 1e9)
            obj = DetectedObject()
            obj.kind = DetectedObject.TARGET
            with lock:
                obj.position.x, obj.position.y = 1.5, target_y[0]
                if first_moved_stamp[0] is None and target_y[0] < 0.0:
                    first_moved_stamp[0] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            obj.radius, obj.confidence = 0.1, 1.0
            msg.objects.append(obj)
            det_pub.publish(msg)

        def publish_odom() -> None:
            now = time.time()
            o = Odometry()
            o.header.frame_id, o.child_frame_id = 'odom', 'base_link'
            o.header.stamp.sec, o.header.stamp.nanosec = int(now), int((now % 1.0) * 1e9)
            o.pose.pose.orientation.w = 1.0
            odom_pub.publish(o)

        def on_cmd(msg: Twist) -> None:
            now = time.time()
            with lock:
                cmds.append((now, (msg.linear.x, msg.linear.y, msg.angular.z)))

        node.create_subscription(Twist, 'cmd_vel', on_cmd, 10)

        def split(stamp: float, t_frame: float) -> None:
            """Planner / driver hops of one trial, at the first changed cmd_vel after stamp."""
            with lock:
                before = [c for t, c in cmds if t <= stamp]
                after = [(t, c) for t, c in cmds if stamp < t <= t_frame]
            if not before:
                return
            for t, c in after:
                if max(abs(a - b) for a, b in zip(c, before[-1], strict=True)) > 1e-3:
                    out.planner_s.append(t - stamp)
                    out.driver_s.append(t_frame - t)
                    return

        if not camera:
            node.create_timer(1.0 / 15.0, publish_detection)
        node.create_timer(0.02, publish_odom)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        spin = threading.Thread(target=ex.spin, daemon=True)
        spin.start()

        def read_frames() -> list[dict[str, Any]]:
            if not frames.is_file():
                return []
            rows = []
            for line in frames.read_text().splitlines():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError:
                    pass
            return rows

        def settled(after_t: float) -> list[int] | None:
            """The rates once the last 10 frames after ``after_t`` are identical and non-zero."""
            rows = [r for r in read_frames() if float(r['t']) > after_t]
            last = [r['rates'] for r in rows[-10:]]
            if len(last) == 10 and all(x == last[0] for x in last) and any(last[0]):
                return list(last[0])
            return None

        t_phase = time.time()
        deadline = time.monotonic() + 30.0      # discovery, HELLO, ramp-up
        for _ in range(trials):
            base = None
            while base is None and time.monotonic() < deadline:
                time.sleep(0.05)
                base = settled(t_phase)
            if base is None:
                break
            move_target(-0.1)
            got = None
            end = time.monotonic() + 2.0
            while got is None and time.monotonic() < end:
                time.sleep(0.02)
                stamp = first_moved_stamp[0]
                if stamp is None:
                    continue
                for r in read_frames():
                    if float(r['t']) > stamp and any(
                            abs(a - b) > 20 for a, b in zip(r['rates'], base, strict=True)):
                        got = float(r['t']) - stamp
                        split(stamp, float(r['t']))
                        break
            if got is not None:
                out.total_s.append(got)
            # Back to +0.1 (not measured: its first detection has no marker), then settle.
            time.sleep(settle_s / 2)
            move_target(0.1)
            t_phase = time.time() + settle_s / 2
            deadline = time.monotonic() + settle_s + 5.0
        ex.shutdown()
        if view_run is not None:
            out.view = view_run.cpu()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        procs.stop()
    if view_run is not None:
        out.view.update(view_run.traffic())
    return out


def _ticks(run: SerialRun) -> dict[str, float]:
    """The planner's own tick time [ms]: median of its 1-s p50s, largest max, samples."""
    if not run.tick_p50_ms:
        return {'p50': float('nan'), 'max': float('nan'), 'n': 0}
    return {'p50': statistics.median(run.tick_p50_ms), 'max': max(run.tick_max_ms),
            'n': len(run.tick_p50_ms)}


def main() -> int:
    """Print the two latencies as a markdown table (and JSON with ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument('--trials', type=int, default=30)
    ap.add_argument('--settle', type=float, default=1.2, help='seconds per trial (default 1.2)')
    ap.add_argument('--camera-s', type=float, default=8.0)
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--rates', type=float, nargs=2, metavar=('PLANNER_HZ', 'DRIVER_HZ'),
                    help='override planner rate_hz and driver send_rate_hz (default: configs)')
    ap.add_argument('--no-camera', action='store_true', help='skip measurements 1 and 3')
    ap.add_argument('--no-synthetic', action='store_true',
                    help='skip measurement 2 (detections published by this process)')
    ap.add_argument('--view', action='store_true',
                    help='also run view_node, watched by one Foxglove client (every channel) '
                    'and one open page (tools/view_load.py)')
    ap.add_argument('--view-idle', action='store_true',
                    help='view_node runs but nobody watches it')
    ap.add_argument('--stages', action='store_true',
                    help='also print the stage breakdown (one more camera run with an image probe)')
    ns = ap.parse_args()
    view = 'idle' if ns.view_idle else 'watched' if ns.view else 'off'
    domain = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain.domain_id), PYTHONUNBUFFERED='1',
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    try:
        with tempfile.TemporaryDirectory(prefix='apf-bench-') as tmp:
            tmp_dir = Path(tmp)
            empty_cam = CameraRun([], [], {})
            empty_ser = SerialRun([], [], [])
            cam_run = empty_cam if ns.no_camera else camera_to_detections(
                env, tmp_dir, ns.camera_s, view=view)
            probe = camera_to_detections(env, tmp_dir, ns.camera_s, image_probe=True) \
                if ns.stages and not ns.no_camera else empty_cam
            rates = (ns.rates[0], ns.rates[1]) if ns.rates else None
            ser_run = empty_ser if ns.no_synthetic else detections_to_serial(
                env, tmp_dir, ns.trials, ns.settle, rates=rates)
            full_run = empty_ser if ns.no_camera else detections_to_serial(
                env, tmp_dir, ns.trials, ns.settle, rates=rates, camera=True, view=view)
    finally:
        domain.release()
    cam, ser, full = stats(cam_run.detections_s), stats(ser_run.total_s), stats(full_run.total_s)
    stages = {
        'probe: frame stamp → /camera/image_raw received (render + image over DDS)':
            stats(probe.image_s),
        'probe: frame stamp → /apf/detections received (with the probe subscribed)':
            stats(probe.detections_s),
        'detection stamp → changed cmd_vel received (planner hop)': stats(ser_run.planner_s),
        'cmd_vel received → SET_RATES at the MCU (driver hop)': stats(ser_run.driver_s),
        'whole chain: frame stamp → changed cmd_vel received': stats(full_run.planner_s),
        'whole chain: cmd_vel received → SET_RATES at the MCU': stats(full_run.driver_s),
    }
    if ns.json:
        print(json.dumps({'camera_to_detections': cam.__dict__,
                          'detections_to_serial': ser.__dict__,
                          'frame_to_serial': full.__dict__,
                          'stages': {k: v.__dict__ for k, v in stages.items()},
                          'node_means_ms': probe.diag_ms,
                          'planner_tick_ms': _ticks(full_run if full_run.tick_p50_ms
                                                    else ser_run),
                          'view': {'camera': cam_run.view, 'chain': full_run.view}
                          if view != 'off' else None}))
        return 0
    print('| latency | n | p50 [ms] | p99 [ms] | max [ms] |\n|---|---|---|---|---|')
    for name, s in (('frame stamp → /apf/detections received', cam),
                    ('detection stamp → SET_RATES at the MCU', ser),
                    ('frame stamp → SET_RATES at the MCU (whole chain)', full)):
        print(f'| {name} | {s.n} | {s.p50_ms:.1f} | {s.p99_ms:.1f} | {s.max_ms:.1f} |')
    print('\n| stage | n | p50 [ms] | p99 [ms] | max [ms] |\n|---|---|---|---|---|')
    for name, s in stages.items():
        if s.n:
            print(f'| {name} | {s.n} | {s.p50_ms:.1f} | {s.p99_ms:.1f} | {s.max_ms:.1f} |')
    for key, label in (('render_ms_mean', 'fake camera render, mean of the node'),
                       ('ms_per_frame', 'detector image callback, mean of the node')):
        if key in probe.diag_ms:
            print(f'| {label} | | {probe.diag_ms[key]:.2f} | | |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
