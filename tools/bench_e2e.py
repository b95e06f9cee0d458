"""End-to-end latency of the stack over DDS and the (pty) serial line, started from sim.launch.yaml.

Every measurement starts the stack the way a user does (``python -m apf_bringup.launch sim ...``
through :mod:`apf_common.processes`), so the node command lines are the launch file's; the
benchmark only sets launch arguments: ``camera:=false`` (it publishes the detections itself),
``driver_odom:=/bench/driver_odom`` (the driver's odometry moved away, so that this process's
constant ``/odom`` holds the robot's pose and hence the settled command), ``container:=true``
with ``--container`` (detector, planner and driver in one process). All times are on this
machine's wall clock.

1. **frame stamp → detections** (fake camera → detector → here): receive time minus the header
   stamp (= the image's stamp) of every ``/apf/detections`` during measurement 3.
2. **detections → serial frame** (here → planner → driver → mock MCU): this process publishes the
   target's detection at ``(1.5, +0.1)`` m in base_link at 15 Hz, stamped at publication, waits
   until the SET_RATES frames the mock MCU receives are constant, then moves the target to
   ``(1.5, -0.1)`` m. One trial's latency: the mock's receive time of the first SET_RATES whose
   rates differ from the settled ones, minus the stamp of the first moved detection (DDS, the
   planner's tick, the driver, pyserial, the pty and the modelled wire time at the protocol's
   500000 baud).
3. **frame stamp → serial frame** (the whole chain): as 2., but the target moves in the camera's
   world (the fake camera's ``world_file`` parameter switches between two worlds); the start is
   the stamp of the first detection that shows the moved target = the stamp of its image.

Stage breakdowns (``--stages``): a run with an image probe (this process also subscribes
``/camera/image_raw``: image stamp → image received here, i.e. render + transport of the 0.9 MB
image), the nodes' own means from ``/diagnostics`` (``render_ms_mean`` of the fake camera,
``ms_per_frame`` of the detector), and for 2. and 3. the split at the first changed ``cmd_vel``
received here (planner hop; then driver hop = its callback, pyserial, pty, 0.44 ms of wire).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
import ros_domain
import yaml
from apf_common.processes import ProcessGroup
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from apf_base_driver import kinematics as kin
from apf_base_driver.config import kinematics_from_params, load_ros_params
from apf_common import yamlio
from apf_msgs.msg import DetectedObject, Detections

REPO = Path(__file__).resolve().parents[1]
SIM_YAML = REPO / 'install' / 'apf_bringup' / 'share' / 'apf_bringup' / 'config' / 'sim.yaml'
DRIVER_YAML = REPO / 'install' / 'apf_base_driver' / 'share' / 'apf_base_driver' / 'config' / \
    'driver.yaml'
WORLD_TEMPLATE = '''arena: {{x_min: -1.0, x_max: 3.0, y_min: -2.0, y_max: 2.0}}
start: [0.0, 0.0, 0.0]
target: [1.5, {y}, 0.10, 0.30]
obstacles: []
'''
TARGET_Y = (0.1, -0.1)  # settled, moved [m]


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


def stamp_s(msg: Any) -> float:
    """A message's header stamp [s]."""
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def set_stamp(msg: Any, t: float) -> None:
    """Stamp ``msg`` with wall time ``t`` [s]."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1.0) * 1e9)


# --- the stack ------------------------------------------------------------------------------

@dataclass
class Config:
    """One measurement's set-up."""

    camera: bool
    container: bool
    rates: tuple[float, float] | None = None  # planner rate_hz, driver send_rate_hz
    image_probe: bool = False
    # The live view: 'off', 'idle' (view_node, nobody watching) or 'watched' (view_node with one
    # Foxglove client on every channel and one open page, tools/view_load.py); its ports.
    view: str = 'off'
    view_ports: tuple[int, int] = (0, 0)   # page, Foxglove


