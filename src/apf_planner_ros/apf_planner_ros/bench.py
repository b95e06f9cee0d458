"""Benchmark every force model on seeded random scenes.

Usage::

    python -m apf_planner_ros.bench [--scenes N] [--seed S] [--jobs J] [--method M ...] [--json]
        [--micro] [--kinematic] [--no-progress]

Scenes (paper units, see ``make_scene``): half *general*, half *collinear* (one obstacle exactly
on the start–goal line, random orientation). Per subset and method: success, collision, local
minimum, oscillation and step-limit rates, mean path length ÷ the shortest collision-free path
(visibility graph, independent of any potential field; over successful runs), smoothness,
clearance, ms per run. ``--micro`` adds µs per force evaluation for 1, 10, 100 obstacles,
vectorised vs plain Python loops. Progress goes to stderr, results to stdout.

Bounded: at most :data:`MAX_SCENES` scenes and :data:`MAX_JOBS` worker processes, a seed in
[0, 2**63); anything else is a one-line ``error:`` and exit status 2. ``--json`` is strict JSON
(a rate or mean that is not defined, e.g. the path ratio of a method with no success, is
``null``). It runs the open-loop paper simulator (:mod:`apf_planner_ros.core.simulator`).
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import time
import timeit
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from apf_common.jsonio import json_safe

from apf_common import cli

from .core.api import ApfParams, Method
from .core.forces import compute_forces, compute_forces_loop, compute_forces_rows
from .core.geometry import shortest_path
from .core.simulator import SimConfig, SimStatus, simulate

SUBSETS = ('general', 'collinear')
MAX_SCENES = 100_000
MAX_JOBS = 64


@dataclass(frozen=True)
class BenchConfig:
    """The scene distribution and the model parameters of a benchmark run."""

    length_min: float = 40.0        # start–goal distance range
    length_max: float = 80.0
    obstacles_max: int = 6          # 1..max obstacles per scene
    radius_min: float = 1.0         # obstacle radii
    radius_max: float = 5.0
    lateral_sigma: float = 0.12     # obstacle offset from the line, × start–goal distance
    end_clearance: float = 1.0      # min clearance of start and goal to every obstacle
    step: float = 0.5
    goal_tolerance: float = 0.5
    steps_per_length: float = 4.0   # max_steps = this × distance / step
    mode: str = 'paper'             # or 'kinematic' (max_speed, max_accel, dt below)
    max_speed: float = 5.0
    max_accel: float = 10.0
    dt: float = 0.1
    xi: float = 0.01
    eta: float = 100.0
    rho0: float = 10.0
    kappa: float = 20.0
    alpha: float = 0.5
    beta: float = -0.5
    robot_radius: float = 1.0

    def params(self) -> ApfParams:
        """The model parameters shared by every method."""
        return ApfParams(xi=self.xi, eta=self.eta, rho0=self.rho0, kappa=self.kappa,
                         alpha=self.alpha, beta=self.beta, robot_radius=self.robot_radius)


@dataclass(frozen=True)
class Scene:
    """One benchmark scene and its reference (shortest) path length."""

    index: int
    subset: str
    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray
    shortest: float


def make_scene(seed: int, index: int, cfg: BenchConfig) -> Scene:
    """Draw scene ``index`` of a seeded run (independent of the order scenes are drawn in).

    Distribution: start uniform in [−10, 10]², heading uniform, start–goal distance uniform in
    [length_min, length_max]; 1..obstacles_max circles of radius U(radius_min, radius_max),
    centred at a uniform fraction t ∈ [0.15, 0.85] of the segment plus a normal lateral offset
    (σ = lateral_sigma × distance). Collinear scenes (odd indices) put their first obstacle
    exactly on the line (t ∈ [0.3, 0.7], no offset). Draws are rejected until start and goal
    have ``end_clearance`` to every obstacle and a collision-free path exists.
    """
    subset = SUBSETS[index % 2]
    rng = np.random.default_rng([seed, index])
    while True:
        start = rng.uniform(-10.0, 10.0, 2)
        heading = rng.uniform(0.0, 2.0 * math.pi)
        length = rng.uniform(cfg.length_min, cfg.length_max)
        u = np.array([math.cos(heading), math.sin(heading)])
        goal = start + length * u
        count = int(rng.integers(1, cfg.obstacles_max + 1))
        t = rng.uniform(0.15, 0.85, count)
        lateral = rng.normal(0.0, cfg.lateral_sigma * length, count)
        if subset == 'collinear':
            t[0], lateral[0] = rng.uniform(0.3, 0.7), 0.0
        centres = start + np.outer(t * length, u) + np.outer(lateral, [-u[1], u[0]])
        radii = rng.uniform(cfg.radius_min, cfg.radius_max, count)
        obstacles = np.column_stack([centres, radii])
        ends_ok = all(
            np.all(np.hypot(*(point - centres).T) - radii - cfg.robot_radius >= cfg.end_clearance)
            for point in (start, goal))
        if not ends_ok:
            continue
        path = shortest_path(start, goal, obstacles, cfg.robot_radius, sides=32)
        if path is not None:
            return Scene(index, subset, start, goal, obstacles, path.length)


def run_scene(args: tuple[int, int, BenchConfig, tuple[str, ...]]) -> list[dict[str, object]]:
    """Simulate every method on one scene; one row per method."""
    seed, index, cfg, methods = args
    scene = make_scene(seed, index, cfg)
    params = cfg.params()
    length = float(np.hypot(*(scene.goal - scene.start)))
    sim = SimConfig(step=cfg.step, goal_tolerance=cfg.goal_tolerance,
                    max_steps=math.ceil(cfg.steps_per_length * length / cfg.step),
                    mode=cfg.mode, max_speed=cfg.max_speed, max_accel=cfg.max_accel, dt=cfg.dt)
    rows = []
    for method in methods:
        res = simulate(method, scene.start, scene.goal, scene.obstacles, params, config=sim)
        rows.append({'index': index, 'subset': scene.subset, 'method': method,
                     'status': res.status.value, 'ratio': res.path_length / scene.shortest,
                     'smoothness': res.smoothness, 'min_clearance': res.min_clearance,
                     'ms': res.elapsed_ms, 'recoveries': res.recoveries})
    return rows


def summarise(rows: Sequence[dict[str, object]], methods: Sequence[str]) \
        -> dict[str, dict[str, dict[str, float]]]:
    """Aggregate rows per subset and method."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for subset in SUBSETS:
        out[subset] = {}
        for method in methods:
            sel = [r for r in rows if r['subset'] == subset and r['method'] == method]
            if not sel:
                continue
            n = len(sel)
            ok = [r for r in sel if r['status'] == SimStatus.REACHED.value]

            def rate(status: SimStatus, group: list[dict[str, object]] = sel) -> float:
                return 100.0 * sum(r['status'] == status.value for r in group) / len(group)

            clear = [float(r['min_clearance']) for r in sel]  # type: ignore[arg-type]
            out[subset][method] = {
                'scenes': n,
                'success_pct': rate(SimStatus.REACHED),
                'collision_pct': rate(SimStatus.COLLISION),
                'local_minimum_pct': rate(SimStatus.LOCAL_MINIMUM),
                'oscillation_pct': rate(SimStatus.OSCILLATION),
                'step_limit_pct': rate(SimStatus.STEP_LIMIT),
                'path_ratio_mean': _mean([r['ratio'] for r in ok]),
                'path_ratio_max': max((float(r['ratio']) for r in ok),  # type: ignore[arg-type]
                                      default=math.nan),
                'smoothness_mean': _mean([r['smoothness'] for r in ok]),
                'min_clearance_min': min(clear),
                'min_clearance_mean': _mean(clear),
                'ms_per_run': _mean([r['ms'] for r in sel]),
                'recoveries_mean': _mean([r['recoveries'] for r in sel]),
            }
    return out


