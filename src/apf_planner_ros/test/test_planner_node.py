"""Node tests: planner_node in a real rclpy graph (one process), scripted detections and odometry.

A ``Rig`` node plays camera and base: it publishes odometry (50 Hz) for a scripted pose and the
detections (15 Hz) a camera at that pose would report for objects fixed in odom, and records
what the planner publishes. Waits are bounded and condition-based.
"""
from __future__ import annotations

import itertools
import math
import signal
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import rclpy
from apf_common.geometry import Pose2D
from apf_common.processes import Managed, ProcessGroup
from apf_common.status_text import detail_words
from apf_planner_ros.planner.controller import PlannerState
from apf_planner_ros.planner_node import PlannerNode
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from apf_msgs.msg import DetectedObject, Detections, PlannerStatus

TIMEOUT_S = 10.0


@dataclass
class Scene:
    """What the rig pretends: robot pose and objects in odom."""

    pose: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    target: tuple[float, float, float] | None = (2.0, 0.0, 0.05)
    obstacles: list[tuple[float, float, float]] = field(default_factory=list)
    publish_detections: bool = True
    publish_odom: bool = True
    nan_object: bool = False


class Rig(Node):
    def __init__(self) -> None:
        super().__init__('planner_test_rig')
        self.scene = Scene()
        rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.det_pub = self.create_publisher(Detections, 'apf/detections', rel)
        self.odom_pub = self.create_publisher(Odometry, 'odom', rel)
        self.cmds: list[tuple[float, Twist]] = []
        self.statuses: list[tuple[float, PlannerStatus]] = []
        self.markers: list[MarkerArray] = []
        self.diags: list[DiagnosticArray] = []
        self.logs: list[Log] = []
        self.last_det_pub_s = math.nan
        self._objects_key: Any = None
        self._objects: list[DetectedObject] = []
        self.create_subscription(Twist, 'cmd_vel',
                                 lambda m: self.cmds.append((time.monotonic(), m)),
                                 QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(PlannerStatus, 'apf/status',
                                 lambda m: self.statuses.append((time.monotonic(), m)), rel)
        self.marker_sub = self.create_subscription(MarkerArray, 'apf/markers',
                                                   self.markers.append, rel)
        self.create_subscription(DiagnosticArray, 'diagnostics', self.diags.append, rel)
        self.create_subscription(Log, 'rosout', self.logs.append, rel)
        self.set_client = self.create_client(SetParameters, 'planner_node/set_parameters')
        self.get_client = self.create_client(GetParameters, 'planner_node/get_parameters')
        self.pause_client = self.create_client(Trigger, 'planner_node/pause')
        self.resume_client = self.create_client(Trigger, 'planner_node/resume')
        self.create_timer(0.02, self._odom)
        self.create_timer(1.0 / 15.0, self._detections)

    def _odom(self) -> None:
        if not self.scene.publish_odom:
            return
        p = self.scene.pose
        m = Odometry()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        m.pose.pose.position.x, m.pose.pose.position.y = p.x, p.y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(p.yaw / 2), \
            math.cos(p.yaw / 2)
        self.odom_pub.publish(m)

    def _detections(self) -> None:
        if not self.scene.publish_detections:
            return
        s = self.scene
        m = Detections()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = 'base_link'
        key = (s.pose, s.target, tuple(s.obstacles))
        if key != self._objects_key:  # the same scene: reuse the objects (200 blobs are slow)
            objs = ([(DetectedObject.TARGET, s.target)] if s.target else []) + \
                [(DetectedObject.OBSTACLE, o) for o in s.obstacles]
            self._objects = []
            for kind, (x, y, r) in objs:
                o = DetectedObject()
                o.kind = kind
                o.position.x, o.position.y = s.pose.to_body(x, y)
                o.radius, o.confidence = float(r), 0.9
                self._objects.append(o)
            self._objects_key = key
        m.objects = list(self._objects)
        if s.nan_object:
            o = DetectedObject()
            o.kind = DetectedObject.OBSTACLE
            o.position.x, o.position.y, o.radius, o.confidence = math.nan, 0.3, 0.06, 0.9
            m.objects.append(o)
        self.det_pub.publish(m)
        self.last_det_pub_s = time.monotonic()


@pytest.fixture
def graph() -> Iterator[tuple[PlannerNode, Rig, Callable[..., Any]]]:
    rclpy.init()
    # The rig's camera reports every object at once and its robot stands still: the issue-12
    # look before moving (tested in test_planner_perception.py) would only turn it in place.
    planner = planner_with({'input_timeout_s': 0.3, 'markers_rate_hz': 10.0,
                            'look_before_move': False})
    rig = Rig()
    ex = SingleThreadedExecutor()
    ex.add_node(planner)
    ex.add_node(rig)

    def spin_until(cond: Callable[[], bool], timeout_s: float = TIMEOUT_S, what: str = '') -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
            if cond():
                return
        pytest.fail(f'timed out after {timeout_s} s waiting for {what or cond}')

    try:
        yield planner, rig, spin_until
    finally:
        ex.shutdown()
        planner.destroy_node()
        rig.destroy_node()
        rclpy.try_shutdown()


def planner_with(overrides: dict[str, Any]) -> PlannerNode:
    return PlannerNode(parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def state_of(rig: Rig) -> PlannerState | None:
    return PlannerState(rig.statuses[-1][1].state) if rig.statuses else None


def wait_state(spin: Callable[..., Any], rig: Rig, state: PlannerState) -> None:
    spin(lambda: state_of(rig) == state, what=f'state {state.name}')


def moving_cmds(rig: Rig, n: int, spin: Callable[..., Any]) -> list[Twist]:
    start = len(rig.cmds)
    spin(lambda: len(rig.cmds) - start >= n, what=f'{n} commands')
    return [c for _, c in rig.cmds[start:]]


def set_params(spin: Callable[..., Any], rig: Rig, **values: Any) -> list[Any]:
    spin(rig.set_client.service_is_ready, what='set_parameters service')
    req = SetParameters.Request()
    req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    fut = rig.set_client.call_async(req)
    spin(fut.done, what='set_parameters reply')
    return list(fut.result().results)


def test_drives_toward_target(graph: Any) -> None:
    _planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    cmds = moving_cmds(rig, 20, spin)
    last = cmds[-1]
    assert last.linear.x > 0.1
    assert abs(last.linear.y) < 0.02 * last.linear.x + 1e-6
    assert abs(last.angular.z) < 1e-6  # target straight ahead: no turning
    status = rig.statuses[-1][1]
    assert status.method == 'robust'
    assert status.distance_to_goal == pytest.approx(2.0, abs=0.01)
    assert status.total.x > 0.0


def test_pushes_away_from_obstacle_and_keeps_target_in_view(graph: Any) -> None:
    _planner, rig, spin = graph
    rig.scene.obstacles = [(0.45, 0.3, 0.06)]  # close, left of the straight line to the target
    wait_state(spin, rig, PlannerState.MOVING)
    last = moving_cmds(rig, 20, spin)[-1]
    assert last.linear.y < -0.02, 'must move right, away from the obstacle on the left'
    assert last.linear.x > 0.0, 'and still towards the target ahead'
    assert rig.statuses[-1][1].obstacles_tracked == 1
    # The paper's field (sun_gauss: eq. 8) pushes away too, and the status shows the repulsion.
    assert all(r.successful for r in set_params(spin, rig, method='sun_gauss'))
    spin(lambda: rig.statuses[-1][1].method == 'sun_gauss', what='method switched')
    last = moving_cmds(rig, 10, spin)[-1]
    assert last.linear.y < 0.0 and last.linear.x > 0.0
    status = rig.statuses[-1][1]
    assert status.repulsive.y < 0.0 and status.repulsive.x < 0.0
    assert status.total.x > 0.0
    # Target to the left of the heading: the heading controller turns left to keep it in view.
    rig.scene.obstacles = []
    rig.scene.target = (1.5, 1.0, 0.05)
    spin(lambda: rig.cmds[-1][1].angular.z > 0.3, what='turn towards the target')


def test_single_zero_on_arrival_then_silence(graph: Any) -> None:
    _planner, rig, spin = graph
    rig.scene.target = (1.0, 0.0, 0.05)
    wait_state(spin, rig, PlannerState.MOVING)
    moving_cmds(rig, 5, spin)
    # The base "drives" there: arrival distance is 0.05 + 0.24 + 0.05 = 0.34 m from the centre.
    rig.scene.pose = Pose2D(0.7, 0.0, 0.0)
    wait_state(spin, rig, PlannerState.REACHED)
    t_reached = rig.statuses[-1][0]
    n_status = len(rig.statuses)
    spin(lambda: len(rig.statuses) >= n_status + 20, what='1 s of REACHED status')
    after = [c for t, c in rig.cmds if t >= t_reached - 0.2]
    zeros = [c for c in after if c.linear.x == c.linear.y == c.angular.z == 0.0]
    moving_after = [c for t, c in rig.cmds if t > t_reached + 0.05]
    assert len(zeros) == 1, f'expected exactly one zero command on arrival, got {len(zeros)}'
    assert moving_after in ([], zeros), 'nothing but the zero may follow REACHED'
    assert all(PlannerState(s.state) == PlannerState.REACHED for _, s in rig.statuses[n_status:])


def test_stale_detections_stop_within_timeout_plus_one_tick(graph: Any) -> None:
    planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    moving_cmds(rig, 5, spin)
    rig.scene.publish_detections = False
    spin(lambda: math.isfinite(rig.last_det_pub_s), what='a detection')
    t_last = rig.last_det_pub_s
    wait_state(spin, rig, PlannerState.STOPPED)
    t_stop = next(t for t, s in rig.statuses if t > t_last and s.state == PlannerState.STOPPED)
    zero_t = [t for t, c in rig.cmds if t > t_last and c.linear.x == 0.0 and c.linear.y == 0.0
              and c.angular.z == 0.0]
    assert zero_t, 'a zero command must follow stale detections'
    p = planner._params
    # Bound from the issue (timeout + one tick) plus delivery/scheduling slack of this 2-core box.
    assert zero_t[0] - t_last <= p.input_timeout_s + p.period_s + 0.15
    assert zero_t[0] <= t_stop + 0.05
    assert 'detections stale' in rig.statuses[-1][1].detail
    # Fresh input again: it moves again.
    rig.scene.publish_detections = True
    wait_state(spin, rig, PlannerState.MOVING)


def test_stale_odometry_stops(graph: Any) -> None:
    _planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    rig.scene.publish_odom = False
    wait_state(spin, rig, PlannerState.STOPPED)
    assert 'odometry stale' in rig.statuses[-1][1].detail
    c = rig.cmds[-1][1]
    assert c.linear.x == c.linear.y == c.angular.z == 0.0


def test_nan_detection_ignored_with_warning_node_alive(graph: Any) -> None:
    _planner, rig, spin = graph
    rig.scene.nan_object = True
    wait_state(spin, rig, PlannerState.MOVING)
    spin(lambda: any('non-finite' in log.msg and log.name == 'planner_node' for log in rig.logs),
         what='a warning about the NaN detection')
    n = len(rig.statuses)
    spin(lambda: len(rig.statuses) > n + 10, what='the node to keep ticking')
    assert state_of(rig) == PlannerState.MOVING
    assert rig.statuses[-1][1].obstacles_tracked == 0  # the NaN object was not tracked
    assert rig.cmds[-1][1].linear.x > 0.0


def test_nan_odometry_faults_and_stops(graph: Any) -> None:
    _planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    rig.scene.pose = Pose2D(math.nan, 0.0, 0.0)
    wait_state(spin, rig, PlannerState.FAULT)
    c = rig.cmds[-1][1]
    assert c.linear.x == c.linear.y == c.angular.z == 0.0
    rig.scene.pose = Pose2D(0.0, 0.0, 0.0)
    wait_state(spin, rig, PlannerState.MOVING)


def test_runtime_parameter_changes_take_effect(graph: Any) -> None:
    planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    spin(lambda: rig.cmds[-1][1].linear.x > 0.2, what='full speed')
    results = set_params(spin, rig, max_speed_mps=0.1, method='khatib')
    assert all(r.successful for r in results)
    spin(lambda: rig.statuses[-1][1].method == 'khatib', what='method switched')
    spin(lambda: abs(rig.cmds[-1][1].linear.x - 0.1) < 1e-6, what='new speed limit')
    # Differential drive: a target to the side makes it turn in place first.
    assert all(r.successful for r in set_params(spin, rig, drive_mode='differential'))
    rig.scene.target = (0.0, 1.5, 0.05)
    spin(lambda: rig.cmds[-1][1].angular.z > 0.3 and abs(rig.cmds[-1][1].linear.y) == 0.0,
         what='turn in place')
    # Rate change: the timer follows.
    assert all(r.successful for r in set_params(spin, rig, rate_hz=40.0))
    n = len(rig.statuses)
    spin(lambda: len(rig.statuses) >= n + 40, what='40 ticks')
    assert planner._params.rate_hz == 40.0


def test_invalid_parameters_refused_with_reason(graph: Any) -> None:
    planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    assert all(r.successful for r in set_params(spin, rig, method='sun'))
    (r,) = set_params(spin, rig, beta=0.5)  # alpha is 0.5: the paper forbids alpha == beta
    assert not r.successful
    assert 'alpha == beta' in r.reason
    (r,) = set_params(spin, rig, max_speed_mps=99.0)  # outside the declared range
    assert not r.successful
    (r,) = set_params(spin, rig, method='magic')
    assert not r.successful and 'not one of' in r.reason
    (r,) = set_params(spin, rig, odom_frame='map')
    assert not r.successful  # read-only
    req = GetParameters.Request(names=['beta', 'max_speed_mps', 'method'])
    fut = rig.get_client.call_async(req)
    spin(fut.done, what='get_parameters')
    values = fut.result().values
    assert (values[0].double_value, values[1].double_value, values[2].string_value) == \
        (-0.5, 0.25, 'sun')
    assert planner._params.beta == -0.5
    assert state_of(rig) == PlannerState.MOVING


def test_pause_and_resume_services(graph: Any) -> None:
    _planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    spin(rig.pause_client.service_is_ready, what='pause service')
    fut = rig.pause_client.call_async(Trigger.Request())
    spin(fut.done, what='pause reply')
    assert fut.result().success
    wait_state(spin, rig, PlannerState.STOPPED)
    c = rig.cmds[-1][1]
    assert c.linear.x == c.linear.y == c.angular.z == 0.0
    assert 'paused' in rig.statuses[-1][1].detail
    fut = rig.resume_client.call_async(Trigger.Request())
    spin(fut.done, what='resume reply')
    wait_state(spin, rig, PlannerState.MOVING)


def test_status_at_its_rate_and_at_once_when_the_state_or_its_words_change(graph: Any) -> None:
    """``status_rate_hz`` 0.5: while the detail only changes its numbers, one status in 2 s;
    a pause (state STOPPED) and the resume (MOVING) are published at the tick they happen."""
    _planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    assert all(r.successful for r in set_params(spin, rig, status_rate_hz=0.5))
    n = len(rig.statuses)
    end = time.monotonic() + 1.5
    spin(lambda: time.monotonic() >= end, timeout_s=5.0, what='a 1.5 s sampling window')
    words = {detail_words(m.detail) for _, m in rig.statuses[n:]}
    assert len(rig.statuses) - n <= 1 + len(words), 'status while nothing but numbers changed'
    spin(rig.pause_client.service_is_ready, what='pause service')
    t0 = time.monotonic()
    fut = rig.pause_client.call_async(Trigger.Request())
    spin(fut.done, what='pause reply')
    wait_state(spin, rig, PlannerState.STOPPED)
    assert time.monotonic() - t0 < 0.5, 'the pause waited for the status rate'
    t0 = time.monotonic()
    fut = rig.resume_client.call_async(Trigger.Request())
    spin(fut.done, what='resume reply')
    wait_state(spin, rig, PlannerState.MOVING)
    assert time.monotonic() - t0 < 0.5, 'the resume waited for the status rate'


def test_markers_and_diagnostics(graph: Any) -> None:
    _planner, rig, spin = graph
    rig.scene.obstacles = [(0.8, 0.5, 0.06)]
    wait_state(spin, rig, PlannerState.MOVING)
    rig.scene.pose = Pose2D(0.1, -0.05, 0.0)  # moves: the path gets a second point
    spin(lambda: any({m.ns for m in a.markers} >= {
        'target', 'obstacles', 'influence', 'force_attractive', 'force_repulsive',
        'force_total', 'path', 'robot'} for a in rig.markers), what='all marker namespaces')
    arr = rig.markers[-1]
    ring = next(m for m in arr.markers if m.ns == 'influence')
    r = math.hypot(ring.points[0].x - 0.8, ring.points[0].y - 0.5)
    assert r == pytest.approx(0.06 + 0.24 + 0.8, abs=0.02)
    spin(lambda: any(d.status and 'planner_node' in d.status[0].name for d in rig.diags),
         timeout_s=5.0, what='diagnostics')
    st = next(d.status[0] for d in rig.diags if d.status)
    values = {kv.key: kv.value for kv in st.values}
    assert values['state'] in ('MOVING', 'STOPPED', 'IDLE')
    assert float(values['tick_ms_p50']) >= 0.0


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[ProcessGroup]:
    """The harness for planner_node processes, their output in ``tmp_path``; stops them after."""
    with ProcessGroup(log_dir=tmp_path) as group:
        yield group


def _planner_proc(procs: ProcessGroup, *ros_args: str) -> Managed:
    return procs.start([sys.executable, '-m', 'apf_planner_ros.planner_node', '--ros-args',
                        *ros_args], 'planner_node')


def test_sigterm_sends_zero_command(procs: ProcessGroup) -> None:
    """main(): SIGTERM while moving → a zero command in `finally`, exit status 0."""
    rclpy.init()
    rig = Rig()
    ex = SingleThreadedExecutor()
    ex.add_node(rig)
    # look_before_move off: the rig's robot stands still (see the graph fixture).
    proc = _planner_proc(procs, '-p', 'look_before_move:=false')
    try:
        end = time.monotonic() + 20.0
        while time.monotonic() < end and not (rig.cmds and rig.cmds[-1][1].linear.x > 0.05):
            ex.spin_once(timeout_sec=0.02)
        assert rig.cmds and rig.cmds[-1][1].linear.x > 0.05, 'planner never drove'
        # Inputs stay fresh, so only the zero in main()'s `finally` can stop the robot.
        # This process keeps spinning while the node shuts down, to receive that zero.
        proc.signal(signal.SIGTERM)
        end = time.monotonic() + 10.0
        while time.monotonic() < end and proc.alive():
            ex.spin_once(timeout_sec=0.02)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.02)
        assert proc.returncode == 0, proc.output()
        last = rig.cmds[-1][1]
        assert last.linear.x == last.linear.y == last.angular.z == 0.0
    finally:
        procs.stop_all()
        ex.shutdown()
        rig.destroy_node()
        rclpy.try_shutdown()


def test_sigterm_exits_with_sim_time_after_the_clock_stopped(procs: ProcessGroup) -> None:
    """use_sim_time and /clock stopped (bag replay ended): SIGTERM still ends the node promptly.

    No ROS timer fires without /clock, so shutdown must not wait for one.
    """
    rclpy.init()
    node = Node('planner_test_clock')
    clock_pub = node.create_publisher(Clock, 'clock', 10)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    proc = _planner_proc(procs, '-p', 'use_sim_time:=true')
    try:
        end = time.monotonic() + 20.0
        while time.monotonic() < end and node.count_publishers('cmd_vel') == 0:
            ex.spin_once(timeout_sec=0.05)
        assert node.count_publishers('cmd_vel') > 0, 'planner_node never came up'
        end = time.monotonic() + 3.0
        while time.monotonic() < end and node.count_subscribers('clock') == 0:
            ex.spin_once(timeout_sec=0.05)
        for k in range(3):  # a few ticks of sim time, then the clock stops
            msg = Clock()
            msg.clock.sec = 100 + k
            clock_pub.publish(msg)
            ex.spin_once(timeout_sec=0.05)
        ex.spin_once(timeout_sec=0.3)
        rc = procs.stop(proc, signal.SIGTERM, timeout_s=5.0)  # SIGKILL after 5 s
        if rc == -signal.SIGKILL:
            pytest.fail('planner_node ignored SIGTERM with use_sim_time and a stopped /clock\n'
                        + proc.output())
        assert rc == 0, proc.output()
    finally:
        procs.stop_all()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def test_detections_trigger_a_tick_without_waiting_for_the_timer(graph: Any) -> None:
    """react_to_detections: with a 2 Hz timer, commands still follow the 15 Hz detections."""
    _planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    assert all(r.successful for r in set_params(spin, rig, input_timeout_s=1.0))
    assert all(r.successful for r in set_params(spin, rig, rate_hz=2.0))
    n = len(rig.cmds)
    t0 = time.monotonic()
    spin(lambda: time.monotonic() - t0 > 1.0, what='1 s')
    from_det = len(rig.cmds) - n
    assert from_det >= 8, f'{from_det} commands in 1 s: ticks did not follow the detections'
    assert all(r.successful for r in set_params(spin, rig, react_to_detections=False))
    n = len(rig.cmds)
    t0 = time.monotonic()
    spin(lambda: time.monotonic() - t0 > 1.0, what='1 s')
    assert len(rig.cmds) - n <= 4, 'with react_to_detections off, only the 2 Hz timer ticks'


def test_frames_set_the_tick_rate_and_the_timer_fills_in_without_them(graph: Any) -> None:
    """Issue 16: with 15 Hz detections and rate_hz 20 the frames alone set the tick rate (no
    timer tick 50 ms after a frame when the next is due at 67 ms); without detections the
    timer ticks at rate_hz, and with them off it fills in, as before."""
    planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)

    def ticks_over(seconds: float) -> int:
        ticks = planner._counts['ticks']
        t0 = time.monotonic()
        spin(lambda: time.monotonic() - t0 > seconds, what=f'{seconds} s')
        return planner._counts['ticks'] - ticks

    ticks = ticks_over(1.0)
    assert 12 <= ticks <= 17, f'{ticks} ticks in 1 s with detections at 15 Hz, rate_hz 20'
    assert all(r.successful for r in set_params(spin, rig, rate_hz=10.0, input_timeout_s=1.0))
    rig.scene.publish_detections = False
    ticks_over(0.2)  # detections still in flight
    ticks = ticks_over(1.0)
    assert 8 <= ticks <= 12, f'{ticks} ticks in 1 s without detections at rate_hz 10'


