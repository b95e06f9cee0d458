"""driver_node and mock_mcu as separate processes over a real pseudo-terminal and real DDS.

What a user would check on the robot: the wheels get the rates the kinematics say, odometry
matches the true motion, the base stops when commands stop, when the driver dies, and the link
survives noise and unplugging. Waits are bounded and condition-based.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import rclpy
from apf_base_driver.driver_core import DriverParams
from apf_common.processes import Managed, ProcessGroup
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from apf_base_driver import kinematics as kin
from apf_base_driver.config import kinematics_from_params, load_ros_params
from apf_msgs.msg import StepperState

PKG = Path(__file__).resolve().parents[1]
CONFIG = PKG / 'config' / 'driver.yaml'
KIN = kinematics_from_params(load_ros_params(CONFIG))


class MockProc:
    """``mock_mcu`` in the rig's process group, its output followed: pty path, states, events."""

    def __init__(self, group: ProcessGroup, tmp: Path, *extra: str) -> None:
        self.group = group
        self.link = str(tmp / 'apf_base')
        self.frames_path = tmp / 'frames.jsonl'
        self.proc = group.start(
            [sys.executable, '-m', 'apf_base_driver.mock_mcu', '--link', self.link,
             '--geometry', str(CONFIG), '--log-frames', str(self.frames_path), *extra],
            'mock_mcu')
        self.path = group.wait_for_line(self.proc, lambda line: line.startswith('/dev/'), 30.0,
                                        'mock_mcu to print its pty path')
        self._states: list[dict[str, Any]] = []
        self._events: list[dict[str, Any]] = []
        self._other: list[str] = []
        self._cursor = 0

    def _read(self) -> None:
        """Take in the lines printed since the last call."""
        lines, self._cursor = self.proc.lines_since(self._cursor)
        for line in lines:
            if line == self.path:
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                self._other.append(line + '\n')
                continue
            (self._events if 'event' in obj else self._states).append(obj)

    @property
    def states(self) -> list[dict[str, Any]]:
        self._read()
        return self._states

    @property
    def events(self) -> list[dict[str, Any]]:
        self._read()
        return self._events

    @property
    def other(self) -> list[str]:
        self._read()
        return self._other

    @property
    def state(self) -> dict[str, Any]:
        return self.states[-1]

    def frames(self) -> list[dict[str, Any]]:
        return [json.loads(x) for x in self.frames_path.read_text().splitlines() if x]

    def stop(self) -> None:
        self.group.stop(self.proc, timeout_s=5.0)


class Graph:
    """The test's own ROS node: publishes /cmd_vel, records /odom and /base/state."""

    def __init__(self) -> None:
        self.node = rclpy.create_node('pty_system_test')
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(Twist, '/cmd_vel', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.odom: list[Odometry] = []
        self.states: list[StepperState] = []
        self.node.create_subscription(Odometry, '/odom', self.odom.append, reliable)
        self.node.create_subscription(StepperState, '/base/state', self.states.append, reliable)
        self.last_pub_wall = 0.0

    def spin_until(self, cond: Callable[[], bool], timeout_s: float, what: str,
                   cmd: kin.Twist2D | None = None, logs: Callable[[], str] = str) -> None:
        deadline = time.monotonic() + timeout_s
        next_pub = 0.0
        while time.monotonic() < deadline:
            if cmd is not None and time.monotonic() >= next_pub:
                self.publish(cmd)
                next_pub = time.monotonic() + 0.05  # 20 Hz, like a planner
            if cond():
                return
            self.ex.spin_once(timeout_sec=0.01)
        raise AssertionError(f'timed out after {timeout_s} s waiting for {what}\n{logs()}')

    def drive(self, cmd: kin.Twist2D, duration_s: float) -> None:
        self.spin_until(lambda: False, 0.0, '') if duration_s <= 0 else None
        end = time.monotonic() + duration_s
        try:
            self.spin_until(lambda: time.monotonic() >= end, duration_s + 1.0, 'drive', cmd)
        except AssertionError:
            pass

    def publish(self, cmd: kin.Twist2D) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = cmd.vx, cmd.vy, cmd.wz
        self.pub.publish(msg)
        self.last_pub_wall = time.time()

    def pose(self) -> kin.Pose2D:
        o = self.odom[-1].pose.pose
        return kin.Pose2D(o.position.x, o.position.y,
                          2.0 * math.atan2(o.orientation.z, o.orientation.w))

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope='module')
def ros() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()


