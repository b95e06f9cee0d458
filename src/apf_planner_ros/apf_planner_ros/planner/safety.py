"""Method-independent safety filter: the last word on every command the planner publishes.

Whatever the force model asks for, the command never drives the robot's footprint closer than
``safety_margin_m`` to a tracked obstacle (in view or remembered out of view):

* **Footprint.** The circle of ``robot_radius_m`` around base_link. The default 0.245 m covers
  the 0.32 × 0.36 m body (half-diagonal 0.241 m), so a rotation in place never sweeps the body
  outside the circle: rotation is collision-free by construction, and only translation has to
  be limited.
* **Translation.** For every obstacle the approach speed (velocity component towards it) is
  capped so that the robot, reacting after ``safety_reaction_s`` and braking at
  ``max_accel_mps2``, stops ``safety_margin_m`` before touching:
  ``v·τ + v²/(2a) ≤ clearance − margin``. At or inside the margin no approach is allowed at all;
  moving away or sliding past stays allowed. A holonomic command keeps its sliding component
  (nearest allowed velocity); a differential one is scaled along its heading.
* **Moving obstacles (look-ahead).** With the tracks' velocities, each obstacle counts at the
  point of its path over the stopping horizon (``safety_reaction_s + max_speed_mps /
  max_accel_mps2``) nearest to the robot (:func:`~apf_planner_ros.planner.prediction.
  nearest_on_path`): the robot never drives into the place an obstacle is moving to, and waits
  for one that will cross its path. The clearance reported stays the one to where it is now.
* **Rotation while braking.** On a mecanum base with per-wheel acceleration ramps, a change of
  yaw rate uses the same wheel acceleration as braking: with opposite wheel pairs ramping in
  opposite directions the translation does not slow down at all until the yaw rate has settled
  (seen in the launched simulation: the robot coasted at 0.11 m/s for 0.5 s into an obstacle
  while its commands were already reversing). So while the filter is limiting the approach to
  an obstacle and the robot is still moving towards it (measured from odometry or commanded
  last tick), the yaw rate is held at its previous value: every wheel's ramp goes to braking.

Obstacle positions from the camera are a few centimetres off; ``safety_margin_m`` must cover
that error (the default 0.05 m does, measured: tracked obstacle 1–2 cm off near the camera's
minimum range).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D, Twist2D

from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.prediction import nearest_on_path, time_to_collision

# Approach speed below which the robot counts as no longer closing in [m/s].
_CLOSING_MPS = 0.02


@dataclass(frozen=True)
class SafetyResult:
    """The filtered command and why it differs from the input.

    Attributes:
        command: the safe command (base_link).
        limited: the translation was reduced to keep the margin.
        rotation_held: the yaw rate was held at the previous command's (braking first).
        min_clearance_m: smallest footprint-to-obstacle clearance now [m] (inf without obstacles).
    """

    command: Twist2D
    limited: bool
    rotation_held: bool
    min_clearance_m: float


def allowed_approach_mps(room_m: npt.NDArray[np.float64], reaction_s: float,
                         decel_mps2: float) -> npt.NDArray[np.float64]:
    """Largest approach speed that can still stop within ``room_m`` [m/s].

    Solves ``v·τ + v²/(2a) = room`` for v (0 when ``room ≤ 0``).
    """
    room = np.maximum(room_m, 0.0)
    a, tau = decel_mps2, max(reaction_s, 0.0)
    return a * (np.sqrt(tau * tau + 2.0 * room / a) - tau)


def safety_filter(cmd: Twist2D, pose: Pose2D, obstacles: npt.NDArray[np.float64],
                  params: PlannerParams, *, previous: Twist2D,
                  velocity_odom: tuple[float, float],
                  walls: npt.NDArray[np.float64] | None = None,
                  velocities: npt.NDArray[np.float64] | None = None) -> SafetyResult:
    """Limit ``cmd`` so the footprint keeps ``safety_margin_m`` to every obstacle.

    Args:
        cmd: the command the planner wants to publish (base_link).
        pose: robot pose in odom.
        obstacles: (N, 3) x, y, radius in odom [m], every tracked obstacle.
        params: planner parameters.
        previous: the command published last tick (base_link).
        velocity_odom: the robot's measured velocity in odom (from odometry) [m/s].
        walls: (K, 3) boundary half-planes ``(nx, ny, d)``, inward unit normal, inside where
            ``n·p − d > 0`` (``planner.boundary``, issue 12); treated like obstacles.
        velocities: (N, 2) the obstacles' velocities in odom [m/s] (issue 17), rows as
            ``obstacles``; each then counts where its path over the stopping horizon comes
            nearest to the robot. None: all static.
    """
    has_walls = walls is not None and walls.shape[0] > 0
    if obstacles.shape[0] == 0 and not has_walls:
        return SafetyResult(cmd, False, False, math.inf)
    p = params
    here = np.array([pose.x, pose.y])
    now_obstacles = obstacles
    now_clearance = np.hypot(*(here - obstacles[:, :2]).T) - obstacles[:, 2] - p.robot_radius_m
    if velocities is not None and obstacles.shape[0]:
        obstacles = nearest_on_path(obstacles, velocities, here, stopping_horizon_s(p))
    diff = here - obstacles[:, :2]          # obstacle → robot
    dist = np.hypot(diff[:, 0], diff[:, 1])
    clearance = dist - obstacles[:, 2] - p.robot_radius_m
    n = diff / np.maximum(dist, 1e-9)[:, None]
    if has_walls:
        assert walls is not None
        clearance = np.concatenate([clearance, walls[:, 0] * pose.x + walls[:, 1] * pose.y
                                    - walls[:, 2] - p.robot_radius_m])
        n = np.vstack([n, walls[:, :2]])
    # Reported: where the obstacles are now (and the walls), not where they may be.
    min_clearance = float(min(now_clearance.min(initial=math.inf),
                              clearance[len(now_clearance):].min(initial=math.inf)))
    allowed = allowed_approach_mps(clearance - p.safety_margin_m, p.safety_reaction_s,
                                   p.max_accel_mps2)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)

    def to_odom(t: Twist2D) -> npt.NDArray[np.float64]:
        return np.array([c * t.vx - s * t.vy, s * t.vx + c * t.vy])

    v = to_odom(cmd)
    approach = -(n @ v)
    limited = bool(np.any(approach > allowed + 1e-12))
    vx, vy = cmd.vx, cmd.vy
    if limited:
        if p.drive_mode == 'differential':
            # Only along the heading: scale the speed down.
            ratio = np.where(approach > allowed, allowed / np.maximum(approach, 1e-12), 1.0)
            k = float(np.clip(ratio.min(), 0.0, 1.0))
            vx, vy = cmd.vx * k, cmd.vy * k
        else:
            # Nearest allowed velocity (keep the sliding part): cyclic projection onto the
            # half-planes -n_i·v ≤ allowed_i, then scale towards 0 (always allowed) if needed.
            for _ in range(5):
                excess = -(n @ v) - allowed
                i = int(np.argmax(excess))
                if excess[i] <= 1e-12:
                    break
                v = v + excess[i] * n[i]
            approach = -(n @ v)
            over = approach > allowed + 1e-12
            if np.any(over):
                k = float(np.min(allowed[over] / np.maximum(approach[over], 1e-12)))
                v = v * min(max(k, 0.0), 1.0)
            vx, vy = c * float(v[0]) + s * float(v[1]), -s * float(v[0]) + c * float(v[1])
    evading = False
    if velocities is not None and bool(np.any(velocities != 0.0)):
        out_v = np.array([c * vx - s * vy, s * vx + c * vy])
        best = _evade(here, out_v, (now_obstacles, velocities), (n, allowed), p=p,
                      heading=(c, s))
        if best is not None:
            evading = True
            limited = True
            bx, by = float(best[0]), float(best[1])
            vx, vy = c * bx + s * by, -s * bx + c * by
    wz = cmd.wz
    # Hold the yaw rate while still closing in on an obstacle inside the braking band whose
    # approach had to be (or still is over) the limit: braking gets every wheel's ramp.
    closing = np.maximum(-(n @ np.asarray(velocity_odom, dtype=np.float64)),
                         -(n @ to_odom(previous)))
    near = clearance - p.safety_margin_m < _braking_band_m(p)
    rotation_held = False
    if not evading and (limited or bool(np.any(closing > allowed))) and \
            bool(np.any(near & (closing > _CLOSING_MPS))):
        wz = previous.wz
        rotation_held = wz != cmd.wz
    out = Twist2D(vx, vy, wz)
    return SafetyResult(out, limited, rotation_held, min_clearance)


def _braking_band_m(p: PlannerParams) -> float:
    """Room the robot needs to stop from full speed: reaction plus braking distance [m]."""
    v = p.max_speed_mps
    return v * p.safety_reaction_s + v * v / (2.0 * p.max_accel_mps2)


def stopping_horizon_s(p: PlannerParams) -> float:
    """Time the robot needs to stop from full speed: reaction plus braking [s]."""
    return p.safety_reaction_s + p.max_speed_mps / p.max_accel_mps2


_EVADE_DIRECTIONS = 16


def _evade(here: npt.NDArray[np.float64], v: npt.NDArray[np.float64],
           movers: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]],
           limits: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], *, p: PlannerParams,
           heading: tuple[float, float]) -> npt.NDArray[np.float64] | None:
    """Escape or stop when a moving obstacle would reach the robot before it could stop.

    With both velocities held, the time to collision ``ttc`` of the filtered velocity ``v``
    (odom) with a moving obstacle is compared with the time the robot needs to come to rest from
    ``v`` (``safety_reaction_s + |v| / max_accel_mps2``). When it is shorter, the velocity is
    replaced: by the candidate (full speed in one of 16 directions — along ±heading only for a
    differential base — that keeps every half-plane ``−n·u ≤ allowed``) whose time to collision
    exceeds its own time to rest by the most, or by zero when no candidate escapes: a robot that
    cannot avoid the contact is at rest when it comes (passive safety). None: ``v`` is fine.
    """
    obstacles, velocities = movers
    n, allowed = limits
    moving = np.any(velocities != 0.0, axis=1)
    obs, vel = obstacles[moving], velocities[moving]
    reach = p.robot_radius_m + 0.5 * p.safety_margin_m

    def spare(u: npt.NDArray[np.float64]) -> float:
        ttc = time_to_collision(here, u, obs, vel, reach)
        need = p.safety_reaction_s + math.hypot(u[0], u[1]) / p.max_accel_mps2
        return float(ttc.min(initial=math.inf)) - need

    if spare(v) >= 0.0:
        return None
    c, s = heading
    if p.drive_mode == 'differential':
        dirs = np.array([[c, s], [-c, -s]])
    else:
        ang = np.linspace(-math.pi, math.pi, _EVADE_DIRECTIONS, endpoint=False)
        dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    best, best_spare = np.zeros(2), spare(np.zeros(2))
    for d in dirs:
        u = p.max_speed_mps * d
        if np.any(-(n @ u) > allowed + 1e-9):
            continue
        sp = spare(u)
        if sp > max(best_spare, 0.0):
            best, best_spare = u, sp
    return best
