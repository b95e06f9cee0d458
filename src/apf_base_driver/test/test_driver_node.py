"""driver_node in one process with a real rclpy graph, on the in-process simulator (port: mock)."""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable, Iterator

import pytest
import rclpy
from apf_base_driver.driver_node import DriverNode
from apf_base_driver.link import SimLink
from apf_common.node import EXIT_CONFIG, EXIT_FAILURE, run_nodes
from apf_common.params import ParamError
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from apf_base_driver import kinematics as kin
from apf_msgs.msg import StepperState


class Harness:
    def __init__(self, namespace: str = '', executor: type[Executor] = SingleThreadedExecutor,
                 params: list[Parameter] | None = None) -> None:
        self.driver = DriverNode(namespace=namespace,
                                 parameter_overrides=[Parameter('port', value='mock'),
                                                      *(params or [])])
        self.driver.trigger_configure()
        self.driver.trigger_activate()
        self.node = rclpy.create_node('driver_node_test')
        self.ex = executor()
        self.ex.add_node(self.driver)
        self.ex.add_node(self.node)
        rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        ns = namespace.rstrip('/')
        self.pub = self.node.create_publisher(Twist, f'{ns}/cmd_vel', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.odom: list[Odometry] = []
        self.state: list[StepperState] = []
        self.diag: list[DiagnosticArray] = []
        self.node.create_subscription(Odometry, f'{ns}/odom', self.odom.append, rel)
        self.node.create_subscription(StepperState, f'{ns}/base/state', self.state.append, rel)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, rel)

    def until(self, cond: Callable[[], bool], timeout_s: float, what: str,
              cmd: tuple[float, float, float] | None = None) -> None:
        end = time.monotonic() + timeout_s
        next_pub = 0.0
        while time.monotonic() < end:
            if cmd is not None and time.monotonic() >= next_pub:
                m = Twist()
                m.linear.x, m.linear.y, m.angular.z = cmd
                self.pub.publish(m)
                next_pub = time.monotonic() + 0.05
            if cond():
                return
            self.ex.spin_once(timeout_sec=0.01)
        raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')

    def call(self, name: str) -> Trigger.Response:
        cli = self.node.create_client(Trigger, name)
        self.until(cli.service_is_ready, 5.0, f'service {name}')
        fut = cli.call_async(Trigger.Request())
        self.until(fut.done, 5.0, f'{name} response')
        res = fut.result()
        assert res is not None
        return res

    def close(self) -> None:
        self.driver.stop_motors()
        self.ex.shutdown()
        self.driver.destroy_node()
        self.node.destroy_node()


@pytest.fixture(params=['single_threaded'])
def h(request: pytest.FixtureRequest) -> Iterator[Harness]:
    rclpy.init()
    # driver_node's main spins on the EventsExecutor; tests marked with it run on both.
    harness = Harness(executor=EventsExecutor if request.param == 'events' else
                      SingleThreadedExecutor)
    try:
        yield harness
    finally:
        harness.close()
        rclpy.try_shutdown()


@pytest.mark.parametrize('h', ['single_threaded', 'events'], indirect=True)
def test_drives_forward_and_publishes_odom_state_with_frames(h: Harness) -> None:
    h.until(lambda: bool(h.state) and h.state[-1].link_up, 5.0, 'link up')
    h.until(lambda: bool(h.odom) and h.odom[-1].pose.pose.position.x > 0.05, 5.0, 'moved 5 cm',
            cmd=(0.2, 0.0, 0.0))
    o = h.odom[-1]
    assert (o.header.frame_id, o.child_frame_id) == ('odom', 'base_link')
    assert abs(o.pose.pose.position.y) < 1e-3
    assert o.pose.covariance[0] > 0 and o.pose.covariance[35] > 0
    assert o.twist.twist.linear.x == pytest.approx(0.2, abs=0.01)
    assert h.state[-1].enabled and not h.state[-1].estop
    assert max(abs(r) for r in h.state[-1].commanded_steps_per_s) > 0


def test_base_state_comes_at_once_when_the_wheels_start_or_stop_and_else_at_its_rate() -> None:
    """``state_rate_hz`` 0.1 (one every 10 s): a start and a stop are still shown at once."""
    rclpy.init()
    h = Harness(params=[Parameter('state_rate_hz', value=0.1)])
    try:
        h.until(lambda: bool(h.state) and h.state[-1].link_up, 5.0, 'link up')
        h.until(lambda: bool(h.state) and any(h.state[-1].rate_steps_per_s), 2.0,
                'a base/state with the wheels turning', cmd=(0.2, 0.0, 0.0))
        h.until(lambda: bool(h.odom) and h.odom[-1].twist.twist.linear.x > 0.19, 3.0,
                'full speed', cmd=(0.2, 0.0, 0.0))
        n = len(h.state)
        _spin_for(h, 1.5, cmd=(0.2, 0.0, 0.0))     # a steady drive
        assert len(h.state) <= n + 1, 'base/state while nothing a person sees changed'
        h.until(lambda: h.state[-1].commanded_steps_per_s.tolist() == [0.0] * 4, 1.0,
                'the stop command shown at once', cmd=(0.0, 0.0, 0.0))
        h.until(lambda: not any(h.state[-1].rate_steps_per_s), 1.0,
                'the wheels at rest shown at once', cmd=(0.0, 0.0, 0.0))
    finally:
        h.close()
        rclpy.try_shutdown()