# The robot's pose is held constant: the planner's look-before-move (translate only through floor
# it has observed) and its search turn would hold or turn it on purpose, which is behaviour, not
# latency; both are off in the benchmark (nothing else differs from sim.yaml).
BENCH_PLANNER = {'look_before_move': False, 'search_enabled': False}


def params_file(cfg: Config, directory: Path) -> Path:
    """sim.yaml, plus BENCH_PLANNER and the rate overrides of ``--rates``."""
    doc = yamlio.load(SIM_YAML)
    planner = doc.setdefault('/**/planner_node', {}).setdefault('ros__parameters', {})
    driver = doc.setdefault('/**/driver_node', {}).setdefault('ros__parameters', {})
    if cfg.rates is not None:
        planner['rate_hz'], driver['send_rate_hz'] = cfg.rates
    planner.update(BENCH_PLANNER)
    out = directory / 'bench_params.yaml'
    out.write_text(yaml.safe_dump(doc))
    return out


def launch_stack(group: ProcessGroup, cfg: Config, run_dir: Path, world: Path) -> Path:
    """Start sim.launch.yaml for one measurement; return the mock MCU's frame log."""
    frames = run_dir / 'set_rates.jsonl'
    launch = group.start_launch([
        'sim', f'world:={world}', f'mcu_link:={run_dir / "mcu"}', f'mcu_frame_log:={frames}',
        f'camera:={str(cfg.camera).lower()}', f'container:={str(cfg.container).lower()}',
        'driver_odom:=/bench/driver_odom', f'params_file:={params_file(cfg, run_dir)}',
        *view_arguments(cfg), '--sigterm-timeout', '3'])
    expected = (2 if cfg.camera else 1) + (1 if cfg.container else (3 if cfg.camera else 2)) \
        + (cfg.view != 'off')
    group.wait_for(lambda: len(ProcessGroup.launched_pids(launch)) == expected, 30.0,
                   'the benchmark stack to start')
    return frames


def view_arguments(cfg: Config) -> list[str]:
    """Launch arguments of the live view for ``cfg.view``."""
    if cfg.view == 'off':
        return []
    return ['view:=true', f'view_port:={cfg.view_ports[0]}', f'foxglove_port:={cfg.view_ports[1]}']


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def cpu_s(pid: int) -> float:
    """CPU time [s] (user + system) a running process used so far (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class ViewWatch:
    """The view during one measurement: its watchers, CPU and traffic."""

    def __init__(self, group: ProcessGroup, cfg: Config) -> None:
        launch = next(p for p in group.procs if p.name == 'launch')
        self.pid = ProcessGroup.launched_pids(launch)['view_node']
        self.load = group.start([sys.executable, str(REPO / 'tools' / 'view_load.py'),
                                 '--page-port', str(cfg.view_ports[0]),
                                 '--foxglove-port', str(cfg.view_ports[1])],
                                'view_load') if cfg.view == 'watched' else None
        self.t0, self.cpu0 = time.monotonic(), cpu_s(self.pid)
        self.load_cpu0 = cpu_s(self.load.pid) if self.load is not None else 0.0

    def finish(self, group: ProcessGroup) -> dict[str, float]:
        """CPU [% of one core] of view_node and the watchers since the start; traffic [1/s]."""
        wall = max(1e-3, time.monotonic() - self.t0)
        out = {'view_node_cpu_pct': round(100.0 * (cpu_s(self.pid) - self.cpu0) / wall, 1)}
        if self.load is not None:
            out['watchers_cpu_pct'] = round(
                100.0 * (cpu_s(self.load.pid) - self.load_cpu0) / wall, 1)
            group.stop(self.load)
            for line in reversed(self.load.output().splitlines()):
                if line.startswith('{'):
                    out.update(json.loads(line))
                    break
        return out


def read_frames(frames: Path) -> list[dict[str, Any]]:
    """Every SET_RATES the mock MCU logged: wall time ``t``, ``rates`` [steps/s]."""
    if not frames.is_file():
        return []
    rows = []
    for line in frames.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            pass  # a line being written
    return rows


def settled_rates(frames: Path, after_t: float) -> list[int] | None:
    """The rates once the last 10 frames after ``after_t`` are identical and non-zero."""
    last = [r['rates'] for r in read_frames(frames) if float(r['t']) > after_t][-10:]
    if len(last) == 10 and all(x == last[0] for x in last) and any(last[0]):
        return list(last[0])
    return None


def first_changed_frame(frames: Path, after_t: float, base: list[int]) -> float | None:
    """Receive time of the first SET_RATES after ``after_t`` whose rates are not ``base``.

    One rule for the end of a trial and for the stage split (:func:`rates_of`): the first
    reaction, whatever its size. (Before 15 Dec 19:30 the end needed a change of 20 steps/s
    and the split a ``cmd_vel`` change of 1e-3 m/s, 6.4 steps/s: a first reaction between the
    two was split off, the trial ended at a later tick, and its "driver hop" took ~67 ms.)
    """
    for r in read_frames(frames):
        if float(r['t']) > after_t and list(r['rates']) != list(base):
            return float(r['t'])
    return None


def driver_kinematics() -> kin.KinematicsParams:
    """The driver's kinematics as the launch file configures it (driver.yaml, then sim.yaml)."""
    params = load_ros_params(DRIVER_YAML)
    try:
        params.update(load_ros_params(SIM_YAML))
    except ValueError:
        pass   # sim.yaml sets nothing for the driver
    return kinematics_from_params(params)


