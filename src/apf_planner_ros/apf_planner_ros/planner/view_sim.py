"""What the detector would report from a known world, without images: the camera's view, simulated.

Pure geometry for the closed loop (:mod:`~apf_planner_ros.planner.sim_loop`), the tick benchmark
and tests: a :class:`~apf_common.world.World` (its objects at one instant: ``world.at(t)`` for a
moving one), a robot pose in the world frame and a :class:`ViewModel` (horizontal field of view,
range limits, mounting, position noise) give the
:class:`~apf_planner_ros.planner.world_model.Detection` list in base_link that ``detector_node``
would publish. Objects outside the view, out of range, or hidden behind a nearer object are not
reported; optional seeded Gaussian noise perturbs positions.

The world file, its parser and its geometry types live in :mod:`apf_common.world`; this module
only models the camera's view of it (the image-level simulation is ``apf_vision``'s renderer).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from apf_common.geometry import Cylinder, Pose2D, wrap_angle
from apf_common.world import World

from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.world_model import Detection, ObjectKind


@dataclass(frozen=True)
class ViewModel:
    """What the camera can see, relative to base_link."""

    fov_rad: float = 1.05          # horizontal field of view [rad] (~60°)
    min_range_m: float = 0.4       # nearest visible floor distance from the camera [m]
    max_range_m: float = 2.5       # farthest reported distance [m]
    camera_x_m: float = 0.16       # camera ahead of base_link [m] (apf_vision's default)
    camera_height_m: float = 0.25  # lens above the floor [m]
    position_noise_m: float = 0.0  # σ of Gaussian noise on reported positions [m]

    @classmethod
    def from_params(cls, params: PlannerParams, position_noise_m: float = 0.0) -> ViewModel:
        """The view the planner's own view model (``camera_*`` parameters) assumes."""
        return cls(fov_rad=params.camera_fov_rad, min_range_m=params.camera_min_range_m,
                   max_range_m=params.camera_max_range_m, camera_x_m=params.camera_x_m,
                   position_noise_m=position_noise_m)


def detect(world: World, robot: Pose2D, view: ViewModel,
           rng: np.random.Generator | None = None) -> list[Detection]:
    """What the camera at ``robot`` (world frame) reports, in base_link.

    The objects are taken where ``world`` holds them (a static snapshot: pass ``world.at(t)``).
    An object is reported when its centre is within ±fov/2 of the camera axis, between the range
    limits from the camera, and not hidden: behind a nearer object covering its centre bearing
    whose top also hides its top (with the camera above the objects, as on the robot, a farther
    object of the same height shows above a nearer one, and the detector still sees it).
    """
    c, s = math.cos(robot.yaw), math.sin(robot.yaw)
    cam_x, cam_y = robot.x + c * view.camera_x_m, robot.y + s * view.camera_x_m
    objs = ([(ObjectKind.TARGET, world.target)] if world.target is not None else []) + \
        [(ObjectKind.OBSTACLE, o) for o in world.obstacles]
    # range, bearing, angular half-width, elevation of the top, kind, object
    seen: list[tuple[float, float, float, float, ObjectKind, Cylinder]] = []
    for kind, o in objs:
        dx, dy = o.x - cam_x, o.y - cam_y
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        rng_m = math.hypot(fwd, left)
        bearing = math.atan2(left, fwd)
        if abs(bearing) > 0.5 * view.fov_rad or not \
                view.min_range_m <= rng_m <= view.max_range_m:
            continue
        half = math.asin(min(1.0, o.radius / max(rng_m, 1e-9)))
        top = math.atan2(o.height - view.camera_height_m, max(rng_m - o.radius, 1e-9))
        seen.append((rng_m, bearing, half, top, kind, o))
    seen.sort(key=lambda e: e[0])
    out: list[Detection] = []
    for i, (_, bearing, _, top, kind, o) in enumerate(seen):
        if any(abs(wrap_angle(bearing - b)) < h and top <= t for _, b, h, t, _, _ in seen[:i]):
            continue  # hidden behind a nearer, taller-looking object
        bx, by = robot.to_body(o.x, o.y)
        if rng is not None and view.position_noise_m > 0.0:
            bx += float(rng.normal(0.0, view.position_noise_m))
            by += float(rng.normal(0.0, view.position_noise_m))
        edge = abs(bearing) > 0.5 * view.fov_rad - math.asin(
            min(1.0, o.radius / max(math.hypot(bx, by), 1e-9)))
        out.append(Detection(kind, bx, by, o.radius, 0.9, truncated=edge))
    return out
