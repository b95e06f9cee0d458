"""Unit tests of the planner's world model (pure, no ROS)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from apf_common.geometry import Cylinder, Pose2D, wrap_angle
from apf_common.world import World, parse_world
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.view_sim import ViewModel, detect
from apf_planner_ros.planner.world_gen import ARENA
from apf_planner_ros.planner.world_model import (
    Detection,
    Fit,
    ObjectKind,
    WorldModel,
)
from hypothesis import given
from hypothesis import strategies as st

finite = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


@given(finite, finite, angle, finite, finite)
def test_pose_transform_round_trip(x: float, y: float, yaw: float, px: float, py: float) -> None:
    pose = Pose2D(x, y, yaw)
    wx, wy = pose.to_world(px, py)
    bx, by = pose.to_body(wx, wy)
    assert bx == pytest.approx(px, abs=1e-9)
    assert by == pytest.approx(py, abs=1e-9)


@pytest.mark.parametrize('period_s', [0.02, 0.04])
@pytest.mark.parametrize('phase', [0.1, 0.5, 0.9])
def test_a_tick_between_two_odometry_messages_decides_for_where_the_robot_is(
        period_s: float, phase: float) -> None:
    """The tick's pose is the robot's at the tick, not at the newest odometry stamp.

    Driving at 0.25 m/s while turning at 1 rad/s: a tick ``phase`` of an odometry period after
    the newest message; with the newest pose it was up to 1 cm and 0.04 rad behind (25 Hz).
    Odometry stamped ahead of the tick's clock, or older than ``max_pose_extrapolation_s``, is
    taken as it is.
    """
    from apf_planner_ros.planner.controller import Controller

    def truth(t: float) -> Pose2D:
        return Pose2D(0.25 * t, 0.0, wrap_angle(1.0 * t))

    ctl = Controller(PlannerParams())
    t = 0.0
    for k in range(40):
        t = 10.0 + k * period_s
        ctl.on_odometry(t, t, truth(t))
        ctl.on_detections(t, t, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05)])
    now = t + phase * period_s
    d = ctl.tick(now)
    assert d.pose is not None
    want = truth(now)
    assert (d.pose.x, d.pose.y) == pytest.approx((want.x, want.y), abs=1e-6)
    assert abs(wrap_angle(d.pose.yaw - want.yaw)) < 1e-6
    # Odometry stamped after the tick's time (another clock): the newest pose as it is.
    ctl.on_odometry(now, now + 0.01, truth(now + 0.01))
    d = ctl.tick(now + 0.005)
    assert d.pose is not None and d.pose == truth(now + 0.01)


def test_a_tick_long_after_the_newest_odometry_takes_the_newest_pose() -> None:
    """Beyond ``max_pose_extrapolation_s`` the motion is not extrapolated."""
    from apf_planner_ros.planner.controller import Controller

    p = PlannerParams(max_pose_extrapolation_s=0.05)
    ctl = Controller(p)
    t = 0.0
    for k in range(20):
        t = 10.0 + 0.02 * k
        ctl.on_odometry(t, t, Pose2D(0.25 * t, 0.0, 0.0))
        ctl.on_detections(t, t, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05)])
    ctl.on_detections(t + 0.1, t + 0.1, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05)])
    d = ctl.tick(t + 0.1)
    assert d.pose == Pose2D(0.25 * t, 0.0, 0.0)


def test_late_detection_placed_with_pose_at_its_stamp() -> None:
    """The robot drives on +x at 0.5 m/s; a frame taken at t=1.0 arrives after t=1.2."""
    wm = WorldModel(PlannerParams())
    for i in range(30):
        t = i * 0.05
        wm.add_odometry(t, Pose2D(0.5 * t, 0.0, 0.0))
    # Obstacle at odom (1.5, 0.2); at t=1.0 the robot was at x=0.5 -> base_link (1.0, 0.2).
    report = wm.add_detections(1.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.2, 0.06)])
    assert report.accepted == 1
    ob = wm.obstacles()[0]
    assert (ob.x_m, ob.y_m) == pytest.approx((1.5, 0.2), abs=1e-9)
    # Placed with the newest pose instead, it would have been 0.225 m off.


def test_detection_outside_history_is_rejected_with_reason() -> None:
    wm = WorldModel(PlannerParams())
    r = wm.add_detections(1.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.0, 0.06)])
    assert r.accepted == 0
    assert 'no odometry yet' in r.rejected[0]
    wm.add_odometry(10.0, Pose2D(0.0, 0.0, 0.0))
    r = wm.add_detections(5.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.0, 0.06)])
    assert 'cannot place' in r.rejected[0]
    assert not r.placed
    assert len(wm) == 0


def test_nan_detection_ignored_others_kept() -> None:
    wm = WorldModel(PlannerParams())
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    r = wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, math.nan, 0.0, 0.06),
                                Detection(ObjectKind.OBSTACLE, 1.0, math.inf, 0.06),
                                Detection(ObjectKind.OBSTACLE, 1.0, 0.3, 0.06),
                                Detection(ObjectKind.TARGET, 2.0, 0.0, 0.05)])
    assert r.accepted == 2
    assert len(r.rejected) == 2
    assert all('non-finite' in s for s in r.rejected)
    assert len(wm) == 1
    assert wm.target is not None


def test_association_and_smoothing_converges_without_duplicates() -> None:
    rng = np.random.default_rng(1)
    wm = WorldModel(PlannerParams(smoothing=0.3))
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    for _ in range(60):
        n = rng.normal(0.0, 0.02, 4)
        dets = [Detection(ObjectKind.OBSTACLE, 1.0 + n[0], 0.5 + n[1], 0.06),
                Detection(ObjectKind.OBSTACLE, 1.2 + n[2], -0.4 + n[3], 0.08)]
        wm.add_detections(0.0, dets)
    obs = sorted(wm.obstacles(), key=lambda o: o.y_m)
    assert len(obs) == 2
    assert (obs[0].x_m, obs[0].y_m) == pytest.approx((1.2, -0.4), abs=0.03)
    assert (obs[1].x_m, obs[1].y_m) == pytest.approx((1.0, 0.5), abs=0.03)
    assert obs[1].hits == 60


def test_low_confidence_ignored() -> None:
    wm = WorldModel(PlannerParams(min_confidence=0.5))
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.0, 0.06, confidence=0.2)])
    assert len(wm) == 0


def test_in_view_unseen_obstacle_forgotten_out_of_view_kept() -> None:
    p = PlannerParams(obstacle_forget_s=1.0, memory_s=30.0)
    wm = WorldModel(p)
    pose = Pose2D(0.0, 0.0, 0.0)
    wm.add_odometry(0.0, pose)
    wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.0, 0.06),    # ahead
                            Detection(ObjectKind.OBSTACLE, 1.5, 0.3, 0.06)])   # ahead too
    # The robot turns 90° left: the first obstacle is now to its right, out of view; the second
    # stays out of view too. Then only t passes: both are kept (out of view), for memory_s.
    turned = Pose2D(0.0, 0.0, math.pi / 2)
    wm.add_odometry(5.0, turned)
    wm.update(5.0, turned)
    assert len(wm) == 2
    assert not any(o.in_view for o in wm.obstacles())
    # Facing them again: not forgotten at once (a detection is on its way)...
    wm.add_odometry(6.0, pose)
    wm.update(6.0, pose)
    assert len(wm) == 2
    assert all(o.in_view for o in wm.obstacles())
    # ...but not seen for > obstacle_forget_s in view: forgotten (false positive, or moved).
    wm.add_odometry(7.1, pose)
    wm.update(7.1, pose)
    assert len(wm) == 0
    # Out of view longer than memory_s: forgotten as well.
    wm.add_detections(6.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.0, 0.06)])
    wm.update(40.0, turned)
    assert len(wm) == 0


def test_obstacle_hidden_behind_nearer_one_is_not_forgotten() -> None:
    wm = WorldModel(PlannerParams(obstacle_forget_s=0.5))
    pose = Pose2D(0.0, 0.0, 0.0)
    wm.add_odometry(0.0, pose)
    wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 2.0, 0.0, 0.06)])
    # A nearer obstacle now covers it; the far one is no longer reported but is only hidden.
    for k in range(1, 20):
        t = 0.1 * k
        wm.add_odometry(t, pose)
        wm.add_detections(t, [Detection(ObjectKind.OBSTACLE, 0.8, 0.0, 0.1)])
        wm.update(t, pose)
    assert len(wm) == 2


def test_target_moved_is_followed() -> None:
    wm = WorldModel(PlannerParams())
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    wm.add_detections(0.0, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05)])
    wm.add_detections(0.0, [Detection(ObjectKind.TARGET, 1.5, 0.8, 0.05)])
    t = wm.target
    assert t is not None
    assert (t.x_m, t.y_m) == pytest.approx((1.5, 0.8))


def test_view_sim_detect_field_of_view_range_and_occlusion() -> None:
    world = World(ARENA, Pose2D(0.0, 0.0, 0.0), Cylinder(2.0, 0.0, 0.05),
                  (Cylinder(1.0, 0.0, 0.1, 0.4),  # taller than the camera: hides the target
                   Cylinder(1.0, 1.5, 0.06),     # 56° left of the axis: outside ±30°
                   Cylinder(0.2, 0.0, 0.06),     # too near
                   Cylinder(1.5, -0.3, 0.06)))   # visible
    cam = ViewModel(camera_x_m=0.0)
    dets = detect(world, Pose2D(0.0, 0.0, 0.0), cam)
    got = sorted((d.kind, round(d.x_m, 3), round(d.y_m, 3)) for d in dets)
    assert got == [(ObjectKind.OBSTACLE, 1.0, 0.0), (ObjectKind.OBSTACLE, 1.5, -0.3)]
    # Same height as the target: the camera (0.25 m) sees the target's top above it.
    low = dataclasses.replace(world, obstacles=(Cylinder(1.0, 0.0, 0.1, 0.2),),
                              obstacle_motions=())
    assert {d.kind for d in detect(low, Pose2D(0.0, 0.0, 0.0), cam)} == \
        {ObjectKind.TARGET, ObjectKind.OBSTACLE}
    # Turned towards the one that was at 56°, the robot sees only it, straight ahead.
    dets = detect(world, Pose2D(0.0, 0.0, math.atan2(1.5, 1.0)), cam)
    assert [(d.kind, round(d.x_m, 3), round(d.y_m, 3)) for d in dets] == \
        [(ObjectKind.OBSTACLE, round(math.hypot(1.0, 1.5), 3), 0.0)]


def test_view_sim_detects_a_moving_world_where_it_is_at_t() -> None:
    """``detect(world.at(t), ...)``: a moving obstacle is reported at its position then."""
    world = parse_world({'arena': {'x_min': -1, 'x_max': 3, 'y_min': -2, 'y_max': 2},
                         'start': [0.0, 0.0, 0.0], 'target': [2.0, 0.0, 0.05, 0.2],
                         'obstacles': [{'at': [1.2, -0.5], 'radius': 0.06,
                                        'velocity': [0.0, 0.2]}]})
    cam = ViewModel(camera_x_m=0.0)
    for t, y in ((0.0, -0.5), (2.5, 0.0), (5.0, 0.5)):
        obs = [d for d in detect(world.at(t), world.start, cam) if d.kind == ObjectKind.OBSTACLE]
        assert [(round(d.x_m, 3), round(d.y_m, 3)) for d in obs] == [(1.2, y)]


def test_unplaceable_detections_do_not_count_as_fresh_input() -> None:
    """A camera whose stamps cannot be matched to odometry must not keep the robot driving."""
    from apf_planner_ros.planner.controller import Controller, PlannerState

    p = PlannerParams(input_timeout_s=0.3)
    ctl = Controller(p)
    for k in range(20):
        t = 100.0 + 0.05 * k
        ctl.on_odometry(t, t, Pose2D(0.0, 0.0, 0.0))
        # Stamped 50 s in the past (a camera with the wrong clock): never placed.
        ctl.on_detections(t, t - 50.0, [Detection(ObjectKind.TARGET, 2.0, 0.0, 0.05)])
        d = ctl.tick(t)
    assert d.state == PlannerState.STOPPED
    assert d.detail.startswith('waiting for detections (cannot place detections: stamp')


def test_two_close_obstacles_stay_two_tracks() -> None:
    """Closer together than the gate, seen in the same frames: never merged into one."""
    rng = np.random.default_rng(4)
    wm = WorldModel(PlannerParams(association_gate_m=0.25))
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    for _ in range(40):
        n = rng.normal(0.0, 0.01, 4)
        wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 1.5 + n[0], 0.0 + n[1], 0.06),
                                Detection(ObjectKind.OBSTACLE, 1.5 + n[2], 0.14 + n[3], 0.06)])
    obs = sorted(wm.obstacles(), key=lambda o: o.y_m)
    assert len(obs) == 2
    assert obs[0].y_m == pytest.approx(0.0, abs=0.02)
    assert obs[1].y_m == pytest.approx(0.14, abs=0.02)


@pytest.mark.parametrize('kind', [ObjectKind.TARGET, ObjectKind.OBSTACLE])
@pytest.mark.parametrize('fit', [Fit.EDGES, Fit.BASE_POINT])
def test_prior_radius_detections_take_the_measured_radius(kind: ObjectKind, fit: Fit) -> None:
    """A hidden base leaves the detector's default radius; the track measured whole knows better.

    The camera (camera_x_m = 0.16) saw a 0.10 m cylinder at x = 2.0 whole; closer, a nearer
    object hides its base and the detector, assuming 0.06 m, reports it nearer: 0.6 of the range
    from the camera for edges (the angular size is fixed), 0.04 m nearer for a base point.
    Re-placed with the track's radius, the track stays where the object is.
    """
    p = PlannerParams(camera_x_m=0.16)
    wm = WorldModel(p)
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    wm.add_detections(0.0, [Detection(kind, 2.0, 0.0, 0.10)])
    rng = 2.0 - 0.16
    near = 0.16 + (rng * 0.6 if fit == Fit.EDGES else rng - 0.04)
    for _ in range(30):
        wm.add_detections(0.0, [Detection(kind, near, 0.0, 0.06, 0.35, True, fit)])
    tr = wm.target if kind == ObjectKind.TARGET else wm.obstacles()[0]
    assert tr is not None and len(wm.obstacles()) == (kind == ObjectKind.OBSTACLE)
    assert (tr.x_m, tr.y_m, tr.radius_m) == pytest.approx((2.0, 0.0, 0.10), abs=1e-6)


def test_prior_radius_detection_of_an_unmeasured_track_stays_as_it_came() -> None:
    """No whole view yet: the detector's prior is all there is, and the radius is not learnt."""
    wm = WorldModel(PlannerParams(camera_x_m=0.16))
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    wm.add_detections(0.0, [Detection(ObjectKind.TARGET, 1.2, 0.0, 0.06, 0.35, True, Fit.EDGES)])
    wm.add_detections(0.0, [Detection(ObjectKind.TARGET, 1.2, 0.0, 0.06, 0.35, True, Fit.EDGES)])
    t = wm.target
    assert t is not None and (t.x_m, t.radius_m) == pytest.approx((1.2, 0.06))
    # The first whole view sets the radius at once (a prior is not averaged into it).
    wm.add_detections(0.0, [Detection(ObjectKind.TARGET, 1.2, 0.0, 0.11)])
    assert wm.target is not None and wm.target.radius_m == pytest.approx(0.11)