def rates_of(kinematics: kin.KinematicsParams, cmd: tuple[float, float, float]
             ) -> tuple[int, int, int, int]:
    """The step rates the driver sends for a ``cmd_vel`` (vx, vy, wz)."""
    return kin.twist_to_step_rates(kinematics, kin.Twist2D(*cmd)).rates


# --- this process's node --------------------------------------------------------------------

@dataclass
class Observed:
    """What the bench node saw (guarded by ``lock``)."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    target_y: float = TARGET_Y[0]
    first_moved_stamp: float | None = None
    detections_s: list[float] = field(default_factory=list)
    image_s: list[float] = field(default_factory=list)
    cmds: list[tuple[float, tuple[float, float, float]]] = field(default_factory=list)
    diag_ms: dict[str, float] = field(default_factory=dict)
    planner_ms: dict[str, list[float]] = field(default_factory=dict)   # its /diagnostics, 1 Hz


class BenchNode:
    """Publishes constant odometry (and synthetic detections); watches detections and cmd_vel."""

    def __init__(self, domain_id: int, cfg: Config, worlds: dict[float, Path]) -> None:
        self.cfg, self.worlds, self.seen = cfg, worlds, Observed()
        self.kinematics = driver_kinematics()
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        node = self.node = rclpy.create_node('bench_e2e', context=self.ctx)
        self._det_pub = node.create_publisher(Detections, 'apf/detections', 5)
        self._odom_pub = node.create_publisher(Odometry, 'odom', 10)
        node.create_subscription(Twist, 'cmd_vel', self._on_cmd, 10)
        node.create_timer(0.02, self._publish_odom)
        if cfg.camera:
            node.create_subscription(Detections, 'apf/detections', self._on_detections, 10)
            self._set_params = node.create_client(SetParameters,
                                                  '/fake_camera_node/set_parameters')
        else:
            node.create_timer(1.0 / 15.0, self._publish_detection)
        if cfg.image_probe:
            node.create_subscription(Image, 'camera/image_raw', self._on_image,
                                     qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(node)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()

    def close(self) -> None:
        """Stop spinning and leave the graph."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

    def move_target(self, y: float) -> None:
        """Move the target (in the synthetic detections, or in the camera's world)."""
        with self.seen.lock:
            self.seen.first_moved_stamp = None
            self.seen.target_y = y
        if self.cfg.camera:
            req = SetParameters.Request()
            req.parameters = [Parameter('world_file', value=str(self.worlds[y])).to_parameter_msg()]
            self._set_params.call_async(req)

    def _on_detections(self, msg: Detections) -> None:
        now = time.time()
        with self.seen.lock:
            self.seen.detections_s.append(now - stamp_s(msg))
            if self.seen.target_y > 0.0 or self.seen.first_moved_stamp is not None:
                return
            if any(o.kind == DetectedObject.TARGET and o.position.y < -0.03 for o in msg.objects):
                self.seen.first_moved_stamp = stamp_s(msg)

    def _publish_detection(self) -> None:
        msg = Detections()
        msg.header.frame_id = 'base_link'
        set_stamp(msg, time.time())
        obj = DetectedObject()
        obj.kind = DetectedObject.TARGET
        with self.seen.lock:
            obj.position.x, obj.position.y = 1.5, self.seen.target_y
            if self.seen.first_moved_stamp is None and self.seen.target_y < 0.0:
                self.seen.first_moved_stamp = stamp_s(msg)
        obj.radius, obj.confidence = 0.1, 1.0
        msg.objects.append(obj)
        self._det_pub.publish(msg)

    def _publish_odom(self) -> None:
        o = Odometry()
        o.header.frame_id, o.child_frame_id = 'odom', 'base_link'
        set_stamp(o, time.time())
        o.pose.pose.orientation.w = 1.0
        self._odom_pub.publish(o)

    def _on_cmd(self, msg: Twist) -> None:
        with self.seen.lock:
            self.seen.cmds.append((time.time(), (msg.linear.x, msg.linear.y, msg.angular.z)))

    def _on_image(self, msg: Image) -> None:
        with self.seen.lock:
            self.seen.image_s.append(time.time() - stamp_s(msg))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key in ('render_ms_mean', 'ms_per_frame'):
                    with self.seen.lock:
                        self.seen.diag_ms[kv.key] = float(kv.value)
                elif kv.key in PLANNER_KEYS and st.name.startswith('planner_node'):
                    try:
                        value = float(kv.value)
                    except ValueError:
                        continue   # 'nan' before the first tick
                    with self.seen.lock:
                        self.seen.planner_ms.setdefault(kv.key, []).append(value)

    def split(self, stamp: float, t_frame: float) -> tuple[float, float] | None:
        """(planner hop, driver hop) [s] of one trial, at the first changed cmd_vel after stamp."""
        with self.seen.lock:
            before = [c for t, c in self.seen.cmds if t <= stamp]
            after = [(t, c) for t, c in self.seen.cmds if stamp < t <= t_frame]
        if not before:
            return None
        settled = rates_of(self.kinematics, before[-1])
        for t, c in after:
            if rates_of(self.kinematics, c) != settled:
                return t - stamp, t_frame - t
        return None