def _spin_for(h: Harness, seconds: float, cmd: tuple[float, float, float]) -> None:
    """Spin (publishing ``cmd`` at 20 Hz) for a sampling window."""
    end = time.monotonic() + seconds
    h.until(lambda: time.monotonic() >= end, seconds + 5.0, 'the sampling window', cmd=cmd)


def test_nan_command_stops_and_node_survives(h: Harness) -> None:
    h.until(lambda: bool(h.odom) and h.odom[-1].twist.twist.linear.x > 0.19, 5.0, 'moving',
            cmd=(0.2, 0.0, 0.0))
    h.until(lambda: h.state[-1].commanded_steps_per_s.tolist() == [0.0] * 4, 2.0, 'zero',
            cmd=(math.nan, 0.0, 0.0))
    h.until(lambda: h.odom[-1].twist.twist.linear.x == 0.0, 3.0, 'stopped',
            cmd=(math.nan, 0.0, 0.0))
    h.until(lambda: h.odom[-1].twist.twist.linear.x > 0.1, 5.0, 'moving again',
            cmd=(0.2, 0.0, 0.0))


def test_estop_service_latches_until_clear(h: Harness) -> None:
    h.until(lambda: bool(h.state) and h.state[-1].link_up, 5.0, 'link up')
    res = h.call('/driver_node/estop')
    assert res.success
    h.until(lambda: h.state[-1].estop and not h.state[-1].enabled, 2.0, 'estop reported',
            cmd=(0.2, 0.0, 0.0))
    assert h.state[-1].link_up
    h.until(lambda: h.state[-1].rate_steps_per_s.tolist() == [0.0] * 4, 1.0, 'rates zero',
            cmd=(0.2, 0.0, 0.0))
    assert h.call('/driver_node/clear_estop').success
    h.until(lambda: not h.state[-1].estop and max(h.state[-1].rate_steps_per_s) > 0, 3.0,
            'moving after clear', cmd=(0.2, 0.0, 0.0))


def test_parameters_validated_together_and_live(h: Harness) -> None:
    bad = h.driver.set_parameters([Parameter('wheel_order', value=['front_left'] * 4)])
    assert not bad[0].successful and 'wheel_order' in bad[0].reason
    bad = h.driver.set_parameters([Parameter('drive', value='tank')])
    assert not bad[0].successful and 'drive' in bad[0].reason
    ok = h.driver.set_parameters([Parameter('max_step_rate', value=1000.0)])
    assert ok[0].successful
    h.until(lambda: bool(h.state) and h.state[-1].link_up
            and max(abs(r) for r in h.state[-1].commanded_steps_per_s) > 0, 5.0, 'commanding',
            cmd=(0.5, 0.0, 0.0))
    assert max(abs(r) for r in h.state[-1].commanded_steps_per_s) == 1000.0
    ro = h.driver.set_parameters([Parameter('port', value='/dev/null')])
    assert not ro[0].successful


@pytest.mark.parametrize('h', ['single_threaded', 'events'], indirect=True)
def test_lifecycle_deactivate_stops_and_reactivate_resumes(h: Harness) -> None:
    h.until(lambda: bool(h.state) and h.state[-1].link_up
            and max(h.state[-1].rate_steps_per_s) > 0, 5.0, 'moving', cmd=(0.2, 0.0, 0.0))
    h.driver.trigger_deactivate()
    core = h.driver.core
    assert core is not None and not core.link_up
    h.driver.trigger_cleanup()
    assert h.driver.core is None
    h.driver.trigger_configure()
    h.driver.trigger_activate()
    n = len(h.state)
    h.until(lambda: len(h.state) > n and h.state[-1].link_up
            and max(h.state[-1].rate_steps_per_s) > 0, 5.0, 'moving again', cmd=(0.2, 0.0, 0.0))


