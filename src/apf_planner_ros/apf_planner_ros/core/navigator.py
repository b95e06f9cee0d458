"""Navigators: turn a force model into a direction per step, with stuck detection.

* Paper models (``khatib``, ``krogh``, ``sfeir``, ``sun_gauss``, ``sun``): the direction is the
  unit total force. A ``StuckDetector`` watches the progress; when the robot is stuck the
  navigator stops for good with ``LOCAL_MINIMUM`` or ``OSCILLATION`` (the paper has no recovery).
* ``robust`` (ours): three layers, all relative to the goal (so rotation invariant) and all
  thresholds derived from ``ApfParams`` and ``step_hint`` (so scale-free):

  1. *Sub-goal field*: the attraction keeps the paper's magnitude ``ξ·d_goal`` but points at a
     sub-goal: the first visible vertex of a visibility-graph path around the obstacle circles
     inflated by ``margin = max(2·step_hint, 0.1·ρ0)`` (the goal itself when it is in sight;
     the path is re-planned when obstacles move, appear or vanish, or the sub-goal goes out of
     sight). Repulsion is eq. 8 (Gaussian-attenuated, so the goal stays reachable beside an
     obstacle) with the influence distance ρ0 replaced by the margin — a barrier around the
     plan rather than a field that pushes the robot off it — and with its component against
     the attraction removed and its size capped at the attraction's: it pushes sideways (at
     most 45°), never backwards, so the forces cannot cancel away from the goal. The
     world-frame α, β of ``sun`` are not used: they cannot turn a repulsion that is parallel
     to an axis.
  2. *Watchdog and recovery*: the ``StuckDetector`` (as for the paper models) plus a faster
     reversal counter flag a local minimum or an oscillation; the navigator then re-plans with
     a halved margin and follows the sub-goals without the repulsion (state ``RECOVERING``)
     until it has passed a sub-goal. It stops (``LOCAL_MINIMUM``) only when no collision-free
     path exists, and tries again when the obstacles or the goal change.
  3. *Clearance projection* (:meth:`RobustNavigator._clearance_projection`): the approach
     speed towards an obstacle closer than ``safety`` (``2·step_hint``, or the caller's
     ``stop_distance``) is limited, to zero below half of it, and with inertia the observed
     motion is braked; if no admissible direction remains, it recovers. (Not to be confused
     with the planner's command-level layers: ``planner.command.braking_guard`` and the
     method-independent ``planner.safety.safety_filter``; ``docs/planner_node.md`` lists them.)

With many obstacles (more than ``PlanBudget.small_n``) the plan of layer 1 is bounded
(:mod:`.replan`): it takes the obstacles nearest to the robot, the start–goal line and the
current sub-goal, runs a resumable A* a few vertex expansions per step, and while it is pending
the robot follows its previous plan (or the line to the goal) through the clearance projection.
The cost of a step is bounded whatever the number of obstacles.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from collections import deque

import numpy as np

from .api import ApfParams, Forces, Method, NavOutput, NavState, ObstacleArray, Vec2
from .forces import as_obstacles, compute_forces
from .geometry import Circles, ShortestPath, segment_min_clearance, shortest_path
from .replan import PlanBudget, PlanSearch, blocking, select_for_plan

_ZERO = np.zeros(2)


def default_step_hint(params: ApfParams) -> float:
    """Expected distance per navigator step when the caller gives none: ρ0 / 60."""
    return params.rho0 / 60.0


class StuckDetector:
    """Flags a robot that makes no progress towards the goal.

    Stuck = over the last ``window`` steps the best distance to the goal did not improve by
    ``0.1·step`` and the robot's net displacement is below ``0.25·window·step`` (a detour that
    moves away steadily is not stuck). Classified as ``LOCAL_MINIMUM`` when the recent positions
    stay within ``2.5·step`` of their centroid (a force equilibrium, jittering by a step at
    most), else ``OSCILLATION`` (a limit cycle).
    """

    def __init__(self, step: float, window: int = 40) -> None:
        self.step = step
        self.window = window
        self._history: deque[Vec2] = deque(maxlen=window + 1)
        self._best = math.inf
        self._since = 0

    def reset(self) -> None:
        """Forget the history."""
        self._history.clear()
        self._best = math.inf
        self._since = 0

    def update(self, position: Vec2, goal_distance: float) -> NavState | None:
        """Record one position; return ``LOCAL_MINIMUM`` / ``OSCILLATION`` when stuck."""
        self._history.append(position)
        if goal_distance < self._best - 0.1 * self.step:
            self._best = goal_distance
            self._since = 0
            return None
        self._since += 1
        if self._since < self.window or len(self._history) <= self.window:
            return None
        first = self._history[0]
        if math.hypot(position[0] - first[0], position[1] - first[1]) \
                >= 0.25 * self.window * self.step:
            return None
        pts = np.asarray(self._history)
        extent = float(np.max(np.hypot(*(pts - pts.mean(axis=0)).T)))
        return NavState.LOCAL_MINIMUM if extent <= 2.5 * self.step else NavState.OSCILLATION


def _unit(v: Vec2) -> Vec2:
    n = math.hypot(v[0], v[1])
    return v / n if n > 1e-300 else _ZERO


def _rotate_onto(d: Vec2, n: Vec2, allow: float) -> Vec2:
    """The unit vector nearest to unit ``d`` with ``v·n = −allow`` (on the constraint's edge)."""
    tangent = d - float(d @ n) * n
    if math.hypot(tangent[0], tangent[1]) < 1e-9:        # head-on: go round counter-clockwise
        tangent = np.array([-n[1], n[0]])
    return -allow * n + math.sqrt(max(1.0 - allow * allow, 0.0)) * _unit(tangent)


class ApfNavigator:
    """A paper model: move along the unit total force; stop when stuck."""

    def __init__(self, method: Method, params: ApfParams, step_hint: float,
                 window: int = 40) -> None:
        self.method = method
        self.params = params
        self.step_hint = step_hint
        self._detector = StuckDetector(step_hint, window)
        self._terminal: tuple[NavState, str] | None = None

    def reset(self) -> None:
        """Forget the history (new goal, new run)."""
        self._detector.reset()
        self._terminal = None

    def step(self, position: Vec2, goal: Vec2, obstacles: ObstacleArray) -> NavOutput:
        """Direction of the unit total force, or a terminal state once stuck."""
        p = np.asarray(position, dtype=np.float64)
        g = np.asarray(goal, dtype=np.float64)
        forces = compute_forces(self.method, p, g, as_obstacles(obstacles), self.params)
        if self._terminal is None:
            stuck = self._detector.update(p, math.hypot(*(g - p)))
            if stuck is not None:
                self._terminal = (stuck, f'{self.method.value}: no progress for '
                                         f'{self._detector.window} steps')
        if self._terminal is not None:
            return NavOutput(forces, _ZERO, self._terminal[0], self._terminal[1])
        return NavOutput(forces, _unit(forces.total), NavState.MOVING)


class RobustNavigator:
    """Ours (module docstring): sub-goal field + watchdog recovery + clearance projection."""

    method = Method.ROBUST

    def __init__(self, params: ApfParams, step_hint: float, window: int = 40,
                 stop_distance: float | None = None, budget: PlanBudget | None = None) -> None:
        self.params = params
        self.budget = budget or PlanBudget()
        self.step_hint = step_hint
        self.margin = max(2.0 * step_hint, 0.1 * params.rho0)   # planned clearance
        # No inward motion below this clearance: two steps, or the caller's stopping distance
        # (v²/2a + one period) when the robot cannot stop within two steps.
        self.safety = max(2.0 * step_hint, stop_distance or 0.0)
        self._inertia = stop_distance is not None     # brake against the observed motion
        # The repulsion acts inside the planned clearance only: a barrier that keeps the robot
        # on its plan instead of a field that pushes it off into another homotopy class.
        self.field_params = dataclasses.replace(params, rho0=self.margin)
        self._detector = StuckDetector(step_hint, window)
        self._reversals: deque[bool] = deque(maxlen=12)
        self._obs_in: object = None
        self._obs: ObstacleArray = np.zeros((0, 3))
        self._radii: np.ndarray = np.zeros(0)
        self._circles = Circles(np.zeros((0, 2)), np.zeros(0))
        self._plan_view: ObstacleArray = self._obs   # what plans see: all, or a bounded subset
        self.reset()

    def reset(self) -> None:
        """Forget the history (new goal, new run)."""
        self._detector.reset()
        self._reversals.clear()
        self._path: list[Vec2] = []
        self._plan_obstacles: ObstacleArray | None = None
        self._plan_goal: Vec2 | None = None
        self._plan_margin = 0.0
        self._margin_level = 0
        self._recovering = False
        self._recoveries = 0
        self._replans = 0
        self._last_dir: Vec2 | None = None
        self._last_pos: Vec2 | None = None
        self._recover_from: Vec2 = _ZERO
        self._terminal: tuple[NavState, str] | None = None
        self._search: PlanSearch | None = None   # a bounded plan in progress
        self._search_reason = ''
        self._search_margins: list[float] = []
        self._since_plan = 0
        self._sticky: ObstacleArray = np.zeros((0, 3))

    # ----------------------------------------------------------------------------------------
    def step(self, position: Vec2, goal: Vec2, obstacles: ObstacleArray) -> NavOutput:
        """One step: field towards the current sub-goal, always through the clearance projection."""
        p = np.asarray(position, dtype=np.float64)
        g = np.asarray(goal, dtype=np.float64)
        fresh = obstacles is not self._obs_in
        if fresh:                                   # validate (and compare) each new array once
            self._obs = as_obstacles(obstacles).copy()
            self._radii = self._obs[:, 2] + self.params.robot_radius
            self._circles = Circles(self._obs[:, :2], self._radii)
            self._obs_in = obstacles
        obs = self._obs
        if fresh or self._bounded:
            self._plan_view = self._view(p, g)
        forces = compute_forces(Method.ROBUST, p, g, obs, self.field_params)
        d_goal = math.hypot(g[0] - p[0], g[1] - p[1])
        if self._terminal is not None and self._scene_changed(g, self._plan_view):
            self._terminal = None                   # new obstacles or goal: try again
            self._path = []
            self._detector.reset()
        if self._terminal is not None:
            return self._out(forces, _ZERO, *self._terminal)
        if d_goal <= 1e-9 * self.params.rho0:
            return self._out(forces, _ZERO, NavState.MOVING, 'at the goal')

        stuck = self._detector.update(p, d_goal) or self._reversing()
        if stuck is not None:
            self._recoveries += 1
            self._recovering = True
            self._recover_from = p
            self._margin_level = min(self._margin_level + 1, 3)
            self._detector.reset()
            self._reversals.clear()
            if not self._plan(p, g, obs, f'{stuck.value} detected'):
                return self._fail(p, obs, forces)
        elif self._needs_plan(p, g, obs, fresh):
            if not self._plan(p, g, obs, 'new plan'):
                return self._fail(p, obs, forces)
        elif self._search is not None and not self._advance_search():
            return self._fail(p, obs, forces)

        motion = p - self._last_pos if self._last_pos is not None else _ZERO
        self._last_pos = p
        direction = self._clearance_projection(p, obs, self._desired(p, g, d_goal, forces),
                                               motion)
        if not direction.any() and self._search is None:
            # Wedged: recover at once, without the field's push (a pending bounded plan is
            # left to finish: restarting it every step would never let it end).
            self._recovering = True
            self._recover_from = p
            self._margin_level = min(self._margin_level + 1, 3)
            if not self._plan(p, g, obs, 'no admissible direction'):
                return self._fail(p, obs, forces)
            direction = self._clearance_projection(p, obs, self._desired(p, g, d_goal, forces),
                                                   motion)
        if self._last_dir is not None:
            self._reversals.append(bool(direction @ self._last_dir < -0.5))
        self._last_dir = direction
        state = NavState.RECOVERING if self._recovering else NavState.MOVING
        return self._out(forces, direction, state)

    # ----------------------------------------------------------------------------------------
    def _out(self, forces: Forces, direction: Vec2, state: NavState, detail: str = '') \
            -> NavOutput:
        return NavOutput(forces, direction, state, detail,
                         {'recoveries': float(self._recoveries), 'replans': float(self._replans),
                          'recovering': 1.0 if self._recovering else 0.0,
                          'waypoints': float(len(self._path)),
                          'plan_pending': 1.0 if self._search is not None else 0.0,
                          'plan_obstacles': float(self._plan_view.shape[0])})

    def _fail(self, p: Vec2, obs: ObstacleArray, forces: Forces) -> NavOutput:
        """No plan: back out, or stop for good.

        Backs out when the robot overlaps an obstacle (a late or noisy detection); otherwise the
        goal is enclosed or inside an obstacle and the navigator stops (``LOCAL_MINIMUM``).
        """
        if obs.shape[0]:
            diff = p - obs[:, :2]
            dist = np.hypot(diff[:, 0], diff[:, 1])
            inside = dist - self._radii <= 0.0
            if inside.any():
                self._terminal = None
                away = _unit((diff[inside] / np.maximum(dist[inside], 1e-300)[:, None]).sum(0))
                if away.any():
                    self._recovering = True
                    self._recover_from = p
                    self._path = []
                    return self._out(forces, away, NavState.RECOVERING,
                                     'overlapping an obstacle: backing out')
        state, detail = self._terminal or (NavState.LOCAL_MINIMUM, 'no collision-free path')
        self._terminal = (state, detail)
        return self._out(forces, _ZERO, state, detail)

    def _scene_changed(self, g: Vec2, obs: ObstacleArray) -> bool:
        """Goal or obstacles differ (by more than margin/4) from those of the last plan."""
        old, goal = self._plan_obstacles, self._plan_goal
        if old is None or goal is None or old.shape != obs.shape:
            return True
        if math.hypot(goal[0] - g[0], goal[1] - g[1]) > 0.25 * self.margin:
            return True
        return bool(obs.size) and float(np.max(np.abs(old - obs))) > 0.25 * self.margin

    def _reversing(self) -> NavState | None:
        """Oscillation seen early: at least 4 of the last 12 steps turned by more than 120°."""
        if len(self._reversals) < self._reversals.maxlen:  # type: ignore[operator]
            return None
        return NavState.OSCILLATION if sum(self._reversals) >= 4 else None

    def _desired(self, p: Vec2, g: Vec2, d_goal: float, forces: Forces) -> Vec2:
        """Layer 1: attraction ξ·d towards the sub-goal, plus the repulsion's sideways part.

        Without a plan (a bounded plan still pending, or none found within its budget) the
        sub-goal is the goal itself: the clearance projection keeps the robot off obstacles.
        """
        while len(self._path) > 1:
            wp = self._path[0]
            if math.hypot(wp[0] - p[0], wp[1] - p[1]) < self.step_hint or \
                    self._circles.segment_min_clearance(p, self._path[1]) \
                    > 0.5 * self._plan_margin:
                self._path.pop(0)
                if math.hypot(p[0] - self._recover_from[0], p[1] - self._recover_from[1]) \
                        > self.margin:
                    self._recovering = False    # moved on along the plan: recovery is over
            else:
                break
        a = _unit((self._path[0] if self._path else g) - p)
        if self._recovering:
            return a
        rep = forces.repulsive
        opposing = float(rep @ a)
        if opposing < 0.0:
            rep = rep - opposing * a
        # Cap the push at the attraction's magnitude (a deflection of at most 45°): between
        # two close obstacles an uncapped barrier would bounce the robot from side to side.
        attraction = self.params.xi * d_goal
        size = math.hypot(rep[0], rep[1])
        if size > attraction:
            rep = rep * (attraction / size)
        return _unit(attraction * a + rep)

    def _needs_plan(self, p: Vec2, g: Vec2, obs: ObstacleArray, fresh: bool) -> bool:
        """Re-plan when obstacles or the goal changed, or the sub-goal went out of sight.

        Obstacles count as changed when their number changes or one moves by more than a
        quarter of the margin (detection noise below that keeps the plan).
        """
        old = self._plan_obstacles
        goal_moved = self._plan_goal is None or math.hypot(
            self._plan_goal[0] - g[0], self._plan_goal[1] - g[1]) > 0.25 * self.margin
        if self._search is not None:
            # A bounded plan is being computed: restart it only for a new goal.
            moved = math.hypot(*(self._search.goal - g)) > 0.25 * self.margin
            if moved:
                self._margin_level = 0
            return moved
        if old is None or not self._path or self._plan_goal is None:
            return True
        if goal_moved:
            self._margin_level = 0              # a new goal: full margin again
            return True
        if self._bounded:
            return self._bounded_plan_stale(p)
        view = self._plan_view
        if (fresh or self._bounded) and (old.shape != view.shape or (
                view.size and float(np.max(np.abs(old - view))) > 0.25 * self.margin)):
            return True
        return self._circles.segment_min_clearance(p, self._path[0]) <= 0.0

    def _clearance_projection(self, p: Vec2, obs: ObstacleArray, direction: Vec2,
                              motion: Vec2) -> Vec2:
        """Layer 3: limit motion towards obstacles closer than ``safety``; zero if impossible.

        Constraint per near obstacle, with outward normal n and clearance c:
        ``d·n ≥ −γ``, ``γ = clip((c − hard) / (safety − hard), 0, 1)``, ``hard = safety / 2``:
        no approach at all below ``hard``, a growing allowance up to ``safety`` (in paper mode a
        fixed step then never closes a clearance below one step). With a ``stop_distance``
        (a robot with inertia), ``motion`` — the last observed displacement — counts too:
        while it still carries the robot towards a near obstacle, the direction gets an outward
        component in proportion, so the robot brakes instead of sliding in. When projecting the
        direction onto the constraints fails, the best admissible of the two tangents of the
        nearest obstacle and the escape direction (away from all near obstacles) is used.
        """
        if not obs.shape[0] or not direction.any():
            return direction
        diff = p - obs[:, :2]
        dist = np.hypot(diff[:, 0], diff[:, 1])
        clear = dist - self._radii
        near = clear < self.safety
        if not near.any():
            return direction
        normals = diff[near] / np.maximum(dist[near], 1e-300)[:, None]
        hard = 0.5 * self.safety
        allow = np.clip((clear[near] - hard) / (self.safety - hard), 0.0, 1.0)
        d = direction
        if self._inertia:
            inward = np.clip(-(normals @ motion) / self.step_hint, 0.0, 1.0)
            d = _unit(direction + 2.0 * (inward @ normals))
        for _ in range(6):
            slack = normals @ d + allow
            k = int(np.argmin(slack))
            if slack[k] >= 0.0:
                break
            d = _rotate_onto(d, normals[k], float(allow[k]))
        if d.any() and float(np.min(normals @ d + allow)) >= -1e-9:
            return d
        k = int(np.argmin(clear[near]))
        tangent = np.array([-normals[k, 1], normals[k, 0]])
        escape = _unit((normals / np.maximum(clear[near], 1e-9)[:, None]).sum(axis=0))
        best, score = _ZERO, -math.inf
        for cand in (tangent, -tangent, escape):
            if cand.any() and float(np.min(normals @ cand + allow)) >= -1e-9:
                value = float(cand @ direction)
                if value > score:
                    best, score = cand, value
        return best

    @property
    def _bounded(self) -> bool:
        """True when there are too many obstacles for the exact plan (see :mod:`.replan`)."""
        return self._obs.shape[0] > self.budget.small_n

    def _view(self, p: Vec2, g: Vec2) -> ObstacleArray:
        """The obstacles plans take into account: all of them, or the bounded selection."""
        if not self._bounded:
            return self._obs
        sub_goal = self._path[0] if self._path else None
        return self._obs[select_for_plan(p, g, self._obs, self.budget, sub_goal=sub_goal,
                                             sticky=self._sticky)]

    def _remember(self, rows: ObstacleArray) -> None:
        """Keep obstacles that blocked a plan in every later selection (the newest first)."""
        if rows.shape[0]:
            self._sticky = np.vstack([rows, self._sticky])[:self.budget.sticky_max]

    def _bounded_plan_stale(self, p: Vec2) -> bool:
        """Bounded mode: re-plan when the plan is blocked, or every ``refresh_steps`` steps.

        The selection of obstacles changes as the robot moves, so "an obstacle changed" would
        re-plan nearly every step; instead the plan is kept while the sub-goal is in sight (all
        obstacles) and its later legs keep half the margin from the obstacles now selected.
        """
        if self._circles.segment_min_clearance(p, self._path[0]) <= 0.0:
            self._remember(self._obs[blocking([(p, self._path[0])], self._obs,
                                              self.params.robot_radius)])
            return True
        self._since_plan += 1
        if self._since_plan >= self.budget.refresh_steps:
            return True
        view = self._plan_view
        if len(self._path) < 2 or not view.shape[0]:
            return False
        radii = view[:, 2] + self.params.robot_radius + 0.5 * self._plan_margin
        return any(segment_min_clearance(a, b, view[:, :2], radii) < 0.0
                   for a, b in zip(self._path[:-1], self._path[1:], strict=True))

    def _start_search(self, p: Vec2, g: Vec2, room: float, reason: str) -> bool:
        """Begin a bounded plan over :attr:`_plan_view` (margins as :meth:`_plan`)."""
        rr = self.params.robot_radius
        margins = []
        for level in range(self._margin_level, 4):
            margin = min(self.margin / 2.0**level, 0.9 * room)
            if margin <= 0.0:
                break
            margins.append(margin)
        self._search = PlanSearch(p, g, self._plan_view, [rr + m for m in margins], self.budget)
        self._search_margins = margins
        self._search_reason = reason
        self._replans += 1
        return self._advance_search()

    def _advance_search(self) -> bool:
        """Run the pending bounded plan for one step's budget; False when no path exists."""
        search = self._search
        assert search is not None
        if not search.advance_step():
            return True                          # still pending: keep the previous plan
        self._search = None
        self._plan_obstacles = search.obstacles
        self._plan_goal = search.goal
        if search.exhausted:                     # no verdict within the budget: drive on the
            self._path = []                      # line to the goal and try again next step
            return True
        if search.path is None:
            why = _why_no_path(search.start, search.goal, self._plan_view,
                               self.params.robot_radius)
            self._terminal = (NavState.LOCAL_MINIMUM,
                              f'{self._search_reason}; no collision-free path to goal ({why})')
            return False
        path = list(search.path.waypoints)
        margin = self._search_margins[search.level]
        legs = list(zip([search.start, *path[:-1]], path, strict=True))
        blockers = blocking(legs, self._obs, self.params.robot_radius + 0.5 * margin)
        if len(blockers):                        # it crosses obstacles outside the selection:
            self._remember(self._obs[blockers])  # plan again with them (next steps)
            self._plan_view = self._view(search.start, search.goal)
            self._search = PlanSearch(search.start, search.goal, self._plan_view,
                                      [self.params.robot_radius + m for m in
                                       self._search_margins], self.budget)
            return True
        self._path = path
        self._plan_margin = margin
        self._since_plan = 0
        return True

    def _plan(self, p: Vec2, g: Vec2, obs: ObstacleArray, reason: str) -> bool:
        """Visibility-graph sub-goals around the circles inflated by a margin.

        The margin halves with every recovery (down to 1/8) and never exceeds 90 % of the
        clearance of the robot or the goal, so a goal close to an obstacle stays plannable.
        Returns False (and goes terminal) when no collision-free path exists.
        """
        rr = self.params.robot_radius
        room = math.inf
        if obs.shape[0]:
            for point in (p, g):
                gaps = np.hypot(*(point - obs[:, :2]).T) - obs[:, 2] - rr
                room = min(room, float(gaps.min()))
        if self._bounded:
            return self._start_search(p, g, room, reason)
        path = None
        margin = 0.0
        for level in range(self._margin_level, 4):
            margin = min(self.margin / 2.0**level, 0.9 * room)
            if margin <= 0.0:
                break
            path = shortest_path(p, g, obs, rr + margin, sides=16)
            if path is not None:
                break
        self._replans += 1
        self._plan_obstacles = obs.copy()
        self._plan_goal = g.copy()
        if path is None:
            why = _why_no_path(p, g, obs, rr)
            self._terminal = (NavState.LOCAL_MINIMUM,
                              f'{reason}; no collision-free path to goal ({why})')
            return False
        kept = self._route_kept(p, g, obs, path) if reason == 'new plan' else None
        self._path = kept or list(path.waypoints)
        self._plan_margin = margin
        return True

    # A re-plan for a changed scene keeps the route it follows while that one is still free
    # and at most this much longer than the new shortest (fraction of the new length), ...
    ROUTE_KEEP = 0.15
    # ... the goal moved at most this many margins (a target estimate refined; 0.1 m on the
    # robot, margin 0.08 m) ...
    ROUTE_KEEP_GOAL = 1.25
    # ... and it is free for the segments that begin within this many rho0 (1 m on the
    # robot), ...
    ROUTE_KEEP_AHEAD = 1.25
    # ... free meaning: no closer than the robot's radius less this many margins (2 cm on the
    # robot). Plans from a squeezed start touch their circles (fig10: margin 3 mm beside the
    # wall); refined estimates then overlap them by millimetres. The route is a guide: the
    # clearance projection and the planner's safety filter keep the robot out of every circle.
    ROUTE_KEEP_SLACK = 0.25

    def _route_kept(self, p: Vec2, g: Vec2, obs: ObstacleArray,
                    path: ShortestPath) -> list[Vec2] | None:
        """The current route, if a scene-change re-plan should not switch to ``path``.

        Two ways round an obstacle of nearly the same length swap places with every small
        change of the estimates (a radius refined, a track added far off, the target's
        estimate moving a few cm): the robot turned to one, then the other, and back
        (launched fig10: loops at the start). The route followed (its end moved to the new
        goal) is kept while its next ``ROUTE_KEEP_AHEAD`` × rho0 stay free
        (``ROUTE_KEEP_SLACK``; farther on, a re-plan on the way decides) and it is at most
        ``ROUTE_KEEP`` longer than the new one. Only against a new plan that leaves on the
        other side of the line to the goal (its first waypoint), and only for a changed
        scene: not after a stuck detection or a wedge (those need another way), nor for a
        goal that moved farther than ``ROUTE_KEEP_GOAL`` margins.
        """
        old = self._path
        if not old or \
                math.hypot(old[-1][0] - g[0], old[-1][1] - g[1]) > \
                self.ROUTE_KEEP_GOAL * self.margin:
            return None
        route = [*(np.asarray(w, dtype=np.float64) for w in old[:-1]), g.copy()]
        def side(w: Vec2) -> float:   # > 0: left of the line from p to g
            return float((g[0] - p[0]) * (w[1] - p[1]) - (g[1] - p[1]) * (w[0] - p[0]))

        if side(path.waypoints[0]) * side(route[0]) >= 0.0:
            return None   # the new plan leaves on the same side: it is the fresher one
        points = [p, *route]
        legs = list(itertools.pairwise(points))
        length = sum(float(math.hypot(*(b - a))) for a, b in legs)
        if length > (1.0 + self.ROUTE_KEEP) * path.length:
            return None
        if obs.shape[0]:
            centres = obs[:, :2]
            radii = obs[:, 2] + self.params.robot_radius - self.ROUTE_KEEP_SLACK * self.margin
            ahead = 0.0
            for a, b in legs:
                if ahead >= self.ROUTE_KEEP_AHEAD * self.params.rho0:
                    break
                if segment_min_clearance(a, b, centres, radii) < 0.0:
                    return None
                ahead += float(math.hypot(*(b - a)))
        return route


def _why_no_path(p: Vec2, g: Vec2, obs: ObstacleArray, robot_radius: float) -> str:
    """Why a plan failed, for the state detail: the start or goal without room, or enclosed."""
    for name, point in (('the robot', p), ('the goal', g)):
        if obs.shape[0]:
            gaps = np.hypot(*(point - obs[:, :2]).T) - obs[:, 2] - robot_radius
            k = int(np.argmin(gaps))
            if gaps[k] <= 0.0:
                x, y, r = obs[k]
                return (f'{name} at ({point[0]:.3f}, {point[1]:.3f}) has {gaps[k]:.3f} m to the '
                        f'obstacle at ({x:.3f}, {y:.3f}) r {r:.3f}')
    return f'the goal at ({g[0]:.3f}, {g[1]:.3f}) is enclosed'


def make_navigator(method: Method | str, params: ApfParams, step_hint: float | None = None,
                   window: int = 40, stop_distance: float | None = None) \
        -> ApfNavigator | RobustNavigator:
    """Create the navigator of a model.

    Args:
        method: model name or ``Method``.
        params: model parameters (any consistent length unit).
        step_hint: expected distance travelled per ``step`` call (the simulator's fixed step,
            or max speed × control period on the robot); default ``rho0 / 60``.
        window: steps without progress before a local minimum / oscillation is declared.
        stop_distance: (robust) distance the robot needs to stop, e.g. v²/(2a) + v·period;
            default 2·step_hint. Below this clearance robust allows no motion towards an
            obstacle.

    Returns:
        A fresh navigator (state lives only in this object).
    """
    method = Method(method)
    hint = default_step_hint(params) if step_hint is None else float(step_hint)
    if hint <= 0.0:
        raise ValueError(f'step_hint must be > 0, got {hint}')
    if method is Method.ROBUST:
        return RobustNavigator(params, hint, window, stop_distance)
    return ApfNavigator(method, params, hint, window)
