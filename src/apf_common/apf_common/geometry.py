"""Planar geometry shared by every package: poses, body twists, cylinders, angle wrapping.

REP-103 axes (x forward, y left, yaw counter-clockwise), SI units. Pure: no ROS imports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_angle(a: float) -> float:
    """``a`` [rad] wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose2D:
    """A planar pose of a frame in a parent frame: position x, y [m] and heading yaw [rad]."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def to_world(self, bx: float, by: float) -> tuple[float, float]:
        """A point given in this pose's frame, expressed in the parent frame [m]."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * bx - s * by, self.y + s * bx + c * by

    def to_body(self, wx: float, wy: float) -> tuple[float, float]:
        """A point given in the parent frame, expressed in this pose's frame [m]."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = wx - self.x, wy - self.y
        return c * dx + s * dy, -s * dx + c * dy

    def compose(self, other: Pose2D) -> Pose2D:
        """``self ∘ other``: ``other`` is expressed in the frame given by ``self``."""
        x, y = self.to_world(other.x, other.y)
        return Pose2D(x, y, wrap_angle(self.yaw + other.yaw))

    def inverse(self) -> Pose2D:
        """The parent frame expressed in this pose's frame."""
        x, y = Pose2D(0.0, 0.0, -self.yaw).to_world(-self.x, -self.y)
        return Pose2D(x, y, wrap_angle(-self.yaw))

    def is_finite(self) -> bool:
        """True when no component is NaN or infinite."""
        return math.isfinite(self.x) and math.isfinite(self.y) and math.isfinite(self.yaw)


@dataclass(frozen=True)
class Twist2D:
    """A planar body velocity in base_link: vx, vy [m/s], wz [rad/s].

    The driver's odometry also uses it for a body displacement over one interval (dx, dy [m],
    dyaw [rad]); the field names stay those of a velocity.
    """

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    @property
    def speed(self) -> float:
        """Translational speed [m/s]."""
        return math.hypot(self.vx, self.vy)

    def is_zero(self) -> bool:
        """True for the stop command."""
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0

    def is_finite(self) -> bool:
        """True when all components are finite."""
        return math.isfinite(self.vx) and math.isfinite(self.vy) and math.isfinite(self.wz)


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder standing on the floor: base centre x, y [m], radius [m], height [m]."""

    x: float
    y: float
    radius: float
    height: float = 0.2

    def moved(self, x: float, y: float) -> Cylinder:
        """The same cylinder with its centre at ``(x, y)`` [m]."""
        return Cylinder(x, y, self.radius, self.height)