def test_topics_are_relative_and_follow_the_namespace() -> None:
    rclpy.init()
    h = Harness(namespace='/robot1')
    try:
        names = dict(h.driver.get_topic_names_and_types())
        for topic in ('/robot1/cmd_vel', '/robot1/odom', '/robot1/base/state', '/diagnostics'):
            assert topic in names, f'{topic} not in {sorted(names)}'
        assert not {'/cmd_vel', '/odom', '/base/state'} & set(names)
        h.until(lambda: bool(h.odom) and h.odom[-1].pose.pose.position.x > 0.02, 5.0,
                'moved 2 cm, commanded on /robot1/cmd_vel', cmd=(0.2, 0.0, 0.0))
        h.until(lambda: bool(h.diag), 3.0, '/diagnostics (global, outside the namespace)')
        assert bool(h.state) and h.state[-1].link_up
    finally:
        h.close()
        rclpy.try_shutdown()


def _sim_target(h: Harness) -> tuple[int, ...]:
    core = h.driver.core
    assert core is not None and isinstance(core._link, SimLink)
    return tuple(core._link.sim.snapshot().target)


@pytest.mark.parametrize('h', ['single_threaded', 'events'], indirect=True)
def test_fresh_cmd_vel_is_written_by_the_callback_not_the_timer(h: Harness) -> None:
    h.until(lambda: bool(h.state) and h.state[-1].link_up
            and max(h.state[-1].commanded_steps_per_s) > 0, 5.0, 'commanding',
            cmd=(0.1, 0.0, 0.0))
    h.driver._timer.cancel()  # no heartbeat any more: only the cmd_vel path can send
    core = h.driver.core
    assert core is not None
    frames = core._link.sim.frames_rx if isinstance(core._link, SimLink) else 0
    want = kin.twist_to_step_rates(core.kin, kin.Twist2D(0.2, 0.0, 0.3)).rates
    h.until(lambda: _sim_target(h) == want, 3.0, 'the MCU applies the new command',
            cmd=(0.2, 0.0, 0.3))
    # A burst of different commands inside one min_send_interval_s: the first is written at
    # once, the rest wait; the one-shot flush timer sends the last one when the gap ends.
    last = (0.0, 0.0, 0.0)
    for i in range(20):
        last = (0.05 + 0.01 * i, 0.0, 0.0)
        m = Twist()
        m.linear.x, m.linear.y, m.angular.z = last
        h.pub.publish(m)
    want_last = kin.twist_to_step_rates(core.kin, kin.Twist2D(*last)).rates
    h.until(lambda: _sim_target(h) == want_last, 3.0, 'the last command of the burst')
    assert isinstance(core._link, SimLink)
    sent = core._link.sim.frames_rx - frames
    assert 2 <= sent < 20 + 1  # not one frame per message of the burst


# --- hostile input: huge commands, callback faults, bad parameters, a failing start --------


def _diag(h: Harness) -> dict[str, str]:
    return {kv.key: kv.value for kv in h.diag[-1].status[0].values}


@pytest.mark.parametrize('h', ['single_threaded', 'events'], indirect=True)
@pytest.mark.parametrize('cmd', [(1e308, 0.0, 0.0), (-1e308, 1e308, 0.0), (0.0, 0.0, 1e308),
                                 (7e305, 7e305, 7e305), (1.7976931348623157e308, 0.0, -1e-300)])
def test_huge_finite_cmd_vel_saturates_in_its_direction_and_the_node_goes_on(
        h: Harness, cmd: tuple[float, float, float]) -> None:
    h.until(lambda: bool(h.state) and h.state[-1].link_up, 5.0, 'link up')
    n = len(h.odom)
    want = kin.twist_to_step_rates(kin.KinematicsParams(), kin.Twist2D(*cmd))
    assert want.limit is kin.CommandLimit.OUT_OF_RANGE and max(map(abs, want.rates)) == 4000
    h.until(lambda: h.state[-1].commanded_steps_per_s.tolist() == [float(r) for r in want.rates],
            3.0, 'the saturated command', cmd=cmd)
    h.until(lambda: len(h.odom) > n + 20, 3.0, 'odom still published', cmd=cmd)
    assert h.driver.guard.total == 0  # handled by the core, not by the guard
    h.until(lambda: bool(h.diag) and int(_diag(h)['commands_limited']) > 0, 3.0,
            'commands_limited in /diagnostics', cmd=cmd)
    h.until(lambda: h.state[-1].commanded_steps_per_s.tolist() == [0.0] * 4, 3.0, 'zero again',
            cmd=(0.0, 0.0, 0.0))


