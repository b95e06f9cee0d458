"""Base kinematics: body twist ↔ wheel speeds ↔ motor step rates, and step counts → odometry.

Pure maths, no ROS. Wheels are named in a fixed logical order (front-left, front-right, rear-left,
rear-right); ``wheel_order`` says which logical wheel each microcontroller channel drives and
``invert`` flips a channel's direction (the right-hand motors are usually mounted mirrored).

A positive wheel speed rolls that wheel towards +x (forward). Mecanum rollers are in the usual
"X" arrangement seen from above (rollers of FL and RR parallel), which gives::

    w_fl = (vx - vy - k wz) / r      w_fr = (vx + vy + k wz) / r
    w_rl = (vx + vy - k wz) / r      w_rr = (vx - vy + k wz) / r      with k = (lx + ly)

where lx, ly are half the wheel separations along x and y. Differential (skid-steer) ignores vy:
left wheels (vx - ly wz) / r, right wheels (vx + ly wz) / r.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from apf_common.geometry import Pose2D, Twist2D

WHEEL_NAMES = ('front_left', 'front_right', 'rear_left', 'rear_right')
INT32_MOD = 1 << 32


class DriveType(enum.Enum):
    """Wheel arrangement."""

    MECANUM = 'mecanum'
    DIFFERENTIAL = 'differential'


class KinematicsError(ValueError):
    """Inconsistent kinematics parameters."""


class CommandLimit(enum.Enum):
    """What :func:`twist_to_step_rates` had to do to the requested twist."""

    NONE = 'none'  # within max_step_rate
    SATURATED = 'saturated'  # all wheels scaled by one factor to respect max_step_rate
    OUT_OF_RANGE = 'out_of_range'  # a component beyond MAX_TWIST: scaled first, then saturated
    NON_FINITE = 'non_finite'  # NaN or infinite component: zero rates


# Largest twist component the wheel arithmetic sees [m/s, rad/s]. Beyond it a finite request
# (1e308) would overflow to inf and then NaN (inf * 0); it is scaled down, direction kept, first.
# Any real base saturates far below it, so the result is the same saturated command.
MAX_TWIST = 1.0e6


@dataclass(frozen=True)
class KinematicsParams:
    """Geometry and motor parameters of the base."""

    drive: DriveType = DriveType.MECANUM
    wheel_radius_m: float = 0.04
    wheel_separation_x_m: float = 0.24  # front axle to rear axle [m]
    wheel_separation_y_m: float = 0.32  # left wheel centre to right wheel centre [m]
    steps_per_rev: int = 200  # full steps per motor revolution
    microsteps: int = 8
    gear_ratio: float = 1.0  # motor revolutions per wheel revolution
    max_step_rate: float = 4000.0  # [steps/s]
    max_step_accel: float = 4000.0  # [steps/s^2]
    wheel_order: tuple[str, str, str, str] = WHEEL_NAMES  # logical wheel of channel 0..3
    invert: tuple[bool, bool, bool, bool] = (False, True, False, True)  # per channel

    def __post_init__(self) -> None:
        """Check the parameters; raise :class:`KinematicsError` naming the bad one."""
        for name in ('wheel_radius_m', 'wheel_separation_x_m', 'wheel_separation_y_m',
                     'gear_ratio', 'max_step_rate', 'max_step_accel'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise KinematicsError(f'{name} must be a finite number > 0, got {v}')
        if self.steps_per_rev <= 0 or self.microsteps <= 0:
            raise KinematicsError('steps_per_rev and microsteps must be > 0, got '
                                  f'{self.steps_per_rev}, {self.microsteps}')
        if sorted(self.wheel_order) != sorted(WHEEL_NAMES):
            raise KinematicsError(f'wheel_order must name each of {WHEEL_NAMES} once, got '
                                  f'{list(self.wheel_order)}')
        if len(self.invert) != len(WHEEL_NAMES):
            raise KinematicsError(f'invert needs 4 booleans, got {list(self.invert)}')

    @property
    def steps_per_rad(self) -> float:
        """Motor steps per radian of wheel rotation [steps/rad]."""
        return self.steps_per_rev * self.microsteps * self.gear_ratio / (2.0 * math.pi)

    @property
    def max_wheel_speed_mps(self) -> float:
        """Wheel rim speed at ``max_step_rate`` [m/s]."""
        return self.max_step_rate / self.steps_per_rad * self.wheel_radius_m


@dataclass(frozen=True)
class StepCommand:
    """Step rates per microcontroller channel, after saturation."""

    rates: tuple[int, int, int, int]  # [steps/s], channel order
    scale: float  # factor applied to every wheel to respect max_step_rate (1.0 = none)
    twist: Twist2D  # the twist these rates really produce
    limit: CommandLimit = CommandLimit.NONE  # what was done to the request, and why

    @property
    def reason(self) -> str:
        """Why the rates differ from the request, or ''."""
        return {CommandLimit.NONE: '',
                CommandLimit.SATURATED: 'scaled to max_step_rate (direction kept)',
                CommandLimit.OUT_OF_RANGE: f'a component beyond {MAX_TWIST:g} m/s or rad/s: '
                                           'scaled to max_step_rate (direction kept)',
                CommandLimit.NON_FINITE: 'NaN or infinite component: zero rates'}[self.limit]

    @property
    def saturated(self) -> bool:
        """Whether the request exceeded max_step_rate and all wheels were scaled down."""
        return self.scale < 1.0


def twist_to_wheel_speeds(p: KinematicsParams, t: Twist2D) -> tuple[float, float, float, float]:
    """Angular wheel speeds [rad/s] in logical order (FL, FR, RL, RR)."""
    r = p.wheel_radius_m
    lx, ly = p.wheel_separation_x_m / 2.0, p.wheel_separation_y_m / 2.0
    if p.drive is DriveType.MECANUM:
        k = lx + ly
        return ((t.vx - t.vy - k * t.wz) / r, (t.vx + t.vy + k * t.wz) / r,
                (t.vx + t.vy - k * t.wz) / r, (t.vx - t.vy + k * t.wz) / r)
    left, right = (t.vx - ly * t.wz) / r, (t.vx + ly * t.wz) / r
    return (left, right, left, right)


def wheel_deltas_to_twist(p: KinematicsParams,
                          w: tuple[float, float, float, float]) -> Twist2D:
    """Body motion from logical wheel speeds [rad/s] (or angles [rad] → displacement).

    Least-squares inverse of :func:`twist_to_wheel_speeds` (exact for consistent wheels).
    """
    fl, fr, rl, rr = w
    r = p.wheel_radius_m
    lx, ly = p.wheel_separation_x_m / 2.0, p.wheel_separation_y_m / 2.0
    if p.drive is DriveType.MECANUM:
        return Twist2D(vx=r * (fl + fr + rl + rr) / 4.0, vy=r * (-fl + fr + rl - rr) / 4.0,
                       wz=r * (-fl + fr - rl + rr) / (4.0 * (lx + ly)))
    left, right = (fl + rl) / 2.0, (fr + rr) / 2.0
    return Twist2D(vx=r * (left + right) / 2.0, vy=0.0, wz=r * (right - left) / (2.0 * ly))


def channel_to_logical(p: KinematicsParams,
                       per_channel: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Reorder channel values (steps, rates) into logical wheel order, undoing inversion."""
    out = [0.0] * 4
    for ch, name in enumerate(p.wheel_order):
        v = float(per_channel[ch])
        out[WHEEL_NAMES.index(name)] = -v if p.invert[ch] else v
    return (out[0], out[1], out[2], out[3])


