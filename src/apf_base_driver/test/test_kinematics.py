"""Kinematics: round trips, saturation keeps direction, channel mapping, counter wrap, odometry."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from apf_base_driver import kinematics as k

SPEED = st.floats(-2.0, 2.0, allow_nan=False)
P = k.KinematicsParams()
DIFF = replace(P, drive=k.DriveType.DIFFERENTIAL)


def close(a: k.Twist2D, b: k.Twist2D, tol: float) -> bool:
    return abs(a.vx - b.vx) <= tol and abs(a.vy - b.vy) <= tol and abs(a.wz - b.wz) <= tol


@given(SPEED, SPEED, SPEED)
def test_mecanum_wheel_round_trip(vx: float, vy: float, wz: float) -> None:
    t = k.Twist2D(vx, vy, wz)
    assert close(k.wheel_deltas_to_twist(P, k.twist_to_wheel_speeds(P, t)), t, 1e-9)


@given(SPEED, SPEED, SPEED)
def test_differential_ignores_vy(vx: float, vy: float, wz: float) -> None:
    back = k.wheel_deltas_to_twist(DIFF, k.twist_to_wheel_speeds(DIFF, k.Twist2D(vx, vy, wz)))
    assert close(back, k.Twist2D(vx, 0.0, wz), 1e-9)


def test_known_values_forward_and_strafe() -> None:
    # 0.2 m/s forward, r = 0.04 m → 5 rad/s per wheel → 5 * 1600 / 2π steps/s.
    cmd = k.twist_to_step_rates(P, k.Twist2D(0.2, 0.0, 0.0))
    want = round(5.0 * 1600 / (2 * math.pi))
    assert cmd.rates == (want, -want, want, -want)  # right channels inverted
    strafe = k.twist_to_step_rates(P, k.Twist2D(0.0, 0.2, 0.0))  # left: FL back, FR fwd, ...
    assert strafe.rates == (-want, -want, want, want)
    spin = k.twist_to_step_rates(P, k.Twist2D(0.0, 0.0, 1.0))
    w = round(0.28 / 0.04 * 1600 / (2 * math.pi))
    assert spin.rates == (-w, -w, -w, -w)


@given(SPEED, SPEED, SPEED)
def test_saturation_keeps_direction(vx: float, vy: float, wz: float) -> None:
    t = k.Twist2D(vx, vy, wz)
    cmd = k.twist_to_step_rates(P, t)
    assert max(abs(r) for r in cmd.rates) <= P.max_step_rate
    assert 0.0 < cmd.scale <= 1.0 or (vx, vy, wz) == (0.0, 0.0, 0.0)
    # The produced twist is the requested one scaled by one factor (up to 1-step rounding).
    assert close(cmd.twist, k.Twist2D(vx * cmd.scale, vy * cmd.scale, wz * cmd.scale), 1e-3)
    speed = math.hypot(vx, vy)
    assume(speed > 0.05 and cmd.saturated)
    ang_req = math.atan2(vy, vx)
    ang_got = math.atan2(cmd.twist.vy, cmd.twist.vx)
    assert abs(math.remainder(ang_req - ang_got, 2 * math.pi)) < 0.02


def test_saturation_scales_all_wheels_not_one() -> None:
    cmd = k.twist_to_step_rates(P, k.Twist2D(2.0, 0.0, 0.5))
    assert cmd.saturated
    assert max(abs(r) for r in cmd.rates) == int(P.max_step_rate)
    unsat = k.twist_to_step_rates(replace(P, max_step_rate=1e9), k.Twist2D(2.0, 0.0, 0.5))
    for a, b in zip(cmd.rates, unsat.rates, strict=True):
        assert a == pytest.approx(b * cmd.scale, abs=1.0)


def test_reaches_0p3_mps_with_default_params() -> None:
    cmd = k.twist_to_step_rates(P, k.Twist2D(0.3, 0.0, 0.5))
    assert not cmd.saturated
    assert P.max_wheel_speed_mps > 0.5


def test_nonfinite_gives_zero() -> None:
    assert k.twist_to_step_rates(P, k.Twist2D(math.nan, 0, 0)).rates == (0, 0, 0, 0)
    assert k.twist_to_step_rates(P, k.Twist2D(0, math.inf, 0)).rates == (0, 0, 0, 0)


@given(st.permutations(list(k.WHEEL_NAMES)), st.lists(st.booleans(), min_size=4, max_size=4),
       SPEED, SPEED, SPEED)
def test_wheel_order_and_inversion_round_trip(order: list[str], inv: list[bool], vx: float,
                                              vy: float, wz: float) -> None:
    p = replace(P, wheel_order=tuple(order), invert=tuple(inv), max_step_rate=1e9)
    t = k.Twist2D(vx, vy, wz)
    cmd = k.twist_to_step_rates(p, t)
    assert close(k.step_rates_to_twist(p, cmd.rates), t, 2e-3)
    # Channel ch carries the wheel named order[ch], negated when inv[ch].
    logical = k.twist_to_wheel_speeds(p, t)
    for ch, name in enumerate(order):
        want = logical[k.WHEEL_NAMES.index(name)] * p.steps_per_rad * (-1 if inv[ch] else 1)
        assert cmd.rates[ch] == round(want)


def test_bad_params_say_which() -> None:
    with pytest.raises(k.KinematicsError, match='wheel_radius_m'):
        k.KinematicsParams(wheel_radius_m=0.0)
    with pytest.raises(k.KinematicsError, match='wheel_order'):
        k.KinematicsParams(wheel_order=('front_left',) * 4)  # type: ignore[arg-type]


@given(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**20), 2**20))
def test_wrap_delta(old: int, delta: int) -> None:
    new = (old + delta + 2**31) % 2**32 - 2**31  # int32 arithmetic of the microcontroller
    assert k.wrap_delta(new, old) == delta


def test_odometry_straight_line_across_counter_wrap() -> None:
    odo = k.Odometry(P)
    start = 2**31 - 500
    odo.update((start, -start, start, -start), 0.0)
    steps = 1600  # one wheel revolution
    c = start + steps
    wrapped = (c + 2**31) % 2**32 - 2**31
    pose = odo.update((wrapped, -wrapped, wrapped, -wrapped), 1.0)
    assert pose.x == pytest.approx(2 * math.pi * P.wheel_radius_m)
    assert pose.y == pytest.approx(0.0, abs=1e-12)


def test_odometry_arc_is_exact_for_constant_twist() -> None:
    # Drive a full circle: wz = 1 rad/s, vx = 0.2 m/s, for 2π s, in 10 or 1000 samples.
    for n in (10, 1000):
        odo = k.Odometry(replace(P, max_step_rate=1e9))
        rates = k.twist_to_step_rates(odo.params, k.Twist2D(0.2, 0.0, 1.0)).rates
        exact = [r for r in rates]
        odo.update((0, 0, 0, 0), 0.0)
        T = 2 * math.pi
        for i in range(1, n + 1):
            odo.update(tuple(round(r * T * i / n) for r in exact), T * i / n)
        assert math.hypot(odo.pose.x, odo.pose.y) < 2e-3