def _mean(values: Sequence[object]) -> float:
    vals = [float(v) for v in values if math.isfinite(float(v))]  # type: ignore[arg-type]
    return sum(vals) / len(vals) if vals else math.nan


def micro_benchmark(repeat: int = 7) -> list[dict[str, float]]:
    """µs per force evaluation (``sun``), all obstacles inside ρ0: vectorised vs loops.

    Best of ``repeat`` runs of the process's CPU time (``time.process_time``), so time spent
    descheduled on a shared machine is not counted.
    """
    params = ApfParams()
    rng = np.random.default_rng(0)
    position, goal = np.array([50.0, 50.0]), np.array([90.0, 80.0])
    out = []
    for n in (1, 10, 100):
        angle = rng.uniform(0.0, 2.0 * math.pi, n)
        dist = rng.uniform(3.0, 25.0, n)
        obs = np.column_stack([position[0] + dist * np.cos(angle),
                               position[1] + dist * np.sin(angle), rng.uniform(0.0, 1.0, n)])
        row = {'obstacles': float(n)}
        for name, fn, number in (('vectorised_us', compute_forces, 2000),
                                 ('loop_math_us', compute_forces_loop, max(20, 2000 // n)),
                                 ('loop_rows_us', compute_forces_rows, max(10, 500 // n))):
            best = min(timeit.repeat(
                lambda f=fn, o=obs: f(Method.SUN, position, goal, o, params),  # type: ignore[misc]
                number=number, repeat=repeat, timer=time.process_time))
            row[name] = best / number * 1e6
        row['speedup_vs_loop_math'] = row['loop_math_us'] / row['vectorised_us']
        row['speedup_vs_loop_rows'] = row['loop_rows_us'] / row['vectorised_us']
        out.append(row)
    return out


def _progress(done: int, total: int, t0: float) -> None:
    width = 30
    filled = width * done // max(total, 1)
    sys.stderr.write(f'\r[{"#" * filled}{"." * (width - filled)}] {done}/{total} scenes '
                     f'{time.perf_counter() - t0:6.1f} s')
    if done == total:
        sys.stderr.write('\n')
    sys.stderr.flush()


def run(scenes: int, seed: int, jobs: int, methods: Sequence[str], cfg: BenchConfig, *,
        progress: bool = True) -> tuple[list[dict[str, object]], float]:
    """Run the scenes (in ``jobs`` processes); returns the rows and the wall time [s]."""
    tasks = [(seed, i, cfg, tuple(methods)) for i in range(scenes)]
    rows: list[dict[str, object]] = []
    t0 = time.perf_counter()
    if jobs <= 1:
        for i, task in enumerate(tasks):
            rows.extend(run_scene(task))
            if progress:
                _progress(i + 1, scenes, t0)
    else:
        with multiprocessing.get_context('fork').Pool(jobs) as pool:
            for i, part in enumerate(pool.imap_unordered(run_scene, tasks, chunksize=8)):
                rows.extend(part)
                if progress:
                    _progress(i + 1, scenes, t0)
    return rows, time.perf_counter() - t0


def _format(summary: dict[str, dict[str, dict[str, float]]]) -> str:
    lines = []
    head = (f'| {"method":<9} | success % | collision % | loc. min. % | oscill. % | step lim. % '
            f'| path ratio (mean / max) | smoothness | min clear. (min / mean) | ms/run | rec. |')
    for subset, per_method in summary.items():
        n = next(iter(per_method.values()))['scenes'] if per_method else 0
        lines += [f'\n{subset} subset ({n:.0f} scenes)', head,
                  '|' + '|'.join('-' * (len(c) + 0) for c in head.split('|')[1:-1]) + '|']
        for method, m in per_method.items():
            lines.append(
                f'| {method:<9} | {m["success_pct"]:9.1f} | {m["collision_pct"]:11.1f} | '
                f'{m["local_minimum_pct"]:11.1f} | {m["oscillation_pct"]:9.1f} | '
                f'{m["step_limit_pct"]:11.1f} | {m["path_ratio_mean"]:10.3f} / '
                f'{m["path_ratio_max"]:10.3f} | {m["smoothness_mean"]:10.4f} | '
                f'{m["min_clearance_min"]:10.3f} / {m["min_clearance_mean"]:10.3f} | '
                f'{m["ms_per_run"]:6.2f} | {m["recoveries_mean"]:4.2f} |')
    return '\n'.join(lines)


@cli.guard_main('python -m apf_planner_ros.bench')
def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = cli.Parser(prog='python -m apf_planner_ros.bench', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenes', type=int, default=1000, help='scenes (half per subset)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1),
                        help='worker processes (default: min(2, cores))')
    parser.add_argument('--method', action='append', help='restrict to these methods')
    parser.add_argument('--json', action='store_true', help='print JSON instead of tables')
    parser.add_argument('--micro', action='store_true', help='add the force micro-benchmark')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    parser.add_argument('--kinematic', action='store_true',
                        help='kinematic motion (speed 5, accel 10, dt 0.1) instead of fixed steps')
    args = parser.parse_args(argv)
    for option, value, lo, hi in (('--scenes', args.scenes, 1, MAX_SCENES),
                                  ('--jobs', args.jobs, 1, MAX_JOBS),
                                  ('--seed', args.seed, 0, 2**63 - 1)):
        if not lo <= value <= hi:
            shown = str(value) if len(str(value)) <= 20 else f'{str(value)[:20]}...'
            print(f'error: {option} {shown}: must be in [{lo}, {hi}]', file=sys.stderr)
            return 2
    methods = args.method or [m.value for m in Method]
    for name in methods:
        if name not in {m.value for m in Method}:
            print(f'error: --method {name}: unknown', file=sys.stderr)
            return 2
    cfg = BenchConfig(mode='kinematic', steps_per_length=6.0) if args.kinematic \
        else BenchConfig()
    rows, wall = run(args.scenes, args.seed, args.jobs, methods, cfg,
                     progress=not args.no_progress)
    summary = summarise(rows, methods)
    micro = micro_benchmark() if args.micro else None
    if args.json:
        print(json.dumps(json_safe({'scenes': args.scenes, 'seed': args.seed, 'jobs': args.jobs,
                                    'wall_s': wall, 'config': asdict(cfg), 'subsets': summary,
                                    'micro': micro}), indent=1, allow_nan=False))
        return 0
    print(f'{args.scenes} scenes, seed {args.seed}, {len(methods)} methods, {args.jobs} jobs, '
          f'{cfg.mode} mode: {wall:.1f} s wall')
    print(_format(summary))
    if micro:
        print('\nforce evaluation (method sun, every obstacle inside rho0), µs per call')
        print('| obstacles | vectorised | loop (math) | loop (numpy rows) | × vs math '
              '| × vs rows |')
        print('|---|---|---|---|---|---|')
        for r in micro:
            print(f'| {r["obstacles"]:.0f} | {r["vectorised_us"]:.1f} | {r["loop_math_us"]:.1f} | '
                  f'{r["loop_rows_us"]:.1f} | {r["speedup_vs_loop_math"]:.1f} | '
                  f'{r["speedup_vs_loop_rows"]:.1f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