def test_internal_error_stops_robot_and_node_survives(graph: Any) -> None:
    """A core exception in a tick: zero command, FAULT with the reason, and recovery after."""
    planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    nav = planner._controller._navigator
    real_step = nav.step

    def broken(*_args: Any) -> Any:
        raise FloatingPointError('injected')

    nav.step = broken
    wait_state(spin, rig, PlannerState.FAULT)
    assert 'injected' in rig.statuses[-1][1].detail
    c = rig.cmds[-1][1]
    assert c.linear.x == c.linear.y == c.angular.z == 0.0
    nav.step = real_step
    wait_state(spin, rig, PlannerState.MOVING)


# ------------------------------------------------------------ issue 14 / 18: the node idiom
def test_misspelt_parameter_refused_naming_the_nearest(graph: Any) -> None:
    """`ros2 param set planner_node max_sped_mps 0.1` says which name was meant."""
    planner, rig, spin = graph
    (r,) = set_params(spin, rig, max_sped_mps=0.1)
    assert not r.successful
    assert 'max_sped_mps (did you mean max_speed_mps?)' in r.reason, r.reason
    assert planner._params.max_speed_mps == 0.25


def test_integer_for_a_float_parameter_accepted(graph: Any) -> None:
    """`rate_hz 20` (an INTEGER parameter value) is a number: accepted and converted."""
    planner, rig, spin = graph
    (r,) = set_params(spin, rig, rate_hz=25)
    assert r.successful, r.reason
    assert planner._params.rate_hz == 25.0 and isinstance(planner._params.rate_hz, float)
    (r,) = set_params(spin, rig, rate_hz='fast')
    assert not r.successful and 'rate_hz: expected a number' in r.reason


