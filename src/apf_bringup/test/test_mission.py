"""Mission bookkeeping: ground-truth pose, clearance of the rectangular footprint, outcomes."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from apf_bringup.mission import (
    Footprint,
    MissionTracker,
    Outcome,
    footprint_corners,
    rectangle_clearance,
)
from apf_common.world import Pose2D, load_world, parse_world

from apf_bringup import mission

WORLDS = Path(__file__).resolve().parents[2] / 'apf_common' / 'worlds'
FP = Footprint(0.32, 0.36)


def world(start: list[float], obstacles: list[list[float]]) -> MissionTracker:
    w = parse_world({'arena': {'x_min': 0.0, 'x_max': 3.0, 'y_min': 0.0, 'y_max': 2.0},
                     'start': start, 'target': [2.0, 1.0, 0.05, 0.2], 'obstacles': obstacles})
    return MissionTracker(w, FP, 'test')


def test_rectangle_clearance_sides_corners_inside() -> None:
    p = Pose2D(1.0, 1.0, 0.0)
    assert rectangle_clearance(p, FP, 1.5, 1.0, 0.05) == pytest.approx(0.5 - 0.16 - 0.05)
    assert rectangle_clearance(p, FP, 1.0, 1.5, 0.05) == pytest.approx(0.5 - 0.18 - 0.05)
    corner = math.hypot(0.1, 0.1)
    assert rectangle_clearance(p, FP, 1.26, 1.28, 0.0) == pytest.approx(corner)
    assert rectangle_clearance(p, FP, 1.0, 1.0, 0.05) < 0.0
    # Turned 90°: length now along world y.
    q = Pose2D(1.0, 1.0, math.pi / 2)
    assert rectangle_clearance(q, FP, 1.0, 1.5, 0.05) == pytest.approx(0.5 - 0.16 - 0.05)


def test_world_is_start_composed_with_odom() -> None:
    t = world([0.5, 0.5, math.pi / 2], [])
    t.on_odom(0.0, 0.0, 0.0, 0.0)
    t.on_odom(1.0, 1.0, 0.0, 0.0)       # 1 m forward in odom = +y in the world
    assert (t.pose.x, t.pose.y) == pytest.approx((0.5, 1.5))
    assert t.path_length_m == pytest.approx(1.0)
    assert t.summary().min_clearance_m is None


def test_reached_without_collision_is_success() -> None:
    t = world([0.5, 1.0, 0.0], [[1.2, 1.6, 0.05, 0.2]])
    forces = ((1.0, 0.0), (0.0, -0.1), (1.0, -0.1))
    t.on_status(0.0, 1, 'robust', '', forces)
    for i in range(11):
        t.on_odom(0.1 * i, 0.1 * i, 0.0, 0.0)
    t.on_status(1.2, 2, 'robust', 'arrived', forces)
    s = t.summary()
    assert t.outcome is Outcome.REACHED and s.success
    assert s.time_s == pytest.approx(1.2)
    assert s.path_length_m == pytest.approx(1.0)
    # Closest at x = 1.2 (odom 0.7): obstacle 0.6 m to the left of the centre.
    assert s.min_clearance_m == pytest.approx(0.6 - 0.18 - 0.05, abs=1e-3)
    assert s.final_distance_m == pytest.approx(0.5)
    assert s.states_seen == ['MOVING', 'REACHED']


def test_collision_ends_the_run_and_fails() -> None:
    t = world([0.5, 1.0, 0.0], [[1.0, 1.0, 0.05, 0.2]])
    t.on_odom(0.0, 0.0, 0.0, 0.0)
    t.on_odom(0.5, 0.3, 0.0, 0.0)       # front edge at 0.96 m: touches the obstacle at 0.95
    assert t.outcome is Outcome.COLLISION
    t.on_status(1.0, 2, 'robust', '', ((0, 0), (0, 0), (0, 0)))
    assert t.outcome is Outcome.COLLISION and not t.summary().success


def test_leaving_the_arena_fails() -> None:
    t = world([0.3, 1.0, 0.0], [])
    t.on_odom(0.0, -0.2, 0.0, 0.0)
    assert t.outcome is Outcome.LEFT_ARENA


@pytest.mark.parametrize(('state', 'outcome'), [(3, Outcome.TRAPPED), (6, Outcome.FAULT)])
def test_terminal_planner_states(state: int, outcome: Outcome) -> None:
    t = world([0.5, 1.0, 0.0], [])
    t.on_status(0.0, 4, 'sun', 'lost', ((0, 0), (0, 0), (0, 0)))
    assert t.outcome is Outcome.RUNNING
    t.on_status(1.0, state, 'sun', 'stuck', ((0, 0), (0, 0), (0, 0)))
    assert t.outcome is outcome and not t.summary().success


def test_forces_are_rotated_into_the_world() -> None:
    t = world([0.5, 1.0, math.pi / 2], [])
    t.on_status(0.0, 1, 'robust', '', ((1.0, 0.0), (0.0, 0.0), (1.0, 0.0)))
    assert t.forces[0].total == pytest.approx((0.0, 1.0))


def test_status_changes_keep_each_new_state_or_wording_not_each_number() -> None:
    """track.json's status history: the details that explain a run, bounded."""
    t = world([0.5, 1.0, 0.0], [])
    z = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    for i, (state, detail) in enumerate([
            (1, 'looking before moving: unobserved floor at bearing 38° (odom)'),
            (1, 'looking before moving: unobserved floor at bearing 41° (odom)'),  # numbers only
            (1, 'moving'), (1, 'moving'),
            (7, 'searching for the target: turned 0° of 360°'),
            (7, 'searching for the target: turned 90.5° of 360°'),
            (1, 'moving')]):
        t.on_status(float(i), state, 'robust', detail, z)
    assert [(round(ts), d) for ts, _, d in t.status_changes] == [
        (0, 'looking before moving: unobserved floor at bearing 38° (odom)'), (2, 'moving'),
        (4, 'searching for the target: turned 0° of 360°'), (6, 'moving')]
    for i in range(3000):   # a detail that changes every message: bounded
        t.on_status(10.0 + i, 1, 'robust', f'step {"ab"[i % 2]}', z)
    assert len(t.status_changes) == mission.MAX_STATUS_CHANGES


