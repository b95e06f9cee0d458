"""A known boundary the robot must stay inside: the arena's walls, which the camera cannot see.

The detector reports red and green cylinders only; the arena's wall (the paper's robot runs in a
3000 × 2000 mm arena) is known to the user, not to the camera. :class:`Boundary` is a convex
polygon in odom — given as a rectangle in the world file's frame together with the start pose
(``world = start ∘ odom``), or directly in odom — that the planner treats like an obstacle:

* the safety filter gets one half-plane constraint per edge (:meth:`Boundary.walls`): the
  approach speed to a wall is capped exactly as to an obstacle, so the footprint keeps
  ``boundary_margin_m`` (``safety_margin_m`` at least) to it;
* the robust navigator plans its visibility-graph path only through vertices inside the polygon
  shrunk by the robot's radius and its margin (for a convex polygon every segment between two
  such points stays inside), so it goes round an obstacle on the side where the robot fits;
* a navigation goal (the stand-off point at the target) needs the same room to the wall.

Only convex polygons: a keep-out area inside the arena would make the free space non-convex.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from apf_common.geometry import Pose2D

from apf_planner_ros.planner.params import PlannerParams

# Radius of the circles that stand for the walls in the navigator's obstacle list [m].
WALL_CIRCLE_RADIUS_M = 2000.0


class BoundaryError(ValueError):
    """A boundary that cannot be used (not convex, degenerate, unreadable world file)."""


@dataclass(frozen=True)
class Boundary:
    """Convex polygon in odom, vertices counter-clockwise [m].

    Attributes:
        vertices: (K, 2) corners, counter-clockwise.
    """

    vertices: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise BoundaryError(f'boundary: need >= 3 finite (x, y) corners, got {v.shape}')
        e = np.roll(v, -1, axis=0) - v
        cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        if np.all(cross <= 0.0):
            v = v[::-1].copy()  # clockwise given: reverse
            e = np.roll(v, -1, axis=0) - v
            cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        if not np.all(cross > 0.0):
            raise BoundaryError('boundary: the polygon must be convex with distinct corners '
                                '(a keep-out area inside it is not supported)')
        object.__setattr__(self, 'vertices', v)
        # The walls are asked for on every planner tick (safety filter, look-ahead, goal): once.
        e = np.roll(v, -1, axis=0) - v
        n = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
        walls = np.column_stack([n, np.einsum('ij,ij->i', n, v)])
        walls.flags.writeable = False
        object.__setattr__(self, '_walls', walls)

    # ------------------------------------------------------------------ construction
    @classmethod
    def rectangle(cls, x_min: float, x_max: float, y_min: float, y_max: float,
                  start: Pose2D | None = None) -> Boundary:
        """Axis-aligned rectangle; in the world frame with the start pose, else in odom."""
        if not (x_max > x_min and y_max > y_min):
            raise BoundaryError(f'boundary: x_min < x_max and y_min < y_max needed, got '
                                f'x {x_min}..{x_max}, y {y_min}..{y_max}')
        corners = [(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max)]
        if start is not None:
            inv = start.inverse()
            corners = [inv.to_world(x, y) for x, y in corners]  # world → odom
        return cls(np.array(corners, dtype=np.float64))

    @classmethod
    def from_params(cls, p: PlannerParams) -> Boundary | None:
        """The boundary the parameters describe, or None (``boundary_frame: none``).

        Raises:
            BoundaryError: unreadable world file, or a degenerate rectangle.
        """
        if p.boundary_world_file:
            arena, world_start = _world_arena(p.boundary_world_file)
            return cls.rectangle(*arena, start=world_start)
        if p.boundary_frame == 'none':
            return None
        start: Pose2D | None = None
        if p.boundary_frame == 'world':
            start = Pose2D(p.boundary_start_x_m, p.boundary_start_y_m, p.boundary_start_yaw_rad)
        return cls.rectangle(p.boundary_x_min_m, p.boundary_x_max_m, p.boundary_y_min_m,
                             p.boundary_y_max_m, start=start)

    # ------------------------------------------------------------------ geometry
    def walls(self) -> npt.NDArray[np.float64]:
        """(K, 3) rows ``(nx, ny, d)``: inward unit normal; ``n·p − d`` = distance inside [m].

        Read-only (computed once); copy it to change it.
        """
        return self._walls  # type: ignore[attr-defined]

    def distance(self, x: float, y: float) -> float:
        """Signed distance from a point to the nearest edge line (> 0 inside) [m]."""
        w = self._walls  # type: ignore[attr-defined]
        return float(min(nx * x + ny * y - d for nx, ny, d in w.tolist()))

    def inner(self, margin_m: float) -> npt.NDArray[np.float64]:
        """The walls moved inwards by ``margin_m`` (same row format as :meth:`walls`)."""
        w = self.walls().copy()
        w[:, 2] += margin_m
        return w

    def wall_circles(self, radius_m: float = WALL_CIRCLE_RADIUS_M) -> npt.NDArray[np.float64]:
        """One huge circle per edge, outside it, as obstacles for the navigator: (K, 3).

        The core's navigators know circles only. A circle of ``radius_m`` (2 km) tangent to an
        edge's line from outside is that line to within ``s²/2R`` at ``s`` from the tangent
        point (1.6 mm at 2.5 m); it is placed so that the edge's ends lie on its surface and the
        middle is ≤ that much inside. All of it lies outside the convex polygon, the inflated
        circles of adjacent edges overlap beyond the corners, so every path out of the polygon
        crosses one: the visibility graph plans inside, forces and guards see the walls.
        """
        v = self.vertices
        w = self.walls()
        nxt = np.roll(v, -1, axis=0)
        mid = 0.5 * (v + nxt)
        half = 0.5 * np.hypot(*(nxt - v).T)
        sag = half * half / (2.0 * radius_m)
        centres = mid - w[:, :2] * (radius_m - sag)[:, None]
        return np.column_stack([centres, np.full(len(v), radius_m)])

    def project_inside(self, x: float, y: float, margin_m: float) -> tuple[float, float]:
        """The point itself if it has ``margin_m`` to every wall, else a nearby one that has.

        Alternating projections onto the inner half-planes (a few passes converge for the
        rectangles and convex polygons used here).
        """
        w = self.inner(margin_m)
        px, py = x, y
        for _ in range(8):
            gap = w[:, 0] * px + w[:, 1] * py - w[:, 2]
            k = int(np.argmin(gap))
            if gap[k] >= -1e-9:
                break
            px -= gap[k] * w[k, 0]
            py -= gap[k] * w[k, 1]
        return px, py


def wall_clearances(walls: npt.NDArray[np.float64], x: float, y: float,
                    robot_radius_m: float) -> npt.NDArray[np.float64]:
    """Footprint-to-wall clearance per wall row (``walls``: :meth:`Boundary.walls`) [m]."""
    return walls[:, 0] * x + walls[:, 1] * y - walls[:, 2] - robot_radius_m


@functools.lru_cache(maxsize=8)
def _world_arena(path: str) -> tuple[tuple[float, float, float, float], Pose2D]:
    from apf_common.world import WorldError, load_world  # noqa: PLC0415 (file loading only)

    try:
        world = load_world(Path(path))
    except (OSError, WorldError) as exc:
        raise BoundaryError(f'boundary_world_file {path!r}: {exc}; give a world file '
                            '(apf_common format) or leave it empty') from exc
    a = world.arena
    return (a.x_min, a.x_max, a.y_min, a.y_max), world.start


def boundary_errors(p: PlannerParams) -> list[str]:
    """Problems with the boundary parameters (for ``PlannerParams.cross_errors``)."""
    try:
        b = Boundary.from_params(p)
    except BoundaryError as exc:
        return [str(exc)]
    if b is None:
        return []
    room = b.distance(*_centroid(b.vertices))
    if room <= p.robot_radius_m + p.boundary_margin_m:
        return [f'boundary: the polygon is too small for the robot (inscribed room {room:.2f} m '
                f'<= robot_radius_m + boundary_margin_m); enlarge it or set boundary_frame none']
    return []


def _centroid(v: npt.NDArray[np.float64]) -> tuple[float, float]:
    return float(v[:, 0].mean()), float(v[:, 1].mean())