def test_callback_exception_stops_robot_counts_and_node_goes_on(graph: Any) -> None:
    """An exception while fusing a message: zero command, FAULT, counted; then it recovers."""
    planner, rig, spin = graph
    wait_state(spin, rig, PlannerState.MOVING)
    real = planner._controller.on_detections

    def broken(*_args: Any) -> Any:
        raise OverflowError('hostile detections')

    planner._controller.on_detections = broken
    wait_state(spin, rig, PlannerState.FAULT)
    assert 'hostile detections' in rig.statuses[-1][1].detail
    c = rig.cmds[-1][1]
    assert c.linear.x == c.linear.y == c.angular.z == 0.0
    spin(lambda: planner._guard.counts.get('detections', 0) >= 4, what='4 bad messages')
    logs = [m.msg for m in rig.logs if 'hostile detections' in m.msg]
    planner._controller.on_detections = real
    wait_state(spin, rig, PlannerState.MOVING)
    n_bad = planner._guard.counts['detections']
    assert n_bad >= 2 and len(logs) < n_bad, 'the error is logged rate-limited, not per message'
    spin(lambda: any(d.status and {kv.key: kv.value for kv in d.status[0].values}.get(
        'callback_errors', '0') != '0' for d in rig.diags), timeout_s=5.0,
        what='callback_errors in /diagnostics')


