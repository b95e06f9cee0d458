"""The world file of docs/CONTRACTS.md: arena, start, red target, green obstacles, floor, light.

Pure: YAML text or a path in, frozen dataclasses out. Every error names the key that is wrong.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

TEXTURES = ('checker', 'flat')


class WorldError(ValueError):
    """The world file is missing a key or holds a value of the wrong shape."""


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position [m] and heading [rad]."""

    x: float
    y: float
    yaw: float

    def compose(self, other: Pose2D) -> Pose2D:
        """``self ∘ other``: ``other`` is expressed in the frame given by ``self``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y,
                      math.atan2(math.sin(self.yaw + other.yaw), math.cos(self.yaw + other.yaw)))

    def inverse_apply(self, x: float, y: float) -> tuple[float, float]:
        """A world point ``(x, y)`` [m] in the frame given by this pose."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return c * dx + s * dy, -s * dx + c * dy


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder standing on the floor: base centre [m], radius [m], height [m]."""

    x: float
    y: float
    radius: float
    height: float


@dataclass(frozen=True)
class Arena:
    """Axis-aligned bounds of the arena in the world frame [m]."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float


@dataclass(frozen=True)
class Floor:
    """Floor appearance: base colour (B, G, R), texture name and checker tile size [m]."""

    color_bgr: tuple[int, int, int]
    texture: str
    tile_m: float


@dataclass(frozen=True)
class World:
    """Everything the fake camera renders."""

    arena: Arena
    start: Pose2D
    target: Cylinder | None
    obstacles: tuple[Cylinder, ...]
    floor: Floor
    brightness: float


def _num(value: Any, key: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise WorldError(f'{key}: expected a finite number, got {value!r}')
    if positive and value <= 0.0:
        raise WorldError(f'{key}: must be > 0, got {value!r}')
    return float(value)


def _seq(value: Any, key: str, n: int) -> list[Any]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise WorldError(f'{key}: expected a list of {n} numbers, got {value!r}')
    return list(value)


def _cylinder(value: Any, key: str) -> Cylinder:
    x, y, r, h = _seq(value, key, 4)
    return Cylinder(_num(x, f'{key}[0] (x)'), _num(y, f'{key}[1] (y)'),
                    _num(r, f'{key}[2] (radius)', positive=True),
                    _num(h, f'{key}[3] (height)', positive=True))


def _mapping(value: Any, key: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise WorldError(f'{key}: expected a mapping, got {value!r}')
    return value


def parse_world(data: Any) -> World:
    """Validate a world already loaded from YAML.

    Args:
        data: the mapping ``yaml.safe_load`` returned.

    Returns:
        The world. ``floor`` and ``lighting`` are optional (grey checker, brightness 1).

    Raises:
        WorldError: naming the key that is missing or malformed.
    """
    top = _mapping(data, '<world>')
    for key in ('arena', 'start'):
        if key not in top:
            raise WorldError(f'{key}: missing (see docs/CONTRACTS.md, world file)')
    a = _mapping(top['arena'], 'arena')
    try:
        arena = Arena(*(_num(a[k], f'arena.{k}') for k in ('x_min', 'x_max', 'y_min', 'y_max')))
    except KeyError as err:
        raise WorldError(f'arena.{err.args[0]}: missing') from None
    if arena.x_max <= arena.x_min or arena.y_max <= arena.y_min:
        raise WorldError(f'arena: need x_min < x_max and y_min < y_max, got {a!r}')
    sx, sy, syaw = _seq(top['start'], 'start', 3)
    start = Pose2D(_num(sx, 'start[0] (x)'), _num(sy, 'start[1] (y)'), _num(syaw, 'start[2] (yaw)'))
    target = None if top.get('target') is None else _cylinder(top['target'], 'target')
    raw_obstacles = top.get('obstacles') or []
    if not isinstance(raw_obstacles, list):
        raise WorldError('obstacles: expected a list of [x, y, radius, height], got '
                         f'{raw_obstacles!r}')
    obstacles = tuple(_cylinder(o, f'obstacles[{i}]') for i, o in enumerate(raw_obstacles))
    f = _mapping(top.get('floor') or {}, 'floor')
    color = _seq(f.get('color_bgr', [150, 150, 150]), 'floor.color_bgr', 3)
    bgr = tuple(int(_num(c, f'floor.color_bgr[{i}]')) for i, c in enumerate(color))
    if not all(0 <= c <= 255 for c in bgr):
        raise WorldError(f'floor.color_bgr: values must be 0..255, got {color!r}')
    texture = f.get('texture', 'checker')
    if texture not in TEXTURES:
        raise WorldError(f'floor.texture: expected one of {TEXTURES}, got {texture!r}')
    tile_m = _num(f.get('tile_m', 0.25), 'floor.tile_m', positive=True)
    light = _mapping(top.get('lighting') or {}, 'lighting')
    brightness = _num(light.get('brightness', 1.0), 'lighting.brightness', positive=True)
    return World(arena, start, target, obstacles,
                 Floor((bgr[0], bgr[1], bgr[2]), str(texture), tile_m), brightness)


def load_world(path: str | Path) -> World:
    """Read and validate a world file.

    Raises:
        WorldError: the file is missing, is not YAML, or a key is wrong (the message says which).
    """
    try:
        text = Path(path).read_text()
    except OSError as err:
        raise WorldError(f'cannot read world file {path}: {err.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise WorldError(f'world file {path} is not valid YAML: {err}') from None
    try:
        return parse_world(data)
    except WorldError as err:
        raise WorldError(f'{path}: {err}') from None


def objects_in_base(world: World, robot: Pose2D) -> list[tuple[bool, Cylinder]]:
    """The world's cylinders in ``base_link`` of a robot at world pose ``robot``.

    Returns:
        ``(is_target, cylinder)`` pairs, the target first, positions in base_link [m].
    """
    out: list[tuple[bool, Cylinder]] = []
    items = ([(True, world.target)] if world.target else []) + [(False, o) for o in world.obstacles]
    for is_target, c in items:
        bx, by = robot.inverse_apply(c.x, c.y)
        out.append((is_target, Cylinder(bx, by, c.radius, c.height)))
    return out
