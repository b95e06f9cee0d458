"""Kinematic model: limits hold, it converges, it stops at the goal."""
from __future__ import annotations

import math

import numpy as np
import pytest
from apf_planner_ros.core.motion import (
    KinematicLimits,
    MotionState,
    desired_velocity,
    step_motion,
)
from hypothesis import given, settings
from hypothesis import strategies as st

finite = st.floats(-10.0, 10.0)


@settings(max_examples=200, deadline=None)
@given(vx=finite, vy=finite, dx=finite, dy=finite, vmax=st.floats(0.05, 5.0),
       amax=st.floats(0.05, 20.0), dt=st.floats(0.001, 0.5))
def test_limits_hold(vx: float, vy: float, dx: float, dy: float, *, vmax: float, amax: float,
                     dt: float) -> None:
    limits = KinematicLimits(vmax, amax, dt)
    v0 = np.array([vx, vy])
    if np.hypot(*v0) > vmax:
        v0 = v0 * (vmax / np.hypot(*v0))
    state = MotionState(np.zeros(2), v0)
    nxt = step_motion(state, np.array([dx, dy]), limits)
    assert np.hypot(*nxt.velocity) <= vmax * (1 + 1e-9)
    assert np.hypot(*(nxt.velocity - v0)) <= amax * dt * (1 + 1e-9)
    np.testing.assert_allclose(nxt.position, 0.5 * (v0 + nxt.velocity) * dt, atol=1e-12)


def test_reaches_desired_velocity_and_stops_at_goal() -> None:
    limits = KinematicLimits(max_speed=0.25, max_accel=0.5, dt=0.05)
    assert limits.step_hint == pytest.approx(0.0125)
    state = MotionState(np.zeros(2), np.zeros(2))
    goal = np.array([1.0, 0.0])
    for _ in range(400):
        d = float(np.hypot(*(goal - state.position)))
        direction = (goal - state.position) / d if d > 1e-9 else np.zeros(2)
        state = step_motion(state, desired_velocity(direction, d, limits), limits)
    assert np.hypot(*(goal - state.position)) < 0.01
    assert np.hypot(*state.velocity) < 0.02


def test_desired_velocity_caps() -> None:
    limits = KinematicLimits(1.0, 2.0, 0.1)
    assert np.hypot(*desired_velocity(np.array([1.0, 0.0]), 10.0, limits)) == pytest.approx(1.0)
    assert np.hypot(*desired_velocity(np.array([1.0, 0.0]), 0.01, limits)) == \
        pytest.approx(math.sqrt(0.04))
    assert not desired_velocity(np.zeros(2), 5.0, limits).any()


@pytest.mark.parametrize('field', ['max_speed', 'max_accel', 'dt'])
def test_bad_limits(field: str) -> None:
    values = {'max_speed': 1.0, 'max_accel': 1.0, 'dt': 0.1, field: 0.0}
    with pytest.raises(ValueError, match=field):
        KinematicLimits(**values)
