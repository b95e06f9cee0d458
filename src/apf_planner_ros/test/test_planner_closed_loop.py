"""Closed loop in process: Controller + the core's kinematic model + a limited-view camera.

Detections come from a known world through ``view_sim.detect`` (~60° view, 0.4–2.5 m, 15 Hz,
60 ms late, seeded noise); the robot is the core's ``step_motion`` model. Success = REACHED with
one zero command, no collision (robot circle never touches an obstacle circle).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from apf_common.geometry import Cylinder, Pose2D
from apf_common.world import Motion, World, find_world, load_world
from apf_planner_ros.planner.controller import Controller, Decision, PlannerState
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.sim_loop import LoopResult, run_closed_loop
from apf_planner_ros.planner.view_sim import ViewModel
from apf_planner_ros.planner.world_gen import (
    ARENA,
    random_arena_world,
    random_moving_world,
    scaled_paper_worlds,
)

WORLDS = scaled_paper_worlds()
CLUTTER = World(ARENA, Pose2D(0.3, 1.0, 0.0), Cylinder(2.7, 1.0, 0.05),
                (Cylinder(1.0, 0.85, 0.06), Cylinder(1.4, 1.25, 0.06), Cylinder(1.9, 0.9, 0.06),
                 Cylinder(2.2, 1.3, 0.06), Cylinder(1.5, 0.5, 0.06)))


def assert_arrived(r: LoopResult, p: PlannerParams, world: World) -> None:
    assert r.state == PlannerState.REACHED, (r.state, r.detail, r.states)
    assert r.min_clearance_m > 0.0, f'collision: clearance {r.min_clearance_m:.3f} m'
    assert world.target is not None
    arrive = p.goal_tolerance_m + p.robot_radius_m + world.target.radius
    assert r.final_distance_m <= arrive + 0.01
    assert r.zero_commands_after_arrival == 1
    assert r.commands_after_arrival == 1
    ax0, ax1, ay0, ay1 = world.arena.as_tuple()
    assert (r.path[:, 0].min() >= ax0 and r.path[:, 0].max() <= ax1 and
            r.path[:, 1].min() >= ay0 and r.path[:, 1].max() <= ay1), 'left the arena'


@pytest.mark.parametrize('drive_mode', ['holonomic', 'differential'])
@pytest.mark.parametrize('name', [*WORLDS, 'clutter'])
def test_robust_reaches_target_without_collision(name: str, drive_mode: str) -> None:
    world = CLUTTER if name == 'clutter' else WORLDS[name]
    p = PlannerParams(drive_mode=drive_mode)
    cam = ViewModel(position_noise_m=0.01)
    r = run_closed_loop(world, p, cam, seed=7, max_time_s=60.0)
    assert_arrived(r, p, world)
    # Straight-line distance less the arrival distance is the least it could drive.
    assert world.target is not None
    straight = math.hypot(world.target.x - world.start.x, world.target.y - world.start.y) - 0.34
    assert r.path_length_m < 1.6 * straight


@pytest.mark.parametrize(('odom_rate_hz', 'odom_latency_s'), [(25.0, 0.005), (50.0, 0.002),
                                                           (20.0, 0.01)])
@pytest.mark.parametrize('drive_mode', ['holonomic', 'differential'])
def test_each_tick_decides_for_where_the_robot_is_with_the_drivers_odometry(
        odom_rate_hz: float, odom_latency_s: float, drive_mode: str) -> None:
    """Odometry at the driver's rate, a little late: the tick's pose is the robot's at the tick.

    At 25 Hz plus 5 ms the newest odometry is 5-45 ms old at a tick (1.1 cm at 0.25 m/s); the
    planner decided for that pose until 15 Dec. Now every tick's pose is within 3 mm of where
    the robot is, and the mission ends as with exact odometry.
    """
    world = WORLDS['fig10']
    p = PlannerParams(drive_mode=drive_mode)
    poses: dict[float, Pose2D] = {}

    def watch(t: float, _ctl: Controller, d: Decision) -> None:
        if d.state == PlannerState.MOVING and d.pose is not None:
            poses[t] = world.world_pose(d.pose)

    r = run_closed_loop(world, p, ViewModel(position_noise_m=0.01), seed=7, on_tick=watch,
                        odom_rate_hz=odom_rate_hz, odom_latency_s=odom_latency_s)
    assert_arrived(r, p, world)
    dt = p.period_s
    errors = [math.hypot(q.x - r.path[round(t / dt), 0], q.y - r.path[round(t / dt), 1])
              for t, q in poses.items()]
    assert len(errors) > 100
    assert max(errors) < 0.003, f'tick pose up to {max(errors) * 1e3:.1f} mm off the robot'


def test_bad_odometry_model_is_refused() -> None:
    for rate, latency in ((-1.0, 0.0), (math.nan, 0.0), (25.0, -0.01), (25.0, math.inf)):
        with pytest.raises(ValueError, match='odom_rate_hz'):
            run_closed_loop(WORLDS['fig4'], PlannerParams(), odom_rate_hz=rate,
                            odom_latency_s=latency, max_time_s=1.0)


@pytest.mark.parametrize('latency_s', [0.0, 0.15])
def test_late_detections_still_reach(latency_s: float) -> None:
    world = WORLDS['fig9']
    p = PlannerParams()
    r = run_closed_loop(world, p, latency_s=latency_s, seed=3)
    assert_arrived(r, p, world)


def test_obstacle_beside_robot_out_of_view_is_still_avoided() -> None:
    """Going round the axis-aligned obstacle, the camera looks at the target, not at it."""
    world = WORLDS['axis_x']
    p = PlannerParams()
    seen_out_of_view: list[float] = []

    def watch(t: float, ctl: Controller, d: Decision) -> None:
        if d.pose is None:
            return
        for ob in ctl.world.obstacles():
            near = math.hypot(ob.x_m - d.pose.x, ob.y_m - d.pose.y) < 0.6
            if near and not ob.in_view:
                seen_out_of_view.append(t)

    r = run_closed_loop(world, p, seed=1, on_tick=watch)
    assert_arrived(r, p, world)
    assert seen_out_of_view, 'the test must exercise an obstacle outside the view'
    # It was still in the model (and pushing) while the camera could not see it, for a while.
    assert len(seen_out_of_view) >= 10


def test_sun_is_trapped_on_the_axis_and_stops() -> None:
    """The paper's method cannot break an axis-aligned tie: TRAPPED, zero command, no crash."""
    world = WORLDS['axis_x']
    p = PlannerParams(method='sun')
    r = run_closed_loop(world, p, seed=1)
    assert r.state == PlannerState.TRAPPED
    assert r.min_clearance_m > 0.0
    assert r.path[-1] == pytest.approx(r.path[-5])  # it stopped


