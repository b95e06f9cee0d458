"""Navigators: turn a force model into a direction per step, with stuck detection.

* Paper models (``khatib``, ``krogh``, ``sfeir``, ``sun_gauss``, ``sun``): the direction is the
  unit total force. A ``StuckDetector`` watches the progress; when the robot is stuck the
  navigator stops for good with ``LOCAL_MINIMUM`` or ``OSCILLATION`` (the paper has no recovery).
* ``robust`` (ours): three layers, all in the goal's frame (so rotation invariant) and all
  thresholds derived from ``ApfParams`` and ``step_hint`` (so scale-free):

  1. *Guided field*: attraction ``ξ·d`` points at the goal, or — when the straight segment to
     the goal is blocked by an obstacle inflated by a margin — at the tangent of the first
     blocking circle, on the side the goal lies (a remembered side breaks exact ties, which the
     paper's world-frame α, β cannot do on an axis). The tangent ray is rotated further while it
     is blocked, so a chain of overlapping circles is passed as one. Repulsion is eq. 8
     (Gaussian-attenuated, so the goal stays reachable near an obstacle) with the component that
     opposes the guided direction removed: it may push sideways, never backwards, so the force
     cannot balance to zero away from the goal.
  2. *Watchdog and recovery*: the ``StuckDetector`` (same as for the paper models) flags a local
     minimum or an oscillation; the navigator then plans a visibility-graph path around the
     inflated circles from where it is and follows it (state ``RECOVERING``) until the goal is in
     sight, then returns to the field. Obstacles that move or appear trigger a re-plan. After
     ``max_field_retries`` recoveries it keeps following plans until the goal. It stops
     (``LOCAL_MINIMUM``) only when no collision-free path exists.
  3. *Safety filter*: any component of the direction towards an obstacle closer than
     ``2·step_hint`` is projected out; if no admissible direction remains, it recovers.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from .api import ApfParams, Forces, Method, NavOutput, NavState, ObstacleArray, Vec2
from .forces import as_obstacles, compute_forces
from .geometry import segment_clearances, shortest_path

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
    """Our method (see the module docstring): guided field + watchdog recovery + safety filter."""

    method = Method.ROBUST

    def __init__(self, params: ApfParams, step_hint: float, window: int = 40,
                 max_field_retries: int = 3) -> None:
        self.params = params
        self.step_hint = step_hint
        self.margin = max(2.0 * step_hint, 0.1 * params.rho0)   # tangent / planning margin
        self.safety = 2.0 * step_hint                            # no inward motion below this
        self.max_field_retries = max_field_retries
        self._detector = StuckDetector(step_hint, window)
        self.reset()

    def reset(self) -> None:
        """Forget the history (new goal, new run)."""
        self._detector.reset()
        self._side = 1.0
        self._side_anchor: Vec2 | None = None
        self._path: list[Vec2] = []
        self._plan_obstacles: ObstacleArray | None = None
        self._recovering = False
        self._recoveries = 0
        self._margin_level = 0
        self._terminal: tuple[NavState, str] | None = None

    # ----------------------------------------------------------------------------------------
    def step(self, position: Vec2, goal: Vec2, obstacles: ObstacleArray) -> NavOutput:
        """One step: guided field, or the recovery path; always through the safety filter."""
        p = np.asarray(position, dtype=np.float64)
        g = np.asarray(goal, dtype=np.float64)
        obs = as_obstacles(obstacles)
        forces = compute_forces(Method.ROBUST, p, g, obs, self.params)
        to_goal = g - p
        d_goal = math.hypot(to_goal[0], to_goal[1])
        if self._terminal is not None:
            return self._out(forces, _ZERO, self._terminal[0], self._terminal[1])
        if d_goal <= 1e-9 * self.params.rho0:
            return self._out(forces, _ZERO, NavState.MOVING, 'at the goal')

        stuck = self._detector.update(p, d_goal)
        if stuck is not None:
            self._margin_level += 1 if self._recovering else 0
            if not self._start_recovery(p, g, obs, f'{stuck.value} detected'):
                return self._out(forces, _ZERO, self._terminal[0], self._terminal[1]) \
                    if self._terminal else self._out(forces, _ZERO, NavState.LOCAL_MINIMUM)

        if self._recovering and self._obstacles_changed(obs) \
                and not self._start_recovery(p, g, obs, 'obstacles changed', count=False):
            return self._out(forces, _ZERO, *self._terminal_or_default())

        if self._recovering:
            desired = self._follow_path(p, g, obs)
        else:
            desired = self._guided(p, g, obs, forces)
        direction = self._safety_filter(p, obs, desired)
        if not direction.any():
            if not self._start_recovery(p, g, obs, 'no admissible direction'):
                return self._out(forces, _ZERO, *self._terminal_or_default())
            direction = self._safety_filter(p, obs, self._follow_path(p, g, obs))
        state = NavState.RECOVERING if self._recovering else NavState.MOVING
        return self._out(forces, direction, state)

    # ----------------------------------------------------------------------------------------
    def _out(self, forces: Forces, direction: Vec2, state: NavState, detail: str = '') \
            -> NavOutput:
        return NavOutput(forces, direction, state, detail,
                         {'recoveries': float(self._recoveries),
                          'recovering': 1.0 if self._recovering else 0.0})

    def _terminal_or_default(self) -> tuple[NavState, str]:
        return self._terminal or (NavState.LOCAL_MINIMUM, 'no collision-free path')

    def _guided(self, p: Vec2, g: Vec2, obs: ObstacleArray, forces: Forces) -> Vec2:
        """Layer 1: attraction along the goal or the blocking circle's tangent + sideways push."""
        to_goal = g - p
        d_goal = math.hypot(to_goal[0], to_goal[1])
        u = to_goal / d_goal
        a = u
        if obs.shape[0]:
            a = self._tangent_direction(p, g, obs, u, d_goal)
        rep = forces.repulsive
        opposing = float(rep @ a)
        if opposing < 0.0:
            rep = rep - opposing * a
        return _unit(self.params.xi * d_goal * a + rep)

    def _tangent_direction(self, p: Vec2, g: Vec2, obs: ObstacleArray, u: Vec2,
                           d_goal: float) -> Vec2:
        rel = obs[:, :2] - p
        dist = np.hypot(rel[:, 0], rel[:, 1])
        gdist = np.hypot(*(obs[:, :2] - g).T)
        radius = obs[:, 2] + self.params.robot_radius
        eps = 1e-6 * self.margin
        # Blocking radius: inflated by the margin, shrunk so neither end point lies inside.
        rb = np.minimum(radius + self.margin, np.minimum(dist, gdist) - eps)
        ray, length = u, d_goal
        side = 0.0
        for _ in range(obs.shape[0] + 1):
            along = rel @ ray
            cross = ray[0] * rel[:, 1] - ray[1] * rel[:, 0]        # > 0: centre left of ray
            blocked = (along > 0.0) & (along < length) & (np.abs(cross) < rb)
            if not blocked.any():
                break
            entry = np.where(blocked, along - np.sqrt(np.maximum(rb**2 - cross**2, 0.0)), np.inf)
            k = int(np.argmin(entry))
            if side == 0.0:
                side = self._choose_side(obs[k], float(cross[k]), float(rb[k]))
            phi = math.asin(min(1.0, max(rb[k], 0.0) / dist[k]))
            c, s = math.cos(side * phi), math.sin(side * phi)
            to_c = rel[k] / dist[k]
            ray = np.array([c * to_c[0] - s * to_c[1], s * to_c[0] + c * to_c[1]])
            length = math.sqrt(max(dist[k] ** 2 - rb[k] ** 2, 0.0))
            if length <= eps:
                break
        return ray

    def _choose_side(self, obstacle: np.ndarray, cross: float, rb: float) -> float:
        """+1 rotates the ray counter-clockwise (pass with the obstacle on the right)."""
        anchor = self._side_anchor
        same = anchor is not None and math.hypot(obstacle[0] - anchor[0],
                                                 obstacle[1] - anchor[1]) <= max(obstacle[2], rb)
        if same and abs(cross) < 0.5 * rb:
            side = self._side                        # ambiguous: keep the committed side
        elif cross != 0.0:
            side = -math.copysign(1.0, cross)        # go round on the goal's side
        else:
            side = self._side
        self._side, self._side_anchor = side, obstacle[:2].copy()
        return side

    def _safety_filter(self, p: Vec2, obs: ObstacleArray, direction: Vec2) -> Vec2:
        """Layer 3: remove motion towards obstacles closer than ``safety``; zero if impossible."""
        if not obs.shape[0] or not direction.any():
            return direction
        diff = p - obs[:, :2]
        dist = np.hypot(diff[:, 0], diff[:, 1])
        near = (dist - obs[:, 2] - self.params.robot_radius) < self.safety
        if not near.any():
            return direction
        normals = diff[near] / np.maximum(dist[near], 1e-300)[:, None]
        d = direction.copy()
        for _ in range(4):
            dots = normals @ d
            k = int(np.argmin(dots))
            if dots[k] >= 0.0:
                break
            d = d - dots[k] * normals[k]
        if np.min(normals @ d) < -1e-9 or math.hypot(d[0], d[1]) < 1e-6:
            return _ZERO
        return _unit(d)

    # ----------------------------------------------------------------------------------------
    def _start_recovery(self, p: Vec2, g: Vec2, obs: ObstacleArray, reason: str,
                        count: bool = True) -> bool:
        """Plan a path around the inflated circles; False (and terminal) when none exists."""
        rr = self.params.robot_radius
        room = math.inf
        if obs.shape[0]:
            for point in (p, g):
                gaps = np.hypot(*(point - obs[:, :2]).T) - obs[:, 2] - rr
                room = min(room, float(gaps.min()))
        path = None
        for level in range(self._margin_level, 4):
            margin = min(self.margin / 2.0**level, 0.9 * room)
            if margin <= 0.0:
                break
            path = shortest_path(p, g, obs, rr + margin, sides=12)
            if path is not None:
                break
        if path is None:
            self._terminal = (NavState.LOCAL_MINIMUM, f'{reason}; no collision-free path to goal')
            self._recovering = False
            return False
        self._path = list(path.waypoints)
        self._plan_obstacles = obs.copy()
        self._recovering = True
        self._detector.reset()
        if count:
            self._recoveries += 1
        return True

    def _obstacles_changed(self, obs: ObstacleArray) -> bool:
        old = self._plan_obstacles
        if old is None or old.shape != obs.shape:
            return True
        return bool(obs.size) and float(np.max(np.abs(old - obs))) > 0.25 * self.margin

    def _follow_path(self, p: Vec2, g: Vec2, obs: ObstacleArray) -> Vec2:
        """Head for the next visible waypoint; leave recovery once the goal is in sight."""
        rr = self.params.robot_radius
        while len(self._path) > 1:
            near_wp = math.hypot(*(self._path[0] - p)) < self.step_hint
            ahead = segment_clearances(p, self._path[1], obs, rr)
            if near_wp or not ahead.size or float(ahead.min()) > 0.5 * self.margin:
                self._path.pop(0)
            else:
                break
        to_goal = segment_clearances(p, g, obs, rr)
        if len(self._path) <= 1 and self._recoveries <= self.max_field_retries and (
                not to_goal.size or float(to_goal.min()) > 0.5 * self.margin):
            self._recovering = False
            self._margin_level = 0
        return _unit(self._path[0] - p) if self._path else _unit(g - p)


def make_navigator(method: Method | str, params: ApfParams, step_hint: float | None = None,
                   window: int = 40) -> ApfNavigator | RobustNavigator:
    """Create the navigator of a model.

    Args:
        method: model name or ``Method``.
        params: model parameters (any consistent length unit).
        step_hint: expected distance travelled per ``step`` call (the simulator's fixed step,
            or max speed × control period on the robot); default ``rho0 / 60``.
        window: steps without progress before a local minimum / oscillation is declared.

    Returns:
        A fresh navigator (state lives only in this object).
    """
    method = Method(method)
    hint = default_step_hint(params) if step_hint is None else float(step_hint)
    if hint <= 0.0:
        raise ValueError(f'step_hint must be > 0, got {hint}')
    if method is Method.ROBUST:
        return RobustNavigator(params, hint, window)
    return ApfNavigator(method, params, hint, window)
