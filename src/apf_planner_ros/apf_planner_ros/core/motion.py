"""Kinematic model shared by the simulator and the planner node: a holonomic point.

A mecanum base can move in any direction without turning, so the planner treats it as a point
with a speed limit and an acceleration limit, integrated with a fixed time step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .api import Vec2


@dataclass(frozen=True)
class KinematicLimits:
    """Limits of the holonomic point.

    Attributes:
        max_speed: largest speed [unit/s] (m/s on the robot).
        max_accel: largest acceleration magnitude [unit/s²].
        dt: integration / control period [s].
    """

    max_speed: float
    max_accel: float
    dt: float

    def __post_init__(self) -> None:
        for name in ('max_speed', 'max_accel', 'dt'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'KinematicLimits.{name} must be finite and > 0, got {value}')

    @property
    def step_hint(self) -> float:
        """Largest distance travelled per step (max_speed·dt): the navigator's ``step_hint``."""
        return self.max_speed * self.dt


@dataclass(frozen=True)
class MotionState:
    """Position [unit] and velocity [unit/s] of the point, world frame."""

    position: Vec2
    velocity: Vec2


def desired_velocity(direction: Vec2, goal_distance: float, limits: KinematicLimits) -> Vec2:
    """Velocity along a unit direction at the highest speed that can still stop at the goal.

    Args:
        direction: unit direction (zeros to stop).
        goal_distance: remaining distance to the goal.
        limits: the kinematic limits.

    Returns:
        The desired velocity: ``direction · min(max_speed, sqrt(2·a·d))``.
    """
    speed = min(limits.max_speed, math.sqrt(2.0 * limits.max_accel * max(goal_distance, 0.0)))
    return np.asarray(direction, dtype=np.float64) * speed


def step_motion(state: MotionState, desired_vel: Vec2, limits: KinematicLimits) -> MotionState:
    """Advance one period towards a desired velocity, within the limits.

    The velocity change is clipped to ``max_accel·dt`` (magnitude), the resulting speed to
    ``max_speed``; the position integrates the mean of the old and new velocity (trapezoid).

    Args:
        state: current state.
        desired_vel: commanded velocity [unit/s].
        limits: the kinematic limits.

    Returns:
        The state one period later.
    """
    desired = np.asarray(desired_vel, dtype=np.float64)
    speed = math.hypot(desired[0], desired[1])
    if speed > limits.max_speed:
        desired = desired * (limits.max_speed / speed)
    dv = desired - state.velocity
    dv_norm = math.hypot(dv[0], dv[1])
    max_dv = limits.max_accel * limits.dt
    if dv_norm > max_dv:
        dv = dv * (max_dv / dv_norm)
    velocity = state.velocity + dv
    position = state.position + 0.5 * (state.velocity + velocity) * limits.dt
    return MotionState(position=position, velocity=velocity)
