"""Unit tests of command shaping and of the planner parameters (pure, no ROS)."""
from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from apf_common.geometry import Pose2D, wrap_angle
from apf_planner_ros.planner.command import (
    RETREAT_RAD,
    ZERO,
    Twist2D,
    desired_twist,
    goal_speed,
    limit_twist,
    view_heading,
)
from apf_planner_ros.planner.params import ParamError, PlannerParams, param_specs
from hypothesis import given
from hypothesis import strategies as st

P = PlannerParams()


def test_holonomic_translates_along_force_in_base_link_and_faces_target() -> None:
    # Robot at the origin facing +y; force along +x (odom) -> base_link -y (to its right).
    pose = Pose2D(0.0, 0.0, math.pi / 2)
    t = desired_twist(np.array([1.0, 0.0]), pose, (0.0, 2.0), 5.0, P)
    assert t.vx == pytest.approx(0.0, abs=1e-12)
    assert t.vy < 0.0
    # Direction outside the camera's view: slowed, and the robot turns right to see where it
    # goes (the target, 90° away from the travel, cannot be kept in view as well).
    assert abs(t.vy) == pytest.approx(P.max_speed_mps * P.blind_speed_factor)
    assert t.wz < 0.0
    # Target 40° off the travel: turn towards it by what it takes to see it, at most
    # travel_view_offset_rad; the travel stays near the middle of the view.
    t = desired_twist(np.array([1.0, 0.0]), Pose2D(0.0, 0.0, 0.0),
                      (2.0 * math.cos(0.7), 2.0 * math.sin(0.7)), 5.0, P)
    assert t.wz == pytest.approx(P.heading_gain * P.travel_view_offset_rad)
    # Target 20° off: already in view, no turn.
    t = desired_twist(np.array([1.0, 0.0]), Pose2D(0.0, 0.0, 0.0),
                      (2.0 * math.cos(0.35), 2.0 * math.sin(0.35)), 5.0, P)
    assert t.wz == 0.0
    assert t.vx == pytest.approx(P.max_speed_mps)  # travel in view: full speed
    # Standing still (no direction): face the target.
    t = desired_twist(np.array([0.0, 0.0]), Pose2D(0.0, 0.0, 0.0), (0.0, 2.0), 5.0, P)
    assert t.wz == pytest.approx(P.max_angular_radps)


