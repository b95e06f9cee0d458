"""Plane geometry over circular obstacles: clearances, segment tests, shortest paths.

Independent of the potential fields: the benchmark uses ``shortest_path`` as the reference
path length, and the ``robust`` navigator uses it to recover from a detected local minimum.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .api import ObstacleArray, Vec2


def clearances(position: Vec2, obstacles: ObstacleArray, robot_radius: float) -> np.ndarray:
    """Clearance between the robot's circle and every obstacle's circle (negative = overlap)."""
    if obstacles.shape[0] == 0:
        return np.zeros(0)
    diff = position - obstacles[:, :2]
    return np.hypot(diff[:, 0], diff[:, 1]) - obstacles[:, 2] - robot_radius


def segment_clearances(a: Vec2, b: Vec2, obstacles: ObstacleArray,
                       robot_radius: float) -> np.ndarray:
    """Smallest clearance of every obstacle to a robot swept along the segment a → b."""
    if obstacles.shape[0] == 0:
        return np.zeros(0)
    ab = b - a
    length2 = float(ab @ ab)
    rel = obstacles[:, :2] - a
    t = (rel @ ab / length2).clip(0.0, 1.0) if length2 > 0.0 else np.zeros(len(rel))
    closest = rel - t[:, None] * ab
    return np.hypot(closest[:, 0], closest[:, 1]) - obstacles[:, 2] - robot_radius


def segment_min_clearance(a: Vec2, b: Vec2, centres: np.ndarray, radii: np.ndarray) -> float:
    """Smallest clearance of a point swept along a → b to circles (radii already inflated).

    The fast path of ``segment_clearances`` for per-step use; ``inf`` without circles.
    """
    if len(radii) == 0:
        return math.inf
    ab = b - a
    length2 = float(ab @ ab)
    rel = centres - a
    if length2 > 0.0:
        t = (rel @ ab / length2).clip(0.0, 1.0)
        rel = rel - t[:, None] * ab
    return float((np.hypot(rel[:, 0], rel[:, 1]) - radii).min())


class Circles:
    """Circles prepared for fast per-step segment tests (radii already inflated).

    Below ``small`` circles a plain Python loop beats numpy's per-call overhead.
    """

    def __init__(self, centres: np.ndarray, radii: np.ndarray, small: int = 12) -> None:
        self.centres = centres
        self.radii = radii
        self.rows: list[tuple[float, float, float]] | None = (
            [(float(x), float(y), float(r)) for (x, y), r in zip(centres, radii, strict=True)]
            if len(radii) <= small else None)

    def segment_min_clearance(self, a: Vec2, b: Vec2) -> float:
        """Same as the module function ``segment_min_clearance``."""
        if self.rows is None:
            return segment_min_clearance(a, b, self.centres, self.radii)
        ax, ay = float(a[0]), float(a[1])
        abx, aby = float(b[0]) - ax, float(b[1]) - ay
        length2 = abx * abx + aby * aby
        best = math.inf
        for cx, cy, r in self.rows:
            rx, ry = cx - ax, cy - ay
            if length2 > 0.0:
                t = min(max((rx * abx + ry * aby) / length2, 0.0), 1.0)
                rx, ry = rx - t * abx, ry - t * aby
            best = min(best, math.hypot(rx, ry) - r)
        return best


def _pairwise_blocked(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(M, M) bool: the segment between points i and j enters a circle (strictly)."""
    m = len(points)
    blocked = np.zeros((m, m), dtype=bool)
    if len(centres) == 0:
        return blocked
    ab = points[None, :, :] - points[:, None, :]                       # (M, M, 2)
    length2 = np.einsum('ijk,ijk->ij', ab, ab)
    safe_len2 = np.where(length2 > 0.0, length2, 1.0)
    tol = 1e-9 * (1.0 + float(np.max(radii)))
    for centre, radius in zip(centres, radii, strict=True):             # N is small; M² is not
        rel = centre - points                                            # (M, 2)
        t = np.einsum('ijk,ik->ij', ab, rel) / safe_len2
        np.clip(t, 0.0, 1.0, out=t)
        cx = rel[:, None, 0] - t * ab[:, :, 0]
        cy = rel[:, None, 1] - t * ab[:, :, 1]
        blocked |= (cx * cx + cy * cy) < (radius - tol) ** 2
    return blocked


@dataclass(frozen=True)
class ShortestPath:
    """A collision-free polyline from start to goal.

    Attributes:
        length: path length.
        waypoints: (K, 2) points after the start, the last one is the goal.
    """

    length: float
    waypoints: np.ndarray


