"""Reading the driver's parameters (config/driver.yaml) into the core's typed params."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from apf_base_driver import kinematics as kin


def load_ros_params(path: str | Path, node_name: str = 'driver_node') -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter file.

    Raises:
        ValueError: the file has no parameters for ``node_name``.
    """
    doc = yaml.safe_load(Path(path).read_text())
    for key in (node_name, f'/{node_name}', '/**'):
        if isinstance(doc, dict) and key in doc:
            params = doc[key].get('ros__parameters', {})
            return dict(params)
    raise ValueError(f'{path}: no "{node_name}: ros__parameters:" section')


def kinematics_from_params(p: Mapping[str, Any]) -> kin.KinematicsParams:
    """Build :class:`KinematicsParams` from parameter values (missing keys keep the defaults).

    Raises:
        KinematicsError: a value is inconsistent (the message names it).
    """
    d = kin.KinematicsParams()
    try:
        drive = kin.DriveType(str(p.get('drive', d.drive.value)))
    except ValueError as exc:
        raise kin.KinematicsError(f'drive must be one of {[t.value for t in kin.DriveType]}, '
                                  f'got {p.get("drive")!r}') from exc
    order = tuple(str(w) for w in p.get('wheel_order', d.wheel_order))
    invert = tuple(bool(b) for b in p.get('invert', d.invert))
    if len(order) != 4 or len(invert) != 4:
        raise kin.KinematicsError(f'wheel_order and invert need 4 entries, got {list(order)}, '
                                  f'{list(invert)}')
    return kin.KinematicsParams(
        drive=drive,
        wheel_radius_m=float(p.get('wheel_radius_m', d.wheel_radius_m)),
        wheel_separation_x_m=float(p.get('wheel_separation_x_m', d.wheel_separation_x_m)),
        wheel_separation_y_m=float(p.get('wheel_separation_y_m', d.wheel_separation_y_m)),
        steps_per_rev=int(p.get('steps_per_rev', d.steps_per_rev)),
        microsteps=int(p.get('microsteps', d.microsteps)),
        gear_ratio=float(p.get('gear_ratio', d.gear_ratio)),
        max_step_rate=float(p.get('max_step_rate', d.max_step_rate)),
        max_step_accel=float(p.get('max_step_accel', d.max_step_accel)),
        wheel_order=(order[0], order[1], order[2], order[3]),
        invert=(invert[0], invert[1], invert[2], invert[3]),
    )
