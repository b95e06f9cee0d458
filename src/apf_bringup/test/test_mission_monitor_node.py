"""mission_monitor in a real rclpy graph: odometry and planner status in, summary files out."""
from __future__ import annotations

import json
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import rclpy
from apf_bringup.mission_monitor import MissionMonitor
from apf_common.processes import Managed, ProcessGroup
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from apf_msgs.msg import PlannerStatus

WORLD = Path(__file__).resolve().parents[2] / 'apf_common' / 'worlds' / 'collinear_axis.yaml'


@pytest.fixture
def ros() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()


def run_until(executor: SingleThreadedExecutor, cond: Callable[[], bool], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not cond():
        executor.spin_once(timeout_sec=0.05)


def _drive_to_reached(monitor: MissionMonitor, *, nan_forces: bool = False,
                      poison: Callable[[PlannerStatus], None] | None = None) -> None:
    """Odometry along x and MOVING statuses until 1 m, then REACHED (as the first test)."""
    source = rclpy.create_node('fake_stack')
    odom_pub = source.create_publisher(Odometry, 'odom', 10)
    status_pub = source.create_publisher(PlannerStatus, 'apf/status', 10)
    ex = SingleThreadedExecutor()
    ex.add_node(monitor)
    ex.add_node(source)
    try:
        run_until(ex, lambda: odom_pub.get_subscription_count() > 0
                  and status_pub.get_subscription_count() > 0, 10.0)
        x, state = 0.0, PlannerStatus.MOVING
        deadline = time.monotonic() + 15.0
        while not monitor.done and time.monotonic() < deadline:
            o = Odometry()
            o.pose.pose.position.x = x
            o.pose.pose.orientation.w = 1.0
            odom_pub.publish(o)
            s = PlannerStatus()
            s.state, s.method = state, 'robust'
            s.total.x = float('nan') if nan_forces else 1.0
            if poison is not None:
                poison(s)
            status_pub.publish(s)
            x = min(x + 0.05, 1.0)
            if x >= 1.0:
                state = PlannerStatus.REACHED
            run_until(ex, lambda: False, 0.02)
    finally:
        ex.shutdown()
        source.destroy_node()


def test_monitor_reports_reached(ros: None, tmp_path: Path) -> None:
    overrides = [Parameter('world_file', value=str(WORLD)),
                 Parameter('output_dir', value=str(tmp_path)),
                 Parameter('settle_s', value=0.2)]
    monitor = MissionMonitor(overrides)
    try:
        _drive_to_reached(monitor)
        assert monitor.done and monitor.exit_code == 0
        result = monitor.set_parameters([Parameter('robot_width_m', value=0.5)])
        assert result[0].successful and monitor.tracker.footprint.width_m == 0.5
    finally:
        monitor.destroy_node()
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['outcome'] == 'REACHED' and summary['success']
    assert summary['path_length_m'] == pytest.approx(1.0, abs=0.06)
    # collinear_axis: start (0.35, 1.0), obstacle at x = 1.859; robot front at 0.35 + 1.0 + 0.16.
    assert summary['min_clearance_m'] == pytest.approx(1.859 - 0.05 - 1.51, abs=1e-3)
    track = json.loads((tmp_path / 'track.json').read_text())
    assert track['path'] and track['forces']


def test_monitor_bad_world_file(ros: None, tmp_path: Path) -> None:
    from apf_common.world import WorldError

    with pytest.raises(WorldError, match='cannot read world file'):
        MissionMonitor([Parameter('world_file', value=str(tmp_path / 'none.yaml'))])


# ---------------------------------------------------------------------- main(): the node idiom
@pytest.fixture
def procs(tmp_path: Path) -> Iterator[ProcessGroup]:
    """The harness for mission_monitor processes, their output in ``tmp_path``; stops them."""
    with ProcessGroup(log_dir=tmp_path) as group:
        yield group


def _monitor_proc(procs: ProcessGroup, *ros_args: str) -> Managed:
    return procs.start([sys.executable, '-m', 'apf_bringup.mission_monitor', '--ros-args',
                        *ros_args], 'mission_monitor')


@pytest.mark.parametrize(('args', 'expect'), [
    (('-p', 'world_file:=/no/such/world.yaml'), 'cannot read world file'),
    (('-p', f'world_file:={WORLD}', '-p', 'timeout_sx:=5.0'),
     'timeout_sx (did you mean timeout_s?)'),
    (('-p', f'world_file:={WORLD}', '-p', 'timeout_s:=0.0'), 'timeout_s'),
])
def test_main_invalid_configuration_exits_2(procs: ProcessGroup, args: tuple[str, ...],
                                            expect: str) -> None:
    proc = _monitor_proc(procs, *args)
    procs.wait_exit(proc, 30.0)
    out = proc.output()
    assert proc.returncode == 2, out
    assert expect in out and 'Traceback' not in out, out


def test_main_exit_status_is_the_verdict(ros: None, procs: ProcessGroup) -> None:
    """0 after a safe REACHED; 1 when stopped by SIGTERM before the end (not a success)."""
    source = rclpy.create_node('fake_stack_main')
    odom_pub = source.create_publisher(Odometry, 'odom', 10)
    status_pub = source.create_publisher(PlannerStatus, 'apf/status', 10)
    ex = SingleThreadedExecutor()
    ex.add_node(source)
    try:
        stopped = _monitor_proc(procs, '-p', f'world_file:={WORLD}')
        run_until(ex, lambda: odom_pub.get_subscription_count() > 0, 20.0)
        assert procs.stop(stopped, signal.SIGTERM, timeout_s=10.0) == 1, stopped.output()
        proc = _monitor_proc(procs, '-p', f'world_file:={WORLD}', '-p', 'settle_s:=0.2')
        run_until(ex, lambda: odom_pub.get_subscription_count() > 0, 20.0)
        x, deadline = 0.0, time.monotonic() + 20.0
        while proc.alive() and time.monotonic() < deadline:
            o = Odometry()
            o.pose.pose.position.x = x
            o.pose.pose.orientation.w = 1.0
            odom_pub.publish(o)
            s = PlannerStatus()
            s.state = PlannerStatus.REACHED if x >= 1.0 else PlannerStatus.MOVING
            status_pub.publish(s)
            x = min(x + 0.05, 1.0)
            run_until(ex, lambda: False, 0.02)
        procs.wait_exit(proc, 10.0)
        out = proc.output()
        assert proc.returncode == 0, out
        assert 'MISSION ' in out and '"REACHED"' in out
    finally:
        procs.stop_all()
        ex.shutdown()
        source.destroy_node()


def test_monitor_writes_strict_json_when_the_forces_are_not_finite(ros: None,
                                                                   tmp_path: Path) -> None:
    monitor = MissionMonitor([Parameter('world_file', value=str(WORLD)),
                              Parameter('output_dir', value=str(tmp_path)),
                              Parameter('settle_s', value=0.2)])
    try:
        _drive_to_reached(monitor, nan_forces=True)
        assert monitor.done and monitor.exit_code == 0
    finally:
        monitor.destroy_node()

    def refuse(token: str) -> None:
        raise AssertionError(f'{token} in strict JSON')

    track = json.loads((tmp_path / 'track.json').read_text(), parse_constant=refuse)
    assert any(f['total'][0] is None for f in track['forces'])     # NaN written as null
    json.loads((tmp_path / 'summary.json').read_text(), parse_constant=refuse)


def test_monitor_survives_a_callback_that_raises_and_says_so(ros: None, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    monitor = MissionMonitor([Parameter('world_file', value=str(WORLD)),
                              Parameter('output_dir', value=str(tmp_path)),
                              Parameter('settle_s', value=0.2)])
    real = monitor.tracker.on_status
    calls = {'n': 0}

    def sometimes_raises(*args: object, **kwargs: object) -> None:
        calls['n'] += 1
        if calls['n'] % 3 == 0:
            raise ValueError('an odd status')
        real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(monitor.tracker, 'on_status', sometimes_raises)
    try:
        _drive_to_reached(monitor)
        assert monitor.done and monitor.exit_code == 0     # still judged the mission
        assert monitor.guard.counts['apf/status'] >= 1
    finally:
        monitor.destroy_node()
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['outcome'] == 'REACHED'
    assert summary['ignored_messages'] == monitor.guard.counts['apf/status']
    assert 'an odd status' in summary['ignored_last_error']


def test_monitor_unwritable_output_is_not_a_success(ros: None, tmp_path: Path) -> None:
    blocker = tmp_path / 'file'
    blocker.write_text('')
    monitor = MissionMonitor([Parameter('world_file', value=str(WORLD)),
                              Parameter('output_dir', value=str(blocker / 'run')),
                              Parameter('settle_s', value=0.2)])
    try:
        _drive_to_reached(monitor)
        assert monitor.done and monitor.exit_code == 1
    finally:
        monitor.destroy_node()