@pytest.mark.parametrize('h', ['single_threaded', 'events'], indirect=True)
def test_an_exception_in_a_callback_is_caught_counted_and_answered_with_zero(
        h: Harness, monkeypatch: pytest.MonkeyPatch) -> None:
    h.until(lambda: bool(h.state) and h.state[-1].link_up
            and max(h.state[-1].commanded_steps_per_s) > 0, 5.0, 'moving', cmd=(0.2, 0.0, 0.0))
    core = h.driver.core
    assert core is not None

    def boom(twist: kin.Twist2D, now_s: float) -> bool:
        raise ValueError('cannot convert float NaN to integer')

    monkeypatch.setattr(core, 'set_command', boom)
    h.until(lambda: h.state[-1].commanded_steps_per_s.tolist() == [0.0] * 4, 3.0,
            'zero rates after the fault', cmd=(0.2, 0.0, 0.0))
    n = len(h.odom)
    h.until(lambda: len(h.odom) > n + 10, 3.0, 'odom still published', cmd=(0.2, 0.0, 0.0))
    h.until(lambda: bool(h.diag) and int(_diag(h)['callback_faults']) > 0, 3.0,
            'callback_faults in /diagnostics', cmd=(0.2, 0.0, 0.0))
    d = _diag(h)
    assert 'cmd_vel: ValueError: cannot convert float NaN' in d['callback_fault_last']
    assert h.diag[-1].status[0].message.startswith('callback fault')
    monkeypatch.undo()
    h.until(lambda: max(h.state[-1].commanded_steps_per_s) > 0, 3.0, 'moving again',
            cmd=(0.2, 0.0, 0.0))


@pytest.mark.parametrize(('name', 'value', 'match'), [
    ('pose_covariance_diagonal', [math.nan] * 6, 'must be finite'),
    ('twist_covariance_diagonal', [1.0, 1.0, math.inf, 1.0, 1.0, 1.0], 'must be finite'),
    ('pose_covariance_diagonal', [-1.0] * 6, 'outside'),
    ('pose_covariance_diagonal', [1.0] * 5, 'expected 6'),
    ('wheel_radius_m', math.nan, 'wheel_radius_m.*(must be finite|out of range)'),
    ('max_step_rate', -1.0, 'max_step_rate.*(outside|out of range)'),
    ('wheel_order', ['front_left', 'front_right', 'rear_left', 'rear_rihgt'], 'rear_rihgt'),
    ('invert', [True, False], 'expected 4'),
    ('min_send_interval_s', 0.1, 'exceeds the heartbeat period'),
    ('send_rate_hz', math.inf, 'send_rate_hz.*(must be finite|out of range)'),
    ('cmd_timout_s', 1.0, 'did you mean cmd_timeout_s'),
])
def test_bad_parameter_sets_are_refused_with_the_reason(h: Harness, name: str, value: object,
                                                        match: str) -> None:
    res = h.driver.set_parameters([Parameter(name, value=value)])
    assert not res[0].successful
    assert re.search(match, res[0].reason), res[0].reason
    assert h.driver.params.values.pose_covariance_diagonal == (1e-3, 1e-3, 1e6, 1e6, 1e6, 3e-3)


def test_integer_for_a_float_parameter_is_accepted(h: Harness) -> None:
    assert h.driver.set_parameters([Parameter('send_rate_hz', value=25)])[0].successful
    assert h.driver.params.values.send_rate_hz == 25.0


def test_bad_start_up_parameter_is_a_param_error() -> None:
    rclpy.init()
    try:
        with pytest.raises(ParamError, match='pose_covariance_diagonal: must be finite'):
            DriverNode(parameter_overrides=[
                Parameter('port', value='mock'),
                Parameter('pose_covariance_diagonal', value=[math.nan] * 6)])
    finally:
        rclpy.try_shutdown()


class _FailingConfigure(DriverNode):
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._configure_error = 'port /dev/nowhere: no such device'
        return TransitionCallbackReturn.FAILURE


def test_run_nodes_exits_failure_when_configure_fails() -> None:
    code = run_nodes([lambda: _FailingConfigure(parameter_overrides=[
        Parameter('port', value='mock')])], 'driver_node', args=[])
    assert code == EXIT_FAILURE


def _run_cli(*ros_args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'apf_base_driver.driver_node', '--ros-args',
                           '-p', 'port:=mock', *ros_args], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ), check=False)


@pytest.mark.parametrize(('arg', 'match'), [
    ('pose_covariance_diagonal:=[.nan, .nan, .nan, .nan, .nan, .nan]', 'must be finite'),
    ('max_step_rate:=-1.0', 'max_step_rate out of range'),
    ('drive:=tank', 'not one of mecanum, differential'),
    ('wheel_radus_m:=0.05', 'did you mean wheel_radius_m'),
])
def test_cli_bad_parameter_exits_2_with_a_one_line_reason(arg: str, match: str) -> None:
    res = _run_cli('-p', arg)
    assert res.returncode == EXIT_CONFIG, res.stdout + res.stderr
    out = res.stdout + res.stderr
    assert match in out
    assert 'Traceback' not in out
