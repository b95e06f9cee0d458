"""Tracks with velocity (issue 17) and a bounded world model (issue 18): pure, no ROS."""
from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from apf_common.geometry import Pose2D
from apf_planner_ros.core.geometry import shortest_path
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.prediction import (
    keep_right,
    nearest_on_path,
    sweep_cover,
    time_to_collision,
)
from apf_planner_ros.planner.tracking import (
    CvTrack,
    MotionWindow,
    merge_circles,
    min_cost_assignment,
)
from apf_planner_ros.planner.world_model import Detection, ObjectKind, WorldModel
from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_assignment_is_optimal_like_brute_force(n: int, m: int, seed: int) -> None:
    """The Hungarian assignment against the reference: every injective map, the cheapest."""
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0.0, 10.0, (n, m))
    cost[rng.uniform(size=(n, m)) < 0.2] = 1e12          # forbidden pairs
    got = min_cost_assignment(cost)
    assert len({i for i, _ in got}) == len(got) == len({j for _, j in got})
    k = min(n, m)
    total = sum(cost[i, j] for i, j in got) + (k - len(got)) * 1e12
    best = min(sum(cost[i, p[i]] for i in range(n)) for p in itertools.permutations(range(m), n)) \
        if n <= m else \
        min(sum(cost[p[j], j] for j in range(m)) for p in itertools.permutations(range(n), m))
    assert total == pytest.approx(best, rel=1e-9)


def test_merge_is_conservative_and_bounded() -> None:
    rng = np.random.default_rng(3)
    xy = np.column_stack([rng.uniform(0.0, 3.0, 1000), rng.uniform(0.9, 1.1, 1000)])  # a hedge
    r = rng.uniform(0.01, 0.05, 1000)
    centre, radius, cell = merge_circles(xy, r, 40)
    assert len(centre) <= 40 and cell > 0.0
    # Every blob lies inside one of the merged circles (nothing uncovered).
    d = np.hypot(xy[:, None, 0] - centre[None, :, 0], xy[:, None, 1] - centre[None, :, 1])
    assert np.all(np.min(d + r[:, None] - radius[None, :], axis=1) <= 1e-9)
    same, _, zero = merge_circles(xy[:10], r[:10], 40)
    assert zero == 0.0 and len(same) == 10


def test_cv_filter_learns_velocity_and_motion_window_tells_it_from_noise() -> None:
    rng = np.random.default_rng(1)
    for speed, moving in ((0.0, False), (0.1, True), (0.25, True)):
        kf, win = CvTrack(1.0, 0.0, 0.0, 4e-4, 0.5), MotionWindow()
        flags = []
        for k in range(1, 45):
            t = k / 15.0
            z = (1.0 + rng.normal(0.0, 0.01), speed * t + rng.normal(0.0, 0.01))
            kf.predict(t, 0.25)
            kf.update(*z, 4e-4, 1.5)
            win.add(t, *z)
            flags.append(win.classify(0.04, 0.02))
        assert all(f == moving for f in flags[-15:]), (speed, flags)
        if moving:
            assert kf.vy == pytest.approx(speed, abs=0.04)


def test_static_objects_are_not_called_moving_over_missions_of_frames() -> None:
    """False alarms per mission, not per frame, are what a static world feels.

    50 static objects seen at 15 Hz for 30 s with the assumed 2 cm noise: 22 500 motion tests,
    about what 25 static missions make. At the old 3.5 sd (0.22 % per test, Rayleigh) that is
    ~50 false "moving" calls — each one made the planner cautious and yield, and static missions
    ended TRAPPED; at the default track_moving_enter_sd 4.5 (4e-5 per test) about one.
    """
    enter_sd = PlannerParams().track_moving_enter_sd
    rng = np.random.default_rng(7)
    false_alarms = 0
    for _ in range(50):
        win = MotionWindow()
        was = False
        for k in range(450):
            win.add(k / 15.0, 1.0 + rng.normal(0.0, 0.02), rng.normal(0.0, 0.02))
            now = win.classify(0.04, 0.02, enter_sd)
            false_alarms += now and not was
            was = now
    assert false_alarms <= 3, false_alarms


def _crossing_frames(noise: float, rng: np.random.Generator) -> list[tuple[float, list[Detection]]]:
    """Two obstacles crossing in an X at 0.2 m/s; one blob while they overlap (< 0.12 m)."""
    frames = []
    for k in range(90):
        t = k / 15.0
        a = (1.0 + 0.2 * t * 0.6, -0.6 + 0.2 * t * 0.8)
        b = (1.72 - 0.2 * t * 0.6, -0.6 + 0.2 * t * 0.8)
        if math.dist(a, b) < 0.12:
            dets = [Detection(ObjectKind.OBSTACLE, (a[0] + b[0]) / 2, (a[1] + b[1]) / 2, 0.12)]
        else:
            dets = [Detection(ObjectKind.OBSTACLE, x + rng.normal(0, noise),
                              y + rng.normal(0, noise), 0.06) for x, y in (a, b)]
        frames.append((t, dets))
    return frames


