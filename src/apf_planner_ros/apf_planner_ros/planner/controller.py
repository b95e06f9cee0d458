"""One control tick: inputs → world model → APF navigator → command, with the planner's state.

:class:`Controller` is the whole planner without ROS: the node feeds it odometry and detections
(converted to :class:`Pose2D` / :class:`Detection`) and calls :meth:`Controller.tick` from its
timer; the closed-loop tests and the benchmark drive the same object.

Command publication policy (what the node does with :attr:`Decision.publish`): while ``MOVING``
or ``SEARCHING`` a command is published every tick; on every transition into a stopping state
(``REACHED``, ``STOPPED``, ``FAULT``, ``TRAPPED``, ``TARGET_LOST``, ``IDLE``) exactly one zero
command is published and then nothing, so the driver's ``cmd_timeout`` watchdog, not a stream
of zeros, holds the robot, and any other source of ``/cmd_vel`` (teleop) is not fought.

What the camera has not seen (issue 12): with no target known the robot turns in place to find
it (``SEARCHING``, :mod:`~apf_planner_ros.planner.search`); it translates only through floor the
camera has observed free (:mod:`~apf_planner_ros.planner.seen_space`), turning to look first
where it has not; and an optional boundary (:mod:`~apf_planner_ros.planner.boundary`) enters
the navigator, the goal and the safety filter like an obstacle.
"""
from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from apf_planner_ros.core.api import ApfParams, Forces, Navigator, NavOutput, NavState
from apf_planner_ros.planner.boundary import Boundary
from apf_planner_ros.planner.command import (
    ZERO,
    Twist2D,
    braking_guard,
    desired_twist,
    limit_twist,
)
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.prediction import keep_right, nearest_on_path, sweep_cover
from apf_planner_ros.planner.safety import safety_filter, stopping_horizon_s
from apf_planner_ros.planner.search import (
    RANGE_EDGE_M,
    VIEW_EDGE_RAD,
    LookAhead,
    LookResult,
    Search,
    look_twist,
)
from apf_planner_ros.planner.seen_space import SeenSpace, ViewWedge
from apf_planner_ros.planner.world_model import (
    Detection,
    DetectionReport,
    Pose2D,
    TrackedObject,
    WorldModel,
)

# (method, params, step_hint [m], stop_distance [m]) -> navigator
NavigatorFactory = Callable[[str, ApfParams, float, float], Navigator]


class PlannerState(enum.IntEnum):
    """Same values as the constants of ``apf_msgs/PlannerStatus``."""

    IDLE = 0
    MOVING = 1
    REACHED = 2
    TRAPPED = 3
    TARGET_LOST = 4
    STOPPED = 5
    FAULT = 6
    SEARCHING = 7


@dataclass(frozen=True)
class Decision:
    """Outcome of one tick.

    Attributes:
        state: the planner's state.
        command: the command (zero unless ``MOVING``).
        publish: whether the node publishes ``command`` this tick (see the module docstring).
        detail: why the planner is in ``state``.
        forces: the core's forces at the robot (odom), None when not computed.
        direction: the navigator's direction of travel (odom), None when not computed.
        pose: robot pose used (odom), None before odometry.
        target: the fused target, None if unknown.
        distance_to_goal_m: robot centre to target centre [m], NaN without a target.
        obstacles_tracked: number of obstacles in the world model.
    """

    state: PlannerState
    command: Twist2D
    publish: bool
    detail: str
    forces: Forces | None = None
    direction: np.ndarray | None = None
    pose: Pose2D | None = None
    target: TrackedObject | None = None
    distance_to_goal_m: float = math.nan
    obstacles_tracked: int = 0


def _default_factory(method: str, params: ApfParams, step_hint: float,
                     stop_distance: float) -> Navigator:
    from apf_planner_ros.core.navigator import make_navigator  # noqa: PLC0415 (core lands late)

    return make_navigator(method, params, step_hint=step_hint, stop_distance=stop_distance)


def _guess_label(o: TrackedObject) -> str:
    """How a guessed track (held out of view) is named in the status detail."""
    return f'{"moving" if o.moving else "unseen (caution)"} track {o.track_id} out of view'