# The planner's own timings in its /diagnostics [ms]: its tick, and its share of the latency.
PLANNER_KEYS = ('tick_ms_p50', 'tick_ms_max', 'detection_to_cmd_ms_p50',
                'detection_to_cmd_ms_p99')

# --- one measurement ------------------------------------------------------------------------

@dataclass
class SerialRun:
    """Per trial [s]: total, and split at the cmd_vel seen here; plus the camera-side samples."""

    total_s: list[float] = field(default_factory=list)
    planner_s: list[float] = field(default_factory=list)
    driver_s: list[float] = field(default_factory=list)
    detections_s: list[float] = field(default_factory=list)
    image_s: list[float] = field(default_factory=list)
    diag_ms: dict[str, float] = field(default_factory=dict)
    planner_ms: dict[str, list[float]] = field(default_factory=dict)
    view: dict[str, float] = field(default_factory=dict)   # --view / --view-idle: ViewWatch


def wait_until(cond: Callable[[], Any], timeout_s: float, poll_s: float = 0.02) -> Any:
    """``cond()``'s first truthy value within ``timeout_s``, else None (a trial is skipped)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(poll_s)
    return None


def one_trial(bench: BenchNode, frames: Path, since: float, out: SerialRun) -> None:
    """Wait for the settled command, move the target, time the first changed SET_RATES."""
    base = wait_until(lambda: settled_rates(frames, since), 30.0, 0.05)
    if base is None:
        return
    bench.move_target(TARGET_Y[1])

    def changed() -> tuple[float, float] | None:
        stamp = bench.seen.first_moved_stamp
        t = first_changed_frame(frames, stamp, base) if stamp is not None else None
        return (stamp, t) if stamp is not None and t is not None else None

    got = wait_until(changed, 2.0)
    if got is not None:
        stamp, t_frame = got
        out.total_s.append(t_frame - stamp)
        hops = bench.split(stamp, t_frame)
        if hops is not None:
            out.planner_s.append(hops[0])
            out.driver_s.append(hops[1])


def measure(env: dict[str, str], log_dir: Path, cfg: Config, trials: int, settle_s: float, *,
            seconds: float = 0.0) -> SerialRun:
    """One launched stack: ``trials`` target moves (or ``seconds`` of detections with a probe)."""
    run_dir = log_dir / ('camera' if cfg.camera else 'synthetic') / (
        'probe' if cfg.image_probe else 'trials')
    run_dir.mkdir(parents=True)
    worlds = {}
    for y in TARGET_Y:
        worlds[y] = run_dir / f'world_{y:+.1f}.yaml'
        worlds[y].write_text(WORLD_TEMPLATE.format(y=y))
    out = SerialRun()
    with ProcessGroup(env, run_dir) as group:
        frames = launch_stack(group, cfg, run_dir, worlds[TARGET_Y[0]])
        view = ViewWatch(group, cfg) if cfg.view != 'off' else None
        bench = BenchNode(int(env['ROS_DOMAIN_ID']), cfg, worlds)
        try:
            if cfg.image_probe:
                wait_until(lambda: bench.seen.detections_s, 30.0)
                with bench.seen.lock:   # the first frames include discovery and warm-up
                    bench.seen.detections_s.clear()
                    bench.seen.image_s.clear()
                time.sleep(seconds)     # a sampling window, not a wait for a condition
            else:
                since = time.time()
                for _ in range(trials):
                    one_trial(bench, frames, since, out)
                    # Back to the settled target (not measured), then settle again.
                    time.sleep(settle_s / 2)
                    bench.move_target(TARGET_Y[0])
                    since = time.time() + settle_s / 2
        finally:
            bench.close()
        if view is not None:
            out.view = view.finish(group)
        with bench.seen.lock:
            out.detections_s = list(bench.seen.detections_s[15:])  # after warm-up
            out.image_s = list(bench.seen.image_s)
            out.diag_ms = dict(bench.seen.diag_ms)
            out.planner_ms = {k: list(v) for k, v in bench.seen.planner_ms.items()}
    return out


def report(ser: SerialRun, full: SerialRun, probe: SerialRun, as_json: bool,
           container: bool) -> None:
    """Print the tables (or one JSON object)."""
    cam, s_ser, s_full = stats(full.detections_s), stats(ser.total_s), stats(full.total_s)
    stages = {
        'probe: frame stamp → /camera/image_raw received (render + image over DDS)':
            stats(probe.image_s),
        'probe: frame stamp → /apf/detections received (with the probe subscribed)':
            stats(probe.detections_s),
        'detection stamp → changed cmd_vel received (planner hop)': stats(ser.planner_s),
        'cmd_vel received → SET_RATES at the MCU (driver hop)': stats(ser.driver_s),
        'whole chain: frame stamp → changed cmd_vel received': stats(full.planner_s),
        'whole chain: cmd_vel received → SET_RATES at the MCU': stats(full.driver_s),
    }
    if as_json:
        print(json.dumps({'mode': 'container' if container else 'separate',
                          'camera_to_detections': cam.__dict__,
                          'detections_to_serial': s_ser.__dict__,
                          'frame_to_serial': s_full.__dict__,
                          'stages': {k: v.__dict__ for k, v in stages.items()},
                          'node_means_ms': probe.diag_ms,
                          'planner_ms': {k: statistics.median(v) for k, v in (
                              full if full.planner_ms else ser).planner_ms.items() if v},
                          'view': full.view or ser.view or None}))
        return
    mode = 'one process (container:=true)' if container else 'separate processes'
    print(f'{mode}\n\n| latency | n | p50 [ms] | p99 [ms] | max [ms] |\n|---|---|---|---|---|')
    for name, s in (('frame stamp → /apf/detections received', cam),
                    ('detection stamp → SET_RATES at the MCU', s_ser),
                    ('frame stamp → SET_RATES at the MCU (whole chain)', s_full)):
        print(f'| {name} | {s.n} | {s.p50_ms:.1f} | {s.p99_ms:.1f} | {s.max_ms:.1f} |')
    print('\n| stage | n | p50 [ms] | p99 [ms] | max [ms] |\n|---|---|---|---|---|')
    for name, s in stages.items():
        if s.n:
            print(f'| {name} | {s.n} | {s.p50_ms:.1f} | {s.p99_ms:.1f} | {s.max_ms:.1f} |')
    for key, label in (('render_ms_mean', 'fake camera render, mean of the node'),
                       ('ms_per_frame', 'detector image callback, mean of the node')):
        if key in probe.diag_ms:
            print(f'| {label} | | {probe.diag_ms[key]:.2f} | | |')


def main() -> int:
    """Print the latencies as markdown tables (or JSON with ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument('--trials', type=int, default=30)
    ap.add_argument('--settle', type=float, default=1.2, help='seconds per trial (default 1.2)')
    ap.add_argument('--camera-s', type=float, default=8.0, help='image-probe run length [s]')
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--rates', type=float, nargs=2, metavar=('PLANNER_HZ', 'DRIVER_HZ'),
                    help='override planner rate_hz and driver send_rate_hz (default: configs)')
    ap.add_argument('--no-camera', action='store_true', help='skip measurements 1 and 3')
    ap.add_argument('--stages', action='store_true',
                    help='also print the stage breakdown (one more camera run with an image probe)')
    ap.add_argument('--container', action='store_true',
                    help='detector, planner and driver in one process (container:=true)')
    ap.add_argument('--no-synthetic', action='store_true',
                    help='skip measurement 2 (detections published by this process)')
    ap.add_argument('--view', action='store_true',
                    help='with the live view (view:=true) watched by one Foxglove client on every '
                    'channel and one open page (tools/view_load.py)')
    ap.add_argument('--view-idle', action='store_true',
                    help='with the live view (view:=true) but nobody watching it')
    ns = ap.parse_args()
    view = 'idle' if ns.view_idle else 'watched' if ns.view else 'off'
    ports = (free_port(), free_port()) if view != 'off' else (0, 0)
    rates = (ns.rates[0], ns.rates[1]) if ns.rates else None
    domain = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain.domain_id), PYTHONUNBUFFERED='1',
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    try:
        with tempfile.TemporaryDirectory(prefix='apf-bench-') as tmp:
            log_dir = Path(tmp)
            ser = full = probe = SerialRun()
            if not ns.no_synthetic:
                ser = measure(env, log_dir, Config(False, ns.container, rates, view=view,
                                                   view_ports=ports), ns.trials, ns.settle)
            if not ns.no_camera:
                full = measure(env, log_dir, Config(True, ns.container, rates, view=view,
                                                    view_ports=ports), ns.trials, ns.settle)
            if ns.stages and not ns.no_camera:
                probe = measure(env, log_dir, Config(True, ns.container, rates, True), 0, 0.0,
                                seconds=ns.camera_s)
    finally:
        domain.release()
    report(ser, full, probe, ns.json, ns.container)
    return 0


if __name__ == '__main__':
    sys.exit(main())
