"""Scenario files (YAML): start, goal, obstacles, model parameters, simulation settings.

Format::

    start: [0.0, 0.0]
    goal: [50.0, 50.0]
    obstacles: [[38.0, 40.0, 0.0]]        # x, y, radius
    params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5,
             robot_radius: 0.0, component_scaling: false}
    sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000, mode: paper}

``params`` and ``sim`` keys are optional (defaults of ``ApfParams`` / ``SimConfig``); unknown
keys, wrong types and out-of-range values raise ``ScenarioError`` naming the key.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .api import ApfParams
from .simulator import SimConfig

_TOP_KEYS = ('start', 'goal', 'obstacles', 'params', 'sim', 'name', 'description')
_PARAM_FIELDS = {f.name: f for f in dataclasses.fields(ApfParams)}
_SIM_FIELDS = {f.name: f for f in dataclasses.fields(SimConfig)}


class ScenarioError(ValueError):
    """A scenario file or override that cannot be used; the message names the key."""


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario."""

    name: str
    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray
    params: ApfParams
    sim: SimConfig
    description: str = ''


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f'{key}: expected a number, got {value!r}')
    if not math.isfinite(value):
        raise ScenarioError(f'{key}: expected a finite number, got {value!r}')
    return float(value)


def _point(value: Any, key: str) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(f'{key}: expected [x, y], got {value!r}')
    return np.array([_number(v, f'{key}[{i}]') for i, v in enumerate(value)])


def _obstacles(value: Any) -> np.ndarray:
    if value is None:
        return np.zeros((0, 3))
    if not isinstance(value, list):
        raise ScenarioError(f'obstacles: expected a list of [x, y, radius], got {value!r}')
    rows = []
    for i, row in enumerate(value):
        key = f'obstacles[{i}]'
        if not isinstance(row, list | tuple) or len(row) != 3:
            raise ScenarioError(f'{key}: expected [x, y, radius], got {row!r}')
        x, y, r = (_number(v, f'{key}[{j}]') for j, v in enumerate(row))
        if r < 0.0:
            raise ScenarioError(f'{key}: radius must be >= 0, got {r}')
        rows.append((x, y, r))
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def _typed(field: dataclasses.Field[Any], value: Any, key: str) -> Any:
    if field.type in (bool, 'bool'):
        if not isinstance(value, bool):
            raise ScenarioError(f'{key}: expected true or false, got {value!r}')
        return value
    if field.type in (int, 'int'):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f'{key}: expected an integer, got {value!r}')
        return value
    if field.type in (str, 'str'):
        if not isinstance(value, str):
            raise ScenarioError(f'{key}: expected a string, got {value!r}')
        return value
    return _number(value, key)


def make_params(values: dict[str, Any]) -> ApfParams:
    """Validated ``ApfParams`` from a mapping (the ``params`` section)."""
    kwargs = {}
    for name, value in values.items():
        if name not in _PARAM_FIELDS:
            raise ScenarioError(f'params.{name}: unknown key (known: {", ".join(_PARAM_FIELDS)})')
        kwargs[name] = _typed(_PARAM_FIELDS[name], value, f'params.{name}')
    params = ApfParams(**kwargs)
    for name in ('xi', 'eta', 'rho0', 'kappa'):
        if getattr(params, name) <= 0.0:
            raise ScenarioError(f'params.{name}: must be > 0, got {getattr(params, name)}')
    if params.robot_radius < 0.0:
        raise ScenarioError(f'params.robot_radius: must be >= 0, got {params.robot_radius}')
    for name in ('alpha', 'beta'):
        if not -1.0 <= getattr(params, name) <= 1.0:
            raise ScenarioError(f'params.{name}: must be in [-1, 1], got {getattr(params, name)}')
    if params.alpha == params.beta:
        raise ScenarioError(f'params.alpha, params.beta: must differ (the paper: equal values '
                            f'cannot rotate the repulsion), both are {params.alpha}')
    return params


def make_sim(values: dict[str, Any]) -> SimConfig:
    """Validated ``SimConfig`` from a mapping (the ``sim`` section)."""
    kwargs = {}
    for name, value in values.items():
        if name not in _SIM_FIELDS:
            raise ScenarioError(f'sim.{name}: unknown key (known: {", ".join(_SIM_FIELDS)})')
        kwargs[name] = _typed(_SIM_FIELDS[name], value, f'sim.{name}')
    try:
        return SimConfig(**kwargs)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from exc


def scenario_from_dict(data: Any, name: str = 'scenario') -> Scenario:
    """Validate a parsed YAML document into a ``Scenario``."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{name}: expected a mapping at the top level, '
                            f'got {type(data).__name__}')
    for key in data:
        if key not in _TOP_KEYS:
            raise ScenarioError(f'{key}: unknown key (known: {", ".join(_TOP_KEYS)})')
    for key in ('start', 'goal'):
        if key not in data:
            raise ScenarioError(f'{key}: missing (expected [x, y])')
    for key in ('params', 'sim'):
        if not isinstance(data.get(key) or {}, dict):
            raise ScenarioError(f'{key}: expected a mapping, got {data[key]!r}')
    start, goal = _point(data['start'], 'start'), _point(data['goal'], 'goal')
    return Scenario(name=str(data.get('name', name)), start=start, goal=goal,
                    obstacles=_obstacles(data.get('obstacles')),
                    params=make_params(data.get('params') or {}),
                    sim=make_sim(data.get('sim') or {}),
                    description=str(data.get('description', '')))


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file.

    Raises:
        ScenarioError: unreadable file, bad YAML, or an invalid key (named in the message).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ScenarioError(f'{path}: cannot read ({exc.strerror})') from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from exc
    return scenario_from_dict(data, name=path.stem)


def with_overrides(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    """Replace ``params`` / ``sim`` keys by name (``{'xi': 0.02, 'max_steps': 500}``).

    Raises:
        ScenarioError: a key that is in neither section, or an invalid value.
    """
    params = dataclasses.asdict(scenario.params)
    sim = dataclasses.asdict(scenario.sim)
    for key, value in overrides.items():
        if key in params:
            params[key] = value
        elif key in sim:
            sim[key] = value
        else:
            raise ScenarioError(f'--set {key}: not a params or sim key (params: '
                                f'{", ".join(_PARAM_FIELDS)}; sim: {", ".join(_SIM_FIELDS)})')
    return dataclasses.replace(scenario, params=make_params(params), sim=make_sim(sim))


def rotated(scenario: Scenario, angle_rad: float) -> Scenario:
    """The same scene rotated by ``angle_rad`` about the start (tests of rotation invariance)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s], [s, c]])

    def turn(points: np.ndarray) -> np.ndarray:
        return (points - scenario.start) @ rot.T + scenario.start

    obstacles = scenario.obstacles.copy()
    if len(obstacles):
        obstacles[:, :2] = turn(obstacles[:, :2])
    return dataclasses.replace(scenario, goal=turn(scenario.goal), obstacles=obstacles,
                               name=f'{scenario.name}@{math.degrees(angle_rad):.0f}deg')
