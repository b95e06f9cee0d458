"""Random scenes for what the camera has not seen (issue 12): any start heading, blind obstacles.

:func:`random_perception_world` puts the robot down anywhere in a 4 × 3 m arena, facing any way,
with the target 1.5–2.3 m away in any direction (behind it, beside it, near a wall), one or two
obstacles beside the start outside the camera's view (often on the target's side) and more
obstacles anywhere. The planner must search, look before it moves and stay inside the arena;
``sim_loop --random N`` runs these scenes next to the forward-facing ones of
:func:`~apf_planner_ros.planner.world_gen.random_arena_world`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from apf_common.geometry import Cylinder, Pose2D, wrap_angle
from apf_common.world import Arena, World

PERCEPTION_ARENA = Arena(0.0, 4.0, 0.0, 3.0)  # [m]
OBSTACLE_RADIUS_M = 0.06
TARGET_RADIUS_M = 0.05
WALL_GAP_M = 0.12         # object centres at least this far inside the walls [m]
START_WALL_GAP_M = 0.35   # the start footprint (0.245 m) fits with room [m]
BESIDE_RANGE_M = (0.7, 1.05)  # centre distance of the obstacles beside the start [m]
HALF_VIEW_RAD = math.radians(35.0)  # "outside the view": beyond ±35° of the start heading


def random_perception_world(rng: np.random.Generator, min_obstacles: int = 2,
                            max_obstacles: int = 6, arena: Arena = PERCEPTION_ARENA) -> World:
    """A seeded random scene (see the module docstring).

    * start: uniform in the arena (footprint ≥ 0.1 m from the walls), heading uniform;
    * target: 1.5–2.3 m away at a uniform bearing, centre ≥ 0.12 m from the walls;
    * 1–2 obstacles beside the start: centre 0.7–1.05 m from it at a bearing outside ±35° of the
      start heading — half the time within 45° of the target's bearing, so the way to the
      target passes them;
    * the rest uniform in the arena; every obstacle ≥ 0.2 m (centres) from the others and from
      the target's centre, and ≥ 0.7 m from the start (nothing in the lens's blind zone there).
    """
    for _ in range(1000):
        world = _attempt(rng, min_obstacles, max_obstacles, arena)
        if world is not None:
            return world
    raise RuntimeError('random_perception_world: no scene fits the arena; enlarge it')


def _attempt(rng: np.random.Generator, lo: int, hi: int, a: Arena) -> World | None:
    sx = float(rng.uniform(a.x_min + START_WALL_GAP_M, a.x_max - START_WALL_GAP_M))
    sy = float(rng.uniform(a.y_min + START_WALL_GAP_M, a.y_max - START_WALL_GAP_M))
    syaw = float(rng.uniform(-math.pi, math.pi))
    d, b = float(rng.uniform(1.5, 2.3)), float(rng.uniform(-math.pi, math.pi))
    tx, ty = sx + d * math.cos(b), sy + d * math.sin(b)
    if not a.contains(tx, ty, WALL_GAP_M):
        return None
    want = int(rng.integers(lo, hi + 1))
    beside = min(want, int(rng.integers(1, 3)))
    obs: list[Cylinder] = []

    def fits(x: float, y: float) -> bool:
        return (a.contains(x, y, WALL_GAP_M) and math.hypot(x - sx, y - sy) >= BESIDE_RANGE_M[0]
                and math.hypot(x - tx, y - ty) > 0.2
                and all(math.hypot(x - o.x, y - o.y) > 0.2 for o in obs))

    tries = 0
    while len(obs) < beside and tries < 200:
        tries += 1
        if rng.uniform() < 0.5:
            bearing = b + float(rng.uniform(-math.pi / 4, math.pi / 4))
        else:
            bearing = float(rng.uniform(-math.pi, math.pi))
        if abs(wrap_angle(bearing - syaw)) <= HALF_VIEW_RAD:
            continue
        r = float(rng.uniform(*BESIDE_RANGE_M))
        x, y = sx + r * math.cos(bearing), sy + r * math.sin(bearing)
        if fits(x, y):
            obs.append(Cylinder(x, y, OBSTACLE_RADIUS_M))
    while len(obs) < want and tries < 400:
        tries += 1
        x = float(rng.uniform(a.x_min, a.x_max))
        y = float(rng.uniform(a.y_min, a.y_max))
        if fits(x, y):
            obs.append(Cylinder(x, y, OBSTACLE_RADIUS_M))
    if len(obs) < want:
        return None
    return World(a, Pose2D(sx, sy, syaw), Cylinder(tx, ty, TARGET_RADIUS_M), tuple(obs))


def boundary_overrides(world: World) -> dict[str, object]:
    """Planner parameters that give it ``world``'s arena as its boundary (world frame + start)."""
    ar = world.arena
    return {'boundary_frame': 'world', 'boundary_x_min_m': ar.x_min,
            'boundary_x_max_m': ar.x_max, 'boundary_y_min_m': ar.y_min,
            'boundary_y_max_m': ar.y_max, 'boundary_start_x_m': world.start.x,
            'boundary_start_y_m': world.start.y,
            'boundary_start_yaw_rad': wrap_angle(world.start.yaw)}


