"""Bounded re-planning (core/replan.py) and the robust navigator with many obstacles."""
from __future__ import annotations

import math

import numpy as np
import pytest
from apf_planner_ros.core import replan
from apf_planner_ros.core.api import ApfParams, NavState
from apf_planner_ros.core.geometry import clearances, shortest_path
from apf_planner_ros.core.navigator import RobustNavigator
from apf_planner_ros.core.replan import PlanBudget, PlanSearch, blocking, select_for_plan
from hypothesis import given, settings
from hypothesis import strategies as st

ROBOT = ApfParams(xi=1.0, eta=0.005, rho0=0.8, kappa=2.13, robot_radius=0.245)
STEP, STOP = 0.0125, 0.075  # 0.25 m/s at 20 Hz; v²/2a + v·T


def hedge(n: int, rng: np.random.Generator) -> np.ndarray:
    """Two rows of blobs 0.9 m beside the line (0.3, 2) → (5.7, 2), two obstacles on it."""
    half = (n - 2) // 2
    xs = np.linspace(0.8, 5.2, half)
    rows = [np.column_stack([xs, 2.0 + side * 0.9 + rng.normal(0.0, 0.01, half),
                             np.full(half, 0.06)]) for side in (1.0, -1.0)]
    return np.vstack([*rows, [[2.0, 2.05, 0.06], [3.8, 1.95, 0.06]]])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(0, 9))
def test_astar_finds_the_exact_shortest_path(seed: int, n: int) -> None:
    """Same graph, same length as the exact Dijkstra (or both find none)."""
    rng = np.random.default_rng(seed)
    obs = np.column_stack([rng.uniform(0.0, 10.0, n), rng.uniform(-3.0, 3.0, n),
                           rng.uniform(0.1, 1.5, n)])
    start, goal = np.array([-1.0, 0.0]), np.array([11.0, 0.0])
    exact = shortest_path(start, goal, obs, 0.3, sides=16)
    search = PlanSearch(start, goal, obs, [0.3], PlanBudget(max_expansions=10**6))
    search.advance(10**6)
    assert search.done and not search.exhausted
    if exact is None:
        assert search.path is None
    else:
        assert search.path is not None
        assert search.path.length == pytest.approx(exact.length, rel=1e-9, abs=1e-9)
        legs = list(zip([start, *search.path.waypoints[:-1]], search.path.waypoints,
                        strict=True))
        assert not len(blocking(legs, obs, 0.3 - 1e-6)), 'the path enters a circle'


def test_search_is_resumable_and_gives_up_after_its_budget() -> None:
    rng = np.random.default_rng(3)
    obs = np.column_stack([rng.uniform(1.0, 9.0, 12), rng.uniform(-2.0, 2.0, 12),
                           np.full(12, 0.4)])
    start, goal = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    whole = PlanSearch(start, goal, obs, [0.3], PlanBudget(max_expansions=10**6))
    whole.advance(10**6)
    sliced = PlanSearch(start, goal, obs, [0.3], PlanBudget(max_expansions=10**6))
    calls = 0
    while not sliced.advance(2):
        calls += 1
    assert calls >= 2 and sliced.expansions == whole.expansions
    assert sliced.path is not None and whole.path is not None
    assert sliced.path.length == whole.path.length
    short = PlanSearch(start, goal, obs, [0.3], PlanBudget(max_expansions=3))
    short.advance(100)
    assert short.done and short.exhausted and short.path is None and short.expansions == 3


def test_selection_takes_the_nearest_the_corridor_and_remembered_blockers() -> None:
    rng = np.random.default_rng(5)
    obs = np.column_stack([rng.uniform(-20.0, 20.0, 500), rng.uniform(-20.0, 20.0, 500),
                           np.full(500, 0.1)])
    p, g = np.array([0.0, 0.0]), np.array([15.0, 0.0])
    budget = PlanBudget()
    far = int(np.argmax(np.hypot(obs[:, 0], obs[:, 1])))
    idx = select_for_plan(p, g, obs, budget, sticky=obs[far:far + 1] + np.array([0.05, 0.0, 0.0]))
    assert len(idx) <= budget.near_k + budget.corridor_k + 1 and far in idx
    d = np.hypot(obs[:, 0], obs[:, 1])
    assert set(np.argsort(d)[:budget.near_k]) <= set(idx.tolist())
    detour = d + np.hypot(obs[:, 0] - g[0], obs[:, 1] - g[1]) - 15.0
    assert set(np.argsort(detour)[:budget.corridor_k]) <= set(idx.tolist())
    assert list(idx) == sorted(idx), 'deterministic order'


@pytest.mark.parametrize('n', [200, 1000])
def test_many_obstacles_bounded_work_per_step_and_goal_reached(
        n: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """A hedge of n blobs beside the path: every step does bounded planning work, no collision.

    Work is counted in segment–circle tests (what the exact plan did (16·N)²·N of); the bound is
    the budget's ``tests_per_step`` plus one expansion, whatever N is.
    """
    tests = [0]
    real = replan._blocked_from

    def counting(a: np.ndarray, bs: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                 tol: float) -> np.ndarray:
        tests[0] += len(bs) * len(radii)
        return real(a, bs, centres, radii, tol)

    monkeypatch.setattr(replan, '_blocked_from', counting)
    rng = np.random.default_rng(1)
    obs = hedge(n, rng)
    budget = PlanBudget()
    nav = RobustNavigator(ROBOT, STEP, 40, STOP, budget)
    p, g = np.array([0.3, 2.0]), np.array([5.7, 2.0])
    bound = budget.tests_per_step + (budget.sides * 64 + 2) * 64
    worst, min_clear = 0, math.inf
    for _ in range(800):
        noisy = obs + np.column_stack([rng.normal(0.0, 0.005, (len(obs), 2)),
                                       np.zeros(len(obs))])
        tests[0] = 0
        out = nav.step(p, g, noisy)
        worst = max(worst, tests[0])
        assert out.state in (NavState.MOVING, NavState.RECOVERING), out.detail
        p = p + STEP * out.direction
        min_clear = min(min_clear, float(clearances(p, obs, ROBOT.robot_radius).min()))
        if math.hypot(*(g - p)) < 0.05:
            break
    assert math.hypot(*(g - p)) < 0.05, f'stopped {math.hypot(*(g - p)):.2f} m short'
    assert min_clear > 0.03
    assert worst <= bound, f'{worst} segment tests in one step (bound {bound})'
    assert out.extra['plan_obstacles'] <= 64


def test_enclosed_goal_among_many_obstacles_is_a_local_minimum() -> None:
    """No path among the selected obstacles means none among all: the verdict stays sound."""
    ring = [(5.0 + 1.0 * math.cos(a), 5.0 + 1.0 * math.sin(a), 0.2)
            for a in np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)]
    rng = np.random.default_rng(2)
    clutter = np.column_stack([rng.uniform(-8.0, -2.0, 300), rng.uniform(-8.0, 8.0, 300),
                               np.full(300, 0.05)])
    obs = np.vstack([np.array(ring), clutter])
    nav = RobustNavigator(ROBOT, STEP, 40, STOP)
    p, g = np.array([0.0, 0.0]), np.array([5.0, 5.0])
    states = []
    for _ in range(300):
        out = nav.step(p, g, obs)
        states.append(out.state)
        if out.state is NavState.LOCAL_MINIMUM:
            break
        p = p + STEP * out.direction
    assert states[-1] is NavState.LOCAL_MINIMUM, states[-5:]
    assert 'no collision-free path' in out.detail
