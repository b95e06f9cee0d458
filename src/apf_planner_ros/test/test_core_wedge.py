"""A start (or goal) squeezed beside a wall and an obstacle still has a path when one exists.

The defect (launched head_on missions, 2 of 10 under load; fig10 starts 5 mm from the wall
margin): the robot, backed up against the arena's wall (a 2 km circle in the navigator) with
an obstacle a hair away, sat in the wedge between the two inflated circles. Every straight line
to a polygon vertex entered one of them by a fraction of a millimetre, so the visibility graph
had no edge out of the start and the navigator latched TRAPPED ("the goal is enclosed") in an
open arena. Checked here against a grid flood fill of the same free space, for both planners
(the exact ``shortest_path`` and the bounded ``PlanSearch``).
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from apf_planner_ros.core.geometry import shortest_path
from apf_planner_ros.core.replan import PlanBudget, PlanSearch
from apf_planner_ros.planner.boundary import Boundary

ROBOT = 0.295   # the navigator's radius: robot 0.245 + safety margin 0.05 [m]


def walls(w: float = 3.0, h: float = 2.0) -> np.ndarray:
    return Boundary.rectangle(0.0, w, 0.0, h).wall_circles()


def grid_connected(start: np.ndarray, goal: np.ndarray, obs: np.ndarray, inflate: float, *,
                   w: float = 3.0, h: float = 2.0, cell: float = 0.005) -> bool:
    """Flood fill over free cells (a cell is free with 1 mm to spare), start cell to goal cell."""
    xs, ys = np.meshgrid(np.arange(0.0, w, cell) + cell / 2, np.arange(0.0, h, cell) + cell / 2)
    free = np.ones(xs.shape, dtype=bool)
    for x, y, r in obs:
        free &= np.hypot(xs - x, ys - y) > r + inflate + 0.001
    reach = np.zeros_like(free)
    near = np.hypot(xs - start[0], ys - start[1])
    reach[np.unravel_index(np.argmin(np.where(free, near, np.inf)), free.shape)] = True
    while True:
        grown = reach.copy()
        grown[1:] |= reach[:-1]
        grown[:-1] |= reach[1:]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= free
        if (grown == reach).all():
            break
        reach = grown
    gi = np.unravel_index(np.argmin(np.hypot(xs - goal[0], ys - goal[1])), free.shape)
    return bool(reach[gi])


def wedge_scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A start a hair from the left wall and from an obstacle; the goal across the arena.

    Returns the start, the goal, the obstacles and the start's room (clearance of the robot's
    circle to the nearest one: the wall circle bulges up to 0.25 mm into the arena).
    """
    eps = float(rng.uniform(3e-4, 3e-3))
    ys = float(rng.uniform(0.5, 1.5))
    start = np.array([ROBOT + eps, ys])
    r = float(rng.uniform(0.04, 0.35))
    bearing = float(rng.uniform(-1.2, 1.2))    # the obstacle ahead of the start, to one side
    d = r + ROBOT + float(rng.uniform(1e-5, 3e-3))
    obstacle = [start[0] + d * math.cos(bearing), start[1] + d * math.sin(bearing), r]
    goal = np.array([2.6, float(rng.uniform(0.5, 1.5))])
    obs = np.vstack([[obstacle], walls()])
    room = float((np.hypot(*(start - obs[:, :2]).T) - obs[:, 2] - ROBOT).min())
    assert room > 0.0
    return start, goal, obs, room


def test_the_launched_head_on_case() -> None:
    """The recorded failure (odom frame: start at world (0.35, 1.0), yaw 0)."""
    obs = np.array([[0.547, 0.007, 0.311], [1.15, -2000.999, 2000.0], [2002.65, 0.0, 2000.0],
                    [1.15, 2000.999, 2000.0], [-2000.35, 0.0, 2000.0]])
    p, g = np.array([-0.0546081, 0.0895491]), np.array([2.2521369, -0.0060981])
    inflate = ROBOT + 0.00035
    path = shortest_path(p, g, obs, inflate, sides=16)
    assert path is not None
    assert path.waypoints[0][1] > p[1]  # out along the wall first
    search = PlanSearch(p, g, obs, [inflate], PlanBudget())
    while not search.advance(200):
        pass
    assert search.path is not None and not search.exhausted
    assert search.path.length == pytest.approx(path.length, rel=0.02)


@pytest.mark.parametrize('seed', range(24))
def test_squeezed_start_finds_the_path_the_grid_finds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    start, goal, obs, room = wedge_scene(rng)
    inflate = ROBOT + 0.9 * room   # the navigator's margin: 90 % of the start's room
    connected = grid_connected(start, goal, obs, inflate)
    path = shortest_path(start, goal, obs, inflate, sides=16)
    assert (path is not None) == connected, (seed, start, goal, obs[0])
    if path is not None:  # and it is collision-free
        legs = np.vstack([start, path.waypoints])
        for a, b in itertools.pairwise(legs):
            ab = b - a
            rel = obs[:, :2] - a
            t = np.clip(rel @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
            gap = np.hypot(*(rel - t[:, None] * ab).T) - obs[:, 2] - inflate
            assert gap.min() > -1e-6, (seed, a, b)
    search = PlanSearch(start, goal, obs, [inflate], PlanBudget())
    while not search.advance(200):
        pass
    assert (search.path is not None) == connected, seed


def test_escape_nodes_only_when_needed() -> None:
    """An open scene keeps the plain graph's path (the escape rings are a fallback)."""
    obs = np.vstack([[[1.5, 1.0, 0.1]], walls()])
    start, goal = np.array([0.5, 1.0]), np.array([2.5, 1.0])
    path = shortest_path(start, goal, obs, ROBOT + 0.08, sides=16)
    assert path is not None
    # The first waypoint is a polygon vertex of the obstacle (radius 0.475 / cos(pi/16)).
    assert math.dist(path.waypoints[0], (1.5, 1.0)) == pytest.approx(
        (0.1 + ROBOT + 0.08) / math.cos(math.pi / 16), rel=1e-6)
