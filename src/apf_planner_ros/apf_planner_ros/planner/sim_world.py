"""A known world seen through a limited camera: what the detector would report, without images.

Pure geometry for closed-loop tests and simulations: objects in the world frame, a robot pose,
and a camera model (horizontal field of view, range limits, mounting offset) give the
:class:`~apf_planner_ros.planner.world_model.Detection` list in base_link that ``detector_node``
would publish. Objects outside the view, out of range, or hidden behind a nearer object are not
reported; optional seeded Gaussian noise perturbs positions.

World files use the contract format (docs/CONTRACTS.md): ``world = start ∘ odom``; use
:meth:`SimWorld.odom_pose` / :meth:`SimWorld.world_pose` to convert.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from apf_common.geometry import Pose2D, wrap_angle

from apf_planner_ros.planner.world_model import Detection, ObjectKind


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder on the floor, world frame [m]."""

    x: float
    y: float
    radius: float
    height: float = 0.2


@dataclass(frozen=True)
class CameraModel:
    """What the camera can see, relative to base_link."""

    fov_rad: float = 1.05          # horizontal field of view [rad] (~60°)
    min_range_m: float = 0.4       # nearest visible floor distance from the camera [m]
    max_range_m: float = 2.5       # farthest reported distance [m]
    camera_x_m: float = 0.16       # camera ahead of base_link [m] (apf_vision's default)
    camera_height_m: float = 0.25  # lens above the floor [m]
    position_noise_m: float = 0.0  # σ of Gaussian noise on reported positions [m]


@dataclass(frozen=True)
class SimWorld:
    """Arena, start pose, target and obstacles in the world frame."""

    start: Pose2D
    target: Cylinder
    obstacles: tuple[Cylinder, ...]
    arena: tuple[float, float, float, float] = (0.0, 3.0, 0.0, 2.0)  # x_min, x_max, y_min, y_max

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> SimWorld:
        """World from the contract's YAML structure.

        Raises:
            ValueError: a missing key or a malformed entry, named.
        """
        try:
            sx, sy, syaw = (float(v) for v in data['start'])
            t = data['target']
            target = Cylinder(float(t[0]), float(t[1]), float(t[2]),
                              float(t[3]) if len(t) > 3 else 0.2)
            obstacles = tuple(Cylinder(float(o[0]), float(o[1]), float(o[2]),
                                       float(o[3]) if len(o) > 3 else 0.2)
                              for o in data.get('obstacles') or [])
            a = data.get('arena', {'x_min': 0.0, 'x_max': 3.0, 'y_min': 0.0, 'y_max': 2.0})
            arena = (float(a['x_min']), float(a['x_max']), float(a['y_min']), float(a['y_max']))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ValueError(f'world: malformed or missing key ({exc!r}); expected start: '
                             '[x, y, yaw], target: [x, y, r, h], obstacles: [[x, y, r, h], ...]'
                             ) from exc
        return cls(Pose2D(sx, sy, syaw), target, obstacles, arena)

    @classmethod
    def load(cls, path: Path) -> SimWorld:
        """World from a YAML file."""
        import yaml  # noqa: PLC0415 (only file loading needs it)

        return cls.from_mapping(yaml.safe_load(path.read_text()))

    def world_pose(self, odom: Pose2D) -> Pose2D:
        """World pose of base_link from its odom pose (odom's origin is the start pose)."""
        x, y = self.start.to_world(odom.x, odom.y)
        return Pose2D(x, y, wrap_angle(self.start.yaw + odom.yaw))

    def odom_pose(self, world: Pose2D) -> Pose2D:
        """Odom pose of base_link from its world pose."""
        x, y = self.start.to_body(world.x, world.y)
        return Pose2D(x, y, wrap_angle(world.yaw - self.start.yaw))

    def min_clearance(self, world: Pose2D, robot_radius_m: float) -> float:
        """Smallest distance between the robot's circle and an obstacle's [m] (inf if none)."""
        if not self.obstacles:
            return math.inf
        return min(math.hypot(o.x - world.x, o.y - world.y) - o.radius - robot_radius_m
                   for o in self.obstacles)


