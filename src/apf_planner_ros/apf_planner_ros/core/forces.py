"""Force models of the paper (eq. 1–12) and ours, vectorised over obstacles.

Every model shares two sums over the obstacles inside the influence distance ρ0:

* ``F_kh = Σ η (1/ρ − 1/ρ0) / ρ² · n`` — Khatib's repulsive force (eq. 3–4), with ``n`` the unit
  vector from the obstacle's centre to the robot (this replaces eq. 5–7: ``θ = arccos(Δx/d)``
  lies in [0, π], so ``sin θ ≥ 0`` and eq. 7 always pushes towards +Y; the unit vector keeps the
  sign of Δy),
* ``Φ = Σ ½ η (1/ρ − 1/ρ0)²`` — Khatib's repulsive potential (eq. 2),

where ρ is the clearance between the robot's circle and the obstacle's circle. The models then
differ by scalar factors only:

* ``khatib``:    ``F_rep = F_kh``
* ``krogh``:     ``U = Φ·d²``           → ``F_rep = −∇U = d²·F_kh + 2Φ·(g − p)``          (eq. 11)
* ``sfeir``:     ``U = Φ·(1 − e^(−d²/R²))`` → ``F_rep = G·F_kh + Φ·e^(−d²/R²)·2(g − p)/R²`` (eq. 12)
* ``sun_gauss``: ``F_rep = G·F_kh`` with ``G = 1 − e^(−d²/κ²)``                            (eq. 8)
* ``sun``:       ``F_rep = diag(1 + α, 1 + β)·G·F_kh`` (world-frame components)       (eq. 8–10)
* ``robust``:    ``F_rep = G·F_kh`` (its navigator adds the goal-relative guidance; see
  ``navigator.py``)

with ``d = |g − p|`` and ``R = κ``. ``component_scaling`` multiplies the repulsion of khatib,
krogh and sfeir by ``diag(1 + α, 1 + β)`` as well (the paper's Fig. 15). Attraction is always
``ξ·(g − p)`` (eq. 1).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .api import ApfParams, Forces, Method, ObstacleArray, Vec2

_SCALABLE = frozenset({Method.KHATIB, Method.KROGH, Method.SFEIR})
_EMPTY = np.zeros((0, 3))


class ObstacleError(ValueError):
    """Obstacles that are not an (N, 3) array of finite x, y, radius ≥ 0."""


def as_obstacles(obstacles: ObstacleArray | Sequence[Sequence[float]] | None) -> ObstacleArray:
    """Convert obstacles to a float64 (N, 3) array of x, y, radius.

    Args:
        obstacles: (N, 3) x, y, radius or (N, 2) points (radius 0); None or empty for none.

    Returns:
        A C-contiguous float64 array of shape (N, 3).

    Raises:
        ObstacleError: wrong shape, non-finite values or a negative radius.
    """
    if obstacles is None:
        return _EMPTY
    arr = np.asarray(obstacles, dtype=np.float64)
    if arr.size == 0:
        return _EMPTY
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise ObstacleError(f'obstacles must have shape (N, 3) [x, y, radius], got {arr.shape}')
    if arr.shape[1] == 2:
        arr = np.hstack([arr, np.zeros((arr.shape[0], 1))])
    if not np.all(np.isfinite(arr)):
        raise ObstacleError('obstacles contain NaN or infinite values')
    if np.any(arr[:, 2] < 0.0):
        raise ObstacleError(f'obstacle radius must be >= 0, got {arr[:, 2].min()}')
    return np.ascontiguousarray(arr)


def clearance_floor(params: ApfParams) -> float:
    """Smallest clearance used in 1/ρ terms, so a touching robot gets a huge finite force."""
    return 1e-9 * params.rho0


def khatib_sums(position: Vec2, obstacles: ObstacleArray, params: ApfParams) -> tuple[Vec2, float]:
    """Khatib's repulsive force and potential summed over obstacles (vectorised).

    Args:
        position: robot position (2,).
        obstacles: (N, 3) array of x, y, radius (see ``as_obstacles``).
        params: model parameters (η, ρ0, robot_radius are used).

    Returns:
        ``(F_kh, Φ)``: Σ of eq. 3 force vectors (2,) and Σ of eq. 2 potentials.
    """
    if obstacles.shape[0] == 0:
        return np.zeros(2), 0.0
    floor = clearance_floor(params)
    diff = position - obstacles[:, :2]                      # obstacle → robot
    dist = np.hypot(diff[:, 0], diff[:, 1])
    rho = dist - obstacles[:, 2]
    rho -= params.robot_radius                              # clearance between circles
    inv = 1.0 / np.maximum(rho, floor, out=rho)
    # 1/ρ − 1/ρ0 is negative exactly outside the influence distance: clip to zero there.
    excess = np.maximum(inv - 1.0 / params.rho0, 0.0)
    # |F|/dist turns diff into n·|F| without a second normalisation pass; η is applied last.
    inv *= inv
    inv *= excess
    inv /= np.maximum(dist, floor, out=dist)
    return (params.eta * (inv @ diff)), 0.5 * params.eta * float(excess @ excess)


def compute_forces(method: Method | str, position: Vec2, goal: Vec2, obstacles: ObstacleArray,
                   params: ApfParams) -> Forces:
    """Attractive, repulsive and total force of a model at one position (world frame).

    Args:
        method: force model (``Method`` or its name).
        position: robot position (2,).
        goal: goal position (2,).
        obstacles: (N, 3) x, y, radius (anything ``as_obstacles`` accepts).
        params: model parameters.

    Returns:
        The forces; ``total = attractive + repulsive``.
    """
    if not isinstance(method, Method):
        method = Method(method)
    p = position if type(position) is np.ndarray and position.dtype == np.float64 \
        else np.asarray(position, dtype=np.float64)
    obs = obstacles if (type(obstacles) is np.ndarray and obstacles.dtype == np.float64
                        and obstacles.ndim == 2 and obstacles.shape[1] == 3) \
        else as_obstacles(obstacles)
    # 2-vectors in Python floats: cheaper than numpy calls on arrays of two elements.
    tx, ty = float(goal[0]) - float(p[0]), float(goal[1]) - float(p[1])
    f_kh, phi = khatib_sums(p, obs, params)
    return _forces(method, f_kh, phi, (tx, ty), params)


def _combine(method: Method, f_kh: tuple[float, float], phi: float, to_goal: tuple[float, float],
             params: ApfParams) -> tuple[float, float]:
    """Turn the Khatib sums (F_kh, Φ) into a model's repulsive force; ``to_goal`` = g − p."""
    fx, fy = f_kh
    tx, ty = to_goal
    if phi == 0.0 and fx == 0.0 and fy == 0.0:
        return 0.0, 0.0
    d2 = tx * tx + ty * ty
    k2 = params.kappa * params.kappa
    if method is Method.KHATIB:
        rx, ry = fx, fy
    elif method is Method.KROGH:
        rx, ry = d2 * fx + 2.0 * phi * tx, d2 * fy + 2.0 * phi * ty
    elif method is Method.SFEIR:
        e = math.exp(-d2 / k2)
        c = phi * e * 2.0 / k2
        rx, ry = (1.0 - e) * fx + c * tx, (1.0 - e) * fy + c * ty
    else:  # SUN_GAUSS, SUN, ROBUST share eq. 8
        gauss = 1.0 - math.exp(-d2 / k2)
        rx, ry = gauss * fx, gauss * fy
    if method is Method.SUN or (params.component_scaling and method in _SCALABLE):
        rx, ry = rx * (1.0 + params.alpha), ry * (1.0 + params.beta)
    return rx, ry