# ---------------------------------------------------------------------- the random-scene table
# Room beyond the safety margin a scene's way must leave on each side [m]: the robust planner
# plans at least this much clearance before halving (a gap narrower than the robot plus
# 2 x (margin + this) is a wall for it; such scenes are drawn again and counted).
PASSAGE_ROOM_M = 0.04
FOOTPRINT_HALF_M = (0.16, 0.18)  # the 0.32 × 0.36 m body, as the mission monitor checks it


@dataclass
class SceneStats:
    """What one closed-loop run did beyond its result (filled by the tick callback)."""

    search_s: float = 0.0   # time in SEARCHING [s]
    look_s: float = 0.0     # time standing to look before moving [s]
    left_arena: bool = False


def footprint_inside(world: World, pose_w: Pose2D) -> bool:
    """Whether the body's rectangle at ``pose_w`` (world frame) lies inside the arena."""
    c, s = math.cos(pose_w.yaw), math.sin(pose_w.yaw)
    hx, hy = FOOTPRINT_HALF_M
    a = world.arena
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        x = pose_w.x + c * sx * hx - s * sy * hy
        y = pose_w.y + s * sx * hx + c * sy * hy
        if not (a.x_min <= x <= a.x_max and a.y_min <= y <= a.y_max):
            return False
    return True


def run_scene(world: World, params: Any, seed: int, noise_m: float, latency_s: float
              ) -> tuple[Any, SceneStats]:
    """One closed-loop run with the world's arena as the planner's boundary."""
    from apf_planner_ros.planner.controller import PlannerState  # noqa: PLC0415
    from apf_planner_ros.planner.sim_loop import run_closed_loop  # noqa: PLC0415
    from apf_planner_ros.planner.view_sim import ViewModel  # noqa: PLC0415

    stats = SceneStats()
    dt = params.period_s

    def on_tick(_t: float, _ctl: Any, d: Any) -> None:
        if d.state == PlannerState.SEARCHING:
            stats.search_s += dt
        elif d.detail.startswith('looking'):
            stats.look_s += dt
        if d.pose is not None and not footprint_inside(world, world.world_pose(d.pose)):
            stats.left_arena = True

    r = run_closed_loop(world, params, ViewModel.from_params(params, position_noise_m=noise_m),
                        seed=seed, latency_s=latency_s, on_tick=on_tick)
    return r, stats