def test_two_crossing_tracks_stay_two_and_keep_their_identities() -> None:
    rng = np.random.default_rng(2)
    wm = WorldModel(PlannerParams())
    ids: list[tuple[int, int]] = []
    for t, dets in _crossing_frames(0.01, rng):
        wm.add_odometry(t, Pose2D(0.0, 0.0, 0.0))
        wm.add_detections(t, dets)
        wm.update(t, Pose2D(0.0, 0.0, 0.0))
        obs = sorted(wm.obstacles(), key=lambda o: o.track_id)
        a = (1.0 + 0.2 * t * 0.6, -0.6 + 0.2 * t * 0.8)
        near_a = [o.track_id for o in obs if math.hypot(o.x_m - a[0], o.y_m - a[1]) < 0.1]
        if t < 2.0 or t > 4.0:
            assert len(near_a) == 1, (t, obs)
            ids.append((near_a[0], len(obs)))
    assert {i for i, _ in ids} == {ids[0][0]}, 'the track on obstacle A changed identity'
    assert max(n for _, n in ids) <= 3   # the merged blob may start one short-lived track


def test_bad_radius_is_kept_with_the_safe_radius_and_said() -> None:
    p = PlannerParams(unknown_radius_m=0.15)
    wm = WorldModel(p)
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    r = wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 1.0, 0.0, math.nan),
                                Detection(ObjectKind.OBSTACLE, 1.5, 0.5, math.inf),
                                Detection(ObjectKind.OBSTACLE, 1.5, -0.5, -0.2)])
    assert r.accepted == 3 and len(wm) == 3
    assert all(o.radius_m == pytest.approx(0.15) for o in wm.obstacles())
    assert wm.stats.radius_substituted == 3
    assert any('kept as 0.15 m' in n for n in r.notes)


def test_hedge_of_blobs_is_merged_bounded_and_conservative() -> None:
    p = PlannerParams(max_frame_obstacles=48, max_tracks=64)
    wm = WorldModel(p)
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    rng = np.random.default_rng(5)
    blobs = [(float(x), float(y), 0.03) for x, y in
             zip(rng.uniform(0.6, 2.5, 1000), rng.uniform(0.3, 0.5, 1000), strict=True)]
    t0 = time.perf_counter()
    r = wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, x, y, rr) for x, y, rr in blobs])
    wm.update(0.0, Pose2D(0.0, 0.0, 0.0))
    elapsed = time.perf_counter() - t0
    arr = wm.obstacle_array()
    assert len(arr) <= 48 and wm.stats.frames_merged == 1 and 'merged' in r.notes[0]
    assert elapsed < 0.5, f'{elapsed:.3f} s for one frame of 1000 blobs'
    for x, y, rr in blobs:
        assert np.min(np.hypot(arr[:, 0] - x, arr[:, 1] - y) + rr - arr[:, 2]) <= 1e-6


def test_track_cap_drops_the_farthest_and_says_so() -> None:
    p = PlannerParams(max_tracks=5, max_frame_obstacles=100)
    wm = WorldModel(p)
    wm.add_odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    r = wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 0.5 + 0.3 * k, 0.0, 0.05)
                                for k in range(8)])
    assert len(wm) == 5
    assert max(o.x_m for o in wm.obstacles()) == pytest.approx(0.5 + 0.3 * 4)
    assert wm.stats.tracks_dropped == 3 and any('max_tracks 5' in n for n in r.notes)


def test_prediction_geometry() -> None:
    obs = np.array([[1.0, -0.5, 0.06], [2.0, 0.0, 0.06]])
    vel = np.array([[0.0, 0.2], [0.0, 0.0]])
    here = np.array([0.5, 0.0])
    near = nearest_on_path(obs, vel, here, 5.0)
    assert near[0, :2] == pytest.approx([1.0, 0.0])      # the crossing point of its path
    assert near[1] == pytest.approx(obs[1])              # static: unchanged
    cover = sweep_cover(obs, vel, 2.0, keep_clear=np.array([[1.0, 0.5]]), clear_m=0.3)
    assert np.hypot(cover[0, 0] - 1.0, cover[0, 1] - 0.5) - cover[0, 2] > 0.3
    assert cover[0, 2] > 0.06                            # it does cover part of the path
    # Head-on: 1.0 m apart, closing at 0.3 m/s, touching at 0.305 m: (1.0 - 0.305) / 0.3.
    ttc = time_to_collision(np.array([0.0, 0.0]), np.array([0.2, 0.0]),
                            np.array([[1.0, 0.0, 0.06]]), np.array([[-0.1, 0.0]]), 0.245)
    assert ttc[0] == pytest.approx((1.0 - 0.305) / 0.3)


