"""Reading the driver's parameter file (config/driver.yaml) into its table and the core's params."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from apf_common.params import ParamError

from apf_base_driver import kinematics as kin
from apf_base_driver.params import DriverTable
from apf_common import yamlio


def load_ros_params(path: str | Path, node_name: str = 'driver_node') -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter file (read strictly).

    Raises:
        ValueError: the file is unreadable, not YAML, or has no parameters for ``node_name``.
    """
    doc = yamlio.load(path, what='parameter file')
    for key in (f'/**/{node_name}', node_name, f'/{node_name}', '/**'):
        if isinstance(doc, dict) and isinstance(doc.get(key), dict):
            params = doc[key].get('ros__parameters', {})
            if isinstance(params, dict):
                return dict(params)
    raise ValueError(f'{path}: no "{node_name}: ros__parameters:" section')


def table_from_params(p: Mapping[str, Any]) -> DriverTable:
    """The validated :class:`DriverTable` for parameter values (missing ones keep defaults).

    Raises:
        ParamError: an unknown name (with the nearest valid one), a bad or inconsistent value.
    """
    return DriverTable.from_mapping(p)


def kinematics_from_params(p: Mapping[str, Any]) -> kin.KinematicsParams:
    """:class:`KinematicsParams` from parameter values (missing keys keep the defaults).

    Raises:
        KinematicsError: a value is unknown, out of range or inconsistent (the message names it).
    """
    try:
        return table_from_params(p).kinematics()
    except ParamError as exc:
        raise kin.KinematicsError(str(exc)) from None
