"""Benchmark of one planner control tick: ``python -m apf_planner_ros.planner.bench_tick``.

Per tick, as the node does it: one odometry message, one detections message with every obstacle
(a 360° camera: the worst case for association, N detections × N tracks), and the tick itself
(forgetting/visibility, navigator step, command shaping and guard). The robot drives the
closed loop with the core's kinematic model through seeded random obstacles, so the navigator
re-plans as it would on the robot. Prints a table of milliseconds per tick.

Up to ``HEDGE_ABOVE`` obstacles the scene is random clutter (at least 0.25 m apart); above it
(200, 1000: more than fit there) it is a *hedge*: two rows of blobs 0.9 m either side of the
start–target line (what a hedge or a green carpet beside the path gives the detector) and two
obstacles on the line, so the navigator re-plans with every blob tracked.
"""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence

import numpy as np
from apf_common.geometry import Cylinder, Pose2D, wrap_angle
from apf_common.world import Arena, World

from apf_common import cli
from apf_planner_ros.core.motion import KinematicLimits, MotionState, step_motion
from apf_planner_ros.planner.controller import Controller
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.view_sim import ViewModel, detect


def random_world(n: int, rng: np.random.Generator) -> World:
    """``n`` obstacles in a 6 × 4 m field, none within 0.5 m of the start or the target."""
    start, target = Pose2D(0.3, 2.0, 0.0), Cylinder(5.7, 2.0, 0.05)
    obs: list[Cylinder] = []
    while len(obs) < n:
        x, y = rng.uniform(0.8, 5.2), rng.uniform(0.3, 3.7)
        if all(math.hypot(x - o.x, y - o.y) > 0.25 for o in obs) and \
                math.hypot(x - target.x, y - target.y) > 0.5:
            obs.append(Cylinder(float(x), float(y), 0.06))
    return World(Arena(0.0, 6.0, 0.0, 4.0), start, target, tuple(obs))


HEDGE_ABOVE = 50  # obstacle counts above this use hedge_world
PROG = 'python -m apf_planner_ros.planner.bench_tick'
MAX_OBSTACLES = 5000  # per row: association is N detections x N tracks per tick
MAX_TICKS = 100_000  # per row
MAX_SEED = 2**63 - 1


