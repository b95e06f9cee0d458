"""Bounded re-planning for the ``robust`` navigator when many obstacles are known.

The exact plan (``geometry.shortest_path``: every pair of polygon vertices tested against every
circle, O((16·N)²·N)) costs about a millisecond with 10 obstacles, 15 ms with 20, a second with
200 and minutes with 1000. A camera that sees a hedge or a green carpet reports hundreds of
blobs, so above :attr:`PlanBudget.small_n` obstacles the navigator plans like this instead:

* **Which obstacles** (:func:`select_for_plan`): the ``near_k`` nearest to the robot, the
  ``corridor_k`` nearest to the straight start–goal line (smallest detour
  ``|o − p| + |o − g| − |g − p|``, an ellipse around the line), the ``path_k`` nearest to the
  segment towards the current sub-goal, and the (at most ``sticky_max``) obstacles that blocked
  an earlier plan. A path found over the selection is checked against *every* obstacle
  (:func:`blocking`) before it is used; the ones it enters are remembered and the search runs
  again with them, so a plan never knowingly crosses an obstacle outside its selection.
  The plan is a receding-horizon one: the robot re-plans as obstacles enter the selection, and
  the navigator's clearance projection and the planner's safety filter still see every obstacle.
  No path among a subset means no path among all (more circles only block more), so "no
  collision-free path" stays a sound verdict.
* **How** (:class:`PlanSearch`): A* over the same visibility graph (circumscribed ``sides``-gons
  around the inflated circles; Euclidean heuristic, so the path is a shortest one on the graph),
  with edges tested lazily, only from the vertex being expanded. The search is resumable:
  :meth:`PlanSearch.advance` runs at most a given number of vertex expansions and returns, so a
  navigator step costs at most ``expansions_per_step`` expansions of at most
  ``(sides · K + 2) × K`` segment–circle tests each (K ≤ near_k + corridor_k + path_k); a search
  that has not finished after ``max_expansions`` gives up (no verdict, the navigator keeps
  driving on its fallback and tries again). While a search is pending the navigator follows its
  previous plan, or the straight line to the goal, through its clearance projection.

Pure numpy; the work per call is bounded by the budget, whatever the number of obstacles.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from .api import ObstacleArray, Vec2
from .geometry import ShortestPath, endpoints_free, graph_points


@dataclass(frozen=True)
class PlanBudget:
    """How much planning one navigator step may do.

    Attributes:
        small_n: up to this many obstacles the exact, synchronous plan over all of them is used
            (the navigator's behaviour with few obstacles is unchanged).
        near_k: obstacles nearest to the robot in a bounded plan.
        corridor_k: obstacles nearest to the start–goal line in a bounded plan.
        path_k: obstacles nearest to the segment to the current sub-goal.
        expansions_per_step: A* vertex expansions per navigator step, at most.
        tests_per_step: segment–circle tests per navigator step, at most (an expansion tests
            every open vertex against every selected circle; fewer expansions run when the
            selection is large).
        max_expansions: expansions after which a search gives up (per search, all margins).
        sides: polygon sides per circle (as the exact plan).
        refresh_steps: a bounded plan that is still valid is re-computed after this many
            steps anyway (obstacles that came into the selection may allow a shorter one).
        sticky_max: obstacles remembered because they blocked a plan (selected from then on).
        sticky_match_m: an obstacle within this distance of a remembered one is selected.
    """

    small_n: int = 12
    near_k: int = 10
    corridor_k: int = 8
    path_k: int = 6
    expansions_per_step: int = 24
    tests_per_step: int = 200_000
    max_expansions: int = 1500
    sides: int = 16
    refresh_steps: int = 20
    sticky_max: int = 40
    sticky_match_m: float = 0.1

    def __post_init__(self) -> None:
        for name in ('near_k', 'corridor_k', 'path_k', 'expansions_per_step', 'tests_per_step',
                     'max_expansions', 'refresh_steps'):
            if getattr(self, name) < 1:
                raise ValueError(f'PlanBudget.{name} must be >= 1, got {getattr(self, name)}')
        if self.sides < 4 or self.small_n < 0:
            raise ValueError(f'PlanBudget: sides must be >= 4 and small_n >= 0, got '
                             f'{self.sides}, {self.small_n}')


def _nearest(score: np.ndarray, k: int) -> np.ndarray:
    if k >= len(score):
        return np.arange(len(score))
    return np.argpartition(score, k - 1)[:k]


def select_for_plan(position: Vec2, goal: Vec2, obstacles: ObstacleArray, budget: PlanBudget, *,
                    sub_goal: Vec2 | None = None, sticky: ObstacleArray | None = None
                    ) -> np.ndarray:
    """Indices (ascending) of the obstacles a bounded plan takes into account.

    Args:
        position: robot position (2,).
        goal: goal (2,).
        obstacles: (N, 3) x, y, radius.
        budget: how many of each kind.
        sub_goal: the current plan's first waypoint, if any.
        sticky: (S, 3) obstacles that blocked an earlier plan; the obstacle nearest to each
            (within ``sticky_match_m``) is selected too, so plans do not flip between two
            subsets that each miss what blocks the other's path.
    """
    n = obstacles.shape[0]
    if n <= budget.near_k + budget.corridor_k:
        return np.arange(n)
    centres, radii = obstacles[:, :2], obstacles[:, 2]
    to_p = np.hypot(centres[:, 0] - position[0], centres[:, 1] - position[1])
    to_g = np.hypot(centres[:, 0] - goal[0], centres[:, 1] - goal[1])
    line = math.hypot(goal[0] - position[0], goal[1] - position[1])
    parts = [_nearest(to_p - radii, budget.near_k),
             _nearest(to_p + to_g - line - 2.0 * radii, budget.corridor_k)]
    if sub_goal is not None:
        ab = np.asarray(sub_goal, dtype=np.float64) - position
        rel = centres - position
        l2 = float(ab @ ab)
        t = np.clip(rel @ ab / l2, 0.0, 1.0) if l2 > 0.0 else np.zeros(n)
        off = rel - t[:, None] * ab
        parts.append(_nearest(np.hypot(off[:, 0], off[:, 1]) - radii, budget.path_k))
    if sticky is not None and len(sticky):
        tol = budget.sticky_match_m
        lo, hi = sticky[:, :2].min(axis=0) - tol, sticky[:, :2].max(axis=0) + tol
        box = np.flatnonzero((centres[:, 0] >= lo[0]) & (centres[:, 0] <= hi[0])
                             & (centres[:, 1] >= lo[1]) & (centres[:, 1] <= hi[1]))
        if len(box):
            dx = np.subtract.outer(centres[box, 0], sticky[:, 0])        # (B, S)
            dy = np.subtract.outer(centres[box, 1], sticky[:, 1])
            d2 = dx * dx + dy * dy
            best = np.argmin(d2, axis=0)
            parts.append(box[best[d2[best, np.arange(len(sticky))] <= tol * tol]])
    return np.unique(np.concatenate(parts))


def blocking(legs: list[tuple[Vec2, Vec2]], obstacles: ObstacleArray, inflate: float
             ) -> np.ndarray:
    """Indices of the obstacles (radius + ``inflate``) that a polyline's legs enter."""
    hit = np.zeros(obstacles.shape[0], dtype=bool)
    if not len(hit):
        return np.flatnonzero(hit)
    centres, radii = obstacles[:, :2], obstacles[:, 2] + inflate
    for a, b in legs:
        ab = b - a
        rel = centres - a
        l2 = float(ab @ ab)
        t = np.clip(rel @ ab / l2, 0.0, 1.0) if l2 > 0.0 else np.zeros(len(rel))
        off = rel - t[:, None] * ab
        hit |= np.hypot(off[:, 0], off[:, 1]) < radii
    return np.flatnonzero(hit)


def _blocked_from(a: np.ndarray, bs: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                  tol: float) -> np.ndarray:
    """(C,) bool: the segment a → bs[i] enters a circle (strictly, as the exact plan)."""
    ab = bs - a                                                       # (C, 2)
    l2 = np.einsum('ij,ij->i', ab, ab)
    rel = centres - a                                                 # (K, 2)
    t = (ab @ rel.T) / np.where(l2 > 0.0, l2, 1.0)[:, None]           # (C, K)
    np.clip(t, 0.0, 1.0, out=t)
    cx = rel[None, :, 0] - t * ab[:, None, 0]
    cy = rel[None, :, 1] - t * ab[:, None, 1]
    return np.any(cx * cx + cy * cy < (radii - tol)[None, :] ** 2, axis=1)


class _AStar:
    """One margin level: lazy A* from node 0 (start) to node 1 (goal)."""

    def __init__(self, start: Vec2, goal: Vec2, obstacles: ObstacleArray, inflate: float,
                 sides: int, *, escape: bool = False) -> None:
        self.done = False
        self.path: ShortestPath | None = None
        centres = obstacles[:, :2]
        radii = obstacles[:, 2] + inflate
        self.centres, self.radii = centres, radii
        self.tol = 1e-9 * (1.0 + float(np.max(radii))) if len(radii) else 0.0
        if not endpoints_free(start, goal, centres, radii):
            self.done = True           # start or goal inside a circle: no path at this margin
            return
        self.points = graph_points(start, goal, centres, radii, sides, escape=escape)
        if not _blocked_from(self.points[0], self.points[1:2], centres, radii, self.tol)[0]:
            self.done = True
            self.path = ShortestPath(float(math.hypot(*(goal - start))), goal[None, :].copy())
            return
        m = len(self.points)
        self.h = np.hypot(self.points[:, 0] - goal[0], self.points[:, 1] - goal[1])
        self.g = np.full(m, np.inf)
        self.g[0] = 0.0
        self.parent = np.full(m, -1)
        self.closed = np.zeros(m, dtype=bool)
        self.heap: list[tuple[float, int]] = [(float(self.h[0]), 0)]

    def expand(self) -> None:
        """Expand one vertex (or finish)."""
        while self.heap:
            f, u = heapq.heappop(self.heap)
            if not self.closed[u] and f <= self.g[u] + self.h[u] + 1e-12:
                break
        else:
            self.done = True           # open set empty: not connected at this margin
            return
        if u == 1:
            self.done = True
            chain = [1]
            while chain[-1] != 0:
                chain.append(int(self.parent[chain[-1]]))
            self.path = ShortestPath(float(self.g[1]), self.points[chain[-2::-1]].copy())
            return
        self.closed[u] = True
        cand = np.flatnonzero(~self.closed)
        pts = self.points[cand]
        new = self.g[u] + np.hypot(pts[:, 0] - self.points[u, 0], pts[:, 1] - self.points[u, 1])
        better = new < self.g[cand]
        cand, new = cand[better], new[better]
        if not len(cand):
            return
        free = ~_blocked_from(self.points[u], self.points[cand], self.centres, self.radii,
                              self.tol)
        for v, gv in zip(cand[free].tolist(), new[free].tolist(), strict=True):
            self.g[v] = gv
            self.parent[v] = u
            heapq.heappush(self.heap, (gv + float(self.h[v]), v))


class PlanSearch:
    """A resumable shortest-path search over a fixed set of circles, trying margins in turn.

    Args:
        start: start (2,).
        goal: goal (2,).
        obstacles: (K, 3) the selected obstacles.
        inflations: radii added to the circles, tried in order until one has a path (the
            robot radius plus a margin that halves from level to level).
        budget: sides and the expansion limits.
    """

    def __init__(self, start: Vec2, goal: Vec2, obstacles: ObstacleArray,
                 inflations: list[float], budget: PlanBudget) -> None:
        self.start = np.asarray(start, dtype=np.float64).copy()
        self.goal = np.asarray(goal, dtype=np.float64).copy()
        self.obstacles = obstacles.copy()
        self._inflations = list(inflations)
        self._budget = budget
        self.expansions = 0
        self.level = 0                 # index into inflations of the current / final search
        self._escape = False           # this level's second try: with escape rings
        self.path: ShortestPath | None = None
        self.exhausted = False         # gave up after max_expansions: no verdict
        self.done = not self._inflations
        self._search: _AStar | None = None
        if not self.done:
            self._search = _AStar(self.start, self.goal, self.obstacles, self._inflations[0],
                                  budget.sides)
            self._settle()

    def _settle(self) -> None:
        """Move on while the current search is finished without a path.

        Each margin is tried as ``shortest_path`` does: the plain graph, then with escape rings
        (``geometry.graph_points``), so both planners find the same path.
        """
        while self._search is not None and self._search.done:
            if self._search.path is not None:
                self.path, self.done = self._search.path, True
                return
            if not self._escape:
                self._escape = True
            else:
                self.level, self._escape = self.level + 1, False
            if self.level >= len(self._inflations):
                self.done, self._search = True, None
                return
            self._search = _AStar(self.start, self.goal, self.obstacles,
                                  self._inflations[self.level], self._budget.sides,
                                  escape=self._escape)

    def advance_step(self) -> bool:
        """One navigator step's share of the work (the budget's expansions and tests)."""
        search = self._search
        if search is None or search.done:
            return self.advance(1)
        per_expansion = max(1, len(search.points) * len(search.radii))
        return self.advance(min(self._budget.expansions_per_step,
                                max(1, self._budget.tests_per_step // per_expansion)))

    def advance(self, expansions: int) -> bool:
        """Run at most ``expansions`` vertex expansions; True once the search has ended."""
        for _ in range(expansions):
            if self.done or self._search is None:
                break
            if self.expansions >= self._budget.max_expansions:
                self.done, self.exhausted, self._search = True, True, None
                break
            self._search.expand()
            self.expansions += 1
            self._settle()
        return self.done