class Controller:
    """Stateful planner: feed inputs, call :meth:`tick` at ``rate_hz``."""

    def __init__(self, params: PlannerParams,
                 navigator_factory: NavigatorFactory | None = None) -> None:
        self.params = params
        self._factory = navigator_factory or _default_factory
        self.world = WorldModel(params)
        self._navigator = self._make_navigator(params)
        self._odom_recv_s: float | None = None
        self._det_recv_s: float | None = None
        self._det_unplaced = ''  # why the last unplaceable detections message was dropped
        self._last_tick_s: float | None = None
        self._last_cmd = ZERO
        self._prev_state: PlannerState | None = None
        self._paused = False
        self._fault_until_s = -math.inf
        self._fault_detail = ''
        self._had_target = False
        self._reached_goal: tuple[float, float] | None = None
        self._trapped: tuple[tuple[float, float], str] | None = None
        self._standoff: tuple[tuple[float, float], np.ndarray] | None = None
        # Issue 12: search, observed floor, boundary.
        self.search = Search()
        self.look = LookAhead()
        self._lost_at_s: float | None = None  # target ignored until seen after this time
        self._looking: NavOutput | None = None  # navigator output held while looking
        self._yield_since: float | None = None  # yielding to moving obstacles since [s]
        # Issue 17: looking at a guess (x, y, what, until [s]) instead of latching TRAPPED on
        # unobserved floor while objects move; (x, y, count) of such looks from one place.
        self._guess_look: tuple[float, float, str, float] | None = None
        self._guess_looks: tuple[float, float, int] = (math.inf, math.inf, 0)
        self._scene_ids: frozenset[int] = frozenset()  # track ids of the last tick
        self._scene_new_s = -math.inf  # when a track last appeared [s]
        # obstacle track id → (x, y, radius, in view) at the last tick
        self._track_last: dict[int, tuple[float, float, float, bool]] = {}
        self.seen = self._make_seen(params)
        self.boundary = Boundary.from_params(params)
        self._walls, self._wall_circles = self._boundary_arrays(params)

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _make_seen(p: PlannerParams) -> SeenSpace:
        return SeenSpace(p.seen_cell_m, p.seen_window_m, p.seen_memory_s, p.seen_object_radius_m)

    def _boundary_arrays(self, p: PlannerParams) -> tuple[np.ndarray, np.ndarray]:
        """Walls for the safety filter (margin boundary_margin_m) and circles for the navigator."""
        if self.boundary is None:
            return np.zeros((0, 3)), np.zeros((0, 3))
        # The filter keeps safety_margin_m to a constraint: shift the walls so that it keeps
        # boundary_margin_m to the boundary.
        return (self.boundary.inner(p.boundary_margin_m - p.safety_margin_m),
                self.boundary.wall_circles())

    def _wedge(self) -> ViewWedge:
        p = self.params
        return ViewWedge(p.camera_x_m, 0.5 * p.camera_fov_rad - VIEW_EDGE_RAD,
                         p.camera_min_range_m + RANGE_EDGE_M, p.camera_max_range_m - 0.1)

    def _make_navigator(self, p: PlannerParams) -> Navigator:
        # Distance to stop from full speed: braking v²/2a plus one period of reaction [m].
        stop = p.max_speed_mps ** 2 / (2.0 * p.max_accel_mps2) + p.max_speed_mps * p.period_s
        apf = p.apf()
        if p.method == 'robust':
            # Plan with the clearance the safety filter will hold: a gap narrower than the
            # robot plus both margins is closed (else its recovery plans through it and the
            # filter stops the robot in the gap, or lets it slide past inside the margin).
            apf = dataclasses.replace(apf, robot_radius=p.robot_radius_m + p.safety_margin_m)
        return self._factory(p.method, apf, p.max_speed_mps * p.period_s, stop)

    def set_params(self, params: PlannerParams) -> None:
        """Use ``params`` from the next tick on; a changed force model restarts the navigator."""
        old = self.params
        self.params = params
        self.world.set_params(params)
        if (old.method, old.apf(), old.max_speed_mps, old.max_accel_mps2, old.rate_hz) != \
                (params.method, params.apf(), params.max_speed_mps, params.max_accel_mps2,
                 params.rate_hz):
            self._navigator = self._make_navigator(params)
            self._trapped = None
        if (old.seen_cell_m, old.seen_window_m) != (params.seen_cell_m, params.seen_window_m):
            self.seen = self._make_seen(params)  # a new grid: the next pose is a new start
        else:
            self.seen.memory_s = params.seen_memory_s
            self.seen.object_radius_m = params.seen_object_radius_m
        self.boundary = Boundary.from_params(params)
        self._walls, self._wall_circles = self._boundary_arrays(params)

    def pause(self) -> None:
        """Stop (one zero command) and stay stopped until :meth:`resume`."""
        self._paused = True

    def resume(self) -> None:
        """Continue after :meth:`pause`; also retries after ``TRAPPED``."""
        self._paused = False
        self._trapped = None
        self._navigator.reset()

    @property
    def paused(self) -> bool:
        """True between :meth:`pause` and :meth:`resume`."""
        return self._paused

    # ------------------------------------------------------------------ inputs
    def on_odometry(self, recv_s: float, stamp_s: float, pose: Pose2D) -> str | None:
        """Record odometry; returns a reason when it was rejected (non-finite → ``FAULT``)."""
        if not (pose.is_finite() and math.isfinite(stamp_s)):
            reason = f'non-finite odometry rejected: {pose}'
            self.report_fault(recv_s, reason)
            return reason
        self.world.add_odometry(stamp_s, pose)
        if not self.seen.started:
            self.seen.start(stamp_s, pose, self.params.seen_start_free_m)
        self._odom_recv_s = recv_s
        return None

    def on_detections(self, recv_s: float, stamp_s: float,
                      detections: Sequence[Detection]) -> DetectionReport:
        """Fuse one detections message; it counts as fresh input only if it could be placed."""
        report = self.world.add_detections(stamp_s, detections)
        if report.placed:
            self._det_recv_s = recv_s
            pose = self.world.poses.at(stamp_s, self.params.max_pose_extrapolation_s)
            if pose is not None:  # the floor this frame saw free (every object casts a shadow)
                self.seen.mark_frame(stamp_s, pose, self._wedge(),
                                     [(d.x_m, d.y_m, max(d.radius_m, 0.0)) for d in detections
                                      if d.is_finite()])
        else:
            self._det_unplaced = report.rejected[0]
        return report

    def report_fault(self, now_s: float, detail: str) -> None:
        """Hold ``FAULT`` (robot stopped) for ``input_timeout_s`` from ``now_s``."""
        self._fault_until_s = now_s + self.params.input_timeout_s
        self._fault_detail = detail

    # ------------------------------------------------------------------ the tick
    def tick(self, now_s: float) -> Decision:
        """Decide the command for this control period (``now_s`` on the node's clock)."""
        p = self.params
        dt = p.period_s if self._last_tick_s is None else now_s - self._last_tick_s
        dt = min(max(dt, 0.0), 2.0 * p.period_s)
        self._last_tick_s = now_s
        d = self._decide(now_s, dt)
        if d.state in (PlannerState.MOVING, PlannerState.SEARCHING):
            self._last_cmd = d.command
            publish = True
        else:
            publish = d.state != self._prev_state or not self._last_cmd.is_zero()
            self._last_cmd = ZERO
        self._prev_state = d.state
        return Decision(d.state, self._last_cmd, publish, d.detail, d.forces, d.direction,
                        d.pose, d.target, d.distance_to_goal_m, d.obstacles_tracked)

    def _step_navigator(self, position: np.ndarray, goal: np.ndarray,
                        obstacles: np.ndarray) -> NavOutput:
        """Step the navigator in the APF frame (odom rotated by ``apf_frame_yaw_rad``).

        Only ``sun`` (and ``component_scaling``) depend on the frame: α, β scale world-frame
        components. In odom the robot starts facing the target, so every start–obstacle–target
        line lies on the x axis, the one case those scalings cannot break (the default 0 keeps
        the paper-literal behaviour); 45° puts it on the diagonal, as in the paper's Fig. 9.
        Forces and direction come back in odom.
        """
        th = self.params.apf_frame_yaw_rad
        if th == 0.0:
            return self._navigator.step(position, goal, obstacles)
        c, s = math.cos(th), math.sin(th)
        to_apf = np.array([[c, s], [-s, c]])      # odom → APF frame
        obs = obstacles.copy()
        if obs.shape[0]:
            obs[:, :2] = obstacles[:, :2] @ to_apf.T
        out = self._navigator.step(to_apf @ position, to_apf @ goal, obs)
        back = to_apf.T
        f = out.forces
        return NavOutput(Forces(back @ f.attractive, back @ f.repulsive, back @ f.total),
                         back @ np.asarray(out.direction, dtype=np.float64), out.state,
                         out.detail, out.extra)

    def _navigation_goal(self, pose: Pose2D, target: TrackedObject,
                         obstacles: np.ndarray) -> np.ndarray:
        """Point the navigator drives to: the target's centre, or a reachable stand-off point.

        With ``stop_at_target_surface`` the robot stops before the target, so its centre never
        needs to be at the target's centre. When that centre is unreachable (an obstacle closer
        to the target than the robot's radius: the robot circle there would overlap it), the goal
        becomes the point of the stand-off ring (robot radius + target radius + half the
        tolerance, inside the arrival distance) that is free and nearest to the robot. Kept while
        it stays free and the target stays put, so the navigator's plan stays valid.
        """
        p = self.params
        # The safety filter keeps safety_margin_m: a goal closer than that is unreachable.
        room_needed = p.safety_margin_m + self._GOAL_ROOM_M
        centre = np.array([target.x_m, target.y_m])
        if not p.stop_at_target_surface or obstacles.shape[0] == 0 or \
                self._free(centre, obstacles) > room_needed:
            self._standoff = None
            return centre
        cached = self._standoff
        if cached is not None and math.dist(cached[0], (target.x_m, target.y_m)) < 0.02 and \
                self._free(cached[1], obstacles) > room_needed:
            return cached[1]
        ring = p.robot_radius_m + target.radius_m + 0.5 * p.goal_tolerance_m
        angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
        pts = centre + ring * np.column_stack([np.cos(angles), np.sin(angles)])
        diff = pts[:, None, :] - obstacles[None, :, :2]
        room = (np.hypot(diff[..., 0], diff[..., 1]) - obstacles[None, :, 2]
                - p.robot_radius_m).min(axis=1)
        ok = room > room_needed + self._GOAL_ROOM_M
        if not ok.any():
            return centre  # nothing free around the target: the navigator reports TRAPPED
        dist = np.hypot(pts[:, 0] - pose.x, pts[:, 1] - pose.y)
        best = pts[int(np.argmin(np.where(ok, dist, np.inf)))]
        self._standoff = ((target.x_m, target.y_m), best)
        return best

    def _look_ahead(self, now_s: float, dt: float, cmd: Twist2D, pose: Pose2D, *,
                    tracked: np.ndarray, target: TrackedObject, direction: np.ndarray,
                    out: NavOutput, walk_on: np.ndarray) -> LookResult:
        """Issue 12: keep ``cmd`` on observed floor, or stand and turn to look (yaw-accel limited).

        While looking, the navigator's output is held (``_looking``): standing still must not
        feed its stuck detector. ``walk_on``: the walk-on chains the navigator avoids (less
        their circles on the robot): no backing towards them.
        """
        p = self.params
        objects = np.vstack([tracked, [[target.x_m, target.y_m, target.radius_m]]])
        look = self.look.filter(now_s, cmd, pose, self.seen, p, objects=objects,
                                direction=(float(direction[0]), float(direction[1])),
                                walls=self.boundary.walls() if self.boundary is not None else None,
                                may_back=self._may_back(), guesses=walk_on)
        if look.stuck:
            self._looking = None
            self.look.reset()
            return look
        if not look.looking:
            self._looking = None
            return look
        self._looking = out
        if look.backing:  # a slow step back over observed floor: shaped and filtered as any
            back = limit_twist(look.command, self._last_cmd, dt, p)
            back = safety_filter(back, pose, tracked, p, previous=self._last_cmd,
                                 velocity_odom=self._measured_velocity(), walls=self._walls,
                                 velocities=self.world.obstacle_velocities()).command
            return LookResult(back, looking=True, detail=look.detail, backing=True)
        return LookResult(self._turn_limited(look.command.wz, dt), looking=True,
                          detail=look.detail)

    def _walk_on(self, here: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Held movers' walk-on chains, less the circles on the robot or the goal.

        A guess there cannot be driven out of; the safety filter keeps the margin to what is
        tracked.
        """
        chain = self.world.walk_on_circles()
        if not len(chain):
            return chain
        p = self.params
        rr = p.robot_radius_m + p.safety_margin_m
        off = (np.hypot(chain[:, 0] - here[0], chain[:, 1] - here[1]) - chain[:, 2] > rr) & \
            (np.hypot(chain[:, 0] - goal[0], chain[:, 1] - goal[1]) - chain[:, 2] > rr)
        return chain[off]

    # Looking at a guess instead of latching TRAPPED: this long each, this many times from
    # one place (within GUESS_LOOK_PLACE_M) [s], [-], [m].
    GUESS_LOOK_HOLD_S = 1.5
    GUESS_LOOK_TRIES = 2
    GUESS_LOOK_PLACE_M = 0.2

    def _look_at_a_guess(self, now_s: float, pose: Pose2D) -> bool:
        """Begin looking at the nearest guess out of view instead of latching TRAPPED.

        The look-before-move gave up: the floor the robot means to cross lies in the lens's
        blind zone, and backing away to bring it into view is not allowed while objects move.
        What pushed the robot there is often a guess — a mover held out of view, or the chain
        of where it may have walked on — and a guess is settled by looking at it (launched
        ``head_on``: the obstacle had stopped, its chain ran past the robot, and the robot
        stood 12 s facing away from both and latched TRAPPED). Bounded: ``GUESS_LOOK_TRIES``
        looks of ``GUESS_LOOK_HOLD_S`` from one place; then the verdict stands.
        """
        if not self.world.objects_move():
            return False
        x, y, n = self._guess_looks
        if math.hypot(pose.x - x, pose.y - y) > self.GUESS_LOOK_PLACE_M:
            x, y, n = pose.x, pose.y, 0
        if n >= self.GUESS_LOOK_TRIES:
            return False
        held = [(o.x_m, o.y_m, _guess_label(o)) for o in self.world.guessed()]
        walked = [(float(c[0]), float(c[1]), 'where a moving track may have walked on')
                  for c in self.world.walk_on_circles()]
        guesses = held + walked
        if not guesses:
            return False
        gx, gy, what = min(guesses, key=lambda g: math.hypot(g[0] - pose.x, g[1] - pose.y))
        self._guess_looks = (x, y, n + 1)
        self._guess_look = (gx, gy, what, now_s + self.GUESS_LOOK_HOLD_S)
        return True

    def _may_back(self) -> bool:
        """Whether floor observed earlier may be backed onto, out of the camera's view.

        Not while a mover's velocity is trusted (seen within ``track_coast_s``): launched
        ``head_on``, three missions at once, the robot backed at 0.1 m/s into the obstacle
        that had come to a stop behind it, on floor observed free before it arrived. A lost
        mover's walk-on chain forbids only a backing towards it (``LookAhead.filter``'s
        ``guesses``). Neither caution (a mover confirmed within ``caution_s``, none tracked
        now) nor a mover held after that forbids it: the robot then stood facing blind-zone
        floor it could neither see nor back away from, and latched TRAPPED (closed loop,
        head_on; a head-on walker that stopped in the blind zone, held "moving" for
        ``memory_s``, its chain running through the robot).
        """
        return not self.world.movers_in_motion()

    def _turn_limited(self, wz: float, dt: float) -> Twist2D:
        """Turn in place at ``wz``, reached from the last command within the yaw acceleration."""
        step = self.params.max_angular_accel_radps2 * dt
        last = self._last_cmd.wz
        return Twist2D(0.0, 0.0, last + max(-step, min(step, wz - last)))

    def _note_tracks(self, now_s: float, target: TrackedObject) -> None:
        """Issue 12: note new tracks (SETTLE_S) and un-observe where one was forgotten.

        A track dropped while out of view (``memory_s``) is an obstacle the planner no longer
        knows of, on floor the memory still holds as observed: that floor must be looked at
        again before the robot drives there.
        """
        obstacles = self.world.obstacles()
        ids = frozenset([target.track_id, *(o.track_id for o in obstacles)])
        if not ids <= self._scene_ids:
            self._scene_new_s = now_s  # a track appeared
        for tid in self._scene_ids - ids:
            last = self._track_last.pop(tid, None)
            if last is not None and not last[3]:
                self.seen.forget_disk(last[0], last[1], last[2] + self.params.seen_object_radius_m)
        self._track_last = {o.track_id: (o.x_m, o.y_m, o.radius_m, o.in_view) for o in obstacles}
        self._scene_ids = ids

    # A navigator verdict "no way" within this long of a new track is not latched [s].
    SETTLE_S = 1.0
    # Yielding this long with a moving track out of view: turn to look at it [s].
    YIELD_LOOK_S = 2.0
    # Blocked by guessed circles only (no mover) for longer than this: TRAPPED after all [s].
    GUESS_LOOK_MAX_S = 10.0

    def _inside_boundary(self, goal: np.ndarray) -> np.ndarray:
        """A navigation goal the robot can reach inside the boundary (issue 12).

        A target estimated outside the arena is a mis-estimate (its foot hidden behind a nearer
        obstacle puts it far beyond, the detector ranges by the foot): drive towards the nearest
        point inside; from there the estimate corrects itself.
        """
        if self.boundary is None:
            return goal
        p = self.params
        room = p.robot_radius_m + p.boundary_margin_m + self._GOAL_ROOM_M
        if self.boundary.distance(float(goal[0]), float(goal[1])) >= room:
            return goal
        return np.array(self.boundary.project_inside(float(goal[0]), float(goal[1]), room))

    _VELOCITY_WINDOW_S = 0.1  # odometry span the measured velocity is taken over [s]

    def _measured_velocity(self) -> tuple[float, float]:
        """Robot velocity in odom from the pose history (0 when it is too short) [m/s]."""
        latest = self.world.poses.latest()
        if latest is None:
            return (0.0, 0.0)
        t1, p1 = latest
        p0 = self.world.poses.at(t1 - self._VELOCITY_WINDOW_S, 0.0)
        if p0 is None:
            return (0.0, 0.0)
        k = 1.0 / self._VELOCITY_WINDOW_S
        return (k * (p1.x - p0.x), k * (p1.y - p0.y))

    _NOTE_S = 2.0  # a world-model note (safe radius, merge, drop) stays in the detail this long [s]
    _GOAL_ROOM_M = 0.02  # clearance a navigation goal needs to count as reachable [m]

    def _free(self, point: np.ndarray, obstacles: np.ndarray) -> float:
        """Clearance of the robot's circle at ``point`` to the nearest obstacle [m]."""
        d = np.hypot(obstacles[:, 0] - point[0], obstacles[:, 1] - point[1])
        return float((d - obstacles[:, 2] - self.params.robot_radius_m).min())

    def _stop(self, state: PlannerState, detail: str, **kw: object) -> Decision:
        return Decision(state, ZERO, False, detail, obstacles_tracked=len(self.world),
                        **kw)  # type: ignore[arg-type]

    def _decide(self, now_s: float, dt: float) -> Decision:
        stopped = self._check_inputs(now_s)
        if stopped is not None:
            return stopped
        world_t, pose = self._pose_now(now_s)
        self.world.update(world_t, pose)
        self.seen.mark_body(now_s, pose, self.params.robot_radius_m)
        target = self._known_target(pose)
        if target is None:
            return self._search_for_target(now_s, dt, pose)
        self.search.reset()
        return self._drive(now_s, dt, pose, target)

    def _pose_now(self, now_s: float) -> tuple[float, Pose2D]:
        """The time the tick decides for and the robot's pose then (odom).

        The pose at the tick's own time, extrapolated from the two newest odometry poses, when
        the newest is older than ``now_s`` by at most ``max_pose_extrapolation_s``: the decision
        is for where the robot is, not where it was when the newest odometry was measured
        (0-40 ms earlier at 25 Hz odometry plus its transport, 1 cm at 0.25 m/s, 0.04 rad at
        1 rad/s). Otherwise (odometry stamped ahead of this clock, or older than that) the
        newest pose at its own stamp, as before.
        """
        latest = self.world.poses.latest()
        assert latest is not None  # odometry was received
        world_t, pose = latest
        if 0.0 < now_s - world_t <= self.params.max_pose_extrapolation_s:
            ahead = self.world.poses.at(now_s, self.params.max_pose_extrapolation_s)
            if ahead is not None:
                return now_s, ahead
        return world_t, pose

    def _check_inputs(self, now_s: float) -> Decision | None:
        """A stop for a fault, a pause or missing/stale inputs; None when all is well."""
        p = self.params
        if now_s < self._fault_until_s:
            return self._stop(PlannerState.FAULT, self._fault_detail)
        if self._paused:
            return self._stop(PlannerState.STOPPED, 'paused (call ~/resume)')
        if self._odom_recv_s is None:
            return self._stop(PlannerState.STOPPED, 'waiting for odometry')
        if now_s - self._odom_recv_s > p.input_timeout_s:
            return self._stop(PlannerState.STOPPED, f'odometry stale: none for '
                              f'{now_s - self._odom_recv_s:.2f} s > {p.input_timeout_s} s')
        unplaced = f' ({self._det_unplaced})' if self._det_unplaced else ''
        if self._det_recv_s is None:
            return self._stop(PlannerState.STOPPED, f'waiting for detections{unplaced}')
        if now_s - self._det_recv_s > p.input_timeout_s:
            return self._stop(PlannerState.STOPPED, f'detections stale: none for '
                              f'{now_s - self._det_recv_s:.2f} s > {p.input_timeout_s} s'
                              f'{unplaced}')
        self._det_unplaced = ''
        return None

    def _known_target(self, pose: Pose2D) -> TrackedObject | None:
        """The target to drive to; None when there is none, or it is lost and being searched.

        A target in view but not seen for ``target_timeout_s`` counts as lost (with
        ``search_on_target_lost``) until a detection newer than the loss updates its track.
        """
        p = self.params
        target = self.world.target
        if target is None:
            return None
        if self._lost_at_s is not None:
            if target.last_seen_s <= self._lost_at_s:
                return None
            self._lost_at_s = None  # seen again
        if target.unseen_in_view_s > p.target_timeout_s and p.search_enabled and \
                p.search_on_target_lost:
            self._lost_at_s = target.last_seen_s
            self._had_target = True
            return None
        return target

    def _search_for_target(self, now_s: float, dt: float, pose: Pose2D) -> Decision:
        """No target to drive to: search by turning in place, or stop (IDLE / TARGET_LOST)."""
        p = self.params
        self._looking = None
        lost_state = PlannerState.TARGET_LOST if self._had_target else PlannerState.IDLE
        if not p.search_enabled or (self._had_target and not p.search_on_target_lost):
            detail = 'target forgotten' if self._had_target else 'no target seen yet'
            return self._stop(lost_state, detail, pose=pose)
        if not self.search.active:
            last = self.world.target
            self.search.start(now_s, pose, (last.x_m, last.y_m) if last is not None else None)
        turn = self.search.update(pose, p)
        if turn is None:
            return self._stop(lost_state, self.search.detail(p), pose=pose)
        cmd = limit_twist(turn, self._last_cmd, dt, p)
        # Translation left over from driving brakes under the safety filter; rotation is free.
        cmd = safety_filter(cmd, pose, self.world.obstacle_array(), p, previous=self._last_cmd,
                            velocity_odom=self._measured_velocity(), walls=self._walls,
                            velocities=self.world.obstacle_velocities()).command
        return Decision(PlannerState.SEARCHING, cmd, True, self.search.detail(p), pose=pose,
                        obstacles_tracked=len(self.world))

    def _drive(self, now_s: float, dt: float, pose: Pose2D, target: TrackedObject) -> Decision:
        """Arrival, trap latch, navigator step, command shaping, safety filter, look-ahead."""
        p = self.params
        self._had_target = True
        dist = math.hypot(target.x_m - pose.x, target.y_m - pose.y)
        info = {'pose': pose, 'target': target, 'distance_to_goal_m': dist}
        if target.unseen_in_view_s > p.target_timeout_s:
            return self._stop(PlannerState.TARGET_LOST, f'target in view but not seen for '
                              f'{target.unseen_in_view_s:.1f} s > target_timeout_s '
                              f'{p.target_timeout_s} s', **info)
        rearm = max(0.1, 2.0 * p.goal_tolerance_m)
        goal = (target.x_m, target.y_m)
        if self._reached_goal is not None:
            if math.dist(goal, self._reached_goal) <= rearm:
                return self._stop(PlannerState.REACHED, 'target reached', **info)
            self._reached_goal = None  # the target moved: a new run
            self._navigator.reset()
        arrive_m = p.goal_tolerance_m + \
            (p.robot_radius_m + target.radius_m if p.stop_at_target_surface else 0.0)
        remaining = dist - arrive_m
        if remaining <= 0.0 and target.speed_mps > p.track_moving_speed_mps:  # issue 17: arrive
            # only once it stops (or its velocity is no longer trusted)
            return Decision(PlannerState.MOVING, ZERO, True, f'following the target (moving '
                            f'{target.speed_mps:.2f} m/s): waiting for it to stop', pose=pose,
                            target=target, distance_to_goal_m=dist,
                            obstacles_tracked=len(self.world))
        if remaining <= 0.0:
            self._reached_goal = goal
            self._looking = None
            return self._stop(PlannerState.REACHED, f'target reached ({dist:.3f} m from its '
                              'centre)', **info)
        if self._trapped is not None:
            if math.dist(goal, self._trapped[0]) <= rearm:
                return self._stop(PlannerState.TRAPPED, self._trapped[1], **info)
            self._trapped = None
            self._navigator.reset()
        tracked = self.world.obstacle_array()
        velocities = self.world.obstacle_velocities()
        self._note_tracks(now_s, target)
        # The boundary's walls are obstacles for the navigator and the goal (issue 12).
        obstacles = np.vstack([tracked, self._wall_circles]) if len(self._wall_circles) \
            else tracked
        nav_goal = self._inside_boundary(self._navigation_goal(pose, target, obstacles))
        # Issue 17: the navigator avoids where moving obstacles are going (prediction_horizon_s),
        # the guard where they come nearest within the stopping horizon.
        here = np.array([pose.x, pose.y])
        ahead = sweep_cover(tracked, velocities, p.prediction_horizon_s,
                            keep_clear=np.array([here, nav_goal]),
                            clear_m=p.robot_radius_m + p.safety_margin_m)
        ahead = keep_right(ahead, self.world.motion_estimates(), here, nav_goal, p.keep_right_m,
                           keep_clear=np.array([here, nav_goal]),
                           clear_m=p.robot_radius_m + p.safety_margin_m)
        nearest = nearest_on_path(tracked, velocities, here, stopping_horizon_s(p))
        walk_on = self._walk_on(here, nav_goal)
        if len(walk_on):
            ahead = np.vstack([ahead, walk_on])
            nearest = np.vstack([nearest, walk_on])
        if len(self._wall_circles):
            ahead = np.vstack([ahead, self._wall_circles])
            nearest = np.vstack([nearest, self._wall_circles])
        if self._looking is not None:
            out = self._looking  # standing still to look: do not feed the stuck detector
        else:
            out = self._step_navigator(here, nav_goal, ahead)
        direction = np.asarray(out.direction, dtype=np.float64)
        if not (np.all(np.isfinite(direction)) and np.all(np.isfinite(out.forces.total))):
            self.report_fault(now_s, f'non-finite force from the core: {out.forces}')
            return self._stop(PlannerState.FAULT, self._fault_detail, **info)
        guessed = self.world.guessed() if out.state in (
            NavState.LOCAL_MINIMUM, NavState.OSCILLATION) else []
        if out.state in (NavState.LOCAL_MINIMUM, NavState.OSCILLATION) and (
                self.world.moving_count() or guessed):
            # Blocked while obstacles move, or by circles out of view that are guesses: wait
            # for the way to clear, or look; do not latch TRAPPED on what has not been seen.
            self._navigator.reset()
            if self._yield_since is None:
                self._yield_since = now_s
            waited = now_s - self._yield_since
            moving = self.world.moving_count()
            # A mover out of view is held where it was last seen: waiting will not clear the
            # way, looking will (it is seen gone, moved on, or standing still). A static track
            # grown by caution does not change by waiting at all: look at once, for at most
            # GUESS_LOOK_MAX_S (then, nothing moving, the verdict stands).
            look_at = [o for o in guessed if waited > self.YIELD_LOOK_S] if moving else \
                [o for o in guessed if waited <= self.GUESS_LOOK_MAX_S]
            if moving or look_at:
                detail = f'yielding: no free path while obstacles move ({out.state.value})' \
                    if moving else f'blocked by a guess: no free path ({out.state.value})'
                cmd = ZERO
                if look_at:
                    o = min(look_at, key=lambda o: math.hypot(o.x_m - pose.x, o.y_m - pose.y))
                    cmd = self._turn_limited(look_twist(pose, (o.x_m, o.y_m), p).wz, dt)
                    detail = f'{detail}; looking at {_guess_label(o)}'
                return Decision(PlannerState.MOVING, cmd, True, detail, out.forces, direction,
                                pose, target, dist, len(self.world))
        self._yield_since = None
        if out.state in (NavState.LOCAL_MINIMUM, NavState.OSCILLATION):
            detail = f'{out.state.value}: {out.detail}'
            if now_s - self._scene_new_s < self.SETTLE_S:
                # Issue 12: a track or the target just appeared (first sightings are the least
                # accurate, often truncated at the image's edge): stand, let it settle.
                self._looking = None
                return Decision(PlannerState.MOVING, ZERO, True, f'settling: {detail}',
                                out.forces, direction, pose, target, dist, len(self.world))
            self._trapped = (goal, detail)
            return self._stop(PlannerState.TRAPPED, detail, forces=out.forces,
                              direction=direction, **info)
        want = desired_twist(direction, pose, goal, remaining, p)
        cmd = braking_guard(limit_twist(want, self._last_cmd, dt, p), pose, nearest, p)
        # Last: the method-independent safety filter (margin to every tracked obstacle and wall).
        cmd = safety_filter(cmd, pose, tracked, p, previous=self._last_cmd,
                            velocity_odom=self._measured_velocity(), walls=self._walls,
                            velocities=velocities).command
        # And only through floor the camera has observed free.
        if self._guess_look is not None and now_s < self._guess_look[3]:
            gx, gy, what, _ = self._guess_look
            self._looking = out
            return Decision(PlannerState.MOVING,
                            self._turn_limited(look_twist(pose, (gx, gy), p).wz, dt), True,
                            f'unobserved floor out of reach while objects move: looking at '
                            f'{what}', out.forces, direction, pose, target, dist,
                            len(self.world))
        self._guess_look = None
        look = self._look_ahead(now_s, dt, cmd, pose, tracked=tracked, target=target,
                                direction=direction, out=out, walk_on=walk_on)
        if look.stuck and self._look_at_a_guess(now_s, pose):
            self.look.reset()
            self._looking = out
            return Decision(PlannerState.MOVING, ZERO, True, 'unobserved floor out of reach '
                            'while objects move: looking at a guess', out.forces, direction,
                            pose, target, dist, len(self.world))
        if look.stuck:
            detail = f'unobserved floor: {look.detail} for {self.look.TIMEOUT_S:.0f} s'
            self._trapped = (goal, detail)
            return self._stop(PlannerState.TRAPPED, detail, forces=out.forces,
                              direction=direction, **info)
        cmd = look.command
        if not cmd.is_finite():
            self.report_fault(now_s, f'non-finite command {cmd}')
            return self._stop(PlannerState.FAULT, self._fault_detail, **info)
        if look.detail:
            detail = look.detail
        else:
            detail = 'moving' if out.state == NavState.MOVING else f'recovering: {out.detail}'
        note = self.world.stats
        if note.note and self.world.now_s - note.note_s <= self._NOTE_S:  # issue 18: say it
            detail = f'{detail}; {note.note}'
        return Decision(PlannerState.MOVING, cmd, True, detail, out.forces, direction, pose,
                        target, dist, len(self.world))
