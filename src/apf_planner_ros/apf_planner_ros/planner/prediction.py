"""Where moving obstacles will be: the geometry the navigator and the safety filter look ahead with.

Pure numpy. An obstacle is a circle ``(x, y, r)`` in odom with a velocity ``(vx, vy)`` from its
track (zero when static: then every function here returns it unchanged). Over a horizon ``T`` it
sweeps a capsule: the segment from ``o`` to ``o + u·T``, widened by ``r``.

* :func:`nearest_on_path` — for the safety filter: each obstacle moved to the point of its swept
  segment nearest to the robot. Keeping the approach to that point stoppable keeps the robot out
  of everything the obstacle occupies over the horizon (the filter's stopping horizon
  ``safety_reaction_s + max_speed_mps / max_accel_mps2``), so the robot yields to an obstacle
  that will cross its path instead of braking only once it is there.
* :func:`sweep_cover` — for the navigator (a planner of circles): each moving obstacle as the
  smallest circle that contains its capsule over ``prediction_horizon_s`` (centre ``o + u·T/2``,
  radius ``r + |u|·T/2``), so the plan goes round where it is moving to (behind a crossing
  obstacle, aside of an oncoming one). The horizon is shortened per obstacle so the circle never
  swallows the robot or the goal (the plan must start and end in free space).
* :func:`keep_right` — for the navigator: a moving obstacle on the robot's way widened on the
  robot's left, so the robot passes it on its right instead of letting noise choose a side.
* :func:`time_to_collision` — when the robot's circle first touches each obstacle if both keep
  their velocities (reported in the status detail).
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

_MIN_SPEED_MPS = 1e-6   # slower counts as static


def nearest_on_path(obstacles: npt.NDArray[np.float64], velocities: npt.NDArray[np.float64],
                    point: npt.NDArray[np.float64], horizon_s: float
                    ) -> npt.NDArray[np.float64]:
    """Each obstacle moved to the point of its path over ``[0, horizon_s]`` nearest ``point``.

    Args:
        obstacles: (N, 3) x, y, radius [m].
        velocities: (N, 2) [m/s].
        point: (2,) the robot's position [m].
        horizon_s: how far ahead [s].

    Returns:
        (N, 3) x, y, radius: static obstacles unchanged.
    """
    if obstacles.shape[0] == 0 or horizon_s <= 0.0:
        return obstacles
    seg = velocities * horizon_s
    len2 = np.einsum('ij,ij->i', seg, seg)
    moving = len2 > (_MIN_SPEED_MPS * horizon_s) ** 2
    if not moving.any():
        return obstacles
    rel = point[None, :] - obstacles[:, :2]
    s = np.where(moving, np.einsum('ij,ij->i', rel, seg) / np.maximum(len2, 1e-300), 0.0)
    s = np.clip(s, 0.0, 1.0)
    out = obstacles.copy()
    out[:, :2] = obstacles[:, :2] + s[:, None] * seg
    return out


def sweep_cover(obstacles: npt.NDArray[np.float64], velocities: npt.NDArray[np.float64],
                horizon_s: float, *, keep_clear: npt.NDArray[np.float64], clear_m: float,
                steps: int = 4) -> npt.NDArray[np.float64]:
    """Each moving obstacle as one circle containing it over ``[0, T_i]``, ``T_i ≤ horizon_s``.

    ``T_i`` is the longest of ``horizon_s · k / steps`` (k = steps … 0) whose circle keeps every
    point of ``keep_clear`` more than ``clear_m`` outside it (``T_i = 0``: the obstacle as it is
    now). Static obstacles are unchanged.

    Args:
        obstacles: (N, 3) x, y, radius [m].
        velocities: (N, 2) [m/s].
        horizon_s: the longest look-ahead [s].
        keep_clear: (K, 2) points that must stay outside every circle (robot, goal) [m].
        clear_m: by at least this much (e.g. the robot's radius plus a margin) [m].
        steps: horizon resolution.
    """
    if obstacles.shape[0] == 0 or horizon_s <= 0.0:
        return obstacles
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    moving = speed > _MIN_SPEED_MPS
    if not moving.any():
        return obstacles
    out = obstacles.copy()
    chosen = np.zeros(len(obstacles), dtype=bool) | ~moving
    for k in range(steps, 0, -1):
        t = horizon_s * k / steps
        centre = obstacles[:, :2] + 0.5 * t * velocities
        radius = obstacles[:, 2] + 0.5 * t * speed
        d = np.hypot(centre[:, None, 0] - keep_clear[None, :, 0],
                     centre[:, None, 1] - keep_clear[None, :, 1])
        ok = (d - radius[:, None] > clear_m).all(axis=1) & ~chosen
        out[ok, :2] = centre[ok]
        out[ok, 2] = radius[ok]
        chosen |= ok
    return out


def keep_right(obstacles: npt.NDArray[np.float64], motion: npt.NDArray[np.float64],
               position: npt.NDArray[np.float64], goal: npt.NDArray[np.float64],
               widen_m: float, *, keep_clear: npt.NDArray[np.float64], clear_m: float
               ) -> npt.NDArray[np.float64]:
    """Moving obstacles on the robot's way widened on its left: the robot passes them on its right.

    An obstacle that moves on the robot's way (coming at it, or going ahead of it) leaves two
    ways round it of nearly the same length, and detection noise — and the velocity estimate of
    an obstacle seen at the edge of the view, which can even point the wrong way — picks one
    or the other from frame to frame: the robot turns to look one way, then the other, while the
    obstacle closes in. As road traffic and ships do, the robot keeps right: each moving
    obstacle within 60° of the robot's way to the goal is grown by ``widen_m`` and moved
    ``widen_m`` to the left (seen from the robot), so its right-hand edge stays where it was and
    only the way round its left gets longer. Not an obstacle crossing towards the robot's right
    (passing it on the right would be passing in front of it: the swept circle of
    :func:`sweep_cover` already sends the robot behind it). It only ever covers more floor; a
    circle that would then come within ``clear_m`` of a ``keep_clear`` point stays as it was.

    Args:
        obstacles: (N, 3) x, y, radius [m] (e.g. the output of :func:`sweep_cover`).
        motion: (N, 3) moving (1/0), vx, vy [m/s] (``WorldModel.motion_estimates``).
        position: (2,) the robot's position [m].
        goal: (2,) where it is going [m].
        widen_m: how much [m]; 0 leaves every obstacle unchanged.
        keep_clear: (K, 2) points that must stay outside every circle (robot, goal) [m].
        clear_m: by at least this much [m].
    """
    if obstacles.shape[0] == 0 or widen_m <= 0.0 or not motion[:, 0].any():
        return obstacles
    way = goal - position
    n = float(np.hypot(way[0], way[1]))
    if n <= 1e-9:
        return obstacles
    hx, hy = way[0] / n, way[1] / n
    rel = obstacles[:, :2] - position[None, :]
    dist = np.hypot(rel[:, 0], rel[:, 1])
    ahead = (rel[:, 0] * hx + rel[:, 1] * hy) > 0.5 * dist
    speed = np.hypot(motion[:, 1], motion[:, 2])
    to_right = (motion[:, 1] * hy - motion[:, 2] * hx) > 0.87 * speed  # v · (right of the way)
    chosen = (motion[:, 0] > 0.0) & ahead & ~(to_right & (speed > _MIN_SPEED_MPS)) & (dist > 1e-9)
    if not chosen.any():
        return obstacles
    # Left of the line of sight robot → obstacle.
    left = np.column_stack([-rel[:, 1], rel[:, 0]]) / np.maximum(dist, 1e-300)[:, None]
    out = obstacles.copy()
    centre = obstacles[:, :2] + widen_m * left
    radius = obstacles[:, 2] + widen_m
    d = np.hypot(centre[:, None, 0] - keep_clear[None, :, 0],
                 centre[:, None, 1] - keep_clear[None, :, 1])
    ok = chosen & (d - radius[:, None] > clear_m).all(axis=1)
    out[ok, :2] = centre[ok]
    out[ok, 2] = radius[ok]
    return out


def time_to_collision(position: npt.NDArray[np.float64], velocity: npt.NDArray[np.float64],
                      obstacles: npt.NDArray[np.float64], velocities: npt.NDArray[np.float64],
                      robot_radius_m: float) -> npt.NDArray[np.float64]:
    """Time [s] until the robot's circle touches each obstacle at constant velocities.

    0 when already touching, ``inf`` when they never meet.
    """
    if obstacles.shape[0] == 0:
        return np.zeros(0)
    rel = position[None, :] - obstacles[:, :2]
    vrel = velocity[None, :] - velocities
    reach = obstacles[:, 2] + robot_radius_m
    a = np.einsum('ij,ij->i', vrel, vrel)
    b = 2.0 * np.einsum('ij,ij->i', rel, vrel)
    c = np.einsum('ij,ij->i', rel, rel) - reach * reach
    disc = b * b - 4.0 * a * c
    with np.errstate(divide='ignore', invalid='ignore'):
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
    ttc = np.where((disc >= 0.0) & (a > 1e-12) & (t >= 0.0), t, np.inf)
    return np.where(c <= 0.0, 0.0, ttc)