def detect(world: SimWorld, robot: Pose2D, camera: CameraModel,
           rng: np.random.Generator | None = None) -> list[Detection]:
    """What the camera at ``robot`` (world frame) reports, in base_link.

    An object is reported when its centre is within ±fov/2 of the camera axis, between the range
    limits from the camera, and not hidden: behind a nearer object covering its centre bearing
    whose top also hides its top (with the camera above the objects, as on the robot, a farther
    object of the same height shows above a nearer one, and the detector still sees it).
    """
    c, s = math.cos(robot.yaw), math.sin(robot.yaw)
    cam_x, cam_y = robot.x + c * camera.camera_x_m, robot.y + s * camera.camera_x_m
    objs = [(ObjectKind.TARGET, world.target)] + [(ObjectKind.OBSTACLE, o) for o in world.obstacles]
    # range, bearing, angular half-width, elevation of the top, kind, object
    seen: list[tuple[float, float, float, float, ObjectKind, Cylinder]] = []
    for kind, o in objs:
        dx, dy = o.x - cam_x, o.y - cam_y
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        rng_m = math.hypot(fwd, left)
        bearing = math.atan2(left, fwd)
        if abs(bearing) > 0.5 * camera.fov_rad or not \
                camera.min_range_m <= rng_m <= camera.max_range_m:
            continue
        half = math.asin(min(1.0, o.radius / max(rng_m, 1e-9)))
        top = math.atan2(o.height - camera.camera_height_m, max(rng_m - o.radius, 1e-9))
        seen.append((rng_m, bearing, half, top, kind, o))
    seen.sort(key=lambda e: e[0])
    out: list[Detection] = []
    for i, (_, bearing, _, top, kind, o) in enumerate(seen):
        if any(abs(wrap_angle(bearing - b)) < h and top <= t for _, b, h, t, _, _ in seen[:i]):
            continue  # hidden behind a nearer, taller-looking object
        bx, by = robot.to_body(o.x, o.y)
        if rng is not None and camera.position_noise_m > 0.0:
            bx += float(rng.normal(0.0, camera.position_noise_m))
            by += float(rng.normal(0.0, camera.position_noise_m))
        edge = abs(bearing) > 0.5 * camera.fov_rad - math.asin(
            min(1.0, o.radius / max(math.hypot(bx, by), 1e-9)))
        out.append(Detection(kind, bx, by, o.radius, 0.9, truncated=edge))
    return out


def scaled_paper_worlds(scale_m: float = 0.8 / 30.0, origin: tuple[float, float] = (0.3, 0.3)
                        ) -> dict[str, SimWorld]:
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

    def paper(obstacles: list[tuple[float, float]]) -> SimWorld:
        gx, gy = at(50.0, 50.0)
        return SimWorld(Pose2D(ox, oy, math.atan2(gy - oy, gx - ox)), Cylinder(gx, gy, 0.05),
                        tuple(Cylinder(*at(x, y), 0.06) for x, y in obstacles))

    return {
        'fig4': paper([(38.0, 40.0)]),
        'fig9': paper([(40.0, 40.0)]),
        'fig10': paper([(15.0, 18.0), (30.0, 35.0), (52.0, 53.0)]),
        'axis_x': SimWorld(Pose2D(0.4, 1.0, 0.0), Cylinder(2.6, 1.0, 0.05),
                           (Cylinder(1.5, 1.0, 0.06),)),
        'axis_y': SimWorld(Pose2D(1.5, 0.25, math.pi / 2), Cylinder(1.5, 1.8, 0.05),
                           (Cylinder(1.5, 1.0, 0.06),)),
    }


def random_arena_world(rng: np.random.Generator, min_obstacles: int = 2,
                       max_obstacles: int = 6) -> SimWorld:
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
    return SimWorld(Pose2D(float(sx), float(sy), math.atan2(ty - sy, tx - sx)),
                    Cylinder(float(tx), float(ty), 0.05), tuple(obs))
