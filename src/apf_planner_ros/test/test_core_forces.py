"""Force models: the paper's equations, vectorised == loop, gradients, sign of eq. 5."""
from __future__ import annotations

import math

import numpy as np
import pytest
from apf_planner_ros.core.api import ApfParams, Method
from apf_planner_ros.core.forces import (
    ObstacleError,
    as_obstacles,
    compute_forces,
    compute_forces_loop,
    compute_forces_rows,
)
from hypothesis import given, settings
from hypothesis import strategies as st

PAPER = ApfParams(xi=0.01, eta=100.0, rho0=30.0, kappa=80.0, alpha=0.5, beta=-0.5)


@pytest.mark.parametrize('method', list(Method))
@pytest.mark.parametrize('scaling', [False, True])
def test_vectorised_equals_loops(method: Method, scaling: bool) -> None:
    rng = np.random.default_rng(7)
    params = ApfParams(robot_radius=0.7, component_scaling=scaling)
    for _ in range(20):
        obs = np.column_stack([rng.uniform(0, 60, (15, 2)), rng.uniform(0, 3, 15)])
        p, g = rng.uniform(0, 60, 2), rng.uniform(0, 60, 2)
        ref = compute_forces(method, p, g, obs, params)
        for fn in (compute_forces_loop, compute_forces_rows):
            other = fn(method, p, g, obs, params)
            np.testing.assert_allclose(other.total, ref.total, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(other.repulsive, ref.repulsive, rtol=1e-9, atol=1e-12)


def test_khatib_magnitude_and_direction_eq4() -> None:
    # rho = 10 from a point obstacle: |F| = eta / rho^2 (1/rho - 1/rho0) (eq. 4), away from it.
    f = compute_forces('khatib', [10.0, 0.0], [100.0, 0.0], [[0.0, 0.0, 0.0]], PAPER)
    want = 100.0 / 100.0 * (1.0 / 10.0 - 1.0 / 30.0)
    np.testing.assert_allclose(f.repulsive, [want, 0.0], rtol=1e-12)
    np.testing.assert_allclose(f.attractive, [0.9, 0.0], rtol=1e-12)
    np.testing.assert_allclose(f.total, f.attractive + f.repulsive)


def test_eq5_sign_kept_with_unit_vector() -> None:
    # Obstacle above the robot: the repulsion must point down (-y). Eq. 5's arccos gives
    # theta in [0, pi], sin(theta) >= 0, i.e. +y: the paper-literal formula is wrong here.
    f = compute_forces('khatib', [0.0, 0.0], [50.0, 0.0], [[3.0, 4.0, 0.0]], PAPER)
    assert f.repulsive[1] < 0.0 and f.repulsive[0] < 0.0
    theta = math.acos((0.0 - 3.0) / 5.0)
    assert math.sin(theta) > 0.0  # what eq. 7 would use
    np.testing.assert_allclose(f.repulsive / np.linalg.norm(f.repulsive), [-0.6, -0.8])


def test_no_repulsion_outside_influence_and_clearance_uses_both_radii() -> None:
    params = ApfParams(rho0=5.0, robot_radius=1.0)
    # centre distance 10, obstacle radius 3.9, robot 1 -> clearance 5.1 > rho0: no force
    assert not compute_forces('khatib', [10.0, 0.0], [20.0, 0.0], [[0.0, 0.0, 3.9]],
                              params).repulsive.any()
    f = compute_forces('khatib', [10.0, 0.0], [20.0, 0.0], [[0.0, 0.0, 4.0]], params)
    want = params.eta / 25.0 * (1.0 / 5.0 - 1.0 / 5.0)
    assert f.repulsive[0] == pytest.approx(want)
    f = compute_forces('khatib', [10.0, 0.0], [20.0, 0.0], [[0.0, 0.0, 5.0]], params)
    assert f.repulsive[0] == pytest.approx(params.eta / 16.0 * (1.0 / 4.0 - 1.0 / 5.0))


def _potential(method: Method, p: np.ndarray, g: np.ndarray, obs: np.ndarray,
               params: ApfParams) -> float:
    rho = np.hypot(*(p - obs[:, :2]).T) - obs[:, 2] - params.robot_radius
    phi = float(np.sum(np.where(rho < params.rho0,
                                0.5 * params.eta * (1 / rho - 1 / params.rho0) ** 2, 0.0)))
    d2 = float((p - g) @ (p - g))
    if method is Method.KHATIB:
        return phi
    if method is Method.KROGH:
        return phi * d2
    return phi * (1.0 - math.exp(-d2 / params.kappa**2))


@pytest.mark.parametrize('method', [Method.KHATIB, Method.KROGH, Method.SFEIR])
def test_potential_models_are_the_full_negative_gradient(method: Method) -> None:
    rng = np.random.default_rng(3)
    obs = np.array([[20.0, 22.0, 1.0], [30.0, 18.0, 0.0]])
    g = np.array([40.0, 40.0])
    for _ in range(10):
        p = rng.uniform(5.0, 35.0, 2)
        if np.min(np.hypot(*(p - obs[:, :2]).T) - obs[:, 2]) < 2.0:
            continue
        h = 1e-6
        grad = np.array([
            (_potential(method, p + e, g, obs, PAPER) - _potential(method, p - e, g, obs, PAPER))
            / (2 * h) for e in (np.array([h, 0.0]), np.array([0.0, h]))])
        rep = compute_forces(method, p, g, obs, PAPER).repulsive
        np.testing.assert_allclose(rep, -grad, rtol=1e-5, atol=1e-10)


def test_gaussian_factor_eq8_vanishes_at_goal_and_sun_scales_components() -> None:
    obs = [[38.0, 40.0, 0.0]]
    at_goal = compute_forces('sun_gauss', [50.0, 50.0], [50.0, 50.0], obs, PAPER)
    assert not at_goal.repulsive.any()
    assert compute_forces('khatib', [50.0, 50.0], [50.0, 50.0], obs, PAPER).repulsive.any()
    p, g = np.array([30.0, 35.0]), np.array([50.0, 50.0])
    kh = compute_forces('khatib', p, g, obs, PAPER).repulsive
    sg = compute_forces('sun_gauss', p, g, obs, PAPER).repulsive
    gauss = 1.0 - math.exp(-float((p - g) @ (p - g)) / PAPER.kappa**2)
    np.testing.assert_allclose(sg, gauss * kh, rtol=1e-12)
    sun = compute_forces('sun', p, g, obs, PAPER).repulsive
    np.testing.assert_allclose(sun, sg * [1.5, 0.5], rtol=1e-12)


@pytest.mark.parametrize('method', [Method.KHATIB, Method.KROGH, Method.SFEIR])
def test_component_scaling_applies_alpha_beta(method: Method) -> None:
    p, g, obs = [30.0, 35.0], [50.0, 50.0], [[38.0, 40.0, 0.0]]
    plain = compute_forces(method, p, g, obs, PAPER).repulsive
    scaled = compute_forces(method, p, g, obs, ApfParams(component_scaling=True)).repulsive
    np.testing.assert_allclose(scaled, plain * [1.5, 0.5], rtol=1e-12)
    # sun_gauss is never scaled
    sg = compute_forces('sun_gauss', p, g, obs, ApfParams(component_scaling=True)).repulsive
    np.testing.assert_allclose(sg, compute_forces('sun_gauss', p, g, obs, PAPER).repulsive)


def test_touching_gives_finite_huge_force() -> None:
    f = compute_forces('khatib', [1.0, 0.0], [10.0, 0.0], [[0.0, 0.0, 1.0]], PAPER)
    assert np.all(np.isfinite(f.total)) and f.repulsive[0] > 1e6


def test_empty_obstacles() -> None:
    for obs in (None, [], np.zeros((0, 3))):
        f = compute_forces('sun', [0.0, 0.0], [1.0, 2.0], obs, PAPER)  # type: ignore[arg-type]
        assert not f.repulsive.any()
        np.testing.assert_allclose(f.total, [0.01, 0.02])


def test_obstacle_validation() -> None:
    assert as_obstacles([[1.0, 2.0]]).tolist() == [[1.0, 2.0, 0.0]]
    with pytest.raises(ObstacleError, match='radius must be >= 0'):
        as_obstacles([[0.0, 0.0, -1.0]])
    with pytest.raises(ObstacleError, match='shape'):
        as_obstacles([1.0, 2.0, 3.0])
    with pytest.raises(ObstacleError, match='NaN'):
        as_obstacles([[math.nan, 0.0, 1.0]])
    with pytest.raises(ValueError, match='nope'):
        compute_forces('nope', [0, 0], [1, 1], [], PAPER)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(angle=st.floats(0.0, 2 * math.pi), dist=st.floats(0.5, 29.0),
       method=st.sampled_from([Method.KHATIB, Method.KROGH, Method.SFEIR, Method.SUN_GAUSS,
                               Method.ROBUST]))
def test_rotation_invariance_except_sun(angle: float, dist: float, method: Method) -> None:
    # Every model but sun (world-frame alpha, beta) rotates with the scene.
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    p, g, o = np.array([dist, 1.0]), np.array([45.0, 7.0]), np.array([0.0, 0.0])
    base = compute_forces(method, p, g, [[*o, 0.5]], PAPER).total
    turned = compute_forces(method, rot @ p, rot @ g, [[*(rot @ o), 0.5]], PAPER).total
    np.testing.assert_allclose(turned, rot @ base, rtol=1e-7, atol=1e-12)
