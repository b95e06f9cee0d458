"""``driver_node``: ``cmd_vel`` → step rates over the serial link; step counters → ``odom``.

A lifecycle node (it owns hardware): *configure* builds the core and opens the port lazily,
*activate* starts the loop (HELLO check → ENABLE → SET_RATES at ``send_rate_hz``), *deactivate*
and shutdown send zero then ESTOP. With ``autostart`` (default) it configures and activates itself.
A fresh ``cmd_vel`` that changes the rates is written at once (at most one SET_RATES per
``min_send_interval_s``); the timer's SET_RATES is the heartbeat. Topic names are relative
(``cmd_vel``, ``odom``, ``base/state``), so ``-r __ns:=/robot1`` moves them; ``/diagnostics`` stays
absolute (the ROS convention). All protocol and state-machine logic is in
:mod:`apf_base_driver.driver_core`.
"""
from __future__ import annotations

import math
import signal
import statistics
import time
from dataclasses import replace
from types import FrameType
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.parameter import Parameter
from rclpy.service import Service
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from apf_base_driver import kinematics as kin
from apf_base_driver import qos
from apf_base_driver.config import kinematics_from_params
from apf_base_driver.driver_core import DriverCore, DriverParams, Phase, check_params
from apf_base_driver.link import ByteLink, SerialLink, SimLink
from apf_base_driver.mcu_sim import McuConfig, McuSim
from apf_msgs.msg import StepperState

KIN_PARAMS = ('drive', 'wheel_radius_m', 'wheel_separation_x_m', 'wheel_separation_y_m',
              'steps_per_rev', 'microsteps', 'gear_ratio', 'max_step_rate', 'max_step_accel',
              'wheel_order', 'invert')
CORE_PARAMS = ('send_rate_hz', 'min_send_interval_s', 'cmd_timeout_s', 'status_timeout_s')


def _float(lo: float, hi: float, text: str, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=read_only, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


def _int(lo: int, hi: int, text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text,
                               integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])


