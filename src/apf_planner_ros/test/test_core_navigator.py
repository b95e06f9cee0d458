"""Navigators: stuck detection, robust's recovery, safety and changing obstacles."""
from __future__ import annotations

import math

import numpy as np
import pytest
from apf_planner_ros.core.api import ApfParams, Method, NavState
from apf_planner_ros.core.navigator import StuckDetector, make_navigator
from apf_planner_ros.core.simulator import SimConfig, SimStatus, simulate

PAPER = ApfParams()


def test_detector_local_minimum_vs_oscillation_vs_progress() -> None:
    det = StuckDetector(step=0.5, window=20)
    states = [det.update(np.array([10.0 + 0.5 * (i % 2), 0.0]), 5.0) for i in range(30)]
    assert states[-1] is NavState.LOCAL_MINIMUM
    det.reset()
    # a limit cycle of radius 3 around a point: no progress, larger than a jitter
    states = [det.update(np.array([3 * math.cos(i / 3), 3 * math.sin(i / 3)]), 10.0)
              for i in range(60)]
    assert NavState.OSCILLATION in states
    det.reset()
    # steady progress is never stuck
    assert all(det.update(np.array([0.5 * i, 0.0]), 100.0 - 0.5 * i) is None for i in range(100))
    det.reset()
    # a steady detour away from the goal (no improvement) is not stuck either
    assert all(det.update(np.array([0.0, 0.5 * i]), 50.0 + 0.1 * i) is None for i in range(100))


def test_paper_navigator_terminal_until_reset() -> None:
    nav = make_navigator('khatib', PAPER, step_hint=0.5, window=10)
    out = None
    for _ in range(30):
        out = nav.step(np.array([35.0, 0.0]), np.array([50.0, 0.0]), np.array([[40.0, 0.0, 0.0]]))
    assert out is not None and out.state is NavState.LOCAL_MINIMUM and not out.direction.any()
    nav.reset()
    out = nav.step(np.array([35.0, 0.0]), np.array([50.0, 0.0]), np.array([[40.0, 0.0, 0.0]]))
    assert out.state is NavState.MOVING


def test_robust_stalled_robot_recovers_instead_of_stopping() -> None:
    # The robot does not move (e.g. wheels slipping): robust must keep trying, not give up.
    nav = make_navigator('robust', PAPER, step_hint=0.5, window=10)
    p, g, obs = np.array([30.0, 0.0]), np.array([50.0, 0.0]), np.array([[40.0, 0.0, 2.0]])
    outs = [nav.step(p, g, obs) for _ in range(40)]
    assert any(o.state is NavState.RECOVERING for o in outs)
    assert all(o.direction.any() for o in outs)
    assert outs[-1].extra['recoveries'] >= 1


