"""Worlds made in code for the closed loop: the paper's scenes scaled to the arena, random scenes.

Every generator returns an :class:`apf_common.world.World` (the one world type; files load with
:func:`apf_common.world.load_world`), so a generated scene and a world file run the same way.
"""
from __future__ import annotations

import math

import numpy as np
from apf_common.geometry import Cylinder, Pose2D
from apf_common.world import Arena, World

ARENA = Arena(0.0, 3.0, 0.0, 2.0)  # the real arena [m]


def scaled_paper_worlds(scale_m: float = 0.8 / 30.0, origin: tuple[float, float] = (0.3, 0.3)
                        ) -> dict[str, World]:
    """The paper's scenes scaled to the real 3.0 × 2.0 m arena, plus axis-aligned collinear cases.

    The paper's units map to metres by ``scale_m`` (ρ0 = 30 units → 0.8 m, the influence of its
    real experiment); its start (0, 0) goes to ``origin``, the robot facing the goal. Obstacles
    are 0.06 m radius cylinders, the target 0.05 m.

    * ``fig4``: goal (50, 50), obstacle (38, 40) — the goal inside the obstacle's influence.
    * ``fig9``: goal (50, 50), obstacle (40, 40) — start, obstacle and goal collinear.
    * ``fig10``: obstacles (15, 18), (30, 35), (52, 53).
    * ``axis_x`` / ``axis_y``: collinear along a world axis (the case the paper's α, β cannot
      break), across the arena's length and width.
    """
    ox, oy = origin

    def at(x: float, y: float) -> tuple[float, float]:
        return ox + scale_m * x, oy + scale_m * y

    def paper(obstacles: list[tuple[float, float]]) -> World:
        gx, gy = at(50.0, 50.0)
        return World(ARENA, Pose2D(ox, oy, math.atan2(gy - oy, gx - ox)),
                     Cylinder(gx, gy, 0.05), tuple(Cylinder(*at(x, y), 0.06) for x, y in obstacles))

    return {
        'fig4': paper([(38.0, 40.0)]),
        'fig9': paper([(40.0, 40.0)]),
        'fig10': paper([(15.0, 18.0), (30.0, 35.0), (52.0, 53.0)]),
        'axis_x': World(ARENA, Pose2D(0.4, 1.0, 0.0), Cylinder(2.6, 1.0, 0.05),
                        (Cylinder(1.5, 1.0, 0.06),)),
        'axis_y': World(ARENA, Pose2D(1.5, 0.25, math.pi / 2), Cylinder(1.5, 1.8, 0.05),
                        (Cylinder(1.5, 1.0, 0.06),)),
    }


def random_arena_world(rng: np.random.Generator, min_obstacles: int = 2,
                       max_obstacles: int = 6) -> World:
    """A seeded random scene in the 3 × 2 m arena.

    Start in the left strip (x 0.35–0.6 m), facing the target in the right strip (x 2.3–2.65 m);
    ``min_obstacles``–``max_obstacles`` cylinders (radius 0.06 m) in x 0.9–2.2 m, at least 0.8 m
    from the start, 0.2 m from the target and 0.2 m apart (centres). Obstacles can be out of the
    camera's view at the start and never come into it before the robot is beside them.
    """
    sx, sy = rng.uniform(0.35, 0.6), rng.uniform(0.35, 1.65)
    tx, ty = rng.uniform(2.3, 2.65), rng.uniform(0.35, 1.65)
    want = int(rng.integers(min_obstacles, max_obstacles + 1))
    obs: list[Cylinder] = []
    while len(obs) < want:
        x, y = rng.uniform(0.9, 2.2), rng.uniform(0.2, 1.8)
        if math.hypot(x - sx, y - sy) > 0.8 and math.hypot(x - tx, y - ty) > 0.2 and \
                all(math.hypot(x - o.x, y - o.y) > 0.2 for o in obs):
            obs.append(Cylinder(float(x), float(y), 0.06))
    return World(ARENA, Pose2D(float(sx), float(sy), math.atan2(ty - sy, tx - sx)),
                 Cylinder(float(tx), float(ty), 0.05), tuple(obs))
