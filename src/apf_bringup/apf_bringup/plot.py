"""Draw a run: the world, the driven path with the robot's footprint, and the planner's forces.

In a moving world (issue 17) each moving object's track is drawn too (dashed, from ``track.json``
``objects``), with the object where it was at the robot's closest approach, and the closest
approach is judged against the objects at that sample's world time.

Usage: ``python -m apf_bringup.plot WORLD.yaml RUN_DIR`` reads ``RUN_DIR/track.json`` and
``RUN_DIR/summary.json`` and writes ``RUN_DIR/run.png`` (matplotlib's Agg canvas, no display).
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from apf_common.world import Pose2D, World, load_world
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from apf_bringup.mission import Footprint, footprint_corners, rectangle_clearance
from apf_common import cli

PROG = 'python -m apf_bringup.plot'
MAX_RUN_FILE_BYTES = 200_000_000  # track.json / summary.json larger than this are refused [bytes]
FORCE_KEYS = ('attractive', 'repulsive', 'total')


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
    ax.set_title(f"{summary.get('world', '')} / {summary.get('method', '')}: "
                 f"{summary.get('outcome', '')} in {_number(summary.get('time_s'), '.1f')} s, "
                 f"path {_number(summary.get('path_length_m'), '.2f')} m, min clearance "
                 f"{_number(summary.get('min_clearance_m'), '.3f')} m")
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


def _number(value: Any, spec: str) -> str:
    """``value`` formatted with ``spec``, or ``None`` (strict JSON writes NaN as null)."""
    return format(value, spec) if _is_number(value) else 'None'


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def read_json_object(path: Path, what: str) -> dict[str, Any]:
    """A JSON file holding one object (a run's ``summary.json`` or ``track.json``).

    Raises:
        OSError: missing or unreadable.
        ValueError: too large, binary, not JSON or not an object (the message names the file).
    """
    size = path.stat().st_size
    if size > MAX_RUN_FILE_BYTES:
        raise ValueError(f'{what} {path}: {size} bytes, larger than {MAX_RUN_FILE_BYTES}')
    try:
        text = path.read_bytes().decode('utf-8')
    except UnicodeDecodeError as err:
        raise ValueError(f'{what} {path}: not UTF-8 text (binary file?) at byte {err.start}'
                         ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f'{what} {path}: not JSON: {err}') from None
    except RecursionError:
        raise ValueError(f'{what} {path}: nested too deeply') from None
    if not isinstance(data, dict):
        raise ValueError(f'{what} {path}: expected a JSON object at the top level, got '
                         f'{type(data).__name__}')
    return data


def _objects(data: dict[str, Any], key: str, where: str) -> list[dict[str, Any]]:
    items = data.get(key) or []
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ValueError(f'{where}: {key} must be a list of objects')
    return items


def _check_numbers(item: dict[str, Any], keys: tuple[str, ...], where: str) -> None:
    for key in keys:
        if not _is_number(item.get(key)):
            raise ValueError(f'{where}.{key}: expected a finite number, got '
                             f'{str(item.get(key))[:40]!r}')


def check_track(track: dict[str, Any], where: str) -> dict[str, Any]:
    """The parts of a ``track.json`` :func:`plot_run` draws, checked.

    Poses and object paths must be finite numbers. A force sample whose vectors are not
    (strict JSON writes a NaN force as null) is left out: it has no arrow to draw.

    Raises:
        ValueError: naming the sample and the key.
    """
    path = _objects(track, 'path', where)
    for i, p in enumerate(path):
        _check_numbers(p, ('x', 'y', 'yaw') + (('world_t',) if 'world_t' in p else ()),
                       f'{where}: path[{i}]')
    forces = []
    for i, f in enumerate(_objects(track, 'forces', where)):
        if not isinstance(f.get('state'), str):
            raise ValueError(f'{where}: forces[{i}].state: expected a string')
        if all(isinstance(f.get(k), list) and len(f[k]) == 2 and all(map(_is_number, f[k]))
               for k in FORCE_KEYS):
            _check_numbers(f, ('x', 'y'), f'{where}: forces[{i}]')
            forces.append(f)
    objects = _objects(track, 'objects', where)
    for i, obj in enumerate(objects):
        pts = obj.get('path') or []
        if not isinstance(pts, list) or not all(
                isinstance(q, list) and len(q) == 3 and all(map(_is_number, q)) for q in pts):
            raise ValueError(f'{where}: objects[{i}].path must be a list of [t, x, y] numbers')
        if 'radius' in obj:
            _check_numbers(obj, ('radius',), f'{where}: objects[{i}]')
    return {'path': path, 'forces': forces, 'objects': objects}


@cli.guard_main(PROG)
def main(argv: list[str] | None = None) -> int:
    """Command line: world file and run directory."""
    parser = cli.Parser(prog=PROG, description=__doc__)
    parser.add_argument('world', type=cli.nonempty)
    parser.add_argument('run_dir', type=Path)
    parser.add_argument('--out', type=cli.output_file, default=None,
                        help='PNG path (default RUN_DIR/run.png)')
    ns = parser.parse_args(argv)
    world = load_world(ns.world)
    track_file = ns.run_dir / 'track.json'
    track = check_track(read_json_object(track_file, 'track file'), str(track_file))
    summary = read_json_object(ns.run_dir / 'summary.json', 'summary file')
    out = ns.out or ns.run_dir / 'run.png'
    plot_run(world, track, summary, out)
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