@pytest.mark.parametrize('name', ['fig9', 'axis_x'])
def test_sun_escapes_when_alpha_beta_act_on_a_diagonal_frame(name: str) -> None:
    """The paper's Fig. 9: the collinear case on the diagonal of the α, β frame is escaped."""
    world = WORLDS[name]
    p = PlannerParams(method='sun', apf_frame_yaw_rad=math.pi / 4)
    r = run_closed_loop(world, p, seed=1)
    assert_arrived(r, p, world)
    # Control: sun_gauss (eq. 8 only, no component scaling) stays trapped there.
    r2 = run_closed_loop(world, dataclasses.replace(p, method='sun_gauss'), seed=1)
    assert r2.state == PlannerState.TRAPPED


@pytest.mark.parametrize('drive_mode', ['holonomic', 'differential'])
def test_random_arena_scenes(drive_mode: str) -> None:
    """25 seeded random scenes: never hits an obstacle it knows of, reaches nearly always.

    An obstacle that was never in the camera's view (beside the start, outside the 60° wedge,
    or in the 0.4 m blind zone in front of the lens) cannot be avoided: counted, bounded.
    """
    rng = np.random.default_rng(11)
    p = PlannerParams(drive_mode=drive_mode)
    reached = unseen_hits = 0
    for k in range(25):
        world = random_arena_world(rng)
        r = run_closed_loop(world, p, ViewModel(position_noise_m=0.01), seed=k)
        if r.min_clearance_m <= 0.0:
            assert not r.closest_obstacle[1], f'scene {k}: hit a tracked obstacle'
            unseen_hits += 1
        else:
            reached += r.state == PlannerState.REACHED
            assert r.state == PlannerState.REACHED, (k, r.state, r.detail)
    assert reached >= 23
    assert unseen_hits <= 2


# One obstacle that walks across or towards the robot's way once, then stands
# (bench_moving --kind single, seed 7, scenes 0, 6, 8 and 60, rounded to the millimetre).
def _single(start: tuple[float, float, float], target: tuple[float, float],
            obstacle: tuple[float, float], to: tuple[float, float, float], after_s: float
            ) -> World:
    return World(ARENA, Pose2D(*start), Cylinder(*target, 0.05), (Cylinder(*obstacle, 0.06),),
                 obstacle_motions=(Motion(waypoints=(to,), start_s=after_s),))


CROSSERS = {
    'stands_then_crosses': _single((0.506, 1.516, -0.4), (2.571, 0.643), (2.297, 1.408),
                                   (1.6, 0.404, 0.167), 4.951),
    'crosses_after_the_look_around': _single((0.467, 1.062, 0.135), (2.413, 1.327),
                                             (2.011, 0.677), (1.371, 1.78, 0.1571), 3.849),
    'slow_crosser': _single((0.507, 1.381, -0.044), (2.48, 1.294), (1.429, 1.907),
                            (1.216, 0.783, 0.0996), 1.133),
    'fast_oncoming': _single((0.485, 0.846, -0.056), (2.476, 0.735), (2.059, 0.758),
                             (0.977, 0.818, 0.2723), 2.91),
}