def feasible(world: World, robot_radius_m: float, clearance_m: float) -> bool:
    """Whether a path inside the arena reaches the arrival ring of the target.

    The path keeps ``clearance_m`` to every obstacle and wall (the planner cannot reach what no
    path leads to).
    """
    from apf_planner_ros.core.geometry import shortest_path  # noqa: PLC0415
    from apf_planner_ros.planner.boundary import Boundary  # noqa: PLC0415

    assert world.target is not None
    a = world.arena
    walls = Boundary.rectangle(a.x_min, a.x_max, a.y_min, a.y_max).wall_circles()
    obs = np.vstack([np.array([(o.x, o.y, o.radius) for o in world.obstacles]).reshape(-1, 3),
                     walls])
    t = world.target
    ring = robot_radius_m + t.radius + 0.025
    start = np.array([world.start.x, world.start.y])
    for ang in np.linspace(-math.pi, math.pi, 24, endpoint=False):
        goal = np.array([t.x + ring * math.cos(ang), t.y + ring * math.sin(ang)])
        if shortest_path(start, goal, obs, robot_radius_m + clearance_m, sides=16) is not None:
            return True
    return False


def perception_summary(args: Any, overrides: dict[str, Any]) -> int:
    """``sim_loop --random N``, issue 12: forward and anywhere scenes with the arena boundary.

    Prints one row per method, drive mode and scene kind; returns 1 on any collision or wall
    crossing, or fewer than 99 % reached.
    """
    from apf_planner_ros.planner.controller import PlannerState  # noqa: PLC0415
    from apf_planner_ros.planner.params import PlannerParams  # noqa: PLC0415
    from apf_planner_ros.planner.world_gen import random_arena_world  # noqa: PLC0415

    kinds = {'forward (3 x 2 m)': random_arena_world, 'anywhere (4 x 3 m)': random_perception_world}
    print('| scenes | method | drive | n | reached | collision, tracked | collision, never seen '
          '| left arena | other end | mean time s | mean searching s | mean looking s | '
          'skipped: no path |')
    print('|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    bad = 0
    for kind, make in kinds.items():
        for method in args.methods:
            for drive in args.drive_modes:
                rng = np.random.default_rng(args.seed)
                n = {'reached': 0, 'tracked': 0, 'unseen': 0, 'left': 0, 'other': 0}
                times, searching, looking, others = [], [], [], []
                skipped = 0
                for k in range(args.random):
                    world = make(rng)
                    p = PlannerParams.from_mapping({**boundary_overrides(world), **overrides,
                                                    'method': method, 'drive_mode': drive})
                    # The arena's walls can close every way through: such a scene has no
                    # answer; draw another (counted).
                    while not feasible(world, p.robot_radius_m, p.safety_margin_m + PASSAGE_ROOM_M):
                        skipped += 1
                        world = make(rng)
                        p = PlannerParams.from_mapping({**boundary_overrides(world), **overrides,
                                                        'method': method, 'drive_mode': drive})
                    r, st = run_scene(world, p, k, args.noise_m, args.latency_s)
                    n['left'] += int(st.left_arena)
                    if r.min_clearance_m <= 0.0:
                        n['tracked' if r.closest_obstacle[1] else 'unseen'] += 1
                    elif r.state == PlannerState.REACHED:
                        n['reached'] += 1
                        times.append(r.time_s)
                        searching.append(st.search_s)
                        looking.append(st.look_s)
                    else:
                        n['other'] += 1
                        others.append(f'{k}:{r.state.name}')
                bad += n['tracked'] + n['unseen'] + n['left'] + \
                    int(n['reached'] < 0.99 * args.random)

                def mean(v: list[float]) -> str:
                    return f'{float(np.mean(v)):.1f}' if v else 'nan'

                print(f"| {kind} | {method} | {drive} | {args.random} | {n['reached']} | "
                      f"{n['tracked']} | {n['unseen']} | {n['left']} | {n['other']} | "
                      f"{mean(times)} | {mean(searching)} | {mean(looking)} | {skipped} |",
                      flush=True)
                if others:
                    print(f'<!-- not reached: {" ".join(others)} -->', flush=True)
    return 1 if bad else 0