def test_keep_right_widens_moving_obstacles_on_the_way_to_the_left_only() -> None:
    here, goal = np.array([0.0, 0.0]), np.array([3.0, 0.0])
    obs = np.array([[1.5, 0.0, 0.06],     # coming at the robot
                    [1.5, 0.8, 0.06],     # static, on the way
                    [1.5, -0.3, 0.06],    # crossing towards the robot's right
                    [-1.0, 0.0, 0.06],    # moving, behind the robot
                    [1.2, 0.1, 0.06]])    # going ahead of the robot, held (velocity kept)
    motion = np.array([[1.0, -0.1, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, -0.2],
                       [1.0, 0.1, 0.0], [1.0, 0.1, 0.0]])
    out = keep_right(obs, motion, here, goal, 0.1, keep_clear=np.array([here, goal]),
                     clear_m=0.3)
    changed = np.any(out != obs, axis=1)
    assert changed.tolist() == [True, False, False, False, True]
    for k in np.flatnonzero(changed):
        o, w = obs[k], out[k]
        sight = o[:2] - here
        right = np.array([sight[1], -sight[0]]) / np.hypot(*sight)
        # The right-hand edge stays, the circle contains the old one and grew on the left.
        assert (w[:2] + w[2] * right) == pytest.approx(o[:2] + o[2] * right)
        assert np.hypot(*(w[:2] - o[:2])) + o[2] <= w[2] + 1e-12
        assert (w[:2] - o[:2]) @ right < 0.0
    # A circle that would come too near the robot or the goal stays as it was.
    tight = keep_right(obs, motion, here, goal, 0.1, keep_clear=np.array([here, goal]),
                       clear_m=1.4)
    assert tight[0] == pytest.approx(obs[0])
    assert keep_right(obs, motion, here, goal, 0.0, keep_clear=here[None], clear_m=0.3) is obs


@pytest.mark.parametrize('widen', [0.0, 0.1])
def test_oncoming_obstacle_is_passed_on_one_side_whatever_the_noise(widen: float) -> None:
    # An obstacle on the robot's straight way, moving at it: the estimates of a real track
    # (positions within 2 cm, velocities off by up to 0.1 m/s, even pointing away while it was
    # seen at the edge of the view) must not make the plan change sides from frame to frame.
    rng = np.random.default_rng(3)
    here, goal = np.array([0.0, 0.0]), np.array([2.3, 0.0])
    sides = []
    for _ in range(200):
        o = np.array([[1.4 + rng.normal(0, 0.02), rng.normal(0, 0.02), 0.06]])
        vx = rng.uniform(-0.2, -0.05) if rng.random() < 0.8 else rng.uniform(0.05, 0.15)
        motion = np.array([[1.0, vx, rng.uniform(-0.05, 0.05)]])
        vel = motion[:, 1:]
        ahead = sweep_cover(o, vel, 1.5, keep_clear=np.array([here, goal]), clear_m=0.295)
        ahead = keep_right(ahead, motion, here, goal, widen,
                           keep_clear=np.array([here, goal]), clear_m=0.295)
        path = shortest_path(here, goal, ahead, 0.245 + 0.05, sides=16)
        assert path is not None
        sides.append(float(np.sign(path.waypoints[0][1])))
    if widen:
        assert set(sides) == {-1.0}, 'passed on its right (y < 0) every time'
    else:
        assert set(sides) == {-1.0, 1.0}, 'without it the noise picks the side'


def test_a_mover_seen_again_after_a_gap_is_still_moving() -> None:
    """Too few positions to fit is no evidence of standing still.

    Launched crossing (TRAPPED): the crosser, held 1.5 s out of view, was seen again; its
    window held three positions (the fit needs four), the test read "static", and the
    robot, which had been yielding to it, latched TRAPPED at once.
    """
    w = MotionWindow(window_s=1.0)
    for i in range(30):                       # 0.2 m/s along y for 2 s
        w.add(i / 15, 1.0, 0.2 * i / 15)
        w.classify(0.04, 0.005)
    assert w.moving
    since = w.moving_since
    for k, t in enumerate((3.5, 3.5 + 1 / 15, 3.5 + 2 / 15)):  # seen again after 1.5 s
        w.add(t, 1.0, 0.2 * t)
        assert w.classify(0.04, 0.005), k
    assert w.moving_since == since
    for i in range(30):                       # it goes on: moving; it stops: static again
        t = 3.7 + i / 15
        w.add(t, 1.0, 0.2 * min(t, 4.0))
        w.classify(0.04, 0.005)
    assert not w.moving
    s = MotionWindow(window_s=1.0)            # a static one seen again stays static
    for t in (0.0, 0.1, 2.0):
        s.add(t, 1.0, 1.0)
        assert not s.classify(0.04, 0.005)