def test_many_blobs_beside_the_path_keep_the_status_flowing(graph: Any) -> None:
    """200 blobs per frame beside the path (a hedge): no stall, no error, no fault.

    The tick's cost is bounded (track caps and merging, bounded re-plan), so the status keeps
    its rate: no gap of 0.5 s (the robot's input timeout) between two status messages.
    """
    planner, rig, spin = graph
    assert all(r.successful for r in set_params(spin, rig, input_timeout_s=0.5))  # default
    rig.destroy_subscription(rig.marker_sub)  # nobody draws markers: the planner builds none
    rig.scene.obstacles = [(0.5 + 0.01 * k, side * 0.8, 0.03)
                           for k in range(100) for side in (-1.0, 1.0)]
    wait_state(spin, rig, PlannerState.MOVING)
    start = len(rig.statuses)
    t0 = time.monotonic()
    spin(lambda: time.monotonic() - t0 > 3.0, timeout_s=10.0, what='3 s of blobs')
    stamps = [t for t, _ in rig.statuses[start:]]
    assert len(stamps) >= 10
    gap = max(b - a for a, b in itertools.pairwise(stamps))
    assert gap < 0.5, f'status stalled for {gap:.2f} s'
    assert planner._guard.total == 0, planner._guard.last_error
    states = [PlannerState(m.state) for _, m in rig.statuses[start:]]
    assert PlannerState.FAULT not in states
    # This process plays camera and base too (one thread, 200 objects per frame each way):
    # tolerate a blip of stale input on a loaded machine, not a stall.
    moving = states.count(PlannerState.MOVING) / len(states)
    assert moving >= 0.8, {m.detail for _, m in rig.statuses[start:]}


