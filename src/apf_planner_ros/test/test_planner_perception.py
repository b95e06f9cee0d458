"""Issue 12, pure: observed-floor memory, boundary, search, look before moving."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from apf_common.geometry import Pose2D, Twist2D
from apf_common.world import load_world, worlds_dir
from apf_planner_ros.core.api import NavState
from apf_planner_ros.core.navigator import make_navigator
from apf_planner_ros.planner.boundary import Boundary, BoundaryError
from apf_planner_ros.planner.command import ZERO, limit_twist
from apf_planner_ros.planner.controller import Controller, PlannerState
from apf_planner_ros.planner.params import ParamError, PlannerParams
from apf_planner_ros.planner.perception_worlds import (
    boundary_overrides,
    feasible,
    random_perception_world,
    run_scene,
)
from apf_planner_ros.planner.search import LookAhead, LookResult, Search
from apf_planner_ros.planner.seen_space import SeenSpace, ViewWedge
from apf_planner_ros.planner.world_model import Detection, ObjectKind, TrackedObject

WEDGE = ViewWedge(camera_x_m=0.16, half_fov_rad=0.475, min_range_m=0.43, max_range_m=2.4)
ORIGIN = Pose2D(0.0, 0.0, 0.0)


def _space(start_free: float = 0.0) -> SeenSpace:
    s = SeenSpace(cell_m=0.04, window_m=8.0, memory_s=10.0, object_radius_m=0.1)
    s.start(0.0, ORIGIN, start_free)
    return s


# ---------------------------------------------------------------------- seen space
def test_a_frame_marks_its_wedge_and_nothing_beside_it() -> None:
    s = _space()
    s.mark_frame(0.0, ORIGIN, WEDGE, [])
    ahead = s.swept_unknown(0.0, (1.2, 0.0), (1.6, 0.0), 0.245)
    beside = s.swept_unknown(0.0, (0.0, 1.2), (0.0, 1.6), 0.245)
    assert len(ahead) == 0, 'floor straight ahead in the view is observed'
    assert len(beside) > 0, 'floor 90° to the side was never in view'


def test_the_shadow_behind_an_object_stays_unobserved_its_disk_is_known() -> None:
    s = _space()
    s.mark_frame(0.0, ORIGIN, WEDGE, [(1.2, 0.0, 0.06)])        # base_link, 1.04 m from the lens
    behind = s.swept_unknown(0.0, (1.7, 0.0), (1.7, 0.0), -0.1)  # one cell, 0.5 m behind it
    beside = s.swept_unknown(0.0, (1.7, 0.4), (1.7, 0.4), -0.1)
    tracked = np.array([[1.2, 0.0, 0.06]])
    disk = s.swept_unknown(0.0, (1.21, 0.0), (1.21, 0.0), -0.1, objects=tracked)
    assert len(behind) and not len(beside) and not len(disk)


def test_start_disk_and_body_are_free_the_blind_zone_is_not_seen_by_a_frame() -> None:
    free = _space(start_free=0.65)
    assert not len(free.swept_unknown(0.0, (0.0, 0.0), (0.2, 0.0), 0.245))
    blind = _space(start_free=0.0)
    blind.mark_frame(0.0, ORIGIN, WEDGE, [])
    blind.mark_body(0.0, ORIGIN, 0.245)
    # 0.3-0.5 m ahead is closer than camera_x + min range: no frame observes it.
    assert len(blind.swept_unknown(0.0, (0.0, 0.0), (0.1, 0.0), 0.245))


def test_a_frame_marks_exactly_the_cells_of_its_definition_and_swept_reads_them() -> None:
    """Issue 16 made mark_frame and swept_unknown cheaper (a tan test instead of an arctan per
    cell, unobserved cells first): both still mark and return the cells their definitions
    name, checked cell by cell against a plain per-cell reference, wide lenses included."""
    rng = np.random.default_rng(3)
    for trial in range(40):
        wedge = dataclasses.replace(WEDGE, half_fov_rad=float(rng.choice([0.475, 1.2, 2.0])))
        s = _space()
        pose = Pose2D(*rng.uniform(-1.0, 1.0, 2), float(rng.uniform(-math.pi, math.pi)))
        objects = [(float(rng.uniform(0.5, 2.3)), float(rng.uniform(-0.8, 0.8)),
                    float(rng.uniform(0.03, 0.2))) for _ in range(int(rng.integers(0, 4)))]
        s.mark_frame(1.0, pose, wedge, objects)
        # The reference: every cell centre, its lens range and bearing, the shadows' bins.
        ii, jj = np.meshgrid(np.arange(s.n), np.arange(s.n), indexing='ij')
        x, y = (ii + s._i0 + 0.5) * s.cell_m, (jj + s._j0 + 0.5) * s.cell_m
        cx = pose.x + math.cos(pose.yaw) * wedge.camera_x_m
        cy = pose.y + math.sin(pose.yaw) * wedge.camera_x_m
        fwd = math.cos(pose.yaw) * (x - cx) + math.sin(pose.yaw) * (y - cy)
        left = -math.sin(pose.yaw) * (x - cx) + math.cos(pose.yaw) * (y - cy)
        rng_m, bearing = np.hypot(fwd, left), np.arctan2(left, fwd)
        want = (np.abs(bearing) <= wedge.half_fov_rad) & (rng_m >= wedge.min_range_m) & \
            (rng_m <= wedge.max_range_m)
        for ox, oy, orad in objects:
            d = math.hypot(ox - wedge.camera_x_m, oy)
            b, half = math.atan2(oy, ox - wedge.camera_x_m), math.asin(min(1.0, orad / d))
            wx, wy = pose.to_world(ox, oy)
            want &= ~((np.abs(bearing - b) < half - math.radians(0.5)) & (rng_m > d + 1e-9))
            want &= ~((x - wx) ** 2 + (y - wy) ** 2 <= (orad + s.cell_m) ** 2)
        got = s._t == 1.0
        # Shadow edges fall on 0.25° bins: only cells within a bin of an edge may differ.
        edge = np.zeros_like(want)
        for ox, oy, orad in objects:
            d = math.hypot(ox - wedge.camera_x_m, oy)
            b, half = math.atan2(oy, ox - wedge.camera_x_m), math.asin(min(1.0, orad / d))
            edge |= (np.abs(np.abs(bearing - b) - half) <= math.radians(0.5)) & (rng_m > d)
        assert not np.any((got != want) & ~edge), f'trial {trial}: cells marked or not'
        # swept_unknown: the unobserved cells within reach of the segment, as defined.
        a = (pose.x, pose.y)
        e = (pose.x + float(rng.uniform(-1, 1)), pose.y + float(rng.uniform(-1, 1)))
        out = s.swept_unknown(1.0, a, e, 0.245)
        reach = 0.245 + s.object_radius_m + 0.7072 * s.cell_m
        abx, aby = e[0] - a[0], e[1] - a[1]
        t = np.clip(((x - a[0]) * abx + (y - a[1]) * aby) / (abx * abx + aby * aby), 0.0, 1.0)
        near = (x - a[0] - t * abx) ** 2 + (y - a[1] - t * aby) ** 2 <= reach * reach
        ref = {(round(px, 6), round(py, 6)) for px, py in
               zip(x[near & ~got], y[near & ~got], strict=True)}
        cells = {(round(px, 6), round(py, 6)) for px, py in out}
        assert ref <= cells and len(cells - ref) <= 1, f'trial {trial}: swept cells'


def test_tracked_objects_and_the_boundary_lift_unknown_cells() -> None:
    s = _space()
    s.mark_frame(0.0, ORIGIN, WEDGE, [])
    a, b = (0.0, 1.5), (0.0, 1.6)
    assert len(s.swept_unknown(0.0, a, b, 0.245))
    near = np.array([[0.0, 1.55, 0.06]])
    # Only the cells within radius + robot radius + object radius of the object are lifted.
    left = s.swept_unknown(0.0, a, b, 0.245, objects=near)
    assert len(left) < len(s.swept_unknown(0.0, a, b, 0.245))
    walls = Boundary.rectangle(-1.0, 1.0, -1.0, 1.0).walls()          # all of it outside
    assert not len(s.swept_unknown(0.0, a, b, 0.245, walls=walls))


def test_memory_expires_and_the_window_rolls_with_bounded_memory() -> None:
    s = _space()
    s.mark_frame(0.0, ORIGIN, WEDGE, [])
    assert not len(s.swept_unknown(5.0, (1.2, 0.0), (1.6, 0.0), 0.245))
    assert len(s.swept_unknown(10.5, (1.2, 0.0), (1.6, 0.0), 0.245)), 'forgotten after memory_s'
    nbytes = s.nbytes
    s.mark_frame(1.0, ORIGIN, WEDGE, [])
    off_path = (1.5, 0.6)
    assert not len(s.swept_unknown(1.0, off_path, off_path, -0.1))
    for k in range(1, 101):      # drive 10 m along x: the window follows, memory stays the same
        s.mark_body(1.0, Pose2D(0.1 * k, 0.0, 0.0), 0.245)
    assert s.nbytes == nbytes == 200 * 200 * 8
    assert len(s.swept_unknown(1.0, off_path, off_path, -0.1)), 'fell out of the window'
    assert not len(s.swept_unknown(1.0, (9.9, 0.0), (9.9, 0.0), -0.1)), 'body disk kept'


@pytest.mark.parametrize('epoch', [0.0, 1.797e9, 4.1e9])
def test_memory_holds_for_memory_s_at_stamps_since_the_epoch(epoch: float) -> None:
    # The node's stamps are seconds since 1970 (~1.8e9): the memory must resolve them to well
    # under a second (float32 resolves 1.8e9 only to 128 s: an observation then lasted anywhere
    # from memory_s - 64 s to memory_s + 64 s).
    s = _space()                                                       # memory_s = 10 s
    s.start(epoch, ORIGIN, 0.65)
    s.mark_frame(epoch + 0.25, ORIGIN, WEDGE, [])
    a, b = (1.2, 0.0), (1.6, 0.0)
    assert not len(s.swept_unknown(epoch + 10.2, a, b, 0.245))
    assert len(s.swept_unknown(epoch + 10.3, a, b, 0.245)), 'forgotten 10 s after 0.25 s'


def test_forgotten_obstacle_floor_is_unobserved_again() -> None:
    s = _space()
    s.mark_frame(0.0, ORIGIN, WEDGE, [])
    assert not len(s.swept_unknown(0.0, (1.5, 0.0), (1.5, 0.0), 0.0))
    s.forget_disk(1.5, 0.0, 0.16)
    assert len(s.swept_unknown(0.0, (1.5, 0.0), (1.5, 0.0), 0.0))
    assert not len(s.swept_unknown(0.0, (1.5, 0.5), (1.5, 0.5), 0.0))


# ---------------------------------------------------------------------- boundary
def test_rectangle_in_the_world_frame_is_placed_in_odom_by_the_start_pose() -> None:
    b = Boundary.rectangle(0.0, 3.0, 0.0, 2.0, start=Pose2D(1.0, 1.0, math.pi / 2))
    # The start faces +y of the world: the world's upper wall (y = 2) is 1 m ahead (odom +x).
    assert b.distance(0.0, 0.0) == pytest.approx(1.0)
    assert b.distance(0.9, 0.0) == pytest.approx(0.1)
    assert b.distance(0.0, -1.5) == pytest.approx(0.5)        # odom -y = world +x: x = 2.5
    assert b.distance(0.0, -2.5) == pytest.approx(-0.5)       # beyond the right wall x = 3


def test_wall_circles_stand_for_the_walls_within_millimetres() -> None:
    b = Boundary.rectangle(0.0, 4.0, 0.0, 3.0)
    c = b.wall_circles()
    for x in np.linspace(0.6, 3.4, 8):        # along the lower wall, 0.5 m above it
        gap = float(np.min(np.hypot(x - c[:, 0], 0.5 - c[:, 1]) - c[:, 2]))
        assert 0.5 - 0.002 <= gap <= 0.5 + 1e-9, 'the circle hugs the wall line, never inside'
    assert float(np.min(np.hypot(2.0 - c[:, 0], 1.5 - c[:, 1]) - c[:, 2])) > 1.4


def test_degenerate_or_too_small_boundaries_are_refused() -> None:
    with pytest.raises(BoundaryError, match='convex'):
        Boundary(np.array([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]], dtype=float))
    with pytest.raises(ParamError, match='too small'):
        PlannerParams.from_mapping({'boundary_frame': 'odom', 'boundary_x_min_m': -0.2,
                                    'boundary_x_max_m': 0.2, 'boundary_y_min_m': -1.0})
    with pytest.raises(ParamError, match='boundary_world_file'):
        PlannerParams.from_mapping({'boundary_world_file': '/nonexistent/world.yaml'})
    with pytest.raises(ParamError, match='seen_start_free_m'):
        PlannerParams.from_mapping({'seen_start_free_m': 0.3})


def test_project_inside_keeps_the_margin() -> None:
    b = Boundary.rectangle(0.0, 3.0, 0.0, 2.0)
    x, y = b.project_inside(3.5, 2.4, 0.3)
    assert b.distance(x, y) == pytest.approx(0.3, abs=1e-6)
    assert b.project_inside(1.0, 1.0, 0.3) == (1.0, 1.0)


# ---------------------------------------------------------------------- controller
def _ctl(**over: object) -> Controller:
    return Controller(PlannerParams.from_mapping({'rate_hz': 20.0, **over}))


def _feed(ctl: Controller, t: float, yaw: float, dets: list[Detection]) -> None:
    ctl.on_odometry(t, t, Pose2D(0.0, 0.0, yaw))
    ctl.on_detections(t, t, dets)


def test_no_target_searches_a_full_turn_then_one_zero_and_silence() -> None:
    ctl = _ctl()
    yaw, t, first = 0.0, 0.0, None
    published: list[tuple[PlannerState, bool, float]] = []
    for _ in range(400):
        _feed(ctl, t, yaw, [])
        d = ctl.tick(t)
        published.append((d.state, d.publish, d.command.wz))
        if d.state == PlannerState.SEARCHING:
            first = first or t
            assert d.publish and d.command.wz > 0.0 and d.command.vx == d.command.vy == 0.0
        yaw += d.command.wz * 0.05
        t += 0.05
    assert first is not None
    end = [k for k, (s, _, _) in enumerate(published) if s == PlannerState.IDLE and k > 5]
    assert end, 'the search never ended'
    assert ctl.tick(t).detail == 'searched 360°: no target in view'
    after = published[end[0]:]
    assert sum(p for _, p, _ in after) == 1 and after[0][1] and after[0][2] == 0.0
    assert math.degrees(ctl.search.turned_rad) == pytest.approx(360.0, abs=8.0)
    # The target shows up later: the mission starts by itself.
    _feed(ctl, t, yaw, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05, 0.9)])
    assert ctl.tick(t).state == PlannerState.MOVING


def test_search_off_waits_in_idle_and_a_lost_target_is_searched_for() -> None:
    off = _ctl(search_enabled=False)
    _feed(off, 0.0, 0.0, [])
    assert off.tick(0.0).state == PlannerState.IDLE
    ctl = _ctl(look_before_move=False)
    t = 0.0
    for _ in range(5):
        _feed(ctl, t, 0.0, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05, 0.9)])
        assert ctl.tick(t).state == PlannerState.MOVING
        t += 0.05
    states = set()
    for _ in range(60):              # in view, not detected for > target_timeout_s (2 s)
        _feed(ctl, t, 0.0, [])
        states.add(ctl.tick(t).state)
        t += 0.05
    assert PlannerState.SEARCHING in states and PlannerState.TARGET_LOST not in states
    legacy = _ctl(look_before_move=False, search_on_target_lost=False)
    t = 0.0
    for _ in range(5):
        _feed(legacy, t, 0.0, [Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05, 0.9)])
        legacy.tick(t)
        t += 0.05
    for _ in range(60):
        _feed(legacy, t, 0.0, [])
        d = legacy.tick(t)
        t += 0.05
    assert d.state == PlannerState.TARGET_LOST


@pytest.mark.parametrize('drive', ['holonomic', 'differential'])
def test_blind_zone_floor_ahead_backs_up_over_observed_floor(drive: str) -> None:
    """Unobserved floor the stopping distance needs, inside the lens's blind zone: back away.

    The defect (closed-loop scenes, 3 of 100 without a boundary, one launched wall_hug): a cell
    beside an obstacle, in its shadow from every earlier viewpoint, came within 0.6 m; turning
    cannot show it (nearer than the camera's range), so the robot faced the travel for 12 s and
    latched TRAPPED. Now it steps back over observed floor until the cell is in range.
    """
    p = PlannerParams.from_mapping({'drive_mode': drive})
    s = _space(start_free=3.0)                 # everything around observed ...
    s.forget_disk(0.40, -0.12, 0.03)           # ... but one cell ahead-right, 0.42 m away
    look = LookAhead()
    r = look.filter(1.0, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p, direction=(1.0, 0.0))
    assert r.looking and r.backing, r
    assert 'blind zone' in r.detail
    assert r.command.vx < 0.0 and r.command.wz == 0.0            # away from it
    if drive == 'differential':
        assert r.command.vy == 0.0                               # straight back only
    else:
        assert r.command.vy > 0.0                                # and away to the left
    # Not while objects move: floor observed earlier may have been entered since (launched
    # head_on, three missions at once: backed into the obstacle that had stopped behind it).
    r3 = LookAhead().filter(1.0, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p, direction=(1.0, 0.0),
                            may_back=False)
    assert not r3.backing and r3.command.vx == r3.command.vy == 0.0, r3
    # No observed floor behind: it does not back up blind (it faces the travel, as before).
    s2 = _space(start_free=0.3)
    s2.mark_frame(0.5, ORIGIN, WEDGE, [])
    s2.forget_disk(0.40, -0.12, 0.03)
    r2 = LookAhead().filter(1.0, Twist2D(0.2, 0.0, 0.0), ORIGIN, s2, p, direction=(1.0, 0.0))
    assert not r2.backing and r2.command.vx == r2.command.vy == 0.0, r2



def test_backing_does_not_go_towards_a_lost_movers_chain_and_a_stalled_one_ends() -> None:
    """A backing does not head for a lost mover's chain, and one that does not move ends.

    Closed loop (a head-on walker stopped in the blind zone): the robot backed towards the
    held walker's circle; the safety filter held the backing at 0 m/s, and the robot stood
    "backing up" until the end of its mission.
    """
    p = PlannerParams.from_mapping({'drive_mode': 'differential'})
    s = _space(start_free=3.0)
    s.forget_disk(0.40, -0.12, 0.03)           # blind-zone floor ahead-right, as above
    # A walk-on chain behind: no backing towards it over the backing's whole way; one in
    # front (the backing goes away from it) does not forbid it.
    behind_chain = np.array([[-0.7, 0.05, 0.08], [-0.8, 0.05, 0.08]])
    r = LookAhead().filter(1.0, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p, direction=(1.0, 0.0),
                           guesses=behind_chain)
    assert not r.backing, r
    # A holonomic base steps off the chain's line instead: aslant, away from the floor.
    holo = PlannerParams.from_mapping({'drive_mode': 'holonomic'})
    rh = LookAhead().filter(1.0, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, holo, direction=(1.0, 0.0),
                            guesses=behind_chain)
    assert rh.backing and rh.command.vx <= 0.0 and abs(rh.command.vy) > 0.05, rh
    ahead_chain = np.array([[0.35, 0.0, 0.08], [0.6, 0.0, 0.1]])
    r2 = LookAhead().filter(1.0, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p, direction=(1.0, 0.0),
                            guesses=ahead_chain)
    assert r2.backing and r2.command.vx < 0.0, r2
    # The robot does not follow the backing (held by the safety filter): after BACK_STALL_S
    # the backing ends, and it is not begun again from the same place.
    look = LookAhead()
    states = [look.filter(1.0 + 0.05 * k, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p,
                          direction=(1.0, 0.0)).backing for k in range(60)]
    stalled = int(LookAhead.BACK_STALL_S / 0.05) + 2
    assert all(states[:stalled - 2]) and not any(states[stalled:]), states
    # The place is held for BACK_STALL_HOLD_S, not for the rest of the mission: what held the
    # backing (a held walker) may be gone when the robot is there again later.
    t_stall = 1.0 + 0.05 * stalled

    def backs_at(t: float) -> bool:
        s.mark_body(t, ORIGIN, 3.0)                # the floor observed again (memory_s 10 s)
        s.forget_disk(0.40, -0.12, 0.03)
        return look.filter(t, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p,
                           direction=(1.0, 0.0)).backing
    assert not backs_at(t_stall + 2.0)             # a new look (after a gap), same place
    assert backs_at(t_stall + LookAhead.BACK_STALL_HOLD_S + 1.0)


def test_a_look_interrupted_starts_its_clock_again() -> None:
    """A look not called for a while (a search, a yield) is a new look when it resumes.

    Closed loop (a head-on walker stopped in the blind zone): a look begun before an 8 s
    search for the target latched TRAPPED 4 s after the search, its clock having run on.
    """
    p = PlannerParams()
    s = _space(start_free=3.0)
    s.forget_disk(0.40, -0.12, 0.03)           # blind-zone floor, backing not allowed
    look = LookAhead()

    def at(t: float) -> LookResult:
        return look.filter(t, Twist2D(0.2, 0.0, 0.0), ORIGIN, s, p, direction=(1.0, 0.0),
                           may_back=False)

    assert at(1.0).looking and not at(1.05).stuck
    t = 1.0 + LookAhead.TIMEOUT_S - 2.0        # it is resumed after a gap, 2 s before the end
    assert not at(t).stuck
    for k in range(1, int(LookAhead.TIMEOUT_S / 0.05) - 2):
        assert not at(t + 0.05 * k).stuck, k  # a whole TIMEOUT_S from the resumption
    assert at(t + LookAhead.TIMEOUT_S + 0.1).stuck


@pytest.mark.parametrize('drive', ['holonomic', 'differential'])
def test_a_backing_step_once_begun_is_carried_through(drive: str) -> None:
    """Backing away from blind-zone floor goes on until the floor is in range, then it is seen.

    Closed-loop perception scene 86: decided afresh each tick, one tick of backing (a few
    millimetres) made a slowed creep forward towards the same floor admissible on the next,
    which undid it; the robot stood there for 40 s. Ticks of 50 ms, the command integrated,
    a camera frame each tick: the cell gets observed (on the old code it never did).
    """
    p = PlannerParams.from_mapping({'drive_mode': drive})
    s = _space(start_free=3.0)
    cell = (0.40, -0.12)
    s.forget_disk(*cell, 0.03)                 # one cell ahead-right, 0.42 m away
    look = LookAhead()
    pose, last = ORIGIN, Twist2D(0.2, 0.0, 0.0)
    for k in range(120):
        t = 1.0 + 0.05 * k
        if not len(s.swept_unknown(t, cell, cell, -s.object_radius_m)):
            break                               # observed
        r = look.filter(t, Twist2D(0.2, 0.0, 0.0), pose, s, p, direction=(1.0, 0.0))
        # The base follows within its acceleration limits (as the controller shapes it).
        last = limit_twist(r.command, last, 0.05, p)
        c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
        vx, vy = c * last.vx - sn * last.vy, sn * last.vx + c * last.vy
        pose = Pose2D(pose.x + 0.05 * vx, pose.y + 0.05 * vy, pose.yaw + 0.05 * last.wz)
        s.mark_body(t, pose, p.robot_radius_m)
        s.mark_frame(t, pose, WEDGE, [])
    else:
        raise AssertionError(f'the cell was never observed; robot at {pose}')
    assert math.hypot(pose.x, pose.y) <= LookAhead.BACK_MAX_M + 0.05


def test_search_turns_towards_where_the_target_was() -> None:
    s = Search()
    s.start(0.0, ORIGIN, (0.0, -1.0))
    turn = s.update(ORIGIN, PlannerParams())
    assert turn is not None and turn.wz < 0.0


def test_first_move_outside_the_view_is_a_look_not_a_translation() -> None:
    """Target 80° left, in memory: the robot turns to look before it translates there."""
    ctl = _ctl(seen_start_free_m=0.65)
    t, yaw = 0.0, 1.4
    _feed(ctl, t, yaw, [Detection(ObjectKind.TARGET, 1.6, 0.0, 0.05, 0.9)])  # seen facing it
    ctl.tick(t)
    yaw = 0.0   # turned away (the target is now ~80° left, remembered)
    for _ in range(3):
        t += 0.05
        _feed(ctl, t, yaw, [])
        d = ctl.tick(t)
        assert d.state == PlannerState.MOVING
        c, s = math.cos(yaw), math.sin(yaw)
        v_odom = (c * d.command.vx - s * d.command.vy, s * d.command.vx + c * d.command.vy)
        # No translation into the unobserved floor on the left beyond the start disk.
        assert math.hypot(*v_odom) < 0.05
    assert d.detail.startswith('looking') or d.command == ZERO or abs(d.command.wz) > 0.0


def test_yielding_to_a_mover_out_of_view_turns_to_look_at_it() -> None:
    """No free path while a track moves: wait; once the mover is out of view, look at it.

    A mover held where it was last seen never clears the way by waiting (launched fig10 on a
    loaded machine yielded for 29 s to a static obstacle seen moving, out of view).
    """
    ctl = _ctl(look_before_move=False, search_enabled=False)
    ring = [Detection(ObjectKind.OBSTACLE, 1.5 + 0.32 * math.cos(a), 0.32 * math.sin(a), 0.06,
                      0.9) for a in np.linspace(-0.6, 0.6, 5)]      # a wall of posts before it
    ring += [Detection(ObjectKind.OBSTACLE, 1.5 + 0.32 * math.cos(a), 0.32 * math.sin(a), 0.06,
                       0.9) for a in np.linspace(0.9, 2 * math.pi - 0.9, 8)]
    target = Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05, 0.9)
    t, details = 0.0, []
    for _ in range(160):            # 8 s; the mover walks left out of the ±30° view in ~3 s
        y = 0.05 + 0.15 * t
        mover = [Detection(ObjectKind.OBSTACLE, 1.0, y, 0.06, 0.9)] if \
            math.atan2(y, 1.16 - 0.16) < math.radians(24) else []
        _feed(ctl, t, 0.0, [target, *ring, *mover])
        d = ctl.tick(t)
        details.append((round(t, 2), d.state, d.detail, d.command))
        t += 0.05
    yielding = [x for x in details if x[2].startswith('yielding')]
    assert yielding, details[-5:]
    assert all(x[1] == PlannerState.MOVING for x in yielding)
    looks = [x for x in yielding if 'looking at moving track' in x[2]]
    assert looks, yielding[-3:]
    assert looks[0][0] >= 2.0                     # after YIELD_LOOK_S of waiting
    assert all(c.vx == c.vy == 0.0 and c.wz > 0.0 for *_, c in looks[3:])   # turns left to it
    assert not any(x[1] == PlannerState.TRAPPED for x in details)


class _AlwaysBlocked:
    """A navigator that finds no way (the real one's forces, its verdict LOCAL_MINIMUM)."""

    def __init__(self, method: str, params: object, step_hint: float, stop_distance: float
                 ) -> None:
        self.real = make_navigator(method, params, step_hint=step_hint,  # type: ignore[arg-type]
                                   stop_distance=stop_distance)

    def reset(self) -> None:
        self.real.reset()

    def step(self, position: np.ndarray, goal: np.ndarray, obstacles: np.ndarray) -> object:
        out = self.real.step(position, goal, obstacles)
        return dataclasses.replace(out, state=NavState.LOCAL_MINIMUM, direction=np.zeros(2),
                                   detail='no collision-free path')


@pytest.mark.parametrize('guess', [True, False])
def test_blocked_by_a_guess_looks_before_it_latches_trapped(guess: bool) -> None:
    """No way, nothing moving: a circle that is a guess (grown by caution out of view) is looked at.

    The launched head_on defect: the stopped obstacle, unseen while the robot looked aside, grew
    by caution and closed the way; the planner latched TRAPPED on it. Now the robot turns to
    look (the guess becomes a measurement) and latches only when the way is still shut with
    nothing left to look at, or after GUESS_LOOK_MAX_S.
    """
    ctl = Controller(PlannerParams.from_mapping({'rate_hz': 20.0, 'look_before_move': False,
                                                 'search_enabled': False}),
                     navigator_factory=_AlwaysBlocked)  # type: ignore[arg-type]
    left = TrackedObject(7, 0.2, 0.8, 0.31, 0.0, 5, in_view=False)   # 76° left, out of view
    ctl.world.guessed = lambda: [left] if guess else []  # type: ignore[method-assign]
    target = Detection(ObjectKind.TARGET, 1.5, 0.0, 0.05, 0.9)
    t, out = 0.0, []
    while t < ctl.GUESS_LOOK_MAX_S + 3.0:
        _feed(ctl, t, 0.0, [target])
        d = ctl.tick(t)
        out.append((t, d))
        t += 0.05
    settled = [(t, d) for t, d in out if t > ctl.SETTLE_S + 0.1]
    trapped = [t for t, d in settled if d.state == PlannerState.TRAPPED]
    if not guess:
        assert trapped and trapped[0] < ctl.SETTLE_S + 0.2
        return
    looking = [(t, d) for t, d in settled if d.state == PlannerState.MOVING]
    assert looking and all('looking at unseen (caution) track 7' in d.detail
                           for _, d in looking), looking[-1]
    assert all(d.command.vx == d.command.vy == 0.0 for _, d in looking)
    assert all(d.command.wz > 0.0 for _, d in looking[2:])     # turns left, towards it
    assert trapped and trapped[0] > ctl.GUESS_LOOK_MAX_S        # the verdict, in the end


def test_guessed_tracks_are_the_unseen_grown_and_movers() -> None:
    """``WorldModel.guessed``: out of view and moving, or grown by caution; never one in view."""
    ctl = _ctl(look_before_move=False)
    wm = ctl.world
    for k in range(40):              # a walker confirms caution; a post ahead stays in view
        t = k / 15.0
        wm.add_odometry(t, Pose2D(0.0, 0.0, 0.0))
        wm.add_detections(t, [Detection(ObjectKind.OBSTACLE, 1.2, -0.4 + 0.2 * t, 0.05),
                              Detection(ObjectKind.OBSTACLE, 1.5, 0.0, 0.06)])
        wm.update(t, Pose2D(0.0, 0.0, 0.0))
    assert wm.guessed() == []        # both in view
    for k in range(40, 80):          # turned round: both out of view
        t = k / 15.0
        wm.add_odometry(t, Pose2D(0.0, 0.0, math.pi))
        wm.update(t, Pose2D(0.0, 0.0, math.pi))
    ids = {o.track_id for o in wm.guessed()}
    assert len(ids) == 2, wm.obstacles()


# ---------------------------------------------------------------------- closed loop
@pytest.mark.parametrize('drive', ['holonomic', 'differential'])
def test_wall_hugging_path_stays_inside_only_with_the_boundary(drive: str) -> None:
    world = load_world(worlds_dir() / 'wall_hug.yaml')
    with_b = PlannerParams.from_mapping({**boundary_overrides(world), 'drive_mode': drive})
    r, st = run_scene(world, with_b, 1, 0.01, 0.06)
    assert r.state == PlannerState.REACHED and r.min_clearance_m > 0.0 and not st.left_arena
    _, st0 = run_scene(world, PlannerParams.from_mapping({'drive_mode': drive}), 1, 0.01, 0.06)
    assert st0.left_arena, 'without the boundary the shortest way leaves the arena'


@pytest.mark.parametrize('name', ['blind_side', 'search_behind'])
def test_shipped_perception_worlds_are_reached(name: str) -> None:
    world = load_world(worlds_dir() / f'{name}.yaml')
    p = PlannerParams.from_mapping(boundary_overrides(world))
    r, st = run_scene(world, p, 3, 0.01, 0.06)
    assert r.state == PlannerState.REACHED and r.min_clearance_m > 0.0 and not st.left_arena
    assert st.search_s > 1.0, 'the target is out of view at the start: it had to search'
    assert PlannerState.SEARCHING in [s for _, s in r.states]


def test_random_perception_scenes_reach_without_collision() -> None:
    rng = np.random.default_rng(11)
    done = 0
    for k in range(12):
        world = random_perception_world(rng)
        if not feasible(world, 0.245, 0.09):
            continue
        p = PlannerParams.from_mapping({**boundary_overrides(world),
                                        'drive_mode': ('holonomic', 'differential')[k % 2]})
        r, st = run_scene(world, p, k, 0.01, 0.06)
        assert r.min_clearance_m > 0.0 and not st.left_arena, (k, r.state, r.detail)
        done += r.state == PlannerState.REACHED
    assert done >= 10