def test_motion_confirmation_time_is_kept_and_reset() -> None:
    """moving_since marks when a track became moving (the world model waits before caution)."""
    w = MotionWindow(window_s=1.0)
    for i in range(15):                       # static: never moving
        w.add(i / 15, 1.0, 1.0)
        assert not w.classify(0.04, 0.005)
    assert w.moving_since == math.inf
    t0 = 1.0
    for i in range(30):                       # then 0.2 m/s along x
        t = t0 + i / 15
        w.add(t, 1.0 + 0.2 * (t - t0), 1.0)
        w.classify(0.04, 0.005)
    assert w.moving and t0 < w.moving_since < t0 + 1.0
    for i in range(30):                       # stops: the flag and its time reset
        t = t0 + 2.0 + i / 15
        w.add(t, 1.4, 1.0)
        w.classify(0.04, 0.005)
    assert not w.moving and w.moving_since == math.inf


@pytest.mark.parametrize('travels', [False, True])
def test_caution_needs_an_object_that_travels(travels: bool) -> None:
    """Unseen static tracks grow (caution) only once something has really gone somewhere.

    Obstacle A ahead either drifts 0.2 m at 0.1 m/s and back, again and again (a static object
    whose fit drifts with the view: moving by the speed test for 2 s at a time, but it stays
    within 0.2 m) or walks away at 0.2 m/s; B, seen
    once behind the robot, is out of view from then on. Only a travelling A may grow B.
    """
    wm = WorldModel(PlannerParams())
    pose = Pose2D(0.0, 0.0, 0.0)
    wm.add_odometry(0.0, pose)
    wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, -1.0, 0.3, 0.05)])
    for k in range(1, 150):
        t = k / 15.0
        wm.add_odometry(t, pose)
        # A triangle wave: 0.1 m/s for 2 s one way, then back (0 to 0.2 m and back).
        y = 0.2 * t if travels else 0.2 - abs(0.1 * (t % 4.0) - 0.2)
        wm.add_detections(t, [Detection(ObjectKind.OBSTACLE, 1.5, y, 0.05)])
        wm.update(t, pose)
    arr = wm.obstacle_array()          # what the navigator and the safety filter get
    b = arr[int(np.argmin(arr[:, 0]))]
    assert b[0] == pytest.approx(-1.0)
    if travels:
        assert b[2] > 0.2, arr           # A went 2 m: B may have moved while unseen
    else:
        assert b[2] == pytest.approx(0.05), arr


def test_caution_never_grows_a_track_into_the_robot() -> None:
    """Caution grows an unseen static track, but not into the robot's own circle.

    The launched head_on defect: the oncoming obstacle stopped 0.53 m ahead, the robot turned
    away to look, the track grew by caution_max_m into the robot's circle, and the navigator
    backed the robot away from a guess until it was pinned against the wall. A near track now
    stops growing safety_margin_m + 1 cm from the robot's circle; a far one grows in full.
    """
    p = PlannerParams()
    wm = WorldModel(p)
    pose = Pose2D(0.0, 0.0, 0.0)
    wm.add_odometry(0.0, pose)
    # A walker (confirms caution), a static track 0.53 m ahead and one 1.5 m ahead.
    wm.add_detections(0.0, [Detection(ObjectKind.OBSTACLE, 0.53, 0.0, 0.06),
                            Detection(ObjectKind.OBSTACLE, 1.5, 0.5, 0.06)])
    for k in range(1, 60):
        t = k / 15.0
        wm.add_odometry(t, pose)
        wm.add_detections(t, [Detection(ObjectKind.OBSTACLE, 0.53, 0.0, 0.06),
                              Detection(ObjectKind.OBSTACLE, 1.5, 0.5, 0.06),
                              Detection(ObjectKind.OBSTACLE, 1.2, -0.5 + 0.2 * t, 0.05)])
        wm.update(t, pose)
    away = Pose2D(0.0, 0.0, math.pi)   # turned round: nothing in view from here on
    for k in range(60, 120):
        t = k / 15.0
        wm.add_odometry(t, away)
        wm.update(t, away)
        arr = wm.obstacle_array()
        near = arr[int(np.argmin(np.hypot(arr[:, 0] - 0.53, arr[:, 1])))]
        gap = math.hypot(near[0], near[1]) - near[2] - p.robot_radius_m
        assert gap >= p.safety_margin_m + 0.01 - 1e-9 or near[2] == pytest.approx(0.06), near
    far = arr[int(np.argmin(np.hypot(arr[:, 0] - 1.5, arr[:, 1] - 0.5)))]
    assert far[2] == pytest.approx(0.06 + p.caution_max_m), arr    # grown in full
    assert near[2] > 0.06 + 0.1, near                                # grown, up to the robot
    assert gap == pytest.approx(p.safety_margin_m + 0.01), near


