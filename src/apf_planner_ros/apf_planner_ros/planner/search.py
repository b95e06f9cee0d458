"""Turning in place to see: the search for a target, and the look before a move into unseen floor.

Both only rotate. Rotation is free while ``robot_radius_m`` covers the body (the circle of
0.245 m contains the 0.32 × 0.36 m rectangle, half-diagonal 0.241 m), so neither needs the
safety filter's translation limits; the yaw rate and yaw acceleration limits still apply.

* :class:`Search`: no target known (start, or lost with ``search_on_target_lost``) → turn at
  ``search_turn_rate_radps`` (towards where the target was last, else counter-clockwise),
  counting the yaw actually turned from odometry. After ``search_max_angle_rad`` it gives up:
  ``searched 360°: no target in view``, one zero command, and waits — a target that appears
  later (the camera keeps running) starts the mission by itself.
* :func:`look_twist`: the next translation would sweep floor the camera has not observed →
  stand still and turn the camera towards it (its unknown cells, see
  :mod:`~apf_planner_ros.planner.seen_space`), then go on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D, Twist2D, wrap_angle

from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.seen_space import SeenSpace


class Search:
    """Bookkeeping of one search turn (angle turned so far, direction)."""

    def __init__(self) -> None:
        self.active = False
        self.turned_rad = 0.0
        self.exhausted = False
        self.direction = 1.0  # +1 counter-clockwise
        self._last_yaw: float | None = None
        self.started_s = math.nan

    def reset(self) -> None:
        """Forget the search (the target was found)."""
        self.active = False
        self.exhausted = False
        self.turned_rad = 0.0
        self._last_yaw = None

    def start(self, now_s: float, pose: Pose2D, towards: tuple[float, float] | None) -> None:
        """Begin a search at ``pose``; turn towards ``towards`` (odom) first, if given."""
        self.reset()
        self.active = True
        self.started_s = now_s
        self._last_yaw = pose.yaw
        if towards is not None:
            bearing = math.atan2(towards[1] - pose.y, towards[0] - pose.x)
            self.direction = 1.0 if wrap_angle(bearing - pose.yaw) >= 0.0 else -1.0
        else:
            self.direction = 1.0

    def update(self, pose: Pose2D, params: PlannerParams) -> Twist2D | None:
        """Advance with the new pose: the turn command, or None once the search gave up."""
        if self._last_yaw is not None:
            self.turned_rad += abs(wrap_angle(pose.yaw - self._last_yaw))
        self._last_yaw = pose.yaw
        if self.exhausted or self.turned_rad >= params.search_max_angle_rad:
            self.exhausted = True
            return None
        # Slow down over the last part so the search ends near its angle, not past it.
        left = params.search_max_angle_rad - self.turned_rad
        rate = min(params.search_turn_rate_radps, params.max_angular_radps,
                   max(0.15, params.heading_gain * left))
        return Twist2D(0.0, 0.0, self.direction * rate)

    def detail(self, params: PlannerParams) -> str:
        """Status text while searching or after giving up."""
        total = math.degrees(params.search_max_angle_rad)
        if self.exhausted:
            return f'searched {total:.0f}°: no target in view'
        return f'searching for the target: turned {math.degrees(self.turned_rad):.0f}° of ' \
               f'{total:.0f}°'


def look_twist(pose: Pose2D, where: tuple[float, float], params: PlannerParams) -> Twist2D:
    """Turn in place so the camera faces ``where`` (odom): no translation."""
    bearing = math.atan2(where[1] - pose.y, where[0] - pose.x)
    err = wrap_angle(bearing - pose.yaw)
    rate = min(params.max_angular_radps, max(params.search_turn_rate_radps, 0.3))
    wz = max(-rate, min(rate, params.heading_gain * err))
    if abs(wz) < 0.2 and abs(err) > 0.02:  # do not creep: the P term alone stalls near 0
        wz = math.copysign(0.2, err)
    return Twist2D(0.0, 0.0, wz)


# Floor beyond the stopping distance that must be observed before moving on [m]: far enough
# that it is still outside the camera's blind zone when the robot decides to look at it.
PREVIEW_M = 0.6
# ... and this much wider on each side than the swept footprint [m]: floor just beside the path
# comes into the lens's blind zone before the path reaches it.
PREVIEW_WIDEN_M = 0.15
# A look ends when the floor looked at is observed, or after facing it this long [s] / this
# closely [rad] (frames are ~70 ms apart and arrive ~60 ms late); floor faced and still not
# observed (in a shadow) is not looked at again for GIVE_UP_S [s].
FACE_HOLD_S = 0.35
FACE_TOLERANCE_RAD = 0.1
GIVE_UP_S = 10.0
GIVE_UP_MOVE_M = 0.1  # ... or until the robot has moved this far [m]
# Margins of the view the seen-space memory credits (the detector misses objects right at the
# edges of the image and of its range) [rad], [m].
VIEW_EDGE_RAD = 0.05
RANGE_EDGE_M = 0.03


# Directions a holonomic base tries to back away in, from straight away from the blind-zone
# floor to square to it [rad].
BACK_TURNS_RAD = (0.0, 0.5, -0.5, 1.0, -1.0, 0.5 * math.pi, -0.5 * math.pi)


def stopping_distance_m(speed_mps: float, params: PlannerParams) -> float:
    """Distance covered before standing still: reaction, braking, one cell of slack [m]."""
    return speed_mps * params.safety_reaction_s + speed_mps ** 2 / (2.0 * params.max_accel_mps2) \
        + params.seen_cell_m


def observable_range_m(params: PlannerParams) -> tuple[float, float]:
    """Distances from base_link at which turning in place brings floor into the credited view."""
    return (params.camera_x_m + params.camera_min_range_m + RANGE_EDGE_M + params.seen_cell_m,
            params.camera_x_m + params.camera_max_range_m - 0.1 - params.seen_cell_m)


@dataclass(frozen=True)
class LookResult:
    """What :class:`LookAhead` made of a command.

    Attributes:
        command: the command to send (translation removed while looking).
        looking: the robot stands and turns to observe the floor ahead.
        stuck: it has looked for ``LookAhead.TIMEOUT_S`` without the floor becoming observed.
        detail: why (empty when the command passed unchanged).
        backing: ``command`` translates away from floor in the lens's blind zone, over observed
            floor (the caller still shapes it and passes it through the safety filter).
    """

    command: Twist2D
    looking: bool = False
    stuck: bool = False
    detail: str = ''
    backing: bool = False   # the command backs away (translation) to bring floor into view


class LookAhead:
    """Look before moving: translate only through observed-free floor (see the module doc).

    *Hard check*: the footprint swept over the stopping distance at the commanded speed (or at
    half or a quarter of it) must lie on observed floor, else no translation at all. *Preview*:
    the floor :data:`PREVIEW_M` further on (and :data:`PREVIEW_WIDEN_M` wider) must be observed
    too, wherever the camera can still observe it by turning (beyond its blind zone, outside
    its current view): else the robot stands and turns until it faces the nearest such floor
    (held for :data:`FACE_HOLD_S`, so frames in flight arrive) — at start-up this is the
    look-around where the first move would leave the view. Floor it faced and still could not
    observe (a shadow) is not looked at again for :data:`GIVE_UP_S`.
    """

    TIMEOUT_S = 12.0
    # A look not called for longer than this was interrupted (a search, a yield, a stop): its
    # clock starts again when it resumes [s].
    GAP_S = 0.5
    # Backing away from blind-zone floor: at most this far per look [m], checked this far ahead
    # on observed floor at each step [m].
    BACK_MAX_M = 0.5
    BACK_STEP_M = 0.15
    BACK_SPEED_MPS = 0.1
    # A backing that has not moved the robot BACK_PROGRESS_M for BACK_STALL_S (the safety
    # filter holds it: an object on its way) ends, and is not begun again from there [m], [s].
    BACK_PROGRESS_M = 0.01
    BACK_STALL_S = 1.0
    BACK_STALL_PLACE_M = 0.05  # "from there": within this of where it stalled [m]
    # ... for this long [s]: what held it (a held walker) may have gone when the robot comes
    # back later (it was kept for the rest of the mission before 25 Dec).
    BACK_STALL_HOLD_S = 12.0

    def __init__(self) -> None:
        self._since: float | None = None
        self._since_xy: tuple[float, float] | None = None  # where the look began (odom)
        self._goal: tuple[float, float] | None = None  # floor being looked at (odom)
        self._facing_since: float | None = None
        # Floor faced and not observed: x, y, robot x, y when it gave up, until [s].
        self._given_up: list[tuple[float, float, float, float, float]] = []
        # Backing away in progress: where it began, the direction (odom unit vector), the
        # blind-zone cell it backs away from (odom).
        self._backing: tuple[tuple[float, float], tuple[float, float],
                             tuple[float, float]] | None = None
        self._last_s = -math.inf  # the last call of filter() [s]
        # The backing's last progress (t, x, y), and where and when one stalled (x, y; odom, s).
        self._back_progress: tuple[float, float, float] | None = None
        self._back_stalled: tuple[float, float, float] | None = None

    def reset(self) -> None:
        """Forget a look in progress."""
        self._since = None
        self._since_xy = None
        self._goal = None
        self._facing_since = None
        self._backing = None

    def filter(self, now_s: float, cmd: Twist2D, pose: Pose2D, seen: SeenSpace,
               params: PlannerParams, *, objects: npt.NDArray[np.float64] | None = None,
               direction: tuple[float, float] | None = None,
               walls: npt.NDArray[np.float64] | None = None,
               may_back: bool = True,
               guesses: npt.NDArray[np.float64] | None = None) -> LookResult:
        """The command, limited to observed floor.

        Args:
            now_s: time now [s].
            cmd: the command after the safety filter (base_link).
            pose: robot pose (odom).
            seen: the observed-floor memory.
            params: planner parameters.
            objects: tracked objects, (N, 3) x, y, radius in odom.
            direction: where the robot means to go (odom, the navigator's direction): the
                preview looks along it even while the command does not translate yet (a
                differential base turning towards it).
            walls: the boundary's walls (``Boundary.walls()``): no obstacle beyond them.
            may_back: whether floor observed earlier is still free to back onto, out of the
                camera's view (not while a mover's velocity is trusted: launched ``head_on``,
                three missions at once, backed at 0.1 m/s into the obstacle that had come to
                a stop behind it on floor observed free before it arrived;
                ``Controller._may_back``).
            guesses: (K, 3) circles (odom) where a mover lost from view may be now (its
                walk-on chain): a backing whose way, up to ``BACK_MAX_M``, comes within the
                safety margin of one it approaches is not begun or not carried on.
        """
        p = params
        if now_s - self._last_s > self.GAP_S:
            # Not called meanwhile (the planner searched for its target, yielded, or stopped):
            # what it looked at then is no look now. Its clock kept running: a look begun
            # before an 8 s search latched TRAPPED 4 s after it (closed loop, head_on walker
            # stopped in the blind zone).
            self.reset()
        self._last_s = now_s
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        vx, vy = c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy
        speed = math.hypot(vx, vy)
        if direction is not None and math.hypot(*direction) > 1e-9:
            n = math.hypot(*direction)
            ux, uy = direction[0] / n, direction[1] / n
        elif speed >= 1e-3:
            ux, uy = vx / speed, vy / speed
        else:
            ux = uy = 0.0
        if not p.look_before_move or (ux == 0.0 and uy == 0.0):
            self.reset()
            return LookResult(cmd)
        here = (pose.x, pose.y)
        if self._backing is not None and not may_back:
            self._backing = None
        if self._backing is not None:
            backing = self._keep_backing(now_s, pose, seen, p, objects=objects, walls=walls,
                                         guesses=guesses)
            if backing is not None:
                return backing
        rr = p.robot_radius_m
        scale: float | None = 1.0
        blocking = np.zeros((0, 2))
        if speed >= 1e-3:
            scale = None
            mx, my = vx / speed, vy / speed
            for k in (1.0, 0.5, 0.25):
                reach = stopping_distance_m(k * speed, p)
                end = (pose.x + mx * reach, pose.y + my * reach)
                blocking = seen.swept_unknown(now_s, here, end, rr, objects=objects,
                                              walls=walls)
                if not len(blocking):
                    scale = k
                    break
        where = self._continue_look(now_s, pose, seen, p)
        if where is None:
            reach = stopping_distance_m(max(speed, p.min_speed_mps), p) + PREVIEW_M
            unknown = seen.swept_unknown(now_s, here, (pose.x + ux * reach, pose.y + uy * reach),
                                         rr, objects=objects, widen_m=PREVIEW_WIDEN_M,
                                         walls=walls)
            # A give-up holds for this viewpoint only: from elsewhere the floor may show.
            self._given_up = [g for g in self._given_up if g[4] > now_s and
                              math.hypot(g[2] - pose.x, g[3] - pose.y) < GIVE_UP_MOVE_M]
            where = _look_point(unknown, pose, p, self._given_up)
            if where is not None:
                self._goal, self._facing_since = where, None
        if scale is not None and where is None:
            self._since = None
            if scale == 1.0:
                return LookResult(cmd)
            return LookResult(Twist2D(cmd.vx * scale, cmd.vy * scale, cmd.wz),
                              detail=f'slowed to {scale:.2f}: unobserved floor ahead')
        if self._since is None:
            self._since, self._since_xy = now_s, here
        if where is None and scale is None and may_back:
            back = self._back_away(now_s, pose, seen, p, blocking, objects=objects, walls=walls,
                                   guesses=guesses)
            if back is not None:
                return back
        if where is None:  # nothing the camera could observe by turning: face the travel
            where = (pose.x + ux, pose.y + uy)
        stuck = now_s - self._since > self.TIMEOUT_S
        bearing = math.degrees(math.atan2(where[1] - pose.y, where[0] - pose.x))
        return LookResult(look_twist(pose, where, p), looking=True, stuck=stuck,
                          detail=f'looking before moving: unobserved floor at bearing '
                                 f'{bearing:.0f}° (odom)')

    def _back_away(self, now_s: float, pose: Pose2D, seen: SeenSpace, p: PlannerParams,
                   blocking: npt.NDArray[np.float64], *,
                   objects: npt.NDArray[np.float64] | None,
                   walls: npt.NDArray[np.float64] | None,
                   guesses: npt.NDArray[np.float64] | None = None) -> LookResult | None:
        """Back away from unobserved floor in the lens's blind zone, over observed floor.

        The floor the next stopping distance needs is unobserved and turning cannot show it: it
        lies closer than the camera's nearest range (floor beside an obstacle, in its shadow
        from every earlier viewpoint, and now within ~0.6 m). Standing still, the robot would
        look for ``TIMEOUT_S`` and latch TRAPPED; stepping back brings it into range, and the
        look turns to it. At most :data:`BACK_MAX_M` per look, only over observed floor; None
        when that is not possible (the caller then faces the travel, as before).
        """
        if not len(blocking) or self._since_xy is None:
            return None
        if self._back_stalled is not None:
            sx, sy, st = self._back_stalled
            if now_s - st > self.BACK_STALL_HOLD_S:
                self._back_stalled = None
            elif math.dist((sx, sy), (pose.x, pose.y)) < self.BACK_STALL_PLACE_M:
                return None   # a backing stalled here lately: the look faces the travel
        here = np.array([pose.x, pose.y])
        lo, _ = observable_range_m(p)
        dist = np.hypot(*(blocking - here).T)
        if not np.all(dist < lo):
            return None   # some of it is observable: the look turns to it
        if math.dist(self._since_xy, (pose.x, pose.y)) >= self.BACK_MAX_M:
            return None
        cell = blocking[int(np.argmin(dist))]
        away = here - cell
        heading = np.array([math.cos(pose.yaw), math.sin(pose.yaw)])
        if p.drive_mode == 'differential':  # straight back (or on) along its heading only
            away = -heading if float(away @ heading) <= 0.0 else heading
        n = float(np.hypot(*away))
        if n < 1e-9:
            return None
        away /= n
        # A holonomic base may also back away aslant, up to square to the way straight away
        # (a lost walker's chain or an object straight behind: step off its line instead).
        turns = (0.0,) if p.drive_mode == 'differential' else BACK_TURNS_RAD
        for turn in turns:
            c, s = math.cos(turn), math.sin(turn)
            u = (float(c * away[0] - s * away[1]), float(s * away[0] + c * away[1]))
            if self._behind_free(now_s, pose, u, seen, p, objects=objects, walls=walls,
                                 guesses=guesses):
                away = np.array(u)
                break
        else:
            return None
        self._backing = ((pose.x, pose.y), (float(away[0]), float(away[1])),
                         (float(cell[0]), float(cell[1])))
        self._back_progress = (now_s, pose.x, pose.y)
        return self._backing_command(pose, p)

    def _backing_command(self, pose: Pose2D, p: PlannerParams) -> LookResult:
        """The command of the backing in progress (``_backing``)."""
        assert self._backing is not None
        _, (ax, ay), cell = self._backing
        v = min(self.BACK_SPEED_MPS, p.max_speed_mps)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        bx, by = c * ax + s * ay, -s * ax + c * ay
        bearing = math.degrees(math.atan2(cell[1] - pose.y, cell[0] - pose.x))
        return LookResult(Twist2D(v * bx, v * by, 0.0), looking=True, backing=True,
                          detail=f'backing up: unobserved floor at bearing {bearing:.0f}° '
                                 f'(odom) in the camera\'s blind zone')

    def _keep_backing(self, now_s: float, pose: Pose2D, seen: SeenSpace, p: PlannerParams, *,
                      objects: npt.NDArray[np.float64] | None,
                      walls: npt.NDArray[np.float64] | None,
                      guesses: npt.NDArray[np.float64] | None = None) -> LookResult | None:
        """Go on backing away once begun, until the floor is in range (None: it is over).

        Decided afresh every tick, one tick of backing was undone by the next tick's creep
        forward (slowed, towards the same blind-zone floor), and the robot stood there for
        the rest of its mission (closed loop, perception scene 86). The backing ends when the
        floor has come into the camera's range (the look then turns to it), after
        ``BACK_MAX_M``, when the floor behind is no longer observed free (or a lost mover's
        chain lies on its way), or when it has stalled for ``BACK_STALL_S`` — then it is not
        begun again from the same place.
        """
        assert self._backing is not None
        start, (ax, ay), cell = self._backing
        lo, _ = observable_range_m(p)
        done = math.dist(cell, (pose.x, pose.y)) >= lo or \
            math.dist(start, (pose.x, pose.y)) >= self.BACK_MAX_M
        if done or not self._behind_free(now_s, pose, (ax, ay), seen, p, objects=objects,
                                         walls=walls, guesses=guesses):
            self._backing = None
            return None
        t0, x0, y0 = self._back_progress or (now_s, pose.x, pose.y)
        if math.dist((x0, y0), (pose.x, pose.y)) >= self.BACK_PROGRESS_M:
            self._back_progress = (now_s, pose.x, pose.y)
        elif now_s - t0 > self.BACK_STALL_S:
            # Held by the safety filter (a held walker's circle on its way, closed loop): it
            # stood "backing up" at 0 m/s until the end of the mission.
            self._backing, self._back_stalled = None, (pose.x, pose.y, now_s)
            return None
        return self._backing_command(pose, p)

    def _behind_free(self, now_s: float, pose: Pose2D, away: tuple[float, float],
                     seen: SeenSpace, p: PlannerParams, *,
                     objects: npt.NDArray[np.float64] | None,
                     walls: npt.NDArray[np.float64] | None,
                     guesses: npt.NDArray[np.float64] | None = None) -> bool:
        """Whether the floor the next ``BACK_STEP_M`` along ``away`` (odom) comes to is observed.

        Cells the robot moves away from (behind it, on the side of the floor it backs away
        from) do not count: the sweep's reach around its start included the very cell it
        backs away from once the robot stood within 0.37 m of it.
        """
        here = np.array([pose.x, pose.y])
        end = (pose.x + away[0] * self.BACK_STEP_M, pose.y + away[1] * self.BACK_STEP_M)
        if objects is not None and len(objects):
            # Not to within the safety margin of a tracked object it approaches: the safety
            # filter would hold it there (closed loop: a held walker's circle).
            gap = np.hypot(objects[:, 0] - end[0], objects[:, 1] - end[1]) - objects[:, 2] \
                - p.robot_radius_m
            nearer = (objects[:, :2] - here) @ np.array(away) > 0.0
            if bool(np.any(nearer & (gap < p.safety_margin_m))):
                return False
        if guesses is not None and len(guesses):
            # Nor along the rest of the way towards where a lost mover may be now.
            u = np.array(away)
            rel = guesses[:, :2] - here
            along = np.clip(rel @ u, 0.0, self.BACK_MAX_M)
            off = np.hypot(*(rel - along[:, None] * u).T) - guesses[:, 2] - p.robot_radius_m
            if bool(np.any((rel @ u > 0.0) & (off < p.safety_margin_m))):
                return False
        cells = seen.swept_unknown(now_s, (pose.x, pose.y), end, p.robot_radius_m,
                                   objects=objects, walls=walls)
        return not len(cells) or not bool(np.any((cells - here) @ np.array(away) > 0.0))

    def _continue_look(self, now_s: float, pose: Pose2D, seen: SeenSpace,
                       p: PlannerParams) -> tuple[float, float] | None:
        """The floor being looked at, until it is observed or was faced for FACE_HOLD_S."""
        goal = self._goal
        if goal is None:
            return None
        if not len(seen.swept_unknown(now_s, goal, goal, -seen.object_radius_m)):
            self._goal = None  # observed
            return None
        err = abs(wrap_angle(math.atan2(goal[1] - pose.y, goal[0] - pose.x) - pose.yaw))
        if err < FACE_TOLERANCE_RAD:
            if self._facing_since is None:
                self._facing_since = now_s
            elif now_s - self._facing_since > FACE_HOLD_S:
                self._given_up.append((goal[0], goal[1], pose.x, pose.y, now_s + GIVE_UP_S))
                self._goal = None
                return None
        return goal


def _look_point(unknown: npt.NDArray[np.float64], pose: Pose2D, p: PlannerParams,
                given_up: list[tuple[float, float, float, float, float]]
                ) -> tuple[float, float] | None:
    """The unobserved cell turning brings into view soonest, or None if turning cannot help."""
    if not len(unknown):
        return None
    dx, dy = unknown[:, 0] - pose.x, unknown[:, 1] - pose.y
    dist = np.hypot(dx, dy)
    rel = np.abs(np.arctan2(np.sin(np.arctan2(dy, dx) - pose.yaw),
                            np.cos(np.arctan2(dy, dx) - pose.yaw)))
    lo, hi = observable_range_m(p)
    half = 0.5 * p.camera_fov_rad - VIEW_EDGE_RAD
    ok = (dist >= lo) & (dist <= hi) & (rel > half - 0.05)
    for gx, gy, *_ in given_up:
        ok &= np.hypot(unknown[:, 0] - gx, unknown[:, 1] - gy) > 0.15
    if not ok.any():
        return None
    i = int(np.argmin(np.where(ok, rel, np.inf)))
    return float(unknown[i, 0]), float(unknown[i, 1])
