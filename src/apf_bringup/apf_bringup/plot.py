"""Draw a run: the world, the driven path with the robot's footprint, and the planner's forces.

In a moving world (issue 17) each moving object's track is drawn too (dashed, from ``track.json``
``objects``), with the object where it was at the robot's closest approach, and the closest
approach is judged against the objects at that sample's world time.

Usage: ``python -m apf_bringup.plot WORLD.yaml RUN_DIR`` reads ``RUN_DIR/track.json`` and
``RUN_DIR/summary.json`` and writes ``RUN_DIR/run.png`` (matplotlib's Agg canvas, no display).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from apf_common.world import Pose2D, World, load_world
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from apf_bringup.mission import Footprint, footprint_corners, rectangle_clearance


def plot_run(world: World, track: dict[str, Any], summary: dict[str, Any], out: Path, *,
             influence_m: float = 0.8, footprint: Footprint | None = None,
             arrows: int = 25) -> None:
    """Write a PNG of ``world`` with the path and force arrows of ``track`` to ``out``."""
    fp = footprint or Footprint()
    a = world.arena
    fig = Figure(figsize=(9, 6.4), dpi=110)
    ax = fig.add_subplot()
    ax.add_patch(Rectangle((a.x_min, a.y_min), a.x_max - a.x_min, a.y_max - a.y_min,
                           fill=False, lw=2, ec='k'))
    for o, m in zip(world.obstacles, world.obstacle_motions, strict=True):
        if m.is_static:
            ax.add_patch(Circle((o.x, o.y), influence_m, color='g', alpha=0.06))
        ax.add_patch(Circle((o.x, o.y), o.radius, color='g', alpha=1.0 if m.is_static else 0.35))
    if world.target is not None:
        ax.add_patch(Circle((world.target.x, world.target.y), world.target.radius, color='r',
                            alpha=1.0 if world.target_motion.is_static else 0.35))
    _draw_object_tracks(ax, track.get('objects') or [])
    path = track.get('path', [])
    if path:
        xs, ys = [p['x'] for p in path], [p['y'] for p in path]
        ax.plot(xs, ys, 'b-', lw=1.5, label='driven path (world = start ∘ odom)')
        for p in (path[0], path[-1]):
            corners = footprint_corners(Pose2D(p['x'], p['y'], p['yaw']), fp)
            ax.add_patch(Polygon(corners, closed=True, fill=False, ec='b', lw=1))
        if world.obstacles:
            def clearance_of(p: dict[str, float]) -> float:
                pose = Pose2D(p['x'], p['y'], p['yaw'])
                return min(rectangle_clearance(pose, fp, o.x, o.y, o.radius)
                           for o in world.at(p.get('world_t', 0.0)).obstacles)
            closest = min(path, key=clearance_of)
            c = clearance_of(closest)
            corners = footprint_corners(Pose2D(closest['x'], closest['y'], closest['yaw']), fp)
            ax.add_patch(Polygon(corners, closed=True, fill=False, ls='--', lw=1.2,
                                 ec='r' if c <= 0.0 else 'tab:gray',
                                 label=f'closest approach ({c:.3f} m)'))
            if not world.is_static:
                then = world.at(closest.get('world_t', 0.0))
                for o, m in zip(then.obstacles, world.obstacle_motions, strict=True):
                    if not m.is_static:
                        ax.add_patch(Circle((o.x, o.y), o.radius, fill=False, ls='--',
                                            ec='tab:gray'))
    forces = [f for f in track.get('forces', []) if f['state'] in ('MOVING', 'RECOVERING')]
    if forces:
        chosen = forces[::max(1, len(forces) // arrows)]
        # Each sample scaled so that its total force is 0.15 m long: directions and the
        # attractive / repulsive proportions stay readable although magnitudes span decades.
        scale = [0.15 / max(math.hypot(*f['total']), 1e-12) for f in chosen]
        for key, color in (('attractive', 'tab:orange'), ('repulsive', 'tab:green'),
                           ('total', 'm')):
            ax.quiver([f['x'] for f in chosen], [f['y'] for f in chosen],
                      [f[key][0] * k for f, k in zip(chosen, scale, strict=True)],
                      [f[key][1] * k for f, k in zip(chosen, scale, strict=True)],
                      color=color, angles='xy', scale_units='xy', scale=1.0, width=0.003,
                      label=f'{key} force (total scaled to 0.15 m)')
    ax.set_xlim(a.x_min - 0.1, a.x_max + 0.1)
    ax.set_ylim(a.y_min - 0.1, a.y_max + 0.1)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(alpha=0.3)
    clearance = summary.get('min_clearance_m')
    ax.set_title(f"{summary.get('world', '')} / {summary.get('method', '')}: "
                 f"{summary.get('outcome', '')} in {summary.get('time_s', 0):.1f} s, "
                 f"path {summary.get('path_length_m', 0):.2f} m, min clearance "
                 f"{clearance if clearance is None else round(clearance, 3)} m")
    ax.legend(loc='upper left', fontsize=7)
    fig.tight_layout()
    fig.savefig(out)


def _draw_object_tracks(ax: Any, objects: list[dict[str, Any]]) -> None:
    """Each moving object's path (dashed), its first position hollow, its last filled."""
    labelled = False
    for obj in objects:
        pts = obj.get('path') or []
        if len(pts) < 2 or all(p[1:] == pts[0][1:] for p in pts):
            continue
        color = 'r' if obj.get('kind') == 'target' else 'g'
        xs, ys = [p[1] for p in pts], [p[2] for p in pts]
        ax.plot(xs, ys, ls='--', lw=1.0, color=color,
                label=None if labelled else 'moving objects: tracks (world time)')
        labelled = True
        r = float(obj.get('radius', 0.05))
        ax.add_patch(Circle((xs[0], ys[0]), r, fill=False, ec=color, lw=1.0))
        ax.add_patch(Circle((xs[-1], ys[-1]), r, color=color, alpha=0.8))
        step = max(1, len(pts) // 8)
        for p in pts[::step]:
            ax.annotate(f'{p[0]:.0f}s', (p[1], p[2]), fontsize=5, color=color,
                        xytext=(2, 2), textcoords='offset points')


def main(argv: list[str] | None = None) -> int:
    """Command line: world file and run directory."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('world')
    parser.add_argument('run_dir', type=Path)
    parser.add_argument('--out', type=Path, default=None, help='PNG path (default RUN_DIR/run.png)')
    ns = parser.parse_args(argv)
    track = json.loads((ns.run_dir / 'track.json').read_text())
    summary = json.loads((ns.run_dir / 'summary.json').read_text())
    out = ns.out or ns.run_dir / 'run.png'
    plot_run(load_world(ns.world), track, summary, out)
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