def shortest_path(start: Vec2, goal: Vec2, obstacles: ObstacleArray, inflate: float,
                  sides: int = 32) -> ShortestPath | None:
    """Shortest path around circles by a visibility graph over circumscribed polygons.

    Every circle (radius + ``inflate``) is replaced by the regular ``sides``-gon that contains it
    (edges tangent to the circle), so a path on the graph never enters a circle, and its length
    exceeds the true shortest length by at most a factor ``1 / cos(π / sides)`` on the arcs
    (0.5 % for 32 sides). Touching a circle is allowed (the infimum of collision-free paths).

    Args:
        start: start point (2,).
        goal: goal point (2,).
        obstacles: (N, 3) x, y, radius.
        inflate: added to every radius (the robot's radius, plus any margin).
        sides: polygon sides per circle.

    Returns:
        The path, or None when start or goal is inside a circle or they are not connected.
    """
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    centres = obstacles[:, :2]
    radii = obstacles[:, 2] + inflate
    if not endpoints_free(start, goal, centres, radii):
        return None
    for escape in (False, True):   # escape nodes only when the plain graph has no path
        points = graph_points(start, goal, centres, radii, sides, escape=escape)
        blocked = _pairwise_blocked(points, centres, radii)
        if not blocked[0, 1]:
            return ShortestPath(float(np.hypot(*(goal - start))), goal[None, :].copy())
        weights = np.hypot(points[None, :, 0] - points[:, None, 0],
                           points[None, :, 1] - points[:, None, 1])
        weights[blocked] = np.inf
        path = _dijkstra(points, weights)
        if path is not None:
            return path
    return None


def endpoints_free(start: Vec2, goal: Vec2, centres: np.ndarray, radii: np.ndarray) -> bool:
    """Neither point is inside a circle (radii already inflated; touching is allowed)."""
    return not any(len(centres) and np.any(np.hypot(*(point - centres).T) < radii - 1e-12)
                   for point in (start, goal))


# Escape rings: distances from start and goal, in units of the smallest inflated radius.
_ESCAPE_RINGS = (0.1, 0.3, 1.0)


def graph_points(start: Vec2, goal: Vec2, centres: np.ndarray, radii: np.ndarray, sides: int,
                 *, escape: bool = False) -> np.ndarray:
    """Visibility-graph nodes: start, goal, then every free vertex of the circumscribed polygons.

    With ``escape``, also free points on rings around start and goal (``sides`` directions at
    0.1, 0.3 and 1 × the smallest inflated radius). A start squeezed
    into the wedge between two touching-close circles — a robot beside a wall (a huge circle)
    next to an obstacle — sees no polygon vertex: every straight line to one enters a circle by
    a hair, although the way out along the wall is free. A ring point along that way is seen
    from the start and sees the vertices beyond.
    """
    angles = np.arange(sides) * (2.0 * math.pi / sides)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    nodes = [(centres[:, None, :] + (radii / math.cos(math.pi / sides))[:, None, None]
              * ring[None, :, :]).reshape(-1, 2)]
    if escape and len(radii):
        unit = float(np.min(radii))
        nodes += [point[None, :] + (f * unit) * ring for point in (start, goal)
                  for f in _ESCAPE_RINGS]
    vertices = np.vstack(nodes)
    if len(vertices) and len(centres):
        gaps = np.hypot(vertices[:, None, 0] - centres[None, :, 0],
                        vertices[:, None, 1] - centres[None, :, 1]) - radii[None, :]
        vertices = vertices[np.all(gaps > -1e-9, axis=1)]
    return np.vstack([start[None, :], goal[None, :], vertices])


def _dijkstra(points: np.ndarray, weights: np.ndarray) -> ShortestPath | None:
    """Dense Dijkstra from node 0 to node 1."""
    m = len(points)
    dist = np.full(m, np.inf)
    prev = np.full(m, -1)
    done = np.zeros(m, dtype=bool)
    dist[0] = 0.0
    for _ in range(m):
        masked = np.where(done, np.inf, dist)
        node = int(np.argmin(masked))
        if not math.isfinite(masked[node]):
            return None
        if node == 1:
            break
        done[node] = True
        cand = dist[node] + weights[node]
        better = cand < dist
        dist[better] = cand[better]
        prev[better] = node
    if not math.isfinite(dist[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(prev[chain[-1]]))
    return ShortestPath(float(dist[1]), points[chain[-2::-1]].copy())