def logical_to_channel(p: KinematicsParams,
                       logical: tuple[float, float, float, float]) -> tuple[float, ...]:
    """Logical wheel values → channel order, applying inversion."""
    return tuple(-logical[WHEEL_NAMES.index(name)] if p.invert[ch]
                 else logical[WHEEL_NAMES.index(name)] for ch, name in enumerate(p.wheel_order))


def twist_to_step_rates(p: KinematicsParams, t: Twist2D) -> StepCommand:
    """Step rates per channel for twist ``t``, scaled so no wheel exceeds ``max_step_rate``.

    Saturation scales every wheel by the same factor, so the direction of motion (and the ratio of
    turning to driving) is kept. Non-finite input gives zero rates and scale 0
    (:attr:`CommandLimit.NON_FINITE`). A finite request too large for the arithmetic (a component
    beyond :data:`MAX_TWIST`) is scaled down to it first, direction kept
    (:attr:`CommandLimit.OUT_OF_RANGE`); it then saturates like any fast request.
    """
    if not (math.isfinite(t.vx) and math.isfinite(t.vy) and math.isfinite(t.wz)):
        return StepCommand((0, 0, 0, 0), 0.0, Twist2D(), CommandLimit.NON_FINITE)
    if p.drive is DriveType.DIFFERENTIAL:
        t = Twist2D(t.vx, 0.0, t.wz)
    big = max(abs(t.vx), abs(t.vy), abs(t.wz))
    pre = 1.0
    if big > MAX_TWIST:
        pre = MAX_TWIST / big  # < 1; each product stays finite (|v| * pre <= MAX_TWIST)
        t = Twist2D(t.vx * pre, t.vy * pre, t.wz * pre)
    spr = p.steps_per_rad
    rates = [w * spr for w in logical_to_channel(p, twist_to_wheel_speeds(p, t))]
    peak = max(abs(v) for v in rates)
    scale = 1.0 if peak <= p.max_step_rate else p.max_step_rate / peak
    ints = tuple(round(v * scale) for v in rates)
    limit = (CommandLimit.OUT_OF_RANGE if pre < 1.0 else
             CommandLimit.SATURATED if scale < 1.0 else CommandLimit.NONE)
    # Rounding could push a wheel at the limit 0.5 step/s over it.
    lim = int(p.max_step_rate)
    clipped = (max(-lim, min(lim, ints[0])), max(-lim, min(lim, ints[1])),
               max(-lim, min(lim, ints[2])), max(-lim, min(lim, ints[3])))
    return StepCommand(clipped, scale * pre, step_rates_to_twist(p, clipped), limit)