def _forces(method: Method, f_kh: Vec2, phi: float, to_goal: tuple[float, float],
            params: ApfParams) -> Forces:
    rx, ry = _combine(method, (float(f_kh[0]), float(f_kh[1])), phi, to_goal, params)
    ax, ay = params.xi * to_goal[0], params.xi * to_goal[1]
    return Forces(attractive=np.array((ax, ay)), repulsive=np.array((rx, ry)),
                  total=np.array((ax + rx, ay + ry)))


def compute_forces_loop(method: Method | str, position: Vec2, goal: Vec2,
                        obstacles: ObstacleArray, params: ApfParams) -> Forces:
    """Reference implementation: the same models with a plain per-obstacle Python loop.

    Used by the tests (vectorised == loop) and by ``bench --micro`` (speed-up of numpy). The loop
    is the fast kind of pure Python (``tolist()`` then ``math``); ``compute_forces_rows`` is the
    direct port that iterates over the numpy rows.
    """
    method = Method(method)
    px, py = float(position[0]), float(position[1])
    gx, gy = float(goal[0]), float(goal[1])
    fx = fy = phi = 0.0
    floor = clearance_floor(params)
    for ox, oy, radius in np.asarray(obstacles, dtype=np.float64).tolist():
        dx, dy = px - ox, py - oy
        dist = math.hypot(dx, dy)
        rho = dist - radius - params.robot_radius
        if rho >= params.rho0:
            continue
        inv = 1.0 / max(rho, floor)
        excess = inv - 1.0 / params.rho0
        mag = params.eta * excess * inv * inv
        if dist > 0.0:
            fx += mag * dx / dist
            fy += mag * dy / dist
        phi += 0.5 * params.eta * excess * excess
    return _forces(method, np.array([fx, fy]), phi, (gx - px, gy - py), params)


def compute_forces_rows(method: Method | str, position: Vec2, goal: Vec2,
                        obstacles: ObstacleArray, params: ApfParams) -> Forces:
    """Reference implementation iterating over numpy rows (a direct MATLAB-style port).

    Same results as ``compute_forces``; slower than ``compute_forces_loop`` because every
    arithmetic operation is on numpy scalars. Only for ``bench --micro``.
    """
    method = Method(method)
    p = np.asarray(position, dtype=np.float64)
    f_kh = np.zeros(2)
    phi = 0.0
    floor = clearance_floor(params)
    for row in np.asarray(obstacles, dtype=np.float64):
        diff = p - row[:2]
        dist = np.linalg.norm(diff)
        rho = dist - row[2] - params.robot_radius
        if rho >= params.rho0:
            continue
        inv = 1.0 / max(rho, floor)
        excess = inv - 1.0 / params.rho0
        if dist > 0.0:
            f_kh = f_kh + params.eta * excess * inv * inv * diff / dist
        phi += 0.5 * params.eta * excess * excess
    to_goal = np.asarray(goal, dtype=np.float64) - p
    return _forces(method, f_kh, float(phi), (float(to_goal[0]), float(to_goal[1])), params)
