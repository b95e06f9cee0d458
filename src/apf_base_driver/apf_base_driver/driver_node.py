"""``driver_node``: ``cmd_vel`` → step rates over the serial link; step counters → ``odom``.

A lifecycle node (it owns hardware): *configure* builds the core and opens the port lazily,
*activate* starts the loop (HELLO check → ENABLE → SET_RATES at ``send_rate_hz``), *deactivate*
and shutdown send zero then ESTOP. With ``autostart`` (default) it configures and activates itself.
A fresh ``cmd_vel`` that changes the rates is written at once (at most one SET_RATES per
``min_send_interval_s``); the timer's SET_RATES is the heartbeat. Topic names are relative
(``cmd_vel``, ``odom``, ``base/state``), so ``-r __ns:=/robot1`` moves them; ``/diagnostics`` stays
absolute (the ROS convention). All protocol and state-machine logic is in
:mod:`apf_base_driver.driver_core`; the parameters are one table, :mod:`apf_base_driver.params`.

Every callback runs inside :class:`apf_common.node.CallbackGuard`: whatever one message makes it
raise is logged (rate-limited), counted in ``/diagnostics`` (``callback_faults``), answered with
zero rates, and the node goes on. ``main`` is :func:`apf_common.node.main_for`: exit 2 for invalid
parameters, 1 when configure/activate fail; zero then ESTOP on every fault and on shutdown.
"""
from __future__ import annotations

import math
import statistics
import time
from typing import Any

from apf_common.cadence import Cadence
from apf_common.node import CallbackGuard, ParamBinding, StartupError, main_for
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.serialization import deserialize_message
from rclpy.service import Service
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from apf_base_driver import kinematics as kin
from apf_base_driver import qos
from apf_base_driver.driver_core import DriverCore, Phase
from apf_base_driver.link import ByteLink, SerialLink, SimLink
from apf_base_driver.mcu_sim import McuConfig, McuSim
from apf_base_driver.params import DriverTable
from apf_base_driver.protocol import StatusFlag
from apf_common import cdr
from apf_msgs.msg import StepperState


