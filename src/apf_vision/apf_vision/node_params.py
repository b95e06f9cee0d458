"""Declaring ROS parameters from one table per node, and reading them merged with pending changes.

Each node lists its parameters as :class:`Spec` rows; :func:`declare` declares them all with a
``ParameterDescriptor`` (description, range with ``step=0`` for floats, read-only flag), and
:func:`merged` gives the values a set-parameters callback would produce, so the callback can build
(and thereby validate) the new core objects before accepting the change.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from apf_vision.camera_model import Mounting


@dataclass(frozen=True)
class Spec:
    """One parameter: name, default (its type is the parameter's type), text, range, read-only."""

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False


def declare(node: Node, specs: Sequence[Spec]) -> None:
    """Declare every parameter in ``specs`` on ``node``."""
    for s in specs:
        desc = ParameterDescriptor(description=s.description, read_only=s.read_only)
        if s.lo is not None and s.hi is not None:
            if isinstance(s.default, bool):
                pass
            elif isinstance(s.default, int):
                desc.integer_range = [IntegerRange(from_value=int(s.lo), to_value=int(s.hi),
                                                   step=1)]
            elif isinstance(s.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(s.lo),
                                                                to_value=float(s.hi), step=0.0)]
        node.declare_parameter(s.name, s.default, desc)


def merged(node: Node, specs: Sequence[Spec],
           changes: Sequence[Parameter] = ()) -> dict[str, Any]:
    """Current values of ``specs`` with ``changes`` applied on top."""
    values = {s.name: node.get_parameter(s.name).value for s in specs}
    values.update({p.name: p.value for p in changes if p.name in values})
    return values


MOUNTING_SPECS = (
    Spec('camera_x_m', 0.16, 'Camera optical centre forward of base_link [m]', -2.0, 2.0),
    Spec('camera_y_m', 0.0, 'Camera optical centre left of base_link [m]', -2.0, 2.0),
    Spec('camera_height_m', 0.25, 'Camera optical centre above the floor [m]', 0.02, 3.0),
    Spec('camera_pitch_rad', 0.35, 'Camera tilt, positive looks down [rad]', -1.5, 1.5),
    Spec('camera_yaw_rad', 0.0, 'Camera pan, positive looks left [rad]', -3.1416, 3.1416),
)


def mounting_from(values: dict[str, Any]) -> Mounting:
    """A Mounting from the merged values of MOUNTING_SPECS."""
    return Mounting(float(values['camera_x_m']), float(values['camera_y_m']),
                    float(values['camera_height_m']), float(values['camera_pitch_rad']),
                    float(values['camera_yaw_rad']))