def test_timeout() -> None:
    t = world([0.5, 1.0, 0.0], [])
    t.on_timeout(5.0)
    assert t.outcome is Outcome.TIMEOUT and not t.summary().success


@pytest.mark.parametrize('name', ['fig4', 'fig9', 'fig10', 'collinear_axis', 'cluttered'])
def test_shipped_worlds_are_valid_and_feasible(name: str) -> None:
    """Start pose clear and inside the arena, target in the camera's view (60°, 0.4-2.5 m)."""
    w = load_world(WORLDS / f'{name}.yaml')
    t = MissionTracker(w, FP, name)
    assert t.inside_arena(w.start)
    assert t.clearance(w.start) > 0.2
    assert w.target is not None
    bx, by = w.start.to_body(w.target.x, w.target.y)
    assert 0.4 < math.hypot(bx, by) < 2.5
    assert abs(math.atan2(by, bx)) < math.radians(30)
    for o in w.obstacles:
        a = w.arena
        assert a.x_min < o.x - o.radius and o.x + o.radius < a.x_max
        assert a.y_min < o.y - o.radius and o.y + o.radius < a.y_max
    corners = footprint_corners(w.start, FP)
    assert len(corners) == 4


def test_paper_scale() -> None:
    """The paper scenes keep the paper's geometry at 0.8/30 m per unit."""
    s = 0.8 / 30
    w9 = load_world(WORLDS / 'fig9.yaml')
    sx, sy = w9.start.x, w9.start.y
    assert w9.target is not None
    assert (w9.target.x - sx, w9.target.y - sy) == pytest.approx((50 * s, 50 * s), abs=2e-3)
    (o,) = w9.obstacles
    assert (o.x - sx, o.y - sy) == pytest.approx((40 * s, 40 * s), abs=2e-3)
    w4 = load_world(WORLDS / 'fig4.yaml')
    assert (w4.obstacles[0].x - sx, w4.obstacles[0].y - sy) == pytest.approx(
        (38 * s, 40 * s), abs=2e-3)