@pytest.fixture
def graph(ros: None) -> Iterator[Graph]:
    g = Graph()
    try:
        yield g
    finally:
        g.close()


class Rig:
    def __init__(self, tmp: Path, graph: Graph) -> None:
        self.tmp = tmp
        self.graph = graph
        self.group = ProcessGroup(log_dir=tmp)  # tmp/driver.log, tmp/mock_mcu.log
        self.mock: MockProc | None = None
        self.driver: Managed | None = None

    def start_mock(self, *extra: str) -> MockProc:
        self.mock = MockProc(self.group, self.tmp, *extra)
        return self.mock

    def start_driver(self, port: str, *params: str) -> Managed:
        self.driver = self.group.start(
            [sys.executable, '-m', 'apf_base_driver.driver_node', '--ros-args',
             '-p', f'port:={port}', *[x for p in params for x in ('-p', p)]], 'driver')
        return self.driver

    def logs(self) -> str:
        mock = '' if self.mock is None else (
            f'mock states: {self.mock.states[-1:]} events: {self.mock.events} '
            f'other: {"".join(self.mock.other)[-2000:]}')
        driver = '' if self.driver is None else self.driver.output()[-3000:]
        return f'--- driver ---\n{driver}\n--- mock ---\n{mock}'

    def wait_link_up(self, timeout_s: float = 20.0) -> None:
        g = self.graph
        self.graph.spin_until(lambda: bool(g.states) and g.states[-1].link_up
                              and g.pub.get_subscription_count() > 0, timeout_s,
                              'driver link up and /cmd_vel matched', logs=self.logs)

    def stop(self) -> None:
        """The driver first (it sends zero + ESTOP to a live MCU), then the mock."""
        if self.driver is not None:
            self.group.stop(self.driver, timeout_s=10.0)
        if self.mock is not None:
            self.mock.stop()
        self.group.stop_all()


@pytest.fixture
def rig(tmp_path: Path, graph: Graph) -> Iterator[Rig]:
    r = Rig(tmp_path, graph)
    try:
        yield r
    finally:
        r.stop()


def test_cmd_vel_gives_kinematic_rates_and_stops_after_cmd_timeout(rig: Rig) -> None:
    mock = rig.start_mock()
    rig.start_driver(mock.link, 'cmd_timeout_s:=0.5')
    rig.wait_link_up()
    cmd = kin.Twist2D(0.2, -0.1, 0.3)
    want = list(kin.twist_to_step_rates(KIN, cmd).rates)
    rig.graph.spin_until(lambda: mock.state['target'] == want and mock.state['rate'] == want,
                         5.0, f'mock rates {want}', cmd, rig.logs)
    last_cmd = rig.graph.last_pub_wall
    rig.graph.spin_until(lambda: mock.state['target'] == [0, 0, 0, 0], 3.0, 'rates zero',
                         logs=rig.logs)
    first_zero = next(f for f in mock.frames() if f['t'] > last_cmd and f['rates'] == [0] * 4)
    # The driver's /cmd_vel watchdog: zero within cmd_timeout_s + 0.1 s of the last command.
    assert first_zero['t'] - last_cmd <= 0.5 + 0.1
    assert first_zero['t'] - last_cmd >= 0.45  # and not before the timeout