def hedge_world(n: int, rng: np.random.Generator) -> World:
    """Two rows of ``n - 2`` blobs 0.9 m beside the start–target line, two obstacles on it."""
    start, target = Pose2D(0.3, 2.0, 0.0), Cylinder(5.7, 2.0, 0.05)
    rows = max(0, n - 2)
    xs = np.linspace(0.8, 5.2, (rows + 1) // 2)
    obs = [Cylinder(float(x), float(2.0 + side * 0.9 + rng.normal(0.0, 0.01)), 0.06)
           for side, count in ((1.0, (rows + 1) // 2), (-1.0, rows // 2))
           for x in xs[:count]]
    obs += [Cylinder(2.0, 2.05, 0.06), Cylinder(3.8, 1.95, 0.06)][:n]
    return World(Arena(0.0, 6.0, 0.0, 4.0), start, target, tuple(obs))


def bench(n_obstacles: int, method: str, ticks: int, seed: int, uncapped: bool = False
          ) -> dict[str, float]:
    """Time ``ticks`` ticks: p50/p99/max [ms] of fuse, tick, total (wall) and CPU time.

    ``uncapped``: ``max_tracks`` and ``max_frame_obstacles`` raised to ``n_obstacles``, so every
    obstacle is tracked (the navigator's worst case; by default the world model caps and merges).
    """
    rng = np.random.default_rng(seed)
    world = hedge_world(n_obstacles, rng) if n_obstacles > HEDGE_ABOVE \
        else random_world(n_obstacles, rng)
    # The 6 x 4 m field is within 8 m of every point: the simulated 360° camera reports all of
    # it every tick; the planner keeps its own (default) view model and remembers the tracks it
    # does not expect to see (memory_s).
    params = PlannerParams.from_mapping({
        'method': method, 'memory_s': 1e3,
        **({'max_tracks': max(n_obstacles, 1), 'max_frame_obstacles': max(n_obstacles, 1)}
           if uncapped else {})})
    cam = ViewModel(fov_rad=2.0 * math.pi, min_range_m=0.0, max_range_m=8.0)
    ctl = Controller(params)
    dt = params.period_s
    limits = KinematicLimits(params.max_speed_mps * 1.5, params.max_accel_mps2 * 1.5, dt)
    motion = MotionState(np.array([world.start.x, world.start.y]), np.zeros(2))
    yaw = world.start.yaw
    fuse, tick, total, cpu, tracked = [], [], [], [], []
    for k in range(ticks):
        t = k * dt
        pose_w = Pose2D(float(motion.position[0]), float(motion.position[1]), yaw)
        dets = detect(world, pose_w, cam)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        ctl.on_odometry(t, t, world.odom_pose(pose_w))
        ctl.on_detections(t, t, dets)
        t1 = time.perf_counter()
        d = ctl.tick(t)
        t2 = time.perf_counter()
        cpu.append(time.thread_time() - c0)
        fuse.append(t1 - t0)
        tick.append(t2 - t1)
        total.append(t2 - t0)
        tracked.append(d.obstacles_tracked)
        c, s = math.cos(yaw), math.sin(yaw)
        cmd = d.command
        motion = step_motion(motion, np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy]),
                             limits)
        yaw = wrap_angle(yaw + cmd.wz * dt)
        if d.state.name in ('REACHED', 'TRAPPED'):
            ctl = Controller(params)   # start a new run from where it is: keep ticking
            motion = MotionState(np.array([world.start.x, world.start.y]), np.zeros(2))
            yaw = world.start.yaw
    ms = {name: 1e3 * np.asarray(v) for name, v in
          (('fuse', fuse), ('tick', tick), ('total', total), ('cpu', cpu))}
    out = {'tracked': float(np.median(tracked))}
    for name, v in ms.items():
        out[f'{name}_p50'] = float(np.percentile(v, 50))
        out[f'{name}_p99'] = float(np.percentile(v, 99))
        out[f'{name}_max'] = float(v.max())
    return out


def seen_table(seed: int, frames: int = 300) -> None:
    """Issue 12: cost of the observed-floor memory with the real camera view (60°, 0.4-2.5 m).

    Per row: ``frames`` frames marked from a robot turning and driving through a field of
    ``n`` objects in view, and one look-ahead check (hard + preview sweep) per frame.
    """
    from apf_planner_ros.planner.search import PREVIEW_M, PREVIEW_WIDEN_M  # noqa: PLC0415
    from apf_planner_ros.planner.seen_space import SeenSpace, ViewWedge  # noqa: PLC0415

    p = PlannerParams()
    wedge = ViewWedge(p.camera_x_m, 0.5 * p.camera_fov_rad - 0.05, p.camera_min_range_m + 0.03,
                      p.camera_max_range_m - 0.1)
    print(f'\nobserved-floor memory (issue 12): {frames} frames per row, cell {p.seen_cell_m} m, '
          f'window {p.seen_window_m} m')
    print('| objects in view | mark frame p50 ms | p99 ms | look-ahead check p50 ms | p99 ms '
          '| memory kB |')
    print('|---:|---:|---:|---:|---:|---:|')
    rng = np.random.default_rng(seed)
    for n in (0, 5, 20, 200):
        seen = SeenSpace(p.seen_cell_m, p.seen_window_m, p.seen_memory_s, p.seen_object_radius_m)
        seen.start(0.0, Pose2D(0.0, 0.0, 0.0), p.seen_start_free_m)
        objs = [(float(rng.uniform(0.5, 2.4)), float(rng.uniform(-0.8, 0.8)), 0.06)
                for _ in range(n)]
        objects = np.array([(x, y, r) for x, y, r in objs]).reshape(-1, 3)
        mark, check = [], []
        for k in range(frames):
            t = 0.05 * k
            pose = Pose2D(0.002 * k, 0.0, 0.05 * k)
            c0 = time.thread_time()
            seen.mark_frame(t, pose, wedge, objs)
            c1 = time.thread_time()
            a = (pose.x, pose.y)
            b = (pose.x + 0.2 * math.cos(pose.yaw), pose.y + 0.2 * math.sin(pose.yaw))
            far = (pose.x + (0.2 + PREVIEW_M) * math.cos(pose.yaw),
                   pose.y + (0.2 + PREVIEW_M) * math.sin(pose.yaw))
            seen.swept_unknown(t, a, b, p.robot_radius_m, objects=objects)
            seen.swept_unknown(t, a, far, p.robot_radius_m, objects=objects,
                               widen_m=PREVIEW_WIDEN_M)
            c2 = time.thread_time()
            mark.append(1e3 * (c1 - c0))
            check.append(1e3 * (c2 - c1))
        print(f'| {n} | {np.percentile(mark, 50):.3f} | {np.percentile(mark, 99):.3f} | '
              f'{np.percentile(check, 50):.3f} | {np.percentile(check, 99):.3f} | '
              f'{seen.nbytes / 1024:.0f} |', flush=True)


@cli.guard_main(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    """Print the table; exit status 1 if the 20-obstacle CPU p99 exceeds ``--budget-ms``."""
    ap = cli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument('--ticks', type=cli.int_in(1, MAX_TICKS), default=600,
                    help='ticks per row (default 600)')
    ap.add_argument('--obstacles', type=cli.int_in(0, MAX_OBSTACLES), nargs='+',
                    default=[0, 5, 10, 20, 50, 200, 1000],
                    help=f'obstacle counts (above {HEDGE_ABOVE}: the hedge scene)')
    ap.add_argument('--methods', nargs='+', default=['robust', 'sun'])
    ap.add_argument('--seed', type=cli.int_in(0, MAX_SEED), default=1)
    ap.add_argument('--budget-ms', type=cli.float_in(0.0, 1e6), default=1.0)
    ap.add_argument('--uncapped-from', type=cli.int_in(0, MAX_OBSTACLES), default=200,
                    metavar='N',
                    help='rows with N or more obstacles are also run with the track caps raised '
                    'to N (every obstacle tracked: the navigator\'s worst case); 0: never')
    ap.add_argument('--goal-ms', type=cli.float_in(0.0, 1e6), default=20.0,
                    help='goal for the CPU p99 of the largest row (default 20 ms: 20 Hz holds)')
    ap.add_argument('--seen-only', action='store_true',
                    help='only the observed-floor memory table (issue 12)')
    args = ap.parse_args(argv)
    for method in args.methods:   # a bad name is refused before any row runs
        PlannerParams.from_mapping({'method': method})
    seen_table(args.seed)
    if args.seen_only:
        return 0
    print(f'planner tick benchmark: {args.ticks} ticks per row, python {sys.version.split()[0]},'
          ' one core; fuse = odometry + detections into the world model, tick = visibility/'
          'forgetting + navigator + command')
    print('| method | obstacles | caps | tracked | fuse p50 ms | tick p50 ms | total p50 ms '
          '| total p99 ms | total max ms | CPU p50 ms | CPU p99 ms | CPU max ms |')
    print('|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    worst = 0.0
    largest = max(args.obstacles)
    big: list[tuple[str, str, float, float]] = []
    for method in args.methods:
        for n in args.obstacles:
            modes = [False] + ([True] if args.uncapped_from and n >= args.uncapped_from else [])
            for uncapped in modes:
                r = bench(n, method, args.ticks, args.seed, uncapped)
                caps = f'raised to {n}' if uncapped else 'default'
                print(f"| {method} | {n} | {caps} | {r['tracked']:.0f} | {r['fuse_p50']:.3f} | "
                      f"{r['tick_p50']:.3f} | {r['total_p50']:.3f} | {r['total_p99']:.3f} | "
                      f"{r['total_max']:.3f} | {r['cpu_p50']:.3f} | {r['cpu_p99']:.3f} | "
                      f"{r['cpu_max']:.3f} |", flush=True)
                if n == 20:
                    worst = max(worst, r['cpu_p99'])
                if n == largest:
                    big.append((method, caps, r['cpu_p99'], r['total_p99']))
    for method, caps, cpu99, wall99 in big:
        verdict = 'OK' if cpu99 <= args.goal_ms else 'OVER THE GOAL'
        print(f'{largest} obstacles, {method}, caps {caps}: CPU p99 {cpu99:.3f} ms (wall '
              f'{wall99:.3f} ms) vs goal {args.goal_ms} ms: {verdict}')
    if worst:
        verdict = 'OK' if worst <= args.budget_ms else 'OVER BUDGET'
        print(f'20 obstacles: worst CPU p99 {worst:.3f} ms vs budget {args.budget_ms} ms: '
              f'{verdict} (wall-clock p99/max include preemption by other processes)')
    return 0 if worst <= args.budget_ms else 1


if __name__ == '__main__':
    raise SystemExit(main())