@pytest.mark.parametrize('drive_mode', ['holonomic', 'differential'])
@pytest.mark.parametrize('name', CROSSERS)
def test_a_crosser_lost_from_view_is_avoided_where_it_walked_on(name: str,
                                                                 drive_mode: str) -> None:
    """A walker seen, then out of the ±30° view, is not met where it walked on.

    Held where the camera last saw it (after ``track_coast_s``), the walker walked on into the
    way the robot took round the held circle, and the robot drove into it: each of these, in
    both drive modes, before the walk-on chain (``track_slide_s``) and a filter whose velocity
    is not noise (``track_accel_sigma_mps2`` 0.1, was 0.5). ``bench_moving --kind single``:
    53 / 57 % reached before, 71 / 78 % after (100 scenes, holonomic / differential).
    """
    world = CROSSERS[name]
    p = PlannerParams(drive_mode=drive_mode)
    r = run_closed_loop(world, p, ViewModel(position_noise_m=0.01), seed=7, max_time_s=60.0,
                        odom_rate_hz=25.0, odom_latency_s=0.005)
    assert r.contact is None, r.contact
    assert r.state == PlannerState.REACHED, (r.state, r.detail)


def test_single_mover_scenes_walk_once_and_keep_clear_of_start_and_target() -> None:
    """``bench_moving --kind single``: one obstacle, one path walked once, clear of the start."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        w = random_moving_world(rng, kind='single')
        assert len(w.obstacles) == 1 and w.target is not None
        o, m = w.obstacles[0], w.obstacle_motions[0]
        assert not m.loop and len(m.waypoints) == 1 and 0.05 <= m.waypoints[0][2] <= 0.3
        ends = np.array([(o.x, o.y), m.waypoints[0][:2]])
        along = np.linspace(ends[0], ends[1], 50)
        assert np.hypot(*(along - (w.start.x, w.start.y)).T).min() >= 0.45 - 1e-9
        assert np.hypot(*(along - (w.target.x, w.target.y)).T).min() >= 0.2 - 1e-9
    with pytest.raises(ValueError, match='kind'):
        random_moving_world(rng, kind='parade')


def test_head_on_with_noisy_detections_does_not_latch_trapped_on_blind_zone_floor() -> None:
    """The head_on world, 2 cm noise: the robot is not left facing floor it cannot observe.

    After stepping aside, the robot meant to go on over floor in the lens's blind zone
    (closer than the camera's nearest range): turning cannot show it, and backing away to
    bring it into view was forbidden while objects "moved" — for caution_s after the
    obstacle had been confirmed moving, though no track was left. It stood 12 s and latched
    TRAPPED (this seed; launched head_on in CI once). Backing is now forbidden only while a
    tracked object moves or a lost mover's walk-on chain exists (``Controller._may_back``),
    and a stuck look at unobserved floor first looks at the nearest guess out of view.
    """
    world = load_world(find_world('head_on'))
    p = PlannerParams(drive_mode='differential')
    r = run_closed_loop(world, p, ViewModel(position_noise_m=0.02), seed=9, max_time_s=60.0,
                        odom_rate_hz=25.0, odom_latency_s=0.005)
    assert r.contact is None, r.contact
    assert r.state == PlannerState.REACHED, (r.state, r.detail)


@pytest.mark.parametrize('stop_x', [0.7, 0.8])
def test_a_walker_that_stops_in_the_blind_zone_does_not_trap_the_robot(stop_x: float) -> None:
    """A head-on walker stops 0.35–0.45 m in front of the robot, inside the lens's blind zone.

    The robot, still looking around at its start, cannot see it any more: the track is held
    "moving" where it was lost. Backing away was forbidden while the held walker "moved", a
    look begun before a search for the target kept its clock through the search, and a
    backing towards the held circle was stopped by the safety filter at 0 m/s: the robot
    latched TRAPPED or stood until the end (launched head_on in CI: TRAPPED on blind-zone
    floor). Now a mover held after track_coast_s forbids only a backing towards its walk-on
    chain, a look resumed after a gap is a new look, and a backing that stalls ends (nor
    does it head for a tracked object).
    """
    world = World(ARENA, Pose2D(0.35, 1.0, 0.0), Cylinder(2.6, 1.0, 0.10, 0.30),
                  (Cylinder(2.0, 1.0, 0.06, 0.2),),
                  obstacle_motions=(Motion(waypoints=((stop_x, 1.0, 0.3),)),))
    r = run_closed_loop(world, PlannerParams(drive_mode='differential'),
                        ViewModel(position_noise_m=0.01), seed=1, max_time_s=60.0)
    assert r.state == PlannerState.REACHED, (r.state, r.detail)
    assert r.contact is None or not r.contact.caused_by_robot, r.contact