def _covariance(diagonal: tuple[float, ...]) -> list[float]:
    """A 6x6 row-major covariance with ``diagonal`` on its diagonal."""
    return [float(diagonal[i // 6]) if i % 7 == 0 else 0.0 for i in range(36)]


class DriverNode(LifecycleNode):
    """The base driver node; see the module docstring and README.md."""

    def __init__(self, **kwargs: Any) -> None:
        # Undeclared names reach the table's check, which names the nearest valid one.
        kwargs.setdefault('allow_undeclared_parameters', True)
        super().__init__('driver_node', **kwargs)
        self.core: DriverCore | None = None
        self._timer: Any = None
        self._flush_timer: Any = None  # one-shot: sends a command held back by the gap
        self._entities: list[Any] = []
        self._last_diag = 0.0
        self._state_cadence = Cadence()  # base/state at state_rate_hz (monotonic clock)
        self._state_sent: tuple[bool, ...] | None = None  # _state_key of the last base/state
        self._warned_at: dict[str, float] = {}
        self._configure_error = ''
        self._fault_t = -math.inf  # last callback fault [s, monotonic]
        self.guard = CallbackGuard(self, on_fault=self._safe_output)
        self.params = ParamBinding(self, DriverTable, self._on_params)
        self._derive(self.params.values)

    def _derive(self, table: DriverTable) -> None:
        """Per-message constants computed once per parameter change, not once per message.

        The Odometry is a serialized template (``apf_common.cdr``): its frames and covariances
        are written here, the 50 Hz publish only packs stamp, pose and twist into it.
        """
        self._odom_cdr = cdr.OdometryTemplate(
            table.odom_frame_id, table.base_frame_id,
            _covariance(table.pose_covariance_diagonal),
            _covariance(table.twist_covariance_diagonal))

    def startup(self) -> None:
        """With ``autostart``: configure, then activate (called by ``run_nodes``).

        Raises:
            StartupError: a transition failed; the message says which and why.
        """
        if not self.params.values.autostart:
            self.get_logger().info('autostart is false: waiting for lifecycle transitions')
            return
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise StartupError(f'driver_node: configure failed: {self._configure_error or "?"}; '
                               'fix it and start again (motors stay stopped)')
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            raise StartupError('driver_node: activate failed; motors stay stopped')

    def stop_safely(self) -> None:
        """Shutdown's safe output: zero, then ESTOP (``run_nodes`` calls it)."""
        self.stop_motors()

    # --- lifecycle ---------------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the core; the port is opened (and retried) by the loop."""
        table = self.params.values
        try:
            kinematics = table.kinematics()
        except kin.KinematicsError as exc:  # the table checked it; kept as a last guard
            self._configure_error = f'bad kinematics parameters: {exc}'
            self.get_logger().error(self._configure_error)
            return TransitionCallbackReturn.FAILURE
        self._configure_error = ''
        port, baud = table.port, table.baud
        if port == 'mock':
            sim = McuSim(McuConfig(max_step_rate=int(kinematics.max_step_rate),
                                   max_step_accel=int(kinematics.max_step_accel)),
                         t0_s=time.monotonic())

            def open_link() -> ByteLink:
                return SimLink(sim)
        else:
            def open_link() -> ByteLink:
                return SerialLink(port, baud)
        self.core = DriverCore(open_link, kinematics, table.driver_params())
        g = self.guard.wrap
        # Relative names: a namespace (-r __ns:=/robot1) moves them; /diagnostics is global by
        # ROS convention (one aggregator per system).
        self._pub_odom = self.create_publisher(Odometry, 'odom', qos.odom())
        self._pub_state = self.create_publisher(StepperState, 'base/state', qos.state())
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.state())
        self._entities = [
            self._pub_odom, self._pub_state, self._pub_diag,
            self.create_subscription(Twist, 'cmd_vel', g('cmd_vel', self._on_cmd_vel_raw),
                                     qos.cmd_vel(), raw=True),
            self.create_service(Trigger, '~/estop', g('estop', self._on_estop)),
            self.create_service(Trigger, '~/clear_estop', g('clear_estop', self._on_clear_estop)),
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

    def _safe_output(self) -> None:
        """After a callback fault: zero rates at once; the node goes on (no ESTOP latch)."""
        self._fault_t = time.monotonic()
        if self.core is not None:
            self.core.zero_command(time.monotonic())

    # --- parameters --------------------------------------------------------------------------

    def _on_params(self, old: DriverTable, new: DriverTable) -> None:
        """A validated change of the table: hand the derived params to the core."""
        changed = old.changed(new)
        self._derive(new)
        if self.core is None:
            return
        if DriverTable.kinematics_changed(changed):
            self.core.set_kinematics(new.kinematics())
        if DriverTable.timing_changed(changed):
            self.core.set_params(new.driver_params())
            if 'send_rate_hz' in changed and self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = None
                self._start_timer()

    def _start_timer(self) -> None:
        period = 1.0 / self.params.values.send_rate_hz
        self._timer = self.create_timer(period, self.guard.wrap('tick', self._tick))
        if self._flush_timer is None:
            self._flush_timer = self.create_timer(period, self.guard.wrap('flush', self._flush))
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

    def _on_cmd_vel_raw(self, buf: bytes) -> None:
        """``cmd_vel`` as serialized CDR: vx, vy and wz read from the buffer (apf_common.cdr)."""
        v = cdr.twist_values(buf)
        if v is None:   # not plain little-endian CDR: the ordinary conversion
            self._on_cmd_vel(deserialize_message(buf, Twist))
        else:
            self._command(v[0], v[1], v[5])

    def _on_cmd_vel(self, msg: Twist) -> None:
        self._command(msg.linear.x, msg.linear.y, msg.angular.z)

    def _command(self, vx: float, vy: float, wz: float) -> None:
        core = self.core
        if core is None:
            return
        now = time.monotonic()
        core.set_command(kin.Twist2D(vx, vy, wz), now)
        # The one exception to "callbacks only store the input": a command that changes the
        # rates is written now instead of waiting up to 1/send_rate_hz (10 ms on average at
        # 50 Hz) for the timer. It stays cheap and bounded: one kinematics call (~30 us), one
        # 22-byte non-blocking write, at most one per min_send_interval_s (a faster command is
        # left pending for the one-shot flush timer); reading, the watchdog, the heartbeat and
        # all publishing stay in the timer. NaN/inf was already replaced by zero above, and a
        # huge finite command is scaled (direction kept) before any arithmetic can overflow.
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
        if core.events:
            self._log_events()
        now_ns = self.get_clock().now().nanoseconds
        if reports:
            # odom is stamped when the MCU measured it (McuClock), not when this tick read it.
            age_ns = int(max(0.0, now - reports[-1].measured_s) * 1e9)
            self._publish_odom(now_ns - age_ns)
        # base/state is for people and tests: at state_rate_hz, and at once when what a person
        # watching must see changes (wheels start or stop, link, enable, ESTOP, watchdog); only
        # when someone listens.
        period = 1.0 / self.params.values.state_rate_hz
        key = self._state_key()
        if (self._state_cadence.due(now, period) or key != self._state_sent) and \
                self._pub_state.get_subscription_count():
            self._publish_state(now_ns)
            self._state_sent = key
        if now - self._last_diag >= 1.0:
            self._last_diag = now
            sec, nanosec = divmod(now_ns, 1_000_000_000)
            self._publish_diagnostics(Time(sec=sec, nanosec=nanosec), now)

    def _state_key(self) -> tuple[bool, ...]:
        """What makes a base/state due at once: wheels commanded / turning, link and flags."""
        core = self.core
        assert core is not None
        rep = core.last_report
        flags = rep.status.status_flags if rep is not None else StatusFlag(0)
        return (any(core.commanded),
                rep is not None and any(rep.status.rate),
                core.link_up, StatusFlag.ENABLED in flags,
                core.estop_latched or StatusFlag.ESTOP in flags,
                StatusFlag.WATCHDOG_TRIPPED in flags)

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

    def _publish_odom(self, stamp_ns: int) -> None:
        assert self.core is not None
        pose, tw = self.core.odometry.pose, self.core.odometry.twist
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        half = pose.yaw / 2.0
        self._pub_odom.publish(self._odom_cdr.pack(
            sec, nanosec, (pose.x, pose.y, 0.0, 0.0, 0.0, math.sin(half), math.cos(half)),
            (tw.vx, tw.vy, 0.0, 0.0, 0.0, tw.wz)))

    def _publish_state(self, stamp_ns: int) -> None:
        core = self.core
        assert core is not None
        rep = core.last_report
        flags = rep.status.status_flags if rep is not None else StatusFlag(0)
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._pub_state.publish(cdr.stepper_state_cdr(
            sec, nanosec, self.params.values.base_frame_id,
            position_steps=rep.status.position if rep is not None else (0, 0, 0, 0),
            rate_steps_per_s=rep.status.rate if rep is not None else (0.0,) * 4,
            commanded_steps_per_s=core.commanded,
            link_up=core.link_up,
            enabled=rep is not None and StatusFlag.ENABLED in flags and core.link_up,
            estop=core.estop_latched or StatusFlag.ESTOP in flags,
            watchdog_tripped=rep is not None and StatusFlag.WATCHDOG_TRIPPED in flags,
            crc_errors=core.crc_errors, reconnects=core.stats.reconnects))

    def _publish_diagnostics(self, stamp: Any, now: float) -> None:
        core = self.core
        assert core is not None
        st = DiagnosticStatus(name='apf_base_driver: base link',
                              hardware_id=self.params.values.port)
        if core.phase is Phase.FAULT:
            st.level, st.message = DiagnosticStatus.ERROR, core.fault_text
        elif not core.link_up:
            st.level, st.message = DiagnosticStatus.ERROR, 'link down, reconnecting'
        elif core.estop_latched:
            st.level, st.message = DiagnosticStatus.WARN, 'ESTOP latched'
        elif now - self._fault_t < 5.0:
            st.level, st.message = DiagnosticStatus.WARN, f'callback fault: {self.guard.last_error}'
        elif core.command_scale < 1.0:
            st.level, st.message = DiagnosticStatus.WARN, 'command saturated at max_step_rate'
        else:
            st.level, st.message = DiagnosticStatus.OK, 'running'
        rtt = list(core.stats.rtt_s)
        gate = core.status_gate
        values = {
            'phase': core.phase.value, 'link_up': core.link_up,
            'reconnects': core.stats.reconnects, 'crc_errors': core.crc_errors,
            'nak': core.stats.nak, 'nak_stale_seq': core.stats.nak_stale,
            'status_frames': core.stats.status_frames,
            'status_refused': gate.refused,
            'status_refused_last': gate.last_reason if gate.refused else '',
            'frames_timed_out': core.decoder_timeouts,
            'commands_limited': core.stats.commands_limited,
            'callback_faults': self.guard.total,
            'callback_fault_last': self.guard.last_error,
            'cmd_age_s': f'{core.command_age_s(now):.3f}',
            'ack_rtt_p50_ms (tick-quantised)': f'{statistics.median(rtt) * 1e3:.1f}' if rtt
            else 'n/a',
            **self.guard.cpu_report(),   # work (callbacks) vs the process's CPU
        }
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = stamp
        msg.status = [st]
        self._pub_diag.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Console script ``driver_node``: exit 0, 2 (invalid parameters) or 1 (could not start)."""
    main_for(DriverNode, 'driver_node', events_executor=True)(args)


if __name__ == '__main__':
    main()