def step_rates_to_twist(p: KinematicsParams, rates: tuple[float, ...]) -> Twist2D:
    """Body twist produced by channel step rates [steps/s]."""
    spr = p.steps_per_rad
    logical = channel_to_logical(p, rates)
    return wheel_deltas_to_twist(p, (logical[0] / spr, logical[1] / spr, logical[2] / spr,
                                     logical[3] / spr))


def wrap_delta(new: int, old: int) -> int:
    """Signed difference ``new - old`` of two int32 counters that may have wrapped."""
    d = (new - old) % INT32_MOD
    return d - INT32_MOD if d >= INT32_MOD // 2 else d


def integrate(pose: Pose2D, d: Twist2D) -> Pose2D:
    """Apply body displacement ``d`` (dx, dy [m], dyaw [rad] over one interval) to ``pose``.

    Exact for constant body velocity over the interval (motion along a circular arc).
    """
    dth = d.wz
    if abs(dth) < 1e-9:
        a, b = 1.0 - dth * dth / 6.0, dth / 2.0
    else:
        a, b = math.sin(dth) / dth, (1.0 - math.cos(dth)) / dth
    # Body-frame displacement along the arc, then rotate into odom.
    bx = a * d.vx - b * d.vy
    by = b * d.vx + a * d.vy
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    yaw = math.atan2(math.sin(pose.yaw + dth), math.cos(pose.yaw + dth))
    return Pose2D(pose.x + c * bx - s * by, pose.y + s * bx + c * by, yaw)


class Odometry:
    """Dead reckoning from the microcontroller's step counters (int32, wrapping)."""

    def __init__(self, params: KinematicsParams) -> None:
        self.params = params
        self.pose = Pose2D()
        self.twist = Twist2D()  # last body velocity estimate [m/s, rad/s]
        self._last: tuple[int, ...] | None = None
        self._last_t: float | None = None

    @property
    def has_reference(self) -> bool:
        """Whether counters were seen (the next update integrates motion)."""
        return self._last is not None

    def reset_counters(self) -> None:
        """Forget the last counters (after a reconnect: the MCU may have restarted)."""
        self._last = None
        self._last_t = None

    def update(self, counters: tuple[int, ...], t_s: float) -> Pose2D:
        """Integrate the motion since the previous counters; ``t_s`` is the sample time [s]."""
        if self._last is None:
            self._last, self._last_t = tuple(counters), t_s
            return self.pose
        deltas = tuple(wrap_delta(n, o) for n, o in zip(counters, self._last, strict=True))
        spr = self.params.steps_per_rad
        logical = channel_to_logical(self.params, deltas)
        d = wheel_deltas_to_twist(self.params, (logical[0] / spr, logical[1] / spr,
                                                logical[2] / spr, logical[3] / spr))
        self.pose = integrate(self.pose, d)
        dt = t_s - (self._last_t if self._last_t is not None else t_s)
        if dt > 1e-4:
            self.twist = Twist2D(d.vx / dt, d.vy / dt, d.wz / dt)
        self._last, self._last_t = tuple(counters), t_s
        return self.pose
