"""Unit tests of the method-independent safety filter (pure, no ROS)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from apf_common.geometry import Pose2D, Twist2D
from apf_planner_ros.core.api import Forces, Method, NavOutput, NavState
from apf_planner_ros.planner.command import ZERO
from apf_planner_ros.planner.controller import Controller, PlannerState
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.safety import SafetyResult, allowed_approach_mps, safety_filter
from apf_planner_ros.planner.world_model import Detection, ObjectKind
from hypothesis import given, settings
from hypothesis import strategies as st

P = PlannerParams()
R = P.robot_radius_m
OBST = np.array([[1.0, 0.0, 0.05]])


def _at_clearance(c: float) -> Pose2D:
    """Robot facing +x with clearance ``c`` to OBST."""
    return Pose2D(1.0 - 0.05 - R - c, 0.0, 0.0)


def _filter(cmd: Twist2D, pose: Pose2D, obstacles: np.ndarray = OBST, *,
            params: PlannerParams = P, previous: Twist2D = ZERO,
            velocity: tuple[float, float] = (0.0, 0.0)) -> SafetyResult:
    return safety_filter(cmd, pose, obstacles, params, previous=previous, velocity_odom=velocity)


def test_far_from_obstacles_the_command_is_untouched() -> None:
    cmd = Twist2D(0.25, 0.05, 0.3)
    out = _filter(cmd, _at_clearance(0.6))
    assert out.command == cmd and not out.limited and not out.rotation_held
    assert out.min_clearance_m == pytest.approx(0.6)
    assert _filter(cmd, _at_clearance(0.6), np.zeros((0, 3))).command == cmd


def test_allowed_approach_stops_within_the_room() -> None:
    room = np.array([0.0, 0.01, 0.1, 0.5])
    v = allowed_approach_mps(room, 0.2, 0.5)
    assert v[0] == 0.0
    np.testing.assert_allclose(v * 0.2 + v ** 2 / (2 * 0.5), room, atol=1e-12)


def test_approach_capped_near_and_removed_inside_the_margin_sliding_kept() -> None:
    c = P.safety_margin_m + 0.03
    out = _filter(Twist2D(0.25, 0.1, 0.0), _at_clearance(c))
    cap = float(allowed_approach_mps(np.array([0.03]), P.safety_reaction_s, P.max_accel_mps2)[0])
    assert out.limited
    assert out.command.vx == pytest.approx(cap)
    assert out.command.vy == pytest.approx(0.1)          # sliding past is not reduced
    inside = _filter(Twist2D(0.25, 0.1, 0.0), _at_clearance(P.safety_margin_m - 0.01))
    assert inside.command.vx <= 1e-12 and inside.command.vy == pytest.approx(0.1)


def test_moving_away_is_allowed_even_inside_the_margin() -> None:
    cmd = Twist2D(-0.2, 0.0, 0.0)
    out = _filter(cmd, _at_clearance(0.0))
    assert out.command == cmd and not out.limited


def test_boxed_in_between_two_obstacles_no_approach_to_either() -> None:
    # Obstacles left-ahead and right-ahead, both at the margin: straight ahead closes on both.
    pose = Pose2D(0.0, 0.0, 0.0)
    d = R + 0.05 + P.safety_margin_m
    obs = np.array([[d * math.cos(a), d * math.sin(a), 0.05] for a in (0.6, -0.6)])
    out = _filter(Twist2D(0.25, 0.0, 0.0), pose, obs)
    n = (np.array([pose.x, pose.y]) - obs[:, :2]) / d
    v = np.array([out.command.vx, out.command.vy])
    assert np.all(-(n @ v) <= 1e-9)
    assert out.command.vx <= 1e-9


def test_differential_is_scaled_along_the_heading() -> None:
    p = dataclasses.replace(P, drive_mode='differential')
    pose = Pose2D(_at_clearance(0.08).x, 0.0, 0.3)     # heading 0.3 rad off the obstacle line
    out = _filter(Twist2D(0.25, 0.0, 0.4), pose, params=p)
    assert out.limited and 0.0 <= out.command.vx < 0.25 and out.command.vy == 0.0


def test_rotation_held_while_braking_towards_an_obstacle_free_once_stopped() -> None:
    pose = _at_clearance(0.07)
    previous = Twist2D(0.2, 0.0, 0.5)
    out = _filter(Twist2D(0.2, 0.0, -1.5), pose, previous=previous, velocity=(0.2, 0.0))
    assert out.limited and out.rotation_held and out.command.wz == 0.5
    # Stopped in front of it: turning in place is free (the circle covers the body).
    still = _filter(Twist2D(0.0, 0.0, -1.5), pose, previous=ZERO, velocity=(0.0, 0.0))
    assert still.command == Twist2D(0.0, 0.0, -1.5) and not still.rotation_held


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-1.0, 1.0), st.floats(-3.2, 3.2),
       st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.02, 0.2)),
                min_size=1, max_size=5),
       st.sampled_from(['holonomic', 'differential']))
def test_filtered_approach_never_exceeds_the_braking_cap(  # noqa: PLR0917 (hypothesis)
        vx: float, vy: float, wz: float, yaw: float,
        obstacles: list[tuple[float, float, float]], mode: str) -> None:
    p = dataclasses.replace(P, drive_mode=mode)
    if mode == 'differential':
        vy = 0.0
    obs = np.array(obstacles)
    pose = Pose2D(0.0, 0.0, yaw)
    out = _filter(Twist2D(vx, vy, wz), pose, obs, params=p)
    c, s = math.cos(yaw), math.sin(yaw)
    v = np.array([c * out.command.vx - s * out.command.vy, s * out.command.vx + c * out.command.vy])
    diff = -obs[:, :2]
    dist = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-9)
    clearance = dist - obs[:, 2] - p.robot_radius_m
    cap = allowed_approach_mps(clearance - p.safety_margin_m, p.safety_reaction_s,
                               p.max_accel_mps2)
    assert np.all(-((diff / dist[:, None]) @ v) <= cap + 1e-9)
    if mode == 'differential':
        assert out.command.vy == 0.0
    assert out.command.speed <= math.hypot(vx, vy) + 1e-9


class _RamNavigator:
    """A force model that drives straight at the goal through whatever is in the way."""

    method = Method.KHATIB

    def __init__(self, params: object) -> None:
        self.params = params

    def step(self, position: np.ndarray, goal: np.ndarray, obstacles: np.ndarray) -> NavOutput:
        d = goal - position
        u = d / max(float(np.hypot(*d)), 1e-9)
        return NavOutput(Forces(u, np.zeros(2), u), u, NavState.MOVING)

    def reset(self) -> None:
        pass


@pytest.mark.parametrize('drive_mode', ['holonomic', 'differential'])
def test_controller_never_drives_into_an_obstacle_whatever_the_method(drive_mode: str) -> None:
    """Closed loop with 0.1 s command delay and per-axis acceleration ramps (as the base has)."""
    p = dataclasses.replace(P, drive_mode=drive_mode, input_timeout_s=1.0)
    ctl = Controller(p, navigator_factory=lambda _m, params, _s, _d: _RamNavigator(params))
    obstacle, target = (1.5, 0.0, 0.05), (2.5, 0.0, 0.1)
    x = y = yaw = 0.0
    vel = np.zeros(3)
    delay_ticks = 2                                             # 0.1 s at 20 Hz
    queue = [Twist2D()] * delay_ticks
    dt = p.period_s
    min_clearance = math.inf
    for k in range(200):
        t = k * dt
        pose = Pose2D(x, y, yaw)
        ctl.on_odometry(t, t, pose)
        dets = [Detection(ObjectKind.TARGET, *pose.to_body(target[0], target[1]), target[2]),
                Detection(ObjectKind.OBSTACLE, *pose.to_body(obstacle[0], obstacle[1]),
                          obstacle[2])]
        ctl.on_detections(t, t, dets)
        d = ctl.tick(t)
        assert d.state in (PlannerState.MOVING, PlannerState.REACHED)
        queue.append(d.command)
        cmd = queue.pop(0)
        want = np.array([cmd.vx, cmd.vy, cmd.wz])
        step = np.array([p.max_accel_mps2, p.max_accel_mps2, p.max_angular_accel_radps2]) * dt
        vel = vel + np.clip(want - vel, -step, step)
        c, s = math.cos(yaw), math.sin(yaw)
        x += (c * vel[0] - s * vel[1]) * dt
        y += (s * vel[0] + c * vel[1]) * dt
        yaw += vel[2] * dt
        clearance = math.hypot(x - obstacle[0], y - obstacle[1]) - obstacle[2] - p.robot_radius_m
        min_clearance = min(min_clearance, clearance)
    assert min_clearance >= p.safety_margin_m - 0.01, min_clearance
    assert min_clearance < p.safety_margin_m + 0.05, 'the robot never came near: no test'
