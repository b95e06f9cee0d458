"""Synthetic scenes for tests, benchmarks and tools: the default camera and worlds in base_link."""
from __future__ import annotations

import math
from collections.abc import Sequence

from apf_common.world import Arena, Cylinder, Floor, Pose2D, World

from apf_vision.camera_model import CameraModel, Mounting, pinhole_from_fov

DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
DEFAULT_HFOV_RAD = math.radians(60.0)


def default_camera(width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                   hfov_rad: float = DEFAULT_HFOV_RAD,
                   mounting: Mounting | None = None) -> CameraModel:
    """The stack's default camera: 60° horizontal FOV, 0.25 m high at the front, 0.35 rad down."""
    return CameraModel(pinhole_from_fov(width, height, hfov_rad), mounting or Mounting())


def scene(target: Sequence[float] | None = None,
          obstacles: Sequence[Sequence[float]] = (),
          floor: Floor | None = None, brightness: float = 1.0) -> World:
    """A world whose frame is the robot's base_link (the robot stands at the origin, yaw 0).

    Args:
        target: ``[x, y, radius, height]`` of the red target in base_link [m], or None.
        obstacles: ``[x, y, radius, height]`` of green obstacles in base_link [m].
        floor: floor appearance (grey 0.25 m checker by default).
        brightness: the world's lighting.
    """
    return World(
        arena=Arena(-1.0, 5.0, -3.0, 3.0),
        start=Pose2D(0.0, 0.0, 0.0),
        target=Cylinder(*target) if target is not None else None,
        obstacles=tuple(Cylinder(*o) for o in obstacles),
        floor=floor or Floor((150, 150, 150), 'checker', 0.25),
        brightness=brightness)


def polar(range_m: float, bearing_rad: float, model: CameraModel) -> tuple[float, float]:
    """base_link (x, y) [m] of a point ``range_m`` from the camera at ``bearing_rad`` (left +)."""
    m = model.mounting
    a = m.yaw_rad + bearing_rad
    return m.x_m + range_m * math.cos(a), m.y_m + range_m * math.sin(a)
