"""Random moving scenes, closed loop: ``python -m apf_planner_ros.planner.bench_moving``.

Issue 17's benchmark: seeded :func:`~apf_planner_ros.planner.world_gen.random_moving_world`
scenes (obstacles at 0.05–0.3 m/s that cross the robot's way, come head-on or go ahead of it,
among static ones — or, ``--kind patrols``, every obstacle patrolling anywhere; optionally a
target that walks away and stops) driven by
:func:`~apf_planner_ros.planner.sim_loop.run_closed_loop` with the same camera, latency and
noise as the static tables. Each contact is classified
(:class:`~apf_planner_ros.planner.sim_loop.Contact`): the robot was moving (it caused it; split
by whether the world model knew where the obstacle was — a track detected in the last 2 s whose
circle held it within 0.1 m in the last 0.5 s — or it came unseen from outside the camera's
view), or it was already at rest ("struck": it could not avoid it). Scenes are also split by
whether every obstacle is slower than the robot's ``max_speed_mps``. Also reachable as
``sim_loop --random N --moving``.
"""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apf_common import cli
from apf_planner_ros.planner.controller import PlannerState
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.sim_loop import (
    MAX_SCENES,
    LoopResult,
    add_loop_arguments,
    checked_params,
    run_closed_loop,
)
from apf_planner_ros.planner.view_sim import ViewModel
from apf_planner_ros.planner.world_gen import KINDS, random_moving_world

PROG = 'python -m apf_planner_ros.planner.bench_moving'
MIN_SPEED_MPS, MAX_SPEED_MPS = 0.01, 5.0  # --speed bounds [m/s] (a moving object moves)
CATEGORIES = ('reached', 'caused_tracked', 'caused_lost', 'caused_unseen', 'struck_at_rest',
              'other')


@dataclass
class Tally:
    """Counts of one table row."""

    scenes: int = 0
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CATEGORIES, 0))
    times: list[float] = field(default_factory=list)
    examples: dict[str, list[int]] = field(default_factory=dict)

    def add(self, k: int, r: LoopResult) -> str:
        """Count one run; returns its category."""
        self.scenes += 1
        c = r.contact
        if c is not None:
            if c.caused_by_robot:
                cat = 'caused_tracked' if c.tracked else \
                    'caused_lost' if c.ever_tracked else 'caused_unseen'
            else:
                cat = 'struck_at_rest'
        elif r.state == PlannerState.REACHED:
            cat = 'reached'
            self.times.append(r.time_s)
        else:
            cat = 'other'
        self.counts[cat] += 1
        if cat != 'reached':
            self.examples.setdefault(cat, []).append(k)
        return cat

    def row(self, label: str) -> str:
        """One markdown row."""
        c = self.counts
        pct = 100.0 * c['reached'] / self.scenes if self.scenes else math.nan
        mean_t = float(np.mean(self.times)) if self.times else math.nan
        return (f"| {label} | {self.scenes} | {c['reached']} ({pct:.1f} %) | "
                f"{c['caused_tracked']} | {c['caused_lost']} | {c['caused_unseen']} | "
                f"{c['struck_at_rest']} | "
                f"{c['other']} | {mean_t:.1f} |")


HEADER = ('| method / drive / scenes | runs | reached, no contact | robot moving: obstacle tracked '
          '| robot moving: track lost (seen earlier) | robot moving: never seen | struck at rest '
          '| other end | mean time s |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|')


def run(n: int, *, methods: Sequence[str], drive_modes: Sequence[str], seed: int,
        noise_m: float, latency_s: float, overrides: dict[str, Any], moving_target: bool,
        speed_mps: tuple[float, float], kind: str = 'encounters', verbose: bool = False,
        odom: tuple[float, float] = (0.0, 0.0)) -> tuple[int, list[str]]:
    """Run the scenes; returns (robot-caused contacts with tracked obstacles, table lines).

    ``odom``: (rate [Hz], latency [s]) of the simulated odometry (``run_closed_loop``'s
    ``odom_rate_hz``, ``odom_latency_s``; (0, 0): exact at every tick).
    """
    lines = [HEADER]
    bad = 0
    for method in methods:
        for drive in drive_modes:
            p = PlannerParams.from_mapping({**overrides, 'method': method, 'drive_mode': drive})
            rng = np.random.default_rng(seed)
            slower, faster, total = Tally(), Tally(), Tally()
            t0 = time.monotonic()
            for k in range(n):
                world = random_moving_world(rng, speed_mps=speed_mps, kind=kind,
                                            moving_target=moving_target)
                fastest = max((math.hypot(*m.velocity_at(o.x, o.y, m.start_s + 0.5))
                               for o, m in zip(world.obstacles, world.obstacle_motions,
                                               strict=True)), default=0.0)
                r = run_closed_loop(world, p, ViewModel.from_params(p, noise_m), seed=k,
                                    latency_s=latency_s, max_time_s=90.0,
                                    odom_rate_hz=odom[0], odom_latency_s=odom[1])
                cat = total.add(k, r)
                (slower if fastest < p.max_speed_mps else faster).add(k, r)
                if verbose and cat != 'reached':
                    print(f'  {method} {drive} scene {k}: {cat} {r.state.name} {r.detail} '
                          f'{r.contact}', file=sys.stderr, flush=True)
            bad += total.counts['caused_tracked']
            label = f'{method} / {drive}'
            lines.append(total.row(f'{label} / all'))
            lines.append(slower.row(f'{label} / every obstacle slower than the robot'))
            lines.append(faster.row(f'{label} / some obstacle faster than the robot'))
            if verbose:
                print(f'  {label}: {time.monotonic() - t0:.0f} s; examples {total.examples}',
                      file=sys.stderr, flush=True)
    return bad, lines


@cli.guard_main(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    """Print the table; exit status 1 if the robot drove into a tracked obstacle."""
    ap = cli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument('--scenes', type=cli.int_in(1, MAX_SCENES), default=200)
    add_loop_arguments(ap, seed=7)
    ap.add_argument('--speed', type=cli.float_in(MIN_SPEED_MPS, MAX_SPEED_MPS), nargs=2,
                    default=(0.05, 0.3), metavar=('MIN', 'MAX'),
                    help='obstacle speeds [m/s] (default 0.05 0.3)')
    ap.add_argument('--moving-target', action='store_true', help='the target walks away too')
    ap.add_argument('--kind', choices=KINDS, default='encounters',
                    help='encounters: obstacles that cross / come head-on / go ahead on the '
                         "robot's way; patrols: every obstacle patrols anywhere (stress case); "
                         'single: one obstacle crosses or comes head-on, once, then stands')
    ap.add_argument('--verbose', action='store_true', help='each failure on stderr')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    type=cli.name_value)
    args = ap.parse_args(argv)
    if args.speed[0] > args.speed[1]:
        ap.error(f'argument --speed: MIN {args.speed[0]:g} above MAX {args.speed[1]:g}')
    overrides = dict(args.set)
    checked_params(args.methods, args.drive_modes, overrides)
    bad, lines = run(args.scenes, methods=args.methods, drive_modes=args.drive_modes,
                     seed=args.seed, noise_m=args.noise_m, latency_s=args.latency_s,
                     overrides=overrides, moving_target=args.moving_target,
                     speed_mps=(args.speed[0], args.speed[1]), kind=args.kind,
                     verbose=args.verbose, odom=(args.odom_rate_hz, args.odom_latency_s))
    print('\n'.join(lines))
    return 1 if bad else 0


if __name__ == '__main__':
    raise SystemExit(main())