class DriverNode(LifecycleNode):
    """The base driver node; see the module docstring and README.md."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('driver_node', **kwargs)
        d = kin.KinematicsParams()
        dp = DriverParams()
        dec = self.declare_parameter
        dec('port', '/dev/apf_base', ParameterDescriptor(
            description='serial device (udev symlink), a pty path printed by mock_mcu, or "mock" '
                        'for the in-process simulator', read_only=True))
        dec('baud', 115200, ParameterDescriptor(description='UART speed [bit/s]', read_only=True))
        dec('autostart', True, ParameterDescriptor(
            description='configure and activate at start-up', read_only=True))
        dec('drive', d.drive.value, ParameterDescriptor(
            description='"mecanum" (holonomic) or "differential" (skid-steer, vy ignored)'))
        dec('wheel_radius_m', d.wheel_radius_m, _float(0.005, 0.5, 'wheel radius [m]'))
        dec('wheel_separation_x_m', d.wheel_separation_x_m,
            _float(0.01, 3.0, 'front axle to rear axle [m]'))
        dec('wheel_separation_y_m', d.wheel_separation_y_m,
            _float(0.01, 3.0, 'left to right wheel centres (effective track for skid-steer) [m]'))
        dec('steps_per_rev', d.steps_per_rev, _int(1, 100000, 'motor full steps per revolution'))
        dec('microsteps', d.microsteps, _int(1, 256, 'driver microstep setting'))
        dec('gear_ratio', d.gear_ratio, _float(0.01, 1000.0, 'motor revs per wheel rev'))
        dec('max_step_rate', d.max_step_rate,
            _float(1.0, 1e6, 'step rate limit [steps/s]; all wheels scale together above it'))
        dec('max_step_accel', d.max_step_accel, _float(
            1.0, 1e7, 'acceleration the firmware ramps with [steps/s^2]; for port=mock the '
                      'simulator uses it'))
        dec('wheel_order', list(d.wheel_order), ParameterDescriptor(
            description='logical wheel (front_left, front_right, rear_left, rear_right) driven by '
                        'microcontroller channel 0..3'))
        dec('invert', list(d.invert), ParameterDescriptor(
            description='per channel: true if the motor turns backwards for a forward wheel'))
        dec('send_rate_hz', dp.send_rate_hz, _float(
            5.0, 200.0, 'SET_RATES heartbeat rate [Hz]; a changed cmd_vel is sent at once'))
        dec('min_send_interval_s', dp.min_send_interval_s, _float(
            0.001, 0.2, 'minimum gap between two command-driven SET_RATES [s] (>= one frame '
                        'on the wire, <= 1/send_rate_hz): bounds the line load when cmd_vel '
                        'floods'))
        dec('cmd_timeout_s', dp.cmd_timeout_s,
            _float(0.05, 10.0, 'no cmd_vel for this long → zero rates [s]'))
        dec('status_timeout_s', dp.status_timeout_s,
            _float(0.05, 5.0, 'no STATUS for this long → link lost, reconnect [s]'))
        dec('odom_frame_id', 'odom', ParameterDescriptor(description='odometry frame',
                                                         read_only=True))
        dec('base_frame_id', 'base_link', ParameterDescriptor(description='robot frame',
                                                              read_only=True))
        dec('pose_covariance_diagonal', [1e-3, 1e-3, 1e6, 1e6, 1e6, 3e-3], ParameterDescriptor(
            description='odom pose variances x, y, z, roll, pitch, yaw [m^2, rad^2] (open-loop '
                        'stepper odometry; 1e6 = not measured)'))
        dec('twist_covariance_diagonal', [1e-4, 1e-4, 1e6, 1e6, 1e6, 1e-3], ParameterDescriptor(
            description='odom twist variances vx, vy, vz, wx, wy, wz [(m/s)^2, (rad/s)^2]'))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.core: DriverCore | None = None
        self._timer: Any = None
        self._flush_timer: Any = None  # one-shot: sends a command held back by the gap
        self._entities: list[Any] = []
        self._last_diag = 0.0
        self._warned_at: dict[str, float] = {}

    # --- lifecycle ---------------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the core; the port is opened (and retried) by the loop."""
        try:
            kinematics = kinematics_from_params(self._values(KIN_PARAMS))
        except kin.KinematicsError as exc:
            self.get_logger().error(f'bad kinematics parameters: {exc}')
            return TransitionCallbackReturn.FAILURE
        port = str(self.get_parameter('port').value)
        baud = int(self.get_parameter('baud').value)
        if port == 'mock':
            sim = McuSim(McuConfig(max_step_rate=int(kinematics.max_step_rate),
                                   max_step_accel=int(kinematics.max_step_accel)),
                         t0_s=time.monotonic())

            def open_link() -> ByteLink:
                return SimLink(sim)
        else:
            def open_link() -> ByteLink:
                return SerialLink(port, baud)
        params = self._driver_params()
        why = check_params(params, baud)
        if why:
            self.get_logger().error(f'bad timing parameters: {why}')
            return TransitionCallbackReturn.FAILURE
        self.core = DriverCore(open_link, kinematics, params)
        # Relative names: a namespace (-r __ns:=/robot1) moves them; /diagnostics is global by
        # ROS convention (one aggregator per system).
        self._pub_odom = self.create_publisher(Odometry, 'odom', qos.odom())
        self._pub_state = self.create_publisher(StepperState, 'base/state', qos.state())
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.state())
        self._entities = [
            self._pub_odom, self._pub_state, self._pub_diag,
            self.create_subscription(Twist, 'cmd_vel', self._on_cmd_vel, qos.cmd_vel()),
            self.create_service(Trigger, '~/estop', self._on_estop),
            self.create_service(Trigger, '~/clear_estop', self._on_clear_estop),
        ]
        self.get_logger().info(f'configured: port {port!r}, {kinematics.drive.value}, '
                               f'{kinematics.max_wheel_speed_mps:.2f} m/s wheel speed limit')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Start the loop: connect, HELLO, ENABLE, SET_RATES."""
        self._start_timer()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the loop: zero, then ESTOP, close the port."""
        self.stop_motors()
        for timer in (self._timer, self._flush_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self._timer = self._flush_timer = None
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Forget the core and the ROS interfaces (configure builds them again)."""
        self.stop_motors()
        for entity in self._entities:
            if isinstance(entity, Service):
                self.destroy_service(entity)
            elif isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            else:
                self.destroy_publisher(entity)
        self._entities = []
        self.core = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Zero, then ESTOP."""
        self.stop_motors()
        return TransitionCallbackReturn.SUCCESS

    def stop_motors(self) -> None:
        """Zero, then ESTOP, then close the link (safe to call twice)."""
        if self.core is not None and self.core.phase is not Phase.DISCONNECTED:
            self.core.shutdown(time.monotonic())
            self._log_events()

    # --- parameters --------------------------------------------------------------------------

    def _values(self, names: tuple[str, ...], new: dict[str, Any] | None = None) -> dict[str, Any]:
        vals = {n: self.get_parameter(n).value for n in names}
        vals.update({k: v for k, v in (new or {}).items() if k in names})
        return vals

    def _driver_params(self, new: dict[str, Any] | None = None) -> DriverParams:
        v = self._values(CORE_PARAMS, new)
        return replace(DriverParams(), send_rate_hz=float(v['send_rate_hz']),
                       min_send_interval_s=float(v['min_send_interval_s']),
                       cmd_timeout_s=float(v['cmd_timeout_s']),
                       status_timeout_s=float(v['status_timeout_s']))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        try:
            kinematics = kinematics_from_params(self._values(KIN_PARAMS, new))
        except (kin.KinematicsError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        driver_params = self._driver_params(new)
        why = check_params(driver_params, int(self.get_parameter('baud').value))
        if why:
            return SetParametersResult(successful=False, reason=why)
        for name in ('pose_covariance_diagonal', 'twist_covariance_diagonal'):
            if name in new and len(new[name]) != 6:
                return SetParametersResult(successful=False, reason=f'{name} needs 6 values')
        if self.core is not None:
            if any(n in new for n in KIN_PARAMS):
                self.core.set_kinematics(kinematics)
            if any(n in new for n in CORE_PARAMS):
                rate_changed = 'send_rate_hz' in new
                self.core.set_params(driver_params)
                if rate_changed and self._timer is not None:
                    self.destroy_timer(self._timer)
                    self._timer = None
                    self._start_timer(float(new['send_rate_hz']))
        return SetParametersResult(successful=True)

    def _start_timer(self, rate_hz: float | None = None) -> None:
        hz = rate_hz if rate_hz is not None else float(self.get_parameter('send_rate_hz').value)
        self._timer = self.create_timer(1.0 / hz, self._tick)
        if self._flush_timer is None:
            self._flush_timer = self.create_timer(1.0 / hz, self._flush)
            self._flush_timer.cancel()

    def _arm_flush(self, now: float) -> None:
        """Start the one-shot flush timer if a command waits for the inter-frame gap."""
        core, timer = self.core, self._flush_timer
        if core is None or timer is None:
            return
        delay = core.pending_delay_s(now)
        if delay is None or not timer.is_canceled():
            return
        timer.timer_period_ns = max(100_000, int(delay * 1e9))  # >= 0.1 ms
        timer.reset()

    def _flush(self) -> None:
        if self._flush_timer is not None:
            self._flush_timer.cancel()
        if self.core is not None:
            now = time.monotonic()
            self.core.flush(now)
            self._arm_flush(now)

    # --- callbacks ---------------------------------------------------------------------------

    def _on_cmd_vel(self, msg: Twist) -> None:
        core = self.core
        if core is None:
            return
        now = time.monotonic()
        core.set_command(kin.Twist2D(msg.linear.x, msg.linear.y, msg.angular.z), now)
        # The one exception to "callbacks only store the input": a command that changes the
        # rates is written now instead of waiting up to 1/send_rate_hz (10 ms on average at
        # 50 Hz) for the timer. It stays cheap and bounded: one kinematics call (~30 us), one
        # 22-byte non-blocking write, at most one per min_send_interval_s (a faster command is
        # left pending for the one-shot flush timer); reading, the watchdog, the heartbeat and
        # all publishing stay in the timer. NaN/inf was already replaced by zero above.
        core.send_command(now)
        self._arm_flush(now)

    def _on_estop(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        if self.core is None:
            response.success, response.message = False, 'driver not configured'
            return response
        self.core.request_estop(time.monotonic())
        response.success, response.message = True, 'ESTOP latched: motors stopped'
        return response

    def _on_clear_estop(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        if self.core is None:
            response.success, response.message = False, 'driver not configured'
            return response
        why = self.core.clear_estop(time.monotonic())
        response.success = not why
        response.message = why or 'ESTOP cleared: motors enabled'
        return response

    def _tick(self) -> None:
        core = self.core
        if core is None:
            return
        now = time.monotonic()
        reports = core.tick(now)
        self._arm_flush(now)
        self._log_events()
        stamp = self.get_clock().now().to_msg()
        if reports:
            self._publish_odom(stamp)
        self._publish_state(stamp)
        if now - self._last_diag >= 1.0:
            self._last_diag = now
            self._publish_diagnostics(stamp, now)

    def _log_events(self) -> None:
        if self.core is None:
            return
        log = self.get_logger()
        now = time.monotonic()
        for ev in self.core.drain_events():
            key = ev.text[:40]
            if ev.level == 'warn' and now - self._warned_at.get(key, -math.inf) < 2.0:
                continue  # throttle repeated warnings (NaN flood, retrying port)
            self._warned_at[key] = now
            # rclpy binds one severity to each call site, hence three calls.
            if ev.level == 'error':
                log.error(ev.text)
            elif ev.level == 'warn':
                log.warning(ev.text)
            else:
                log.info(ev.text)

    # --- outputs -----------------------------------------------------------------------------

    def _publish_odom(self, stamp: Any) -> None:
        assert self.core is not None
        pose, tw = self.core.odometry.pose, self.core.odometry.twist
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = str(self.get_parameter('odom_frame_id').value)
        msg.child_frame_id = str(self.get_parameter('base_frame_id').value)
        msg.pose.pose.position.x = pose.x
        msg.pose.pose.position.y = pose.y
        msg.pose.pose.orientation.z = math.sin(pose.yaw / 2.0)
        msg.pose.pose.orientation.w = math.cos(pose.yaw / 2.0)
        msg.twist.twist.linear.x = tw.vx
        msg.twist.twist.linear.y = tw.vy
        msg.twist.twist.angular.z = tw.wz
        pc = list(self.get_parameter('pose_covariance_diagonal').value)
        tc = list(self.get_parameter('twist_covariance_diagonal').value)
        msg.pose.covariance = [float(pc[i // 6]) if i % 7 == 0 else 0.0 for i in range(36)]
        msg.twist.covariance = [float(tc[i // 6]) if i % 7 == 0 else 0.0 for i in range(36)]
        self._pub_odom.publish(msg)

    def _publish_state(self, stamp: Any) -> None:
        core = self.core
        assert core is not None
        msg = StepperState()
        msg.header.stamp = stamp
        msg.header.frame_id = str(self.get_parameter('base_frame_id').value)
        rep = core.last_report
        if rep is not None:
            msg.position_steps = list(rep.status.position)
            msg.rate_steps_per_s = [float(r) for r in rep.status.rate]
            flags = rep.status.flags
            msg.enabled = bool(flags & 1) and core.link_up
            msg.watchdog_tripped = bool(flags & 4)
        msg.commanded_steps_per_s = [float(r) for r in core.commanded]
        msg.link_up = core.link_up
        msg.estop = core.estop_latched or bool(rep is not None and rep.status.flags & 2)
        msg.crc_errors = core.crc_errors
        msg.reconnects = core.stats.reconnects
        self._pub_state.publish(msg)

    def _publish_diagnostics(self, stamp: Any, now: float) -> None:
        core = self.core
        assert core is not None
        st = DiagnosticStatus(name='apf_base_driver: base link', hardware_id=str(
            self.get_parameter('port').value))
        if core.phase is Phase.FAULT:
            st.level, st.message = DiagnosticStatus.ERROR, core.fault_text
        elif not core.link_up:
            st.level, st.message = DiagnosticStatus.ERROR, 'link down, reconnecting'
        elif core.estop_latched:
            st.level, st.message = DiagnosticStatus.WARN, 'ESTOP latched'
        elif core.command_scale < 1.0:
            st.level, st.message = DiagnosticStatus.WARN, 'command saturated at max_step_rate'
        else:
            st.level, st.message = DiagnosticStatus.OK, 'running'
        rtt = list(core.stats.rtt_s)
        values = {
            'phase': core.phase.value, 'link_up': core.link_up,
            'reconnects': core.stats.reconnects, 'crc_errors': core.crc_errors,
            'nak': core.stats.nak, 'status_frames': core.stats.status_frames,
            'cmd_age_s': f'{core.command_age_s(now):.3f}',
            'ack_rtt_p50_ms (tick-quantised)': f'{statistics.median(rtt) * 1e3:.1f}' if rtt
            else 'n/a',
        }
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = stamp
        msg.status = [st]
        self._pub_diag.publish(msg)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def main(args: list[str] | None = None) -> None:
    """Console script ``driver_node``."""
    # SIGTERM/SIGINT become KeyboardInterrupt in the main thread, so the context stays valid until
    # the finally block has sent zero + ESTOP (rclpy's own handler invalidates it mid-callback).
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    node = DriverNode()
    try:
        if node.get_parameter('autostart').value:
            node.trigger_configure()
            node.trigger_activate()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.stop_motors()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