def test_a_static_track_is_not_extrapolated_into_its_neighbour() -> None:
    """Association expects a static track where it stands, not along its filter's noise velocity.

    The defect (closed-loop perception scene 21, differential): two static tracks, unseen for
    10 s; the filter of A carried a residual velocity of (0.065, -0.03) m/s from its noisy
    fits, so its predicted position had moved 0.2 m towards B. B came into view and its
    detection went to A, frame after frame: A slid 0.3 m onto B, and A's obstacle, beside the
    robot, was no longer tracked.
    """
    p = PlannerParams()
    wm = WorldModel(p)
    pose = Pose2D(0.0, 0.0, 0.0)
    for k in range(10):
        t = k / 15.0
        wm.add_odometry(t, pose)
        wm.add_detections(t, [Detection(ObjectKind.OBSTACLE, 1.06, -0.39, 0.06),
                              Detection(ObjectKind.OBSTACLE, 1.37, -0.29, 0.06)])
        wm.update(t, pose)
    a, b = sorted(wm._obstacles, key=lambda tr: tr.kf.x)
    assert not a.motion.moving and not b.motion.moving
    a.kf.vx, a.kf.vy = 0.065, -0.029     # what the noisy fits left in A's filter
    b.kf.vx, b.kf.vy = -0.04, 0.041
    hits_a, hits_b = a.hits, b.hits
    t = 11.0
    wm.add_odometry(t, pose)
    wm.add_detections(t, [Detection(ObjectKind.OBSTACLE, 1.358, -0.304, 0.06)])  # B again
    wm.update(t, pose)
    assert (a.hits, b.hits) == (hits_a, hits_b + 1)
    assert math.hypot(a.kf.x - 1.06, a.kf.y + 0.39) < 0.01    # A stays on its own obstacle