def test_odometry_follows_a_commanded_square_within_1_percent(rig: Rig) -> None:
    mock = rig.start_mock()
    rig.start_driver(mock.link)
    rig.wait_link_up()
    g = rig.graph
    path_m = 0.0
    rests = [mock.state['truth']]
    for _ in range(4):
        for cmd, dur, dist in ((kin.Twist2D(0.25, 0, 0), 1.6, 0.4),
                               (kin.Twist2D(0, 0, math.pi / 2), 1.0, 0.0)):
            g.drive(cmd, dur)
            g.drive(kin.Twist2D(), 0.1)
            # At rest (rates zero, odom caught up) the odometry must equal the true pose.
            g.spin_until(lambda: mock.state['rate'] == [0, 0, 0, 0]
                         and bool(g.odom) and abs(g.odom[-1].twist.twist.linear.x) < 1e-9
                         and abs(g.odom[-1].twist.twist.angular.z) < 1e-9,
                         3.0, 'robot at rest', kin.Twist2D(), rig.logs)
            g.drive(kin.Twist2D(), 0.15)
            path_m += dist
            truth = mock.state['truth']
            odo = g.pose()
            err = math.hypot(odo.x - truth[0], odo.y - truth[1])
            assert err <= 0.01 * max(path_m, 0.4), (odo, truth)
            assert abs(math.remainder(odo.yaw - truth[2], 2 * math.pi)) <= 0.01 * 2 * math.pi
            rests.append(truth)
    # And it was a square: every leg 0.4 m and every turn 90°, within 10 % (open-loop timing:
    # the commands' durations are wall time, so a busy machine stretches or shortens each a
    # little; summed over the square, 1.6° per turn once left it 4.3 cm from its start).
    for a, b, c in zip(rests[0::2], rests[1::2], rests[2::2], strict=False):
        assert math.hypot(b[0] - a[0], b[1] - a[1]) == pytest.approx(0.4, rel=0.1), (a, b)
        assert math.remainder(c[2] - b[2], 2 * math.pi) == pytest.approx(math.pi / 2, rel=0.1)


def test_sigkill_driver_mock_watchdog_stops_within_300ms(rig: Rig) -> None:
    mock = rig.start_mock()
    drv = rig.start_driver(mock.link)
    rig.wait_link_up()
    cmd = kin.Twist2D(0.2, 0, 0)
    want = list(kin.twist_to_step_rates(KIN, cmd).rates)
    rig.graph.spin_until(lambda: mock.state['rate'] == want, 5.0, 'moving', cmd, rig.logs)
    t_kill = time.time()
    rig.group.stop(drv, signal.SIGKILL)
    rig.graph.spin_until(lambda: mock.state['watchdog_tripped'] and mock.state['rate'] == [0] * 4,
                         3.0, 'mock watchdog stop', logs=rig.logs)
    tripped_at = mock.state['watchdog_tripped_at']
    # Targets zero within 0.3 s of the kill (+ 20 ms for a frame in flight and scheduling).
    assert tripped_at - t_kill <= 0.3 + 0.02
    last_frame = mock.frames()[-1]['t']
    assert tripped_at - last_frame == pytest.approx(0.3, abs=0.01)


def test_unplug_replug_link_back_within_1s_without_restart(rig: Rig) -> None:
    g = rig.graph
    link = str(rig.tmp / 'apf_base')
    # The driver starts first: the port does not exist yet, and it must keep retrying.
    drv = rig.start_driver(link)
    g.spin_until(lambda: bool(g.states) and not g.states[-1].link_up, 20.0,
                 'driver up with link down', logs=rig.logs)
    mock = rig.start_mock('--disconnect-after-s', '4', '--reconnect-after-s', '1.5')
    rig.wait_link_up(5.0)
    cmd = kin.Twist2D(0.1, 0.1, 0)
    want = list(kin.twist_to_step_rates(KIN, cmd).rates)
    g.spin_until(lambda: bool(mock.events), 8.0, 'unplug', cmd, rig.logs)
    g.spin_until(lambda: not g.states[-1].link_up, 2.0, 'link_up false', cmd, rig.logs)
    g.spin_until(lambda: len(mock.events) >= 2, 5.0, 'replug', cmd, rig.logs)
    back = mock.events[1]
    assert back['event'] == 'reconnected'
    g.spin_until(lambda: g.states[-1].link_up, 3.0, 'link back', cmd, rig.logs)
    assert time.time() - back['t'] <= 1.0
    g.spin_until(lambda: mock.state['target'] == want and mock.state['enabled'], 2.0,
                 'motion resumed', cmd, rig.logs)
    assert drv.alive()  # same process, no restart
    assert g.states[-1].reconnects == 1


