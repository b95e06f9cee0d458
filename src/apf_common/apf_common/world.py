"""The world file (docs/CONTRACTS.md): arena, start, red target, green obstacles, floor, light.

The one format and the one parser of the simulated world, used by the fake camera, the planner's
closed-loop simulator, the mission monitor, the plots and the benchmarks. Pure: YAML text or a
path in, frozen dataclasses out. Every error names the key that is wrong (and, for an unknown
key, the nearest valid one).

An object is either the short static form ``[x, y, radius, height]`` or a mapping that may move::

    obstacles:
      - [1.5, 1.1, 0.06, 0.20]                               # static
      - {at: [1.5, 0.2], radius: 0.06, height: 0.2,          # constant velocity [m/s]
         velocity: [0.0, 0.2]}
      - {at: [1.0, 0.3], radius: 0.06, path: [[1.0, 1.7], [1.0, 0.3]],
         speed: 0.2, loop: true, start_s: 2.0}               # waypoints, looping
      - {at: [2.0, 1.0], radius: 0.06, path: [[2.0, 1.5, 0.1], [2.5, 1.5, 0.3]]}
                                                             # [x, y, speed to it] per waypoint

World time ``t`` [s] counts from the start of the run (the robot at ``start``); :meth:`World.at`
gives the static world at ``t``. Motion is piecewise linear: ``start_s`` of rest at ``at``, then
along ``velocity`` for ever, or through ``path`` (from ``at`` to each waypoint in turn at the
segment's speed); at the end it rests at the last waypoint, or with ``loop: true`` goes back to
``at`` and round again.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from apf_common import yamlio
from apf_common.geometry import Cylinder, Pose2D

TEXTURES = ('checker', 'flat')
MAX_OBJECTS = 500  # obstacles in one world file
MAX_WAYPOINTS = 1000  # per moving object
MAX_COORD_M = 1000.0  # |x|, |y| and sizes [m]
MAX_SPEED_MPS = 10.0
WORLD_FILE_MAX_BYTES = 1_000_000
TOP_KEYS = ('arena', 'start', 'target', 'obstacles', 'floor', 'lighting', 'name', 'description')
OBJECT_KEYS = ('at', 'radius', 'height', 'velocity', 'path', 'speed', 'loop', 'start_s')


class WorldError(ValueError):
    """The world file is missing a key, holds a value of the wrong shape, or cannot be."""


@dataclass(frozen=True)
class Arena:
    """Axis-aligned bounds of the arena in the world frame [m]."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether a circle of radius ``margin`` [m] at ``(x, y)`` lies inside the arena."""
        return (self.x_min + margin <= x <= self.x_max - margin
                and self.y_min + margin <= y <= self.y_max - margin)

    def as_tuple(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` [m]."""
        return (self.x_min, self.x_max, self.y_min, self.y_max)


@dataclass(frozen=True)
class Floor:
    """Floor appearance: base colour (B, G, R), texture name and checker tile size [m]."""

    color_bgr: tuple[int, int, int]
    texture: str
    tile_m: float


@dataclass(frozen=True)
class Motion:
    """How an object moves; see the module docstring. Positions [m], speeds [m/s], times [s].

    ``velocity`` and ``waypoints`` exclude each other; both empty means static.
    """

    velocity: tuple[float, float] | None = None
    waypoints: tuple[tuple[float, float, float], ...] = ()  # (x, y, speed to reach it)
    loop: bool = False
    start_s: float = 0.0

    @property
    def is_static(self) -> bool:
        """True when the object never moves."""
        return self.velocity is None and not self.waypoints

    def position(self, x0: float, y0: float, t: float) -> tuple[float, float]:
        """Where an object starting at ``(x0, y0)`` is at world time ``t`` [s]."""
        dt = t - self.start_s
        if dt <= 0.0 or self.is_static:
            return x0, y0
        if self.velocity is not None:
            return x0 + self.velocity[0] * dt, y0 + self.velocity[1] * dt
        legs = self._legs(x0, y0)
        period = sum(d for *_, d in legs)
        if period <= 0.0:
            return x0, y0
        if self.loop:
            dt = math.fmod(dt, period)
        for (ax, ay, bx, by, d) in legs:
            if dt <= d:
                f = dt / d if d > 0.0 else 1.0
                return ax + f * (bx - ax), ay + f * (by - ay)
            dt -= d
        last = self.waypoints[-1] if not self.loop else (x0, y0, 0.0)
        return last[0], last[1]

    def velocity_at(self, x0: float, y0: float, t: float, dt: float = 1e-3) -> tuple[float, float]:
        """Velocity [m/s] at world time ``t`` (central difference of :meth:`position`)."""
        ax, ay = self.position(x0, y0, t - dt)
        bx, by = self.position(x0, y0, t + dt)
        return (bx - ax) / (2 * dt), (by - ay) / (2 * dt)

    def _legs(self, x0: float, y0: float) -> list[tuple[float, float, float, float, float]]:
        """Segments as (from x, from y, to x, to y, duration [s])."""
        pts = [(x0, y0)] + [(w[0], w[1]) for w in self.waypoints]
        speeds = [w[2] for w in self.waypoints]
        if self.loop:
            pts.append((x0, y0))
            speeds.append(self.waypoints[0][2])
        legs = []
        for (ax, ay), (bx, by), v in zip(pts[:-1], pts[1:], speeds, strict=True):
            legs.append((ax, ay, bx, by, math.hypot(bx - ax, by - ay) / v))
        return legs


STATIC = Motion()


@dataclass(frozen=True)
class World:
    """Everything the simulation knows: arena, start, target, obstacles, appearance.

    ``target`` and ``obstacles`` are their positions at world time 0; ``target_motion`` and
    ``obstacle_motions`` (one per obstacle) say how they move.
    """

    arena: Arena
    start: Pose2D
    target: Cylinder | None
    obstacles: tuple[Cylinder, ...]
    floor: Floor = Floor((150, 150, 150), 'checker', 0.25)
    brightness: float = 1.0
    target_motion: Motion = STATIC
    obstacle_motions: tuple[Motion, ...] = ()

    def __post_init__(self) -> None:
        if not self.obstacle_motions:
            object.__setattr__(self, 'obstacle_motions', (STATIC,) * len(self.obstacles))
        if len(self.obstacle_motions) != len(self.obstacles):
            raise WorldError('obstacle_motions: need one per obstacle')

    @property
    def is_static(self) -> bool:
        """True when nothing in the world moves."""
        return self.target_motion.is_static and all(m.is_static for m in self.obstacle_motions)

    def at(self, t: float) -> World:
        """The world at time ``t`` [s]: every object at its position then, all motion removed."""
        if self.is_static:
            return self
        target = None
        if self.target is not None:
            target = self.target.moved(*self.target_motion.position(self.target.x,
                                                                    self.target.y, t))
        obstacles = tuple(o.moved(*m.position(o.x, o.y, t))
                          for o, m in zip(self.obstacles, self.obstacle_motions, strict=True))
        return replace(self, target=target, obstacles=obstacles, target_motion=STATIC,
                       obstacle_motions=(STATIC,) * len(obstacles))

    def odom_pose(self, world_pose: Pose2D) -> Pose2D:
        """A world-frame pose in odom (odom's origin is the start pose: world = start ∘ odom)."""
        return self.start.inverse().compose(world_pose)

    def world_pose(self, odom_pose: Pose2D) -> Pose2D:
        """An odom pose in the world frame."""
        return self.start.compose(odom_pose)


# ---------------------------------------------------------------------- parsing helpers
def _num(value: Any, key: str, *, positive: bool = False, limit: float = MAX_COORD_M) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise WorldError(f'{key}: expected a number, got {value!r}'[:200])
    if not math.isfinite(value) or abs(value) > limit:
        raise WorldError(f'{key}: expected a finite number within ±{limit:g}, got {value!r}'[:200])
    if positive and value <= 0.0:
        raise WorldError(f'{key}: must be > 0, got {value!r}')
    return float(value)


def _seq(value: Any, key: str, n: int | tuple[int, ...]) -> list[Any]:
    ns = (n,) if isinstance(n, int) else n
    if not isinstance(value, list | tuple) or len(value) not in ns:
        want = ' or '.join(str(k) for k in ns)
        raise WorldError(f'{key}: expected a list of {want} numbers, got {value!r}'[:200])
    return list(value)


def _mapping(value: Any, key: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise WorldError(f'{key}: expected a mapping, got {value!r}'[:200])
    return value


def _keys(mapping: Mapping[str, Any], valid: tuple[str, ...], key: str) -> None:
    try:
        yamlio.check_keys(mapping, valid, key)
    except yamlio.YamlError as err:
        raise WorldError(str(err)) from None


def _motion(m: Mapping[str, Any], key: str) -> Motion:
    start_s = _num(m.get('start_s', 0.0), f'{key}.start_s', limit=1e6)
    if start_s < 0.0:
        raise WorldError(f'{key}.start_s: must be >= 0, got {start_s}')
    loop = m.get('loop', False)
    if not isinstance(loop, bool):
        raise WorldError(f'{key}.loop: expected true/false, got {loop!r}')
    if 'velocity' in m and 'path' in m:
        raise WorldError(f'{key}: give either velocity or path, not both')
    if 'velocity' in m:
        vx, vy = (_num(v, f'{key}.velocity[{i}]', limit=MAX_SPEED_MPS)
                  for i, v in enumerate(_seq(m['velocity'], f'{key}.velocity', 2)))
        for k in ('speed', 'loop'):
            if k in m:
                raise WorldError(f'{key}.{k}: only with path, not with velocity')
        return Motion(velocity=(vx, vy), start_s=start_s)
    if 'path' not in m:
        for k in ('speed', 'loop', 'start_s'):
            if k in m:
                raise WorldError(f'{key}.{k}: only for a moving object (give velocity or path)')
        return STATIC
    path = m['path']
    if not isinstance(path, list) or not path:
        raise WorldError(f'{key}.path: expected a non-empty list of [x, y] or [x, y, speed]')
    if len(path) > MAX_WAYPOINTS:
        raise WorldError(f'{key}.path: {len(path)} waypoints, more than {MAX_WAYPOINTS}')
    default_speed = None
    if 'speed' in m:
        default_speed = _num(m['speed'], f'{key}.speed', positive=True, limit=MAX_SPEED_MPS)
    waypoints = []
    for i, w in enumerate(path):
        wk = f'{key}.path[{i}]'
        vals = _seq(w, wk, (2, 3))
        x, y = _num(vals[0], f'{wk}[0] (x)'), _num(vals[1], f'{wk}[1] (y)')
        if len(vals) == 3:
            speed = _num(vals[2], f'{wk}[2] (speed)', positive=True, limit=MAX_SPEED_MPS)
        elif default_speed is not None:
            speed = default_speed
        else:
            raise WorldError(f'{wk}: no speed: give {key}.speed or [x, y, speed]')
        waypoints.append((x, y, speed))
    return Motion(waypoints=tuple(waypoints), loop=loop, start_s=start_s)


def _object(value: Any, key: str) -> tuple[Cylinder, Motion]:
    if isinstance(value, list | tuple):
        vals = _seq(value, key, (3, 4))
        x, y, r = vals[0], vals[1], vals[2]
        h = vals[3] if len(vals) == 4 else 0.2
        return Cylinder(_num(x, f'{key}[0] (x)'), _num(y, f'{key}[1] (y)'),
                        _num(r, f'{key}[2] (radius)', positive=True),
                        _num(h, f'{key}[3] (height)', positive=True)), STATIC
    m = _mapping(value, key)
    _keys(m, OBJECT_KEYS, key)
    for k in ('at', 'radius'):
        if k not in m:
            raise WorldError(f'{key}.{k}: missing')
    ax, ay = _seq(m['at'], f'{key}.at', 2)
    cyl = Cylinder(_num(ax, f'{key}.at[0] (x)'), _num(ay, f'{key}.at[1] (y)'),
                   _num(m['radius'], f'{key}.radius', positive=True),
                   _num(m.get('height', 0.2), f'{key}.height', positive=True))
    return cyl, _motion(m, key)


def _check_geometry(w: World) -> None:
    """Refuse worlds that cannot be: the robot starting outside the arena or inside an object."""
    a, s = w.arena, w.start
    if not a.contains(s.x, s.y):
        raise WorldError(f'start: ({s.x}, {s.y}) lies outside the arena {a.as_tuple()}')
    objects = ([('target', w.target)] if w.target is not None else []) + \
        [(f'obstacles[{i}]', o) for i, o in enumerate(w.obstacles)]
    for name, c in objects:
        if math.hypot(c.x - s.x, c.y - s.y) < c.radius:
            raise WorldError(f'{name}: the start ({s.x}, {s.y}) lies inside it (centre '
                             f'({c.x}, {c.y}), radius {c.radius}); move the start or the object')
    if w.target is not None:
        t = w.target
        for i, o in enumerate(w.obstacles):
            if math.hypot(o.x - t.x, o.y - t.y) < o.radius:
                raise WorldError(f'target: its centre ({t.x}, {t.y}) lies inside obstacles[{i}] '
                                 f'(centre ({o.x}, {o.y}), radius {o.radius})')


def parse_world(data: Any) -> World:
    """Validate a world already loaded from YAML.

    Args:
        data: the mapping the YAML file holds.

    Returns:
        The world. ``target``, ``obstacles``, ``floor`` and ``lighting`` are optional (no
        target, none, grey checker, brightness 1).

    Raises:
        WorldError: naming the key that is missing, unknown or malformed, or the geometry that
            cannot be (start outside the arena, start or target inside an object).
    """
    top = _mapping(data, '<world>')
    _keys(top, TOP_KEYS, '')
    for key in ('arena', 'start'):
        if key not in top:
            raise WorldError(f'{key}: missing (see docs/CONTRACTS.md, world file)')
    a = _mapping(top['arena'], 'arena')
    _keys(a, ('x_min', 'x_max', 'y_min', 'y_max'), 'arena')
    try:
        arena = Arena(*(_num(a[k], f'arena.{k}') for k in ('x_min', 'x_max', 'y_min', 'y_max')))
    except KeyError as err:
        raise WorldError(f'arena.{err.args[0]}: missing') from None
    if arena.x_max <= arena.x_min or arena.y_max <= arena.y_min:
        raise WorldError(f'arena: need x_min < x_max and y_min < y_max, got {a!r}')
    sx, sy, syaw = _seq(top['start'], 'start', 3)
    start = Pose2D(_num(sx, 'start[0] (x)'), _num(sy, 'start[1] (y)'), _num(syaw, 'start[2] (yaw)'))
    target, target_motion = (None, STATIC) if top.get('target') is None else \
        _object(top['target'], 'target')
    raw_obstacles = top.get('obstacles') or []
    if not isinstance(raw_obstacles, list):
        raise WorldError('obstacles: expected a list of [x, y, radius, height] or mappings, got '
                         f'{raw_obstacles!r}'[:200])
    if len(raw_obstacles) > MAX_OBJECTS:
        raise WorldError(f'obstacles: {len(raw_obstacles)} given, more than {MAX_OBJECTS}')
    parsed = [_object(o, f'obstacles[{i}]') for i, o in enumerate(raw_obstacles)]
    f = _mapping(top.get('floor') or {}, 'floor')
    _keys(f, ('color_bgr', 'texture', 'tile_m'), 'floor')
    color = _seq(f.get('color_bgr', [150, 150, 150]), 'floor.color_bgr', 3)
    bgr = tuple(int(_num(c, f'floor.color_bgr[{i}]')) for i, c in enumerate(color))
    if not all(0 <= c <= 255 for c in bgr):
        raise WorldError(f'floor.color_bgr: values must be 0..255, got {color!r}')
    texture = f.get('texture', 'checker')
    if texture not in TEXTURES:
        raise WorldError(f'floor.texture: expected one of {TEXTURES}, got {texture!r}')
    tile_m = _num(f.get('tile_m', 0.25), 'floor.tile_m', positive=True)
    light = _mapping(top.get('lighting') or {}, 'lighting')
    _keys(light, ('brightness',), 'lighting')
    brightness = _num(light.get('brightness', 1.0), 'lighting.brightness', positive=True,
                      limit=100.0)
    world = World(arena, start, target, tuple(c for c, _ in parsed),
                  Floor((bgr[0], bgr[1], bgr[2]), str(texture), tile_m), brightness,
                  target_motion, tuple(m for _, m in parsed))
    _check_geometry(world)
    return world


def load_world(path: str | Path) -> World:
    """Read and validate a world file (strict YAML: see :mod:`apf_common.yamlio`).

    Raises:
        WorldError: the file is missing, too large, binary, not YAML, or a key is wrong (the
            message names the file and the key).
    """
    try:
        data = yamlio.load(path, WORLD_FILE_MAX_BYTES, what='world file')
    except yamlio.YamlError as err:
        raise WorldError(str(err)) from None
    try:
        return parse_world(data)
    except WorldError as err:
        raise WorldError(f'{path}: {err}') from None


def worlds_dir() -> Path:
    """The directory of the shipped worlds (installed share, or the source tree)."""
    try:
        from ament_index_python.packages import (  # noqa: PLC0415 — optional at import time
            PackageNotFoundError,
            get_package_share_directory,
        )
        try:
            share = Path(get_package_share_directory('apf_common')) / 'worlds'
            if share.is_dir():
                return share
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parents[1] / 'worlds'


def find_world(name_or_path: str) -> Path:
    """A shipped world by name (``fig10``) or a path to a world file.

    Raises:
        WorldError: neither a file nor a shipped world (the message lists the shipped ones).
    """
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        if not p.is_file():
            raise WorldError(f'world file {name_or_path} does not exist')
        return p
    candidate = worlds_dir() / f'{name_or_path}.yaml'
    if candidate.is_file():
        return candidate
    names = sorted(q.stem for q in worlds_dir().glob('*.yaml'))
    raise WorldError(f'unknown world {name_or_path!r}{yamlio.nearest(name_or_path, names)}; '
                     f'shipped: {", ".join(names)}, or give a path to a .yaml file')


def objects_in_base(world: World, robot: Pose2D) -> list[tuple[bool, Cylinder]]:
    """The world's cylinders in ``base_link`` of a robot at world pose ``robot``.

    Returns:
        ``(is_target, cylinder)`` pairs, the target first, positions in base_link [m].
    """
    out: list[tuple[bool, Cylinder]] = []
    items = ([(True, world.target)] if world.target else []) + [(False, o) for o in world.obstacles]
    for is_target, c in items:
        bx, by = robot.to_body(c.x, c.y)
        out.append((is_target, Cylinder(bx, by, c.radius, c.height)))
    return out
