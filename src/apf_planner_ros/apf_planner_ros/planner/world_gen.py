"""Worlds made in code for the closed loop: the paper's scenes scaled to the arena, random scenes.

Every generator returns an :class:`apf_common.world.World` (the one world type; files load with
:func:`apf_common.world.load_world`), so a generated scene and a world file run the same way.
"""
from __future__ import annotations

import math

import numpy as np
from apf_common.geometry import Cylinder, Pose2D
from apf_common.world import STATIC, Arena, Motion, World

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


def _segment_distance(p: tuple[float, float], a: tuple[float, float],
                      b: tuple[float, float]) -> float:
    """Distance from point ``p`` to the segment ``a``–``b`` [m]."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    len2 = dx * dx + dy * dy
    u = 0.0 if len2 == 0.0 else min(1.0, max(0.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / len2))
    return math.hypot(p[0] - ax - u * dx, p[1] - ay - u * dy)


KINDS = ('encounters', 'patrols', 'single')  # random_moving_world's scene kinds


def random_moving_world(rng: np.random.Generator, *, speed_mps: tuple[float, float] = (0.05, 0.3),
                        kind: str = 'encounters', moving_target: bool = False,
                        start_clear_m: float = 0.45) -> World:
    """A seeded random scene whose obstacles move (issue 17).

    ``kind='encounters'`` (default): 1–4 static obstacles as in :func:`random_arena_world`, plus
    1–3 obstacles that meet the robot on its way: each patrols back and forth (``loop``) over a
    path through a point 30–80 % of the way along the straight start–target line, either
    *across* it (within 30° of perpendicular, 1.0–1.8 m long), *head-on* (along it towards the
    start, 0.6–1.2 m) or *ahead* (along it towards the target, 0.6–1.2 m); timed to arrive
    about when the robot does (± 2 s). ``kind='patrols'``: the stress case, every obstacle of a
    :func:`random_arena_world` scene patrols with probability 0.75 (at least one) in a random
    direction, 0.4–1.4 m, starting after 0–4 s, and one more crosses the line — these also come
    at the robot from outside its camera's view. ``kind='single'``: no static obstacle and one
    encounter, across or head-on, that walks its path once and then stands (as the shipped
    ``crossing`` and ``head_on`` worlds, and a person walking by).

    Speeds are drawn from ``speed_mps``. Every path keeps ``start_clear_m`` from the start (the
    robot is not struck while it waits for its first detections) and 0.2 m from the target's
    centre, and stays inside the arena. With ``moving_target`` the target walks 0.3–0.6 m at
    0.05–0.15 m/s after 2–8 s and stops.
    """
    if kind not in KINDS:
        raise ValueError(f'kind: expected one of {KINDS}, got {kind!r}')
    base = random_arena_world(rng, 1, 4) if kind == 'encounters' else \
        random_arena_world(rng, 0, 0) if kind == 'single' else random_arena_world(rng)
    assert base.target is not None
    s, tg, a = base.start, base.target, base.arena
    margin = 0.08

    def inside(x: float, y: float) -> bool:
        return a.contains(x, y, margin)

    def path_ok(p0: tuple[float, float], p1: tuple[float, float]) -> bool:
        return inside(*p0) and inside(*p1) and \
            _segment_distance((s.x, s.y), p0, p1) >= start_clear_m and \
            _segment_distance((tg.x, tg.y), p0, p1) >= 0.2

    obstacles = list(base.obstacles)
    motions = [STATIC] * len(obstacles)
    dx, dy = tg.x - s.x, tg.y - s.y
    dist = math.hypot(dx, dy)
    ux, uy = dx / dist, dy / dist
    if kind == 'patrols':
        forced = int(rng.integers(len(obstacles)))
        for i, o in enumerate(base.obstacles):
            if i != forced and rng.uniform() >= 0.75:
                continue
            for _ in range(20):
                ang, length = rng.uniform(-math.pi, math.pi), rng.uniform(0.4, 1.4)
                p1 = (o.x + length * math.cos(ang), o.y + length * math.sin(ang))
                if path_ok((o.x, o.y), p1):
                    motions[i] = Motion(waypoints=((p1[0], p1[1], float(rng.uniform(*speed_mps))),),
                                        loop=True, start_s=float(rng.uniform(0.0, 4.0)))
                    break
        encounters = 1
    elif kind == 'single':
        encounters = 1
    else:
        encounters = int(rng.integers(1, 4))
    for _ in range(encounters):
        for _ in range(30):
            f = rng.uniform(0.3, 0.8)
            cx, cy = s.x + f * dx, s.y + f * dy
            speed = float(rng.uniform(*speed_mps))
            ways = ('across', 'head-on') if kind == 'single' else ('across', 'head-on', 'ahead')
            way = 'across' if kind == 'patrols' else ways[int(rng.integers(len(ways)))]
            if way == 'across':
                ang = math.atan2(uy, ux) + math.pi / 2 + rng.uniform(-math.pi / 6, math.pi / 6)
                half = 0.5 * rng.uniform(1.0, 1.8)
                side = 1.0 if rng.uniform() < 0.5 else -1.0
                p0 = (cx + side * half * math.cos(ang), cy + side * half * math.sin(ang))
                p1 = (cx - side * half * math.cos(ang), cy - side * half * math.sin(ang))
                to_line = half / speed
            else:
                length = rng.uniform(0.6, 1.2) * (-1.0 if way == 'head-on' else 1.0)
                p0, p1 = (cx, cy), (cx + length * ux, cy + length * uy)
                to_line = 0.0
            if not path_ok(p0, p1) or math.hypot(p0[0] - s.x, p0[1] - s.y) < 0.8 or \
                    any(math.hypot(p0[0] - o.x, p0[1] - o.y) < 0.2 for o in obstacles):
                continue
            robot_there = f * dist / 0.2 + 1.0   # the robot's time to the line point [s]
            start = max(0.0, robot_there - to_line + float(rng.uniform(-2.0, 2.0)))
            if way != 'across':
                start = float(rng.uniform(0.0, 3.0))
            obstacles.append(Cylinder(p0[0], p0[1], 0.06))
            motions.append(Motion(waypoints=((p1[0], p1[1], speed),), loop=kind != 'single',
                                  start_s=start))
            break
    target_motion = STATIC
    if moving_target:
        for _ in range(20):
            ang, length = rng.uniform(-math.pi, math.pi), rng.uniform(0.3, 0.6)
            p1 = (tg.x + length * math.cos(ang), tg.y + length * math.sin(ang))
            if a.contains(*p1, 0.35) and all(math.hypot(p1[0] - o.x, p1[1] - o.y) > 0.2
                                             for o in obstacles):
                target_motion = Motion(waypoints=((p1[0], p1[1],
                                                   float(rng.uniform(0.05, 0.15))),),
                                       start_s=float(rng.uniform(2.0, 8.0)))
                break
    return World(a, s, tg, tuple(obstacles), target_motion=target_motion,
                 obstacle_motions=tuple(motions))