@given(st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_view_heading_keeps_travel_in_view_and_target_when_possible(travel: float,
                                                                    target: float) -> None:
    h = view_heading(travel, target, P)
    assert h is not None
    half = 0.5 * P.camera_fov_rad
    if abs(wrap_angle(target - travel)) > RETREAT_RAD:   # backing away: keeps facing the target
        assert h == target
        return
    assert abs(wrap_angle(travel - h)) <= P.travel_view_offset_rad + 1e-9
    if abs(wrap_angle(target - travel)) <= half - 0.1 + P.travel_view_offset_rad:
        assert abs(wrap_angle(target - h)) < half


def test_differential_turns_first_then_drives() -> None:
    p = dataclasses.replace(P, drive_mode='differential')
    pose = Pose2D(0.0, 0.0, 0.0)
    behind = desired_twist(np.array([-1.0, 0.1]), pose, (-2.0, 0.0), 5.0, p)
    assert behind.vx == 0.0 and behind.vy == 0.0
    assert behind.wz > 0.0
    side = desired_twist(np.array([1.0, 0.5]), pose, (2.0, 1.0), 5.0, p)
    assert side.vx == pytest.approx(p.max_speed_mps * math.cos(math.atan2(0.5, 1.0)) ** 2)
    assert side.vy == 0.0
    assert side.wz > 0.0
    steep = desired_twist(np.array([1.0, 1.2]), pose, (2.0, 2.4), 5.0, p)
    assert steep.vx == 0.0  # beyond 45°: turn in place
    ahead = desired_twist(np.array([1.0, 0.0]), pose, (2.0, 0.0), 5.0, p)
    assert ahead == Twist2D(p.max_speed_mps, 0.0, 0.0)


def test_goal_slow_down_is_monotonic_with_floor() -> None:
    speeds = [goal_speed(d, P) for d in np.linspace(0.0, 1.0, 50)]
    assert all(b >= a for a, b in itertools.pairwise(speeds))
    assert speeds[0] == P.min_speed_mps
    assert speeds[-1] == P.max_speed_mps
    assert goal_speed(0.2, P) <= P.max_speed_mps * 0.2 / P.slow_down_radius_m + 1e-12


twists = st.builds(Twist2D, st.floats(-2, 2), st.floats(-2, 2), st.floats(-5, 5))


@given(twists, twists, st.floats(0.0, 0.2))
def test_limits_hold_for_any_command(want: Twist2D, before: Twist2D, dt: float) -> None:
    prev = limit_twist(before, ZERO, 100.0, P)  # a feasible previous command
    out = limit_twist(want, prev, dt, P)
    assert out.speed <= P.max_speed_mps + 1e-9
    assert abs(out.wz) <= P.max_angular_radps + 1e-9
    assert math.hypot(out.vx - prev.vx, out.vy - prev.vy) <= P.max_accel_mps2 * dt + 1e-9
    assert abs(out.wz - prev.wz) <= P.max_angular_accel_radps2 * dt + 1e-9


def test_accel_limit_keeps_direction_of_change() -> None:
    out = limit_twist(Twist2D(0.2, 0.2, 0.0), ZERO, 0.05, P)
    assert out.vx == pytest.approx(out.vy)
    assert out.speed == pytest.approx(P.max_accel_mps2 * 0.05)


def test_params_defaults_valid_and_specs_cover_every_field() -> None:
    specs = param_specs()
    assert [s.name for s in specs] == [f.name for f in dataclasses.fields(PlannerParams)]
    for s in specs:
        assert s.description
        if isinstance(s.default, float):
            assert s.min_value is not None and s.max_value is not None
            assert s.min_value <= s.default <= s.max_value
    assert P.apf().rho0 == 0.8
    # The circle covers the 0.32 x 0.36 m body: turning in place never leaves it.
    assert math.hypot(0.32, 0.36) / 2.0 <= P.robot_radius_m <= math.hypot(0.32, 0.36) / 2.0 + 0.01


@pytest.mark.parametrize(('changes', 'match'), [
    ({'alpha': 0.3, 'beta': 0.3, 'method': 'sun'}, 'alpha == beta'),
    ({'alpha': 0.3, 'beta': 0.3, 'component_scaling': True}, 'alpha == beta'),
    ({'max_speed_mps': -1.0}, r'max_speed_mps: -1.0 outside'),
    ({'method': 'magic'}, 'not one of'),
    ({'drive_mode': 'tank'}, 'not one of'),
    ({'min_speed_mps': 0.5, 'max_speed_mps': 0.2}, 'min_speed_mps'),
    ({'input_timeout_s': 0.04}, 'one control period'),
    ({'camera_min_range_m': 3.0}, 'camera_min_range_m'),
    ({'xi': math.nan}, 'finite'),
    ({'rate_hz': 'fast'}, 'expected a number'),
    ({'no_such': 1.0}, 'unknown planner parameter'),
])
def test_invalid_params_rejected_with_reason(changes: dict[str, object], match: str) -> None:
    with pytest.raises(ParamError, match=match):
        PlannerParams.from_mapping(changes, base=P)


def test_from_mapping_accepts_int_for_float_and_keeps_base() -> None:
    base = dataclasses.replace(P, max_speed_mps=0.1)
    p = PlannerParams.from_mapping({'rate_hz': 30}, base=base)
    assert p.rate_hz == 30.0 and isinstance(p.rate_hz, float)
    assert p.max_speed_mps == 0.1


def test_config_yaml_is_complete_and_valid() -> None:
    import pathlib

    import yaml

    path = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'planner.yaml'
    values = yaml.safe_load(path.read_text())['/**/planner_node']['ros__parameters']
    assert set(values) == {s.name for s in param_specs()}
    p = PlannerParams.from_mapping(values)
    assert p == PlannerParams(), 'config/planner.yaml drifted from the PlannerParams defaults'
    assert p.influence_radius_m == 0.8
    assert p.robot_radius_m == 0.245
    assert p.safety_margin_m == 0.05
    assert p.react_to_detections


def test_camera_mounting_default_matches_apf_vision() -> None:
    """camera_x_m is where apf_vision mounts the camera (0.16 m); launch configs keep reacting."""
    import pathlib

    import yaml

    assert PlannerParams().camera_x_m == 0.16
    cfg = pathlib.Path(__file__).resolve().parents[2] / 'apf_vision' / 'config'
    if not cfg.is_dir():
        pytest.skip('apf_vision sources not next to this package')
    for f in sorted(cfg.glob('*.yaml')):
        for node in yaml.safe_load(f.read_text()).values():
            x = node.get('ros__parameters', {}).get('camera_x_m') if isinstance(node, dict) \
                else None
            if x is not None:
                assert x == PlannerParams().camera_x_m, f
    # The launch configs must not switch off the tick on each detection (latency).
    for f in sorted((cfg.parents[1] / 'apf_bringup' / 'config').glob('*.yaml')):
        for key, node in (yaml.safe_load(f.read_text()) or {}).items():
            if isinstance(node, dict) and key.endswith('planner_node'):
                assert node.get('ros__parameters', {}).get('react_to_detections', True), f


def test_backing_away_from_the_target_keeps_facing_it() -> None:
    """A holonomic robot whose travel points away from the target does not turn round.

    The launched sun trap: at the equilibrium the travel reverses every few steps; turning the
    camera to each reversed travel spun the robot off the axis, to a side set by the sign of a
    ±0 force component, and Sun escaped its trap sideways in some runs.
    """
    pose = Pose2D(0.0, 0.0, 0.0)
    for back in (np.array([-1.0, 0.0]), np.array([-1.0, -0.0]), np.array([-1.0, 1e-12])):
        t = desired_twist(back, pose, (2.0, 0.0), 5.0, P)
        assert t.wz == 0.0 and t.vx < 0.0 and t.vy == pytest.approx(0.0)
    # Sideways (90° off the target) is not a retreat: the camera turns towards the travel.
    side = desired_twist(np.array([0.0, 1.0]), pose, (2.0, 0.0), 5.0, P)
    assert side.wz > 0.0