@pytest.mark.parametrize(('args', 'expect'), [
    (('-p', 'max_sped_mps:=0.1'), 'max_sped_mps (did you mean max_speed_mps?)'),
    (('-p', 'method:=sun', '-p', 'beta:=0.5'), 'alpha == beta'),
    (('-p', 'max_speed_mps:=1e300'), 'max_speed_mps'),
    (('-p', 'rate_hz:=fast'), 'rate_hz'),
])
def test_invalid_startup_parameters_exit_2_with_one_line(procs: ProcessGroup,
                                                          args: tuple[str, ...],
                                                          expect: str) -> None:
    proc = _planner_proc(procs, *args)
    procs.wait_exit(proc, 30.0)
    text = proc.output()
    assert proc.returncode == 2, text
    assert expect in text and 'Traceback' not in text, text


def test_integer_rate_on_the_command_line_starts(procs: ProcessGroup) -> None:
    """`-p rate_hz:=20` (an integer) is accepted; SIGTERM then exits 0."""
    rclpy.init()
    node = Node('planner_test_int_rate')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    proc = _planner_proc(procs, '-p', 'rate_hz:=20', '-p', 'input_timeout_s:=1')
    try:
        end = time.monotonic() + 20.0
        while time.monotonic() < end and node.count_publishers('cmd_vel') == 0 and \
                proc.alive():
            ex.spin_once(timeout_sec=0.05)
        assert node.count_publishers('cmd_vel') > 0, \
            proc.output() if not proc.alive() else 'no node'
        assert procs.stop(proc, signal.SIGTERM, timeout_s=10.0) == 0, proc.output()
    finally:
        procs.stop_all()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