def moving_world() -> MissionTracker:
    """An obstacle walking along y = 1.0 towards -x at 0.2 m/s from (2.0, 1.0), from t = 0."""
    w = parse_world({'arena': {'x_min': 0.0, 'x_max': 3.0, 'y_min': 0.0, 'y_max': 2.0},
                     'start': [0.5, 1.0, 0.0], 'target': [2.8, 1.8, 0.05, 0.2],
                     'obstacles': [{'at': [2.0, 1.0], 'radius': 0.05,
                                    'velocity': [-0.2, 0.0]}]})
    return MissionTracker(w, FP, 'moving')


def test_moving_world_clearance_at_world_time_and_struck_at_rest() -> None:
    """The robot stands still; the obstacle walks into it: a contact it did not cause."""
    t = moving_world()
    for k in range(80):                      # 8 s at rest at the start
        t.on_odom(0.1 * k, 0.0, 0.0, 0.0, world_time_s=0.1 * k)
        if t.contact is not None:
            break
    c = t.contact
    assert c is not None and t.outcome is Outcome.COLLISION
    # Touches the footprint's front (x = 0.5 + 0.16) when its centre is at 0.71: t = 6.45 s,
    # found between the 0.1 s samples (judged every JUDGE_STEP_S).
    assert c.world_time_s == pytest.approx(6.45, abs=mission.JUDGE_STEP_S)
    assert not c.caused_by_robot and c.robot_speed_mps == 0.0
    assert c.obstacle_approach_mps == pytest.approx(0.2, abs=1e-3)
    s = t.summary()
    assert s.moving_world and s.collision is not None and not s.collision['caused_by_robot']
    assert t.objects and len(t.objects[1]['path']) > 10      # the obstacle's track, sampled


def test_moving_world_robot_driving_into_it_caused() -> None:
    t = moving_world()
    for k in range(60):                      # the robot drives at 0.2 m/s towards it
        t.on_odom(0.1 * k, 0.02 * k, 0.0, 0.0, world_time_s=0.1 * k)
        if t.contact is not None:
            break
    c = t.contact
    assert c is not None and c.caused_by_robot
    assert c.robot_speed_mps == pytest.approx(0.2, abs=0.01)
    assert c.robot_approach_mps == pytest.approx(0.2, abs=0.01)


@pytest.mark.parametrize('rate_hz', [10.0, 25.0, 50.0])
def test_clearance_does_not_depend_on_the_odometry_rate(rate_hz: float) -> None:
    """Turning in place at 1 rad/s, a corner sweeps past an obstacle 2 mm beyond its reach.

    The closest instant falls midway between two odometry samples. Judged at the samples
    only, the minimum came out 0.27 mm too large at 25 Hz and 1.7 mm at 10 Hz; judged between
    them too (``JUDGE_STEP_S``) it is the same at every rate.
    """
    fp_corner = math.atan2(FP.width_m / 2.0, FP.length_m / 2.0)
    reach = math.hypot(FP.length_m / 2.0, FP.width_m / 2.0)
    period = 1.0 / rate_hz
    t_star = 1.0 + 0.5 * period            # when the corner points at the obstacle
    d = reach + 0.05 + 0.002
    a = fp_corner + t_star
    t = world([1.0, 1.0, 0.0], [[1.0 + d * math.cos(a), 1.0 + d * math.sin(a), 0.05]])
    for k in range(int(2.0 / period) + 1):
        tk = k * period
        t.on_odom(tk, 0.0, 0.0, 1.0 * tk)
    assert t.min_clearance_m == pytest.approx(0.002, abs=5e-5)
    assert t.outcome is Outcome.RUNNING