def test_one_percent_corrupted_bytes_for_60s(rig: Rig) -> None:
    mock = rig.start_mock('--corrupt-rate', '0.01', '--seed', '6')
    rig.start_driver(mock.link)
    rig.wait_link_up()
    g = rig.graph
    a, b = kin.Twist2D(0.2, 0.05, 0.1), kin.Twist2D(-0.1, 0.15, -0.2)
    allowed = {tuple(kin.twist_to_step_rates(KIN, t).rates) for t in (a, b, kin.Twist2D())}
    t0 = time.time()
    pos0 = list(mock.state['position'])
    g.drive(a, 30.0)
    pos_mid = list(mock.state['position'])
    g.drive(b, 30.0)
    frames = [f for f in mock.frames() if f['t'] >= t0]
    applied = [tuple(f['rates']) for f in frames if f['applied']]
    # No corrupted command was ever applied: every applied frame is one the driver sent.
    assert set(applied) <= allowed, set(applied) - allowed
    # Motion continued: most frames got through (steady rates: a heartbeat every heartbeat_s,
    # a lost one again after two ticks), the wheels moved in both phases, the link held.
    assert len(applied) > 0.6 * 60 / DriverParams().heartbeat_s
    assert mock.state['crc_errors'] > 30  # the noise was real (~20 % of the host's frames)
    assert all(x != y for x, y in zip(pos0, pos_mid, strict=True))
    assert all(x != y for x, y in zip(pos_mid, mock.state['position'], strict=True))
    assert g.states[-1].link_up and g.states[-1].reconnects == 0
    assert g.states[-1].crc_errors > 100


def test_hostile_cmd_vel_over_dds_the_driver_process_lives_and_keeps_publishing(rig: Rig) -> None:
    """``linear.x = 1e308`` (and NaN, and a huge turn) from another process: the driver process
    stays up, saturates in the command's direction, keeps publishing /odom, and obeys the next
    sane command."""
    mock = rig.start_mock()
    drv = rig.start_driver(mock.link)
    rig.wait_link_up()
    g = rig.graph
    for cmd in (kin.Twist2D(1e308, 0.0, 0.0), kin.Twist2D(0.0, 0.0, -1e308),
                kin.Twist2D(math.nan, 0.0, 0.0), kin.Twist2D(1e308, -1e308, 1e308)):
        want = list(kin.twist_to_step_rates(KIN, cmd).rates)
        g.spin_until(lambda w=want: mock.state['target'] == w, 5.0, f'mock target {want}', cmd,
                     rig.logs)
        n = len(g.odom)
        g.spin_until(lambda n=n: len(g.odom) > n + 10, 3.0, '/odom still published', cmd,
                     rig.logs)
        assert drv.alive(), rig.logs()
    forward = list(kin.twist_to_step_rates(KIN, kin.Twist2D(1e308, 0.0, 0.0)).rates)
    assert forward == [4000, -4000, 4000, -4000]  # full speed forward, not reversed or zero
    sane = list(kin.twist_to_step_rates(KIN, kin.Twist2D(0.1, 0.0, 0.0)).rates)
    g.spin_until(lambda: mock.state['target'] == sane, 5.0, 'a sane command applied',
                 kin.Twist2D(0.1, 0.0, 0.0), rig.logs)
    assert 'Traceback' not in rig.logs()
