"""``driver_node``'s parameters: one table, the single source of names, ranges and rules.

:class:`DriverTable` declares every parameter once (:func:`apf_common.params.param`: default,
description with unit, range, choices, read-only); :class:`apf_common.node.ParamBinding` turns
it into ROS declarations and validates every set request against the whole table. The core's
typed parameters are derived from it by field name (:meth:`DriverTable.kinematics`,
:meth:`DriverTable.driver_params`), so no name is written twice. Pure: no ROS imports.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from apf_common.params import ParamTable, param

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p
from apf_base_driver.driver_core import DriverParams, check_params

_KIN_FIELDS = tuple(f.name for f in dataclasses.fields(kin.KinematicsParams))
_CORE_FIELDS = tuple(f.name for f in dataclasses.fields(DriverParams))


@dataclass(frozen=True)
class DriverTable(ParamTable):
    """Every ``driver_node`` parameter (config/driver.yaml sets them for the robot)."""

    TABLE_NAME: ClassVar[str] = 'driver_node'

    port: str = param('/dev/apf_base', 'serial device (udev symlink), a pty path printed by '
                      'mock_mcu, or "mock" for the in-process simulator', read_only=True)
    baud: int = param(p.BAUD, "UART speed [bit/s] (the firmware's UART_BAUD)", 1200, 4_000_000,
                      read_only=True)
    autostart: bool = param(True, 'configure and activate at start-up', read_only=True)
    drive: str = param(kin.DriveType.MECANUM.value, '"mecanum" (holonomic) or "differential" '
                       '(skid-steer, vy ignored)', choices=tuple(t.value for t in kin.DriveType))
    wheel_radius_m: float = param(0.04, 'wheel radius [m]', 0.005, 0.5)
    wheel_separation_x_m: float = param(0.24, 'front axle to rear axle [m]', 0.01, 3.0)
    wheel_separation_y_m: float = param(0.32, 'left to right wheel centres (effective track for '
                                        'skid-steer) [m]', 0.01, 3.0)
    steps_per_rev: int = param(200, 'motor full steps per revolution', 1, 100_000)
    microsteps: int = param(8, 'driver microstep setting', 1, 256)
    gear_ratio: float = param(1.0, 'motor revs per wheel rev', 0.01, 1000.0)
    max_step_rate: float = param(4000.0, 'step rate limit [steps/s]; all wheels scale together '
                                 'above it', 1.0, 1e6)
    max_step_accel: float = param(4000.0, 'acceleration the firmware ramps with [steps/s^2]; for '
                                  'port=mock the simulator uses it', 1.0, 1e7)
    wheel_order: tuple[str, ...] = param(kin.WHEEL_NAMES, 'logical wheel (front_left, '
                                         'front_right, rear_left, rear_right) driven by '
                                         'microcontroller channel 0..3',
                                         choices=kin.WHEEL_NAMES, length=4)
    invert: tuple[bool, ...] = param((False, True, False, True), 'per channel: true if the motor '
                                     'turns backwards for a forward wheel', length=4)
    send_rate_hz: float = param(25.0, 'the loop [Hz]: read STATUS, publish odom (newest '
                                'STATUS), watchdogs, heartbeat; a changed cmd_vel is sent at '
                                'once', 5.0, 200.0)
    heartbeat_s: float = param(0.1, 'steady rates the MCU has ACKed are repeated after this long '
                               '[s] (at most a third of its watchdog is used; unACKed ones after '
                               'two loop periods)', 0.005, 1.0)
    min_send_interval_s: float = param(0.005, 'minimum gap between two command-driven SET_RATES '
                                       '[s] (>= one frame on the wire, <= 1/send_rate_hz): '
                                       'bounds the line load when cmd_vel floods', 0.001, 0.2)
    state_rate_hz: float = param(10.0, 'rate of base/state (for people and tests; published '
                                 'only while subscribed, and at once when the wheels start or '
                                 'stop or the link, enable, ESTOP or watchdog flags change) '
                                 '[Hz]', 0.1, 200.0)
    cmd_timeout_s: float = param(0.5, 'no cmd_vel for this long → zero rates [s]', 0.05, 10.0)
    status_timeout_s: float = param(0.25, 'no STATUS for this long → link lost, reconnect [s]',
                                    0.05, 5.0)
    odom_frame_id: str = param('odom', 'odometry frame', read_only=True)
    base_frame_id: str = param('base_link', 'robot frame', read_only=True)
    pose_covariance_diagonal: tuple[float, ...] = param(
        (1e-3, 1e-3, 1e6, 1e6, 1e6, 3e-3), 'odom pose variances x, y, z, roll, pitch, yaw [m^2, '
        'rad^2] (open-loop stepper odometry; 1e6 = not measured)', 0.0, 1e12, length=6)
    twist_covariance_diagonal: tuple[float, ...] = param(
        (1e-4, 1e-4, 1e6, 1e6, 1e6, 1e-3), 'odom twist variances vx, vy, vz, wx, wy, wz '
        '[(m/s)^2, (rad/s)^2]', 0.0, 1e12, length=6)

    def cross_errors(self) -> list[str]:
        """Rules between fields: a usable port, one channel per wheel, consistent timing."""
        errors = []
        if not self.port.strip():
            errors.append('port: empty; give the serial device, a pty path or "mock"')
        for name in ('odom_frame_id', 'base_frame_id'):
            if not getattr(self, name).strip():
                errors.append(f'{name}: empty; give a frame id')
        if sorted(self.wheel_order) != sorted(kin.WHEEL_NAMES):
            errors.append(f'wheel_order: must name each of {", ".join(kin.WHEEL_NAMES)} once, '
                          f'got {list(self.wheel_order)}')
            return errors
        why = check_params(self.driver_params(), self.baud)
        if why:
            errors.append(why)
        return errors

    def kinematics(self) -> kin.KinematicsParams:
        """The geometry and motor fields as the core's :class:`KinematicsParams`."""
        values: dict[str, Any] = {n: getattr(self, n) for n in _KIN_FIELDS}
        values['drive'] = kin.DriveType(self.drive)
        return kin.KinematicsParams(**values)

    def driver_params(self) -> DriverParams:
        """The host timing fields as the core's :class:`DriverParams` (the rest keep defaults)."""
        return DriverParams(**{n: getattr(self, n) for n in _CORE_FIELDS if hasattr(self, n)})

    @staticmethod
    def kinematics_changed(changed: dict[str, Any]) -> bool:
        """Whether a change touches the kinematics."""
        return any(n in _KIN_FIELDS for n in changed)

    @staticmethod
    def timing_changed(changed: dict[str, Any]) -> bool:
        """Whether a change touches the host timing."""
        return any(n in _CORE_FIELDS for n in changed)