def test_robust_enclosed_goal_stops_with_local_minimum() -> None:
    ring = [[50 + 10 * math.cos(a), 10 * math.sin(a), 3.0]
            for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    res = simulate('robust', [0.0, 0.0], [50.0, 0.0], np.array(ring), PAPER,
                   config=SimConfig(max_steps=1000))
    assert res.status is SimStatus.LOCAL_MINIMUM
    assert 'no collision-free path' in res.detail
    assert res.min_clearance > 0.0


def test_robust_goal_inside_obstacle_influence_is_reached() -> None:
    # goal 0.3 from the obstacle's surface (inside the planning margin): still reachable
    params = ApfParams(rho0=0.8, robot_radius=0.24, xi=1.0, eta=0.002, kappa=1.0)
    res = simulate('robust', [0.3, 0.3], [2.0, 1.5], np.array([[2.0, 2.1, 0.06]]), params,
                   config=SimConfig(mode='kinematic', max_speed=0.25, max_accel=0.5, dt=0.05,
                                    goal_tolerance=0.05, max_steps=3000))
    assert res.reached, res.detail
    assert res.min_clearance > 0.0


def _drive(nav_method: str, obstacles_at: object, steps: int = 600) -> tuple[bool, float]:
    """Fixed-step drive where the obstacle list may change at every step."""
    nav = make_navigator(nav_method, PAPER, step_hint=0.5)
    p, g = np.array([0.0, 0.0]), np.array([60.0, 0.0])
    min_clear = math.inf
    truth = np.array([[30.0, 0.0, 4.0], [45.0, 6.0, 3.0]])
    for k in range(steps):
        seen = obstacles_at(k)  # type: ignore[operator]
        out = nav.step(p, g, seen)
        assert out.state not in (NavState.LOCAL_MINIMUM, NavState.OSCILLATION), out.detail
        p = p + 0.5 * out.direction
        min_clear = min(min_clear, float(np.min(np.hypot(*(p - truth[:, :2]).T) - truth[:, 2])))
        if np.hypot(*(g - p)) <= 0.5:
            return True, min_clear
    return False, min_clear


def test_robust_obstacles_appearing_and_flickering() -> None:
    truth = np.array([[30.0, 0.0, 4.0], [45.0, 6.0, 3.0]])

    def late(k: int) -> np.ndarray:      # seen only when closer than 12 (camera range)
        return truth[: 1 if k < 40 else 2] if k > 30 else np.zeros((0, 3))

    def flicker(k: int) -> np.ndarray:   # detection drops out every third frame, with noise
        rng = np.random.default_rng(k)
        return np.zeros((0, 3)) if k % 3 == 0 else truth + rng.normal(0, 0.05, truth.shape)

    for schedule in (late, flicker):
        reached, clear = _drive('robust', schedule)
        assert reached, schedule.__name__
        assert clear > 0.0, schedule.__name__


def test_robust_bench_scenes_never_collide() -> None:
    from apf_planner_ros.bench import BenchConfig, make_scene

    cfg = BenchConfig()
    for i in range(30):
        scene = make_scene(11, i, cfg)
        res = simulate(Method.ROBUST, scene.start, scene.goal, scene.obstacles, cfg.params(),
                       config=SimConfig(max_steps=1200))
        assert res.reached, (i, res.status, res.detail)
        assert res.min_clearance > 0.0
        assert res.path_length < 1.35 * scene.shortest, i


def test_make_navigator_validates() -> None:
    with pytest.raises(ValueError, match='step_hint'):
        make_navigator('robust', PAPER, step_hint=0.0)
    with pytest.raises(ValueError):
        make_navigator('astar', PAPER)
    assert make_navigator(Method.SUN, PAPER).method is Method.SUN


def test_robust_backs_out_of_a_late_detection_overlapping_the_robot() -> None:
    # A detection that overlaps the robot must not stop it for good: back out, then go on.
    nav = make_navigator('robust', PAPER, step_hint=0.5)
    p, g = np.array([0.0, 0.0]), np.array([40.0, 0.0])
    obs = np.array([[1.0, 0.5, 1.5]])
    first = nav.step(p, g, obs)
    assert first.state is NavState.RECOVERING and 'backing out' in first.detail
    assert first.direction @ (p - obs[0, :2]) > 0.0
    for _ in range(400):
        out = nav.step(p, g, obs)
        assert out.state not in (NavState.LOCAL_MINIMUM, NavState.OSCILLATION)
        p = p + 0.5 * out.direction
        if np.hypot(*(g - p)) <= 0.5:
            break
    assert np.hypot(*(g - p)) <= 0.5


def test_robust_kinematic_with_inertia_never_collides() -> None:
    # Speed 5, accel 10: stopping takes 2.5 steps of 0.5. Scene 748 of seed 1 once made the
    # robot slide into an obstacle in a narrow gap before the stop distance was used.
    from apf_planner_ros.bench import BenchConfig, make_scene

    cfg = BenchConfig()
    sim = SimConfig(mode='kinematic', max_speed=5.0, max_accel=10.0, dt=0.1, max_steps=1500)
    assert sim.stop_distance == pytest.approx(1.75)
    for i in [748, 23, *range(100, 112)]:
        scene = make_scene(1, i, cfg)
        res = simulate(Method.ROBUST, scene.start, scene.goal, scene.obstacles, cfg.params(),
                       config=sim)
        assert res.reached, (i, res.status, res.detail)
        assert res.min_clearance > 0.0, i


def test_robust_goal_inside_an_obstacle_stops_at_once() -> None:
    nav = make_navigator('robust', PAPER, step_hint=0.5)
    out = nav.step(np.array([0.0, 0.0]), np.array([30.0, 0.0]), np.array([[31.0, 0.0, 3.0]]))
    assert out.state is NavState.LOCAL_MINIMUM and not out.direction.any()
    assert 'no collision-free path' in out.detail
    # the same scene stays terminal; when the (spurious) obstacle vanishes it goes on
    again = nav.step(np.array([0.0, 0.0]), np.array([30.0, 0.0]), np.array([[31.0, 0.0, 3.0]]))
    assert again.state is NavState.LOCAL_MINIMUM
    moving = nav.step(np.array([0.0, 0.0]), np.array([30.0, 0.0]), np.zeros((0, 3)))
    assert moving.state is NavState.MOVING
    np.testing.assert_allclose(moving.direction, [1.0, 0.0])


@pytest.mark.parametrize('keep', [True, False])
def test_robust_keeps_its_side_while_estimates_jitter(keep: bool, monkeypatch) -> None:
    """A scene-change re-plan does not swap between two ways of nearly the same length.

    An obstacle on the start-goal line, its estimate jittering by up to 1 unit (of a 3-unit
    radius) every step: each side in turn is the shorter by a hair. The navigator used to
    take whichever was shorter at each re-plan, turning the robot from one side to the
    other (launched fig10 looped at its start, missions 5-10 s longer). It keeps the route it
    follows while that one stays free and within ROUTE_KEEP of the shortest; a side that
    gets blocked is still left (below).
    """
    if not keep:
        monkeypatch.setattr(type(make_navigator('robust', PAPER, step_hint=0.5)),
                            'ROUTE_KEEP', -1.0)
    rng = np.random.default_rng(5)
    nav = make_navigator('robust', PAPER, step_hint=0.5)
    p, g = np.array([0.0, 0.0]), np.array([60.0, 0.0])
    sides = []
    for _ in range(60):
        obs = np.array([[30.0, rng.uniform(-1.0, 1.0), 3.0 + rng.uniform(-0.3, 0.3)]])
        out = nav.step(p, g, obs)
        assert out.state in (NavState.MOVING, NavState.RECOVERING), out.detail
        p = p + 0.5 * out.direction
        if abs(p[1]) > 0.2:
            sides.append(np.sign(p[1]))
    swaps = int(np.sum(np.diff(sides) != 0))
    if keep:
        assert swaps == 0, sides
    else:
        assert swaps > 0   # the defect this guards against (without the keep)


def test_robust_leaves_a_kept_side_that_gets_blocked() -> None:
    """The kept route is only a preference: blocked ahead, the new plan is taken."""
    nav = make_navigator('robust', PAPER, step_hint=0.5)
    p, g = np.array([0.0, 0.0]), np.array([60.0, 0.0])
    obs = np.array([[30.0, 0.0, 3.0]])
    for _ in range(10):
        out = nav.step(p, g, obs)
        p = p + 0.5 * out.direction
    side = np.sign(p[1])
    assert side != 0
    # A wall of circles appears on that side, from the obstacle outwards.
    wall = np.array([[30.0, side * (3.0 + 4.0 * k), 2.5] for k in range(1, 8)])
    passed = None
    for _ in range(200):
        out = nav.step(p, g, np.vstack([obs, wall]))
        p = p + 0.5 * out.direction
        if passed is None and p[0] >= 30.0:
            passed = p.copy()
    assert passed is not None and np.sign(passed[1]) == -side, passed
