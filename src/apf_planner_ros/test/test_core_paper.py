"""The paper's claims, reproduced on the shipped scenario files (paper mode)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from apf_planner_ros.core.api import Method
from apf_planner_ros.core.scenario import Scenario, load_scenario, rotated, with_overrides
from apf_planner_ros.core.simulator import SimResult, SimStatus, simulate

SCENARIOS = Path(__file__).resolve().parents[1] / 'scenarios'


def run(scn: Scenario, method: Method | str) -> SimResult:
    return simulate(method, scn.start, scn.goal, scn.obstacles, scn.params, config=scn.sim)


def scenario(name: str) -> Scenario:
    return load_scenario(SCENARIOS / f'{name}.yaml')


@pytest.mark.parametrize('xi', [0.005, 0.01])
def test_fig4_khatib_goal_unreachable_sun_models_reach(xi: float) -> None:
    scn = with_overrides(scenario('paper_fig4'), {'xi': xi})
    kh = run(scn, 'khatib')
    assert not kh.reached
    assert kh.status in (SimStatus.LOCAL_MINIMUM, SimStatus.OSCILLATION)
    # it gets close but the obstacle's repulsion at the goal holds it off
    assert scn.sim.goal_tolerance < kh.final_distance < 5.0
    for method in ('sun_gauss', 'sun'):
        assert run(scn, method).reached, method


def test_fig9_collinear_traps_all_but_sun() -> None:
    scn = scenario('paper_fig9')
    for method in ('khatib', 'krogh', 'sfeir', 'sun_gauss'):
        res = run(scn, method)
        assert res.status is SimStatus.LOCAL_MINIMUM, method
        # trapped on the diagonal in front of the obstacle
        assert np.allclose(res.path[:, 0], res.path[:, 1]), method
        assert res.final_distance > 10.0, method
    assert run(scn, 'sun').reached


def test_fig10_sun_reaches_with_multiple_obstacles() -> None:
    res = run(scenario('paper_fig10'), 'sun')
    assert res.reached and res.min_clearance > 0.0


def test_fig15_component_scaling_sun_shorter_than_krogh_ties_sfeir() -> None:
    scn = scenario('paper_fig15')
    assert scn.params.component_scaling
    sun, krogh, sfeir = (run(scn, m) for m in ('sun', 'krogh', 'sfeir'))
    assert sun.reached and krogh.reached and sfeir.reached
    assert sun.path_length < 0.7 * krogh.path_length
    # Honest result (docs/core.md): with kappa = R = 80 sun and sfeir differ only by sfeir's
    # small extra gradient term; their paths are within 1 %, sun is NOT clearly shorter.
    assert abs(sun.path_length - sfeir.path_length) < 0.01 * sfeir.path_length


def test_axis_collinear_traps_sun_exactly_on_every_axis() -> None:
    base = scenario('collinear_axis')
    for goal, obstacle in (((50.0, 0.0), (40.0, 0.0)), ((0.0, 50.0), (0.0, 40.0)),
                           ((-50.0, 0.0), (-40.0, 0.0)), ((0.0, -50.0), (0.0, -40.0))):
        scn = dataclasses.replace(base, goal=np.array(goal),
                                  obstacles=np.array([[*obstacle, 0.0]]))
        res = run(scn, 'sun')
        assert res.status is SimStatus.LOCAL_MINIMUM, goal
        assert run(scn, 'robust').reached, goal


ALL = ['paper_fig4', 'paper_fig9', 'paper_fig10', 'paper_fig15', 'collinear_axis',
       'robot_arena']


@pytest.mark.parametrize('name', ALL)
def test_robust_reaches_every_scenario_in_every_orientation(name: str) -> None:
    scn = scenario(name)
    angles = [*range(0, 360, 30), 45.0, 135.0, 225.0, 315.0, 17.3, 101.9]
    for deg in angles:
        res = run(rotated(scn, math.radians(deg)), 'robust')
        assert res.reached, (name, deg, res.status, res.detail)
        assert res.min_clearance > 0.0
        assert res.oscillation_count == 0, (name, deg)


def test_robust_path_is_nearly_straight_on_the_collinear_cases() -> None:
    for name in ('paper_fig9', 'collinear_axis'):
        scn = scenario(name)
        res = run(scn, 'robust')
        straight = float(np.hypot(*(scn.goal - scn.start)))
        assert res.path_length < 1.03 * straight, name


def scaled(scn: Scenario, k: float) -> Scenario:
    """The scene in other units: lengths × k, eta × k⁴ so every force scales by k."""
    obstacles = scn.obstacles * k
    params = dataclasses.replace(scn.params, eta=scn.params.eta * k**4, rho0=scn.params.rho0 * k,
                                 kappa=scn.params.kappa * k,
                                 robot_radius=scn.params.robot_radius * k)
    sim = dataclasses.replace(scn.sim, step=scn.sim.step * k,
                              goal_tolerance=scn.sim.goal_tolerance * k)
    return dataclasses.replace(scn, start=scn.start * k, goal=scn.goal * k, obstacles=obstacles,
                               params=params, sim=sim)


@pytest.mark.parametrize('k', [0.02, 0.5, 40.0])
def test_scale_free_same_run_in_other_units(k: float) -> None:
    from apf_planner_ros.bench import BenchConfig, make_scene

    cfg = BenchConfig()
    scenes = [scenario('paper_fig4'), scenario('paper_fig10')]
    for i in (0, 1, 6, 7):
        s = make_scene(5, i, cfg)
        scenes.append(Scenario(f'bench{i}', s.start, s.goal, s.obstacles, cfg.params(),
                               scenario('paper_fig9').sim))
    for scn in scenes:
        for method in ('robust', 'sfeir'):
            base, other = run(scn, method), run(scaled(scn, k), method)
            assert other.status is base.status, (scn.name, method)
            assert other.steps == base.steps, (scn.name, method)
            assert other.path_length == pytest.approx(k * base.path_length, rel=1e-6)