def _seen(wm: WorldModel, t: float, pose: Pose2D, world: list[tuple[float, float, float]],
          rng: np.random.Generator | None = None, *, noise: float = 0.0) -> None:
    """One frame at ``t`` from ``pose`` of the objects ``world`` (odom x, y, radius)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dets = []
    for x, y, r in world:
        dx, dy = x - pose.x, y - pose.y
        ex, ey = (rng.normal(0.0, noise, 2) if rng is not None else (0.0, 0.0))
        dets.append(Detection(ObjectKind.OBSTACLE, c * dx + s * dy + ex, -s * dx + c * dy + ey, r))
    wm.add_odometry(t, pose)
    wm.add_detections(t, dets)
    wm.update(t, pose)


@pytest.mark.parametrize('seed', range(12))
def test_a_track_out_of_view_does_not_take_an_untracked_neighbours_detection(seed: int) -> None:
    """A static track whose object is out of view is not handed a new neighbour's detection.

    The launched fig10 defect, in every run: at the start-up look-around, obstacle A (seen,
    then out of view as the robot turned) took the first detection of its neighbour B, 0.3 m
    off, at the edge of the view. The track's gate had grown unseen (its filter's velocity
    variance), the 0.3 m jump in 0.9 s read as 0.5 m/s, and the "mover" was held for
    memory_s, blocking the way ("yielding: no free path while obstacles move", 27 s). Random
    geometry: A seen for 0.3-1 s, out of view for 0.3-3 s, then B (beyond A's static gate, up
    to 0.45 m from it) comes into view and is seen for 1.5 s with 1 cm noise.
    """
    rng = np.random.default_rng(seed)
    p = PlannerParams()
    wm = WorldModel(p)
    bearing = rng.uniform(-0.4, 0.4)
    rng_a = rng.uniform(1.0, 2.0)
    ra, rb = rng.uniform(0.03, 0.08), rng.uniform(0.03, 0.06)
    a = (rng_a * math.cos(bearing), rng_a * math.sin(bearing), ra)
    # Centres beyond A's static gate (association_gate_m + its radius), up to 0.45 m apart.
    gap = p.association_gate_m + ra + rng.uniform(0.02, 0.45 - p.association_gate_m - ra)
    side = rng.choice([-1.0, 1.0])                  # B on the side the robot turns to
    b = (a[0] + gap * math.cos(bearing + side * math.pi / 2),
         a[1] + gap * math.sin(bearing + side * math.pi / 2), rb)
    pose = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(int(rng.uniform(0.3, 1.0) * 15)):
        _seen(wm, t, pose, [a], rng, noise=0.01)
        t += 1.0 / 15
    (track_a,) = wm.obstacles()
    t += rng.uniform(0.3, 3.0)                      # turned: A out of view, nothing seen
    turned = Pose2D(0.0, 0.0, math.atan2(b[1], b[0]) + side * 0.45)
    for _ in range(int(1.5 * 15)):
        _seen(wm, t, turned, [b], rng, noise=0.01)
        t += 1.0 / 15
        assert wm.moving_count() == 0, wm.obstacles()
    tracks = {o.track_id: o for o in wm.obstacles()}
    assert track_a.track_id in tracks, tracks
    still_a = tracks.pop(track_a.track_id)
    assert math.hypot(still_a.x_m - a[0], still_a.y_m - a[1]) < 0.03, (still_a, a)
    (new_b,) = tracks.values()
    assert math.hypot(new_b.x_m - b[0], new_b.y_m - b[1]) < 0.03, (new_b, b)


def test_a_held_mover_seen_gone_is_dropped_though_its_circle_is_wide() -> None:
    """A mover held out of view is seen gone when the robot faces it, beside a nearer object.

    The held circle grows by where the mover may have gone (up to 0.3 m wide); judged by
    that circle, any nearer object within half its angular size "hid" its centre, so it was
    never in view, never seen gone, and held for memory_s while the robot yielded to it.
    Hiding is judged by the objects' own sizes.
    """
    p = PlannerParams()
    wm = WorldModel(p)
    pose = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(20):                  # a walker at 0.5 m/s across the view, 1.6 m ahead
        _seen(wm, t, pose, [(1.6, -0.3 + 0.5 * t, 0.05), (0.9, 0.2, 0.05)])
        t += 1.0 / 15
    assert wm.moving_count() == 1
    mover = next(o for o in wm.obstacles() if o.moving)
    t += 2.0                              # it left the view (turned away meanwhile)
    away = Pose2D(0.0, 0.0, math.pi)
    wm.add_odometry(t, away)
    wm.update(t, away)
    held = next(o for o in wm.obstacles() if o.track_id == mover.track_id)
    assert held.radius_m > 0.2           # its circle: a guess of where it went
    # Face the held centre; the static neighbour is nearer and 8° off that line.
    yaw = math.atan2(held.y_m, held.x_m)
    facing = Pose2D(0.0, 0.0, yaw)
    ang = math.atan2(0.2, 0.9)
    assert abs(ang - yaw) < math.asin(0.05 / 0.92) + 0.5 * math.asin(held.radius_m / 1.6)
    for _ in range(int(2 * p.obstacle_forget_s * 15)):
        _seen(wm, t, facing, [(0.9, 0.2, 0.05)])
        t += 1.0 / 15
    ids = [o.track_id for o in wm.obstacles()]
    assert mover.track_id not in ids, wm.obstacles()       # looked at, not there: dropped
    assert len(ids) == 1


@pytest.mark.parametrize('moving', [False, True])
def test_an_obstacle_beside_the_robot_is_not_forgotten_by_time(moving: bool) -> None:
    """memory_s forgets a track out of view, but not a static one closer than the camera sees.

    The launched fig10 collision (CI): the robot yielded 27 s beside obstacle 1, out of the
    camera's reach (nearer than camera_x_m + camera_min_range_m); memory_s forgot it, and
    the robot drove into it at 0.17 m/s. A static track there is kept (no turn could show it
    gone); a far one is forgotten, and so is a mover there (its circle is a guess).
    """
    p = PlannerParams(memory_s=2.0)
    wm = WorldModel(p)
    start = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(20):
        y = -0.3 + 0.3 * t if moving else 0.0
        _seen(wm, t, start, [(1.0, y, 0.05), (2.0, 1.0, 0.05)])
        t += 1.0 / 15
    assert wm.moving_count() == (1 if moving else 0)
    ids = {round(o.x_m): o.track_id for o in wm.obstacles()}
    near_id = min(wm.obstacles(), key=lambda o: o.x_m).track_id
    # The robot now stands beside the near one, 0.3 m off its centre, facing away from it.
    beside = Pose2D(1.0, -0.3 + (0.3 * t if moving else 0.0) - 0.3, -math.pi / 2)
    for _ in range(int(2.5 * p.memory_s * 15)):
        wm.add_odometry(t, beside)
        wm.update(t, beside)
        t += 1.0 / 15
    kept = [o.track_id for o in wm.obstacles()]
    assert ids[2] not in kept                      # far and unseen for memory_s: forgotten
    assert (near_id in kept) == (not moving), wm.obstacles()


@pytest.mark.parametrize('seed', range(8))
def test_only_obstacles_no_turn_can_show_are_kept_past_memory_s(seed: int) -> None:
    """The class of the case above: anywhere round a static obstacle, facing any way.

    Within the camera's blind reach of it (nearer than camera_x_m + camera_min_range_m, plus
    a margin, to its near side) no turn can show it gone: kept. Farther (facing it, the camera
    would see it) it is forgotten after memory_s, as before.
    """
    rng = np.random.default_rng(seed)
    p = PlannerParams(memory_s=2.0)
    reach = p.camera_x_m + p.camera_min_range_m
    for _ in range(6):
        wm = WorldModel(p)
        ob = (rng.uniform(0.8, 2.0), rng.uniform(-0.5, 0.5), rng.uniform(0.03, 0.1))
        t = 0.0
        for _ in range(15):
            _seen(wm, t, Pose2D(0.0, 0.0, math.atan2(ob[1], ob[0])), [ob])
            t += 1.0 / 15
        kept_expected = bool(rng.integers(2))
        gap = rng.uniform(p.robot_radius_m + 0.02, reach - 0.01) if kept_expected else \
            rng.uniform(reach + 0.1, reach + 0.6)          # centre-to-near-side distance
        bearing = rng.uniform(-math.pi, math.pi)
        pose = Pose2D(ob[0] + (gap + ob[2]) * math.cos(bearing),
                      ob[1] + (gap + ob[2]) * math.sin(bearing), rng.uniform(-math.pi, math.pi))
        # Out of view there (or nearer than the camera's range): nothing is detected.
        for _ in range(int(2.5 * p.memory_s * 15)):
            wm.add_odometry(t, pose)
            wm.add_detections(t, [])
            wm.update(t, pose)
            t += 1.0 / 15
        assert (len(wm) == 1) == kept_expected, (ob, pose, gap)


def test_objects_move_while_a_track_moves_and_for_caution_s_after() -> None:
    """objects_move(): a moving track now, or one confirmed moving within caution_s."""
    p = PlannerParams(caution_s=5.0)
    wm = WorldModel(p)
    pose = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(30):                  # static: nothing moves
        _seen(wm, t, pose, [(1.5, 0.0, 0.05)])
        t += 1.0 / 15
    assert not wm.objects_move()
    for _ in range(40):                  # a walker crosses 0.4 m/s (confirms motion)
        _seen(wm, t, pose, [(1.5, 0.0, 0.05), (1.2, -0.8 + 0.4 * (t - 2.0), 0.05)])
        t += 1.0 / 15
    assert wm.objects_move()
    for _ in range(int(7.0 * 15)):       # it is gone; after caution_s nothing moves again
        _seen(wm, t, pose, [(1.5, 0.0, 0.05)])
        t += 1.0 / 15
    assert wm.moving_count() == 0 and not wm.objects_move()


@pytest.mark.parametrize('seed', range(8))
def test_a_target_whose_fit_drifted_as_it_left_the_view_is_held_where_it_was(seed: int) -> None:
    """A static target's fit that drifts with the view is not extrapolated once out of sight.

    The launched fig9 defect: partly seen at the image edge while the robot turned, the target's
    fits slid 5-10 cm in about a second (a bias that changes with the view, not noise), which
    the speed test calls moving; out of view at that moment, the track was extrapolated along
    the drift (centre + v·Δ/2, radius + |v|·Δ/2, up to track_coast_s), and the robot arrived at
    a guess 0.12 m off and 0.08 m too wide, 0.59 m from the real centre. Random drift speeds and
    directions; the target then leaves the view (the robot turns away) for 3 s.
    """
    rng = np.random.default_rng(seed)
    p = PlannerParams()
    wm = WorldModel(p)
    pose = Pose2D(0.0, 0.0, 0.0)
    x0, y0 = 1.5 + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)
    speed, heading = rng.uniform(0.08, 0.15), rng.uniform(-math.pi, math.pi)
    t = 0.0
    for _ in range(20):                       # seen still
        wm.add_odometry(t, pose)
        wm.add_detections(t, [Detection(ObjectKind.TARGET, x0, y0, 0.10)])
        wm.update(t, pose)
        t += 1.0 / 15
    t_drift = t
    for _ in range(14):                       # the fit slides for ~0.9 s (< caution_confirm_m)
        d = speed * (t - t_drift)
        x, y = x0 + d * math.cos(heading), y0 + d * math.sin(heading)
        wm.add_odometry(t, pose)
        wm.add_detections(t, [Detection(ObjectKind.TARGET, x, y, 0.10)])
        wm.update(t, pose)
        t += 1.0 / 15
    seen = wm.target
    assert seen is not None
    moved = math.hypot(seen.x_m - x, seen.y_m - y)   # the last estimate, while still in view
    away = Pose2D(0.0, 0.0, math.pi)                 # turned away: the target is out of view
    for _ in range(45):
        wm.add_odometry(t, away)
        wm.update(t, away)
        t += 1.0 / 15
        tg = wm.target
        assert tg is not None and not tg.in_view
        # Extrapolated for _HOLD_UNSEEN_S (0.2 s) before it is held: r + |v|·0.2/2, |v| ≤ 0.15.
        assert tg.radius_m == pytest.approx(0.10, abs=0.5 * 0.15 * 0.2 + 1e-3), tg
        assert math.hypot(tg.x_m - x, tg.y_m - y) <= moved + 0.03, (tg, x, y)


def test_a_target_confirmed_moving_is_still_followed_out_of_sight() -> None:
    """A target carried away (0.25 m/s for 2 s: it travelled) is still extrapolated unseen."""
    wm = WorldModel(PlannerParams())
    pose = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(30):
        wm.add_odometry(t, pose)
        wm.add_detections(t, [Detection(ObjectKind.TARGET, 1.5, -0.5 + 0.25 * t, 0.10)])
        wm.update(t, pose)
        t += 1.0 / 15
    last_y = -0.5 + 0.25 * (t - 1.0 / 15)
    away = Pose2D(0.0, 0.0, math.pi)
    for _ in range(8):                        # half a second out of sight
        wm.add_odometry(t, away)
        wm.update(t, away)
        t += 1.0 / 15
    tg = wm.target
    assert tg is not None and tg.moving
    assert tg.y_m > last_y + 0.03 and tg.radius_m > 0.12, tg   # ahead of the last sighting


def _walk_then_lose(wm: WorldModel, p: PlannerParams, v: float) -> tuple[float, int]:
    """A walker crossing 1.2 m ahead at ``v`` m/s, seen 3 s; then the robot turns away."""
    pose, t = Pose2D(0.0, 0.0, 0.0), 0.0
    rng = np.random.default_rng(3)
    for _ in range(45):
        _seen(wm, t, pose, [(1.2 + rng.normal(0.0, 0.01), -0.45 + v * t + rng.normal(0.0, 0.01),
                             0.06)])
        t += 1.0 / 15
    assert wm.moving_count() == 1
    return t, wm.obstacles()[0].track_id


@pytest.mark.parametrize('v', [0.1, 0.2, 0.3])
def test_a_mover_lost_from_view_may_have_walked_on_and_is_avoided_there(v: float) -> None:
    """A walker lost from view is held after track_coast_s, and its walk on is a chain too.

    Closed loop (a crossing at 0.086 m/s, lost at the edge of the view): the robot avoided
    the held circle and drove 4 s later into the walker 0.4 m on, where it had walked. The
    chain reaches where its velocity takes it since (with margin), for track_slide_s.
    """
    p = PlannerParams()
    wm = WorldModel(p)
    t, _ = _walk_then_lose(wm, p, v)
    away = Pose2D(0.0, 0.0, math.pi)
    for dt in (0.5, 4.0, p.track_slide_s + 2.0):
        wm.add_odometry(t + dt, away)
        wm.update(t + dt, away)
        chain = wm.walk_on_circles()
        if dt <= p.track_coast_s:
            assert not len(chain)                        # coasting: the circle covers it
            continue
        truth = (1.2, -0.45 + v * min(t + dt, t + p.track_slide_s))
        gaps = np.hypot(chain[:, 0] - truth[0], chain[:, 1] - truth[1]) - chain[:, 2]
        assert len(chain) <= 40 and gaps.min() <= 0.0, (dt, chain, truth)
    static = WorldModel(p)                               # a static object: no chain
    _seen(static, 0.0, Pose2D(0.0, 0.0, 0.0), [(1.2, 0.0, 0.06)])
    static.add_odometry(5.0, away)
    static.update(5.0, away)
    assert not len(static.walk_on_circles())


def test_a_walk_on_chain_the_camera_sees_empty_is_dropped() -> None:
    """Looking where the lost walker would have walked and seeing nothing there ends the chain
    (it stopped or turned: the held circle stays until it is seen gone too)."""
    p = PlannerParams()
    wm = WorldModel(p)
    t, tid = _walk_then_lose(wm, p, 0.1)
    away = Pose2D(0.0, 0.0, math.pi)
    t += 3.0
    wm.add_odometry(t, away)
    wm.update(t, away)
    chain = wm.walk_on_circles()
    assert len(chain)
    x, y = chain[-1, :2]
    facing = Pose2D(0.0, 0.0, math.atan2(y, x))         # face the chain's end: nothing there
    _seen(wm, t + 0.1, facing, [])
    assert not len(wm.walk_on_circles())
    wm.add_odometry(t + 0.5, away)
    wm.update(t + 0.5, away)
    assert not len(wm.walk_on_circles())                 # not back when it looks away again
    assert tid in [o.track_id for o in wm.obstacles()]   # the held circle is still there


def test_a_head_on_walkers_chain_runs_on_through_the_robot() -> None:
    """A walker coming head-on, lost from view: its chain reaches the robot and goes on.

    The walker would walk into a robot standing in its way; the chain through the robot is
    what makes the navigator step off its line. Cut at the robot ("a walker does not walk
    through it"), launched head_on was struck at rest 3 times in 5, the robot 0.22 m aside.
    """
    p = PlannerParams()
    wm = WorldModel(p)
    pose, t = Pose2D(0.0, 0.0, 0.0), 0.0
    for _ in range(30):                      # coming head-on at 0.2 m/s, 1.5 → 1.1 m ahead
        _seen(wm, t, pose, [(1.5 - 0.2 * t, 0.0, 0.06)])
        t += 1.0 / 15
    assert wm.moving_count() == 1 and wm.movers_in_motion() == 1
    away = Pose2D(0.0, 0.0, 0.5 * math.pi)  # looking aside: its line is out of view
    t += 6.0                                 # it would have walked 1.2 m (1.8 m with margin)
    wm.add_odometry(t, away)
    wm.update(t, away)
    assert wm.movers_in_motion() == 0        # held: its velocity is no longer trusted
    chain = wm.walk_on_circles()
    assert chain[:, 0].max() > 0.5 and chain[:, 0].min() < -0.3, chain
