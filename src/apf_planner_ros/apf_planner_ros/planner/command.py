"""Force direction → velocity command in base_link, with speed, acceleration and yaw-rate limits.

Two drive modes:

* ``holonomic`` (mecanum): the translation follows the force direction exactly (vx, vy in
  base_link), and an independent heading controller turns the camera (about 60° wide) so it
  sees the direction of travel and, when both fit, the target (:func:`view_heading`). Moving
  outside the camera's view is slowed by ``blind_speed_factor``: the robot cannot see what it
  drives into there.
* ``differential``: the robot turns towards the force direction; the forward speed is scaled by
  cos(heading error) and is zero beyond ±90°, so it turns in place first.

Near the goal the speed ramps down linearly over ``slow_down_radius_m`` (with a floor of
``min_speed_mps``), and never exceeds √(2·a·d) so the acceleration limit can still stop it in time.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D, Twist2D, wrap_angle

from apf_planner_ros.planner.params import PlannerParams

ZERO = Twist2D()

# Beyond this heading error a differential base turns in place [rad] (also capped at half the
# camera's view, so it only drives where it can see).
DIFF_MAX_HEADING_ERROR_RAD = math.pi / 4
# Keep what must be in view this far inside the edge of the camera's view [rad].
VIEW_MARGIN_RAD = 0.08
# Travel more than this far from the bearing of the target counts as backing away from it [rad].
RETREAT_RAD = math.radians(150.0)


def _clamp(v: float, lim: float) -> float:
    return max(-lim, min(lim, v))


def goal_speed(remaining_m: float, params: PlannerParams) -> float:
    """Speed allowed ``remaining_m`` before arrival [m/s]: ramp, floor and stopping distance."""
    p = params
    v = p.max_speed_mps
    if p.slow_down_radius_m > 0.0:
        v *= min(1.0, max(0.0, remaining_m) / p.slow_down_radius_m)
    v = min(v, math.sqrt(2.0 * p.max_accel_mps2 * max(0.0, remaining_m)))
    return max(v, min(p.min_speed_mps, p.max_speed_mps))


def desired_twist(direction: npt.NDArray[np.float64], pose: Pose2D,
                  target_xy: tuple[float, float], remaining_m: float,
                  params: PlannerParams) -> Twist2D:
    """Unlimited command that moves along ``direction`` (odom, any length) at the goal speed.

    Args:
        direction: desired direction of travel in odom (normalised here; zero → no translation).
        pose: robot pose in odom.
        target_xy: target position in odom (the holonomic heading controller faces it) [m].
        remaining_m: distance left before the arrival condition holds [m].
        params: planner parameters.
    """
    p = params
    n = math.hypot(float(direction[0]), float(direction[1]))
    speed = goal_speed(remaining_m, p) if n > 1e-12 else 0.0
    ux, uy = (float(direction[0]) / n, float(direction[1]) / n) if n > 1e-12 else (0.0, 0.0)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    bx, by = c * ux + s * uy, -s * ux + c * uy  # direction in base_link
    if p.drive_mode == 'differential':
        if speed == 0.0:
            return ZERO
        err = math.atan2(by, bx)
        wz = _clamp(p.heading_gain * err, p.max_angular_radps)
        # The base can only drive along its heading: the part of that motion off the wanted
        # direction grows with sin(err) and may point at an obstacle the navigator is avoiding,
        # so the speed falls with cos²(err) and is zero beyond ±max_heading_error.
        limit = min(DIFF_MAX_HEADING_ERROR_RAD, 0.5 * p.camera_fov_rad)
        v = speed * math.cos(err) ** 2 if abs(err) < limit else 0.0
        return Twist2D(v, 0.0, wz)
    # Holonomic: translation along the force; heading so the camera sees both where the robot
    # goes and the target, and where it goes first when both do not fit in the view.
    tx, ty = target_xy
    travel = math.atan2(uy, ux) if speed > 0.0 else None
    target = math.atan2(ty - pose.y, tx - pose.x) if math.hypot(tx - pose.x, ty - pose.y) > 1e-3 \
        else None
    heading = view_heading(travel, target, p)
    err = wrap_angle(heading - pose.yaw) if heading is not None else 0.0
    wz = _clamp(p.heading_gain * err, p.max_angular_radps)
    if speed > 0.0 and abs(math.atan2(by, bx)) > 0.5 * p.camera_fov_rad:
        speed *= p.blind_speed_factor
    return Twist2D(speed * bx, speed * by, wz)


def view_heading(travel: float | None, target: float | None, params: PlannerParams
                 ) -> float | None:
    """Heading [rad, odom] for a holonomic robot with a narrow forward camera.

    The direction of travel comes first: it stays within ``travel_view_offset_rad`` of the
    camera axis, so the corridor the robot's body sweeps is in view (obstacles are only seen
    ahead; an unseen one beside the robot is what it would hit). Within that, the heading turns
    just enough towards the target to keep it inside the view (less a margin); a target that
    does not fit is held in the world model meanwhile. Without travel the robot faces the
    target.
    """
    if travel is None:
        return target
    if target is None:
        return travel
    half = max(0.0, 0.5 * params.camera_fov_rad - VIEW_MARGIN_RAD)
    diff = wrap_angle(target - travel)
    if abs(diff) > RETREAT_RAD:
        # Backing away from the target (a repulsion stronger than the attraction, a back-out):
        # keep facing it. Turning round to face such a travel spins the robot at every reversal
        # of an oscillation, and the side it turns to is the sign of a force component that is
        # ±0 on a symmetric line (the launched sun trap then escaped sideways now and then).
        # The floor behind is still checked by look-before-move.
        return target
    turn = min(max(0.0, abs(diff) - half), params.travel_view_offset_rad)
    return wrap_angle(travel + math.copysign(turn, diff))


def limit_twist(desired: Twist2D, previous: Twist2D, dt_s: float,
                params: PlannerParams) -> Twist2D:
    """Apply the speed, acceleration and yaw-rate limits relative to the previous command.

    The translational acceleration is limited on the velocity vector (the direction of the change
    is kept), so a mecanum robot does not swerve while it accelerates.
    """
    p = params
    vx, vy = desired.vx, desired.vy
    v = math.hypot(vx, vy)
    if v > p.max_speed_mps:
        vx, vy = vx * p.max_speed_mps / v, vy * p.max_speed_mps / v
    dt = max(0.0, dt_s)
    dvx, dvy = vx - previous.vx, vy - previous.vy
    dv = math.hypot(dvx, dvy)
    dv_max = p.max_accel_mps2 * dt
    if dv > dv_max:
        vx, vy = previous.vx + dvx * dv_max / dv, previous.vy + dvy * dv_max / dv
    wz = _clamp(desired.wz, p.max_angular_radps)
    dw_max = p.max_angular_accel_radps2 * dt
    wz = previous.wz + _clamp(wz - previous.wz, dw_max)
    return Twist2D(vx, vy, wz)


def braking_guard(cmd: Twist2D, pose: Pose2D, obstacles: npt.NDArray[np.float64],
                params: PlannerParams) -> Twist2D:
    """Braking guard: never approach an obstacle faster than the robot can stop.

    The second of the three obstacle layers (``docs/planner_node.md``, *Obstacle layers*):
    after the navigator's own clearance projection (robust only) and before the
    method-independent :func:`apf_planner_ros.planner.safety.safety_filter`, which has the last
    word.

    For each obstacle the approach speed (velocity component towards it) is capped at
    √(2·a·(clearance − guard_margin_m)), so with ``max_accel_mps2`` of braking the robot stops
    ``guard_margin_m`` before touching. Holonomic: only the excess approach component is removed
    (it may still slide past); differential: the forward speed is scaled (it can only drive along
    its heading). Rotation is untouched (the robot is a circle).

    Args:
        cmd: command in base_link.
        pose: robot pose in odom.
        obstacles: (N, 3) x, y, radius in odom [m].
        params: planner parameters.
    """
    if obstacles.shape[0] == 0 or (cmd.vx == 0.0 and cmd.vy == 0.0):
        return cmd
    p = params
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    v = np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy])  # odom
    diff = np.array([pose.x, pose.y]) - obstacles[:, :2]  # obstacle → robot
    dist = np.hypot(diff[:, 0], diff[:, 1])
    clearance = dist - obstacles[:, 2] - p.robot_radius_m
    n = diff / np.maximum(dist, 1e-9)[:, None]
    allowed = np.sqrt(2.0 * p.max_accel_mps2 * np.maximum(clearance - p.guard_margin_m, 0.0))
    approach = -(n @ v)
    excess = approach - allowed
    if not np.any(excess > 0.0):
        return cmd
    if p.drive_mode == 'differential':
        ratio = np.where(excess > 0.0, allowed / np.maximum(approach, 1e-12), 1.0)
        k = float(np.clip(ratio.min(), 0.0, 1.0))
        return Twist2D(cmd.vx * k, cmd.vy * k, cmd.wz)
    for _ in range(3):  # a few passes: removing one approach can add to another
        approach = -(n @ v)
        excess = approach - allowed
        i = int(np.argmax(excess))
        if excess[i] <= 1e-12:
            break
        v = v + excess[i] * n[i]
    if np.any(-(n @ v) - allowed > 1e-9):
        v = np.zeros(2)  # boxed in: stop
    return Twist2D(c * v[0] + s * v[1], -s * v[0] + c * v[1], cmd.wz)
