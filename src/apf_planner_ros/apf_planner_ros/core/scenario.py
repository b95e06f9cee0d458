"""Scenario files (YAML): start, goal, obstacles, model parameters, simulation settings.

Format::

    start: [0.0, 0.0]
    goal: [50.0, 50.0]
    obstacles: [[38.0, 40.0, 0.0]]        # x, y, radius
    params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5,
             robot_radius: 0.0, component_scaling: false}
    sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000, mode: paper}

``params`` and ``sim`` keys are optional (defaults of ``ApfParams`` / ``SimConfig``); unknown
keys (with the nearest valid one), wrong types and out-of-range values raise ``ScenarioError``
naming the key.

Read strictly (:mod:`apf_common.yamlio`): numbers as users write them (``1e3``, ``.5``), no YAML
aliases, no duplicate keys, no binary content. Everything is bounded so that a file cannot make
the simulator allocate or run without limit, and the error says which bound: the file size
(:data:`MAX_FILE_BYTES`), the number of obstacles (:data:`MAX_OBSTACLES`), coordinates and sizes
(:data:`MAX_COORD`), the model gains (:data:`PARAM_LIMITS`) and the simulation settings
(:data:`SIM_LIMITS`, e.g. at most :data:`MAX_STEPS` steps).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apf_common import yamlio

from .api import ApfParams
from .simulator import SimConfig

_TOP_KEYS = ('start', 'goal', 'obstacles', 'params', 'sim', 'name', 'description')
_PARAM_FIELDS = {f.name: f for f in dataclasses.fields(ApfParams)}
_SIM_FIELDS = {f.name: f for f in dataclasses.fields(SimConfig)}

MAX_FILE_BYTES = 1_000_000  # a scenario file [bytes]
MAX_OBSTACLES = 500  # obstacles in one scenario
MAX_COORD = 1e6  # |x|, |y| of start, goal and obstacles, and obstacle radii [unit]
MAX_STEPS = 50_000  # sim.max_steps
MAX_TEXT = 10_000  # characters of name and description
# (smallest, largest) accepted value of each model parameter; the smallest is exclusive when 0.
PARAM_LIMITS: dict[str, tuple[float, float]] = {
    'xi': (0.0, 1e9), 'eta': (0.0, 1e9), 'rho0': (1e-6, MAX_COORD), 'kappa': (1e-6, MAX_COORD),
    'alpha': (-1.0, 1.0), 'beta': (-1.0, 1.0), 'robot_radius': (0.0, MAX_COORD)}
SIM_LIMITS: dict[str, tuple[float, float]] = {
    'step': (0.0, MAX_COORD), 'goal_tolerance': (0.0, MAX_COORD), 'max_steps': (1, MAX_STEPS),
    'max_speed': (0.0, MAX_COORD), 'max_accel': (0.0, 1e9), 'dt': (0.0, 10.0),
    'window': (2, 10_000)}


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


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def _number(value: Any, key: str, limit: float = MAX_COORD) -> float:
    """A finite number with ``|value| <= limit``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f'{key}: expected a number, got {_short(value)}')
    try:
        number = float(value)
    except OverflowError:  # a Python int beyond any float
        raise ScenarioError(f'{key}: {str(value)[:20]}... is too large (|value| <= '
                            f'{limit:g})') from None
    if not math.isfinite(number):
        raise ScenarioError(f'{key}: expected a finite number, got {_short(value)}')
    if abs(number) > limit:
        raise ScenarioError(f'{key}: {number:g} is too large (|value| <= {limit:g})')
    return number


def _point(value: Any, key: str) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(f'{key}: expected [x, y], got {_short(value)}')
    return np.array([_number(v, f'{key}[{i}]') for i, v in enumerate(value)])


def _obstacles(value: Any) -> np.ndarray:
    if value is None:
        return np.zeros((0, 3))
    if not isinstance(value, list):
        raise ScenarioError(f'obstacles: expected a list of [x, y, radius], got {_short(value)}')
    if len(value) > MAX_OBSTACLES:
        raise ScenarioError(f'obstacles: {len(value)} obstacles, more than the limit of '
                            f'{MAX_OBSTACLES} per scenario')
    rows = []
    for i, row in enumerate(value):
        key = f'obstacles[{i}]'
        if not isinstance(row, list | tuple) or len(row) != 3:
            raise ScenarioError(f'{key}: expected [x, y, radius], got {_short(row)}')
        x, y, r = (_number(v, f'{key}[{j}]') for j, v in enumerate(row))
        if r < 0.0:
            raise ScenarioError(f'{key}: radius must be >= 0, got {r}')
        rows.append((x, y, r))
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def _typed(field: dataclasses.Field[Any], value: Any, key: str,
           limits: tuple[float, float] | None = None) -> Any:
    if field.type in (bool, 'bool'):
        if not isinstance(value, bool):
            raise ScenarioError(f'{key}: expected true or false, got {_short(value)}')
        return value
    if field.type in (int, 'int'):
        # 1e4 is how people write ten thousand: an integral float is an integer.
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            if limits is not None and not limits[0] <= value <= limits[1]:
                raise ScenarioError(f'{key}: {value:g} outside [{limits[0]}, {limits[1]}]')
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f'{key}: expected an integer, got {_short(value)}')
        if limits is not None and not limits[0] <= value <= limits[1]:
            shown = str(value) if len(str(value)) <= 20 else f'{str(value)[:20]}...'
            raise ScenarioError(f'{key}: {shown} outside [{limits[0]}, {limits[1]}]')
        return value
    if field.type in (str, 'str'):
        if not isinstance(value, str):
            raise ScenarioError(f'{key}: expected a string, got {_short(value)}')
        return value
    number = _number(value, key, math.inf)
    if limits is not None:
        lo, hi = limits
        if number <= 0.0 and key.rsplit('.', maxsplit=1)[-1] in _POSITIVE:
            raise ScenarioError(f'{key}: must be > 0, got {number:g}')
        if number < lo or number > hi:
            raise ScenarioError(f'{key}: {number:g} outside [{lo:g}, {hi:g}] (the bounds of '
                                'scenario files)')
    return number


_POSITIVE = ('xi', 'eta', 'rho0', 'kappa')


def _check_keys(values: Mapping[Any, Any], valid: Iterable[str], where: str) -> None:
    try:
        yamlio.check_keys(values, valid, where)
    except yamlio.YamlError as exc:
        raise ScenarioError(str(exc)) from None


def make_params(values: dict[str, Any]) -> ApfParams:
    """Validated ``ApfParams`` from a mapping (the ``params`` section)."""
    _check_keys(values, _PARAM_FIELDS, 'params')
    kwargs = {}
    for name, value in values.items():
        if name in ('alpha', 'beta'):   # their own message below
            kwargs[name] = _typed(_PARAM_FIELDS[name], value, f'params.{name}')
            continue
        kwargs[name] = _typed(_PARAM_FIELDS[name], value, f'params.{name}',
                              PARAM_LIMITS.get(name))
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
    _check_keys(values, _SIM_FIELDS, 'sim')
    kwargs = {}
    for name, value in values.items():
        number_ok = name in SIM_LIMITS and not (
            isinstance(value, int | float) and not isinstance(value, bool) and
            _SIM_FIELDS[name].type in (float, 'float') and value <= 0.0)
        # Non-positive lengths and times keep SimConfig's own message ("must be finite and > 0").
        kwargs[name] = _typed(_SIM_FIELDS[name], value, f'sim.{name}',
                              SIM_LIMITS.get(name) if number_ok else None)
    try:
        return SimConfig(**kwargs)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from exc


def scenario_from_dict(data: Any, name: str = 'scenario') -> Scenario:
    """Validate a parsed YAML document into a ``Scenario``."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{name}: expected a mapping at the top level, '
                            f'got {type(data).__name__}')
    _check_keys(data, _TOP_KEYS, '')
    for key in ('start', 'goal'):
        if key not in data:
            raise ScenarioError(f'{key}: missing (expected [x, y])')
    for key in ('params', 'sim'):
        if not isinstance(data.get(key) or {}, dict):
            raise ScenarioError(f'{key}: expected a mapping, got {_short(data[key])}')
    for key in ('name', 'description'):
        value = data.get(key)
        if value is not None and not isinstance(value, str | int | float):
            raise ScenarioError(f'{key}: expected a text, got {_short(value)}')
        if value is not None and len(str(value)) > MAX_TEXT:
            raise ScenarioError(f'{key}: longer than {MAX_TEXT} characters')
    start, goal = _point(data['start'], 'start'), _point(data['goal'], 'goal')
    return Scenario(name=str(data.get('name', name)), start=start, goal=goal,
                    obstacles=_obstacles(data.get('obstacles')),
                    params=make_params(data.get('params') or {}),
                    sim=make_sim(data.get('sim') or {}),
                    description=str(data.get('description', '')))


def loads_scenario(text: str, name: str = 'scenario') -> Scenario:
    """Parse and validate scenario YAML text (strict YAML, see the module docstring).

    Raises:
        ScenarioError: bad YAML, aliases, too large numbers, or an invalid key.
    """
    if len(text) > MAX_FILE_BYTES:
        raise ScenarioError(f'{name}: {len(text)} characters, larger than the limit of '
                            f'{MAX_FILE_BYTES}')
    try:
        data = yamlio.loads(text, name)
    except yamlio.YamlError as exc:
        raise ScenarioError(str(exc)) from None
    return scenario_from_dict(data, name=name)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file.

    Raises:
        ScenarioError: unreadable file, bad YAML, or an invalid key (named in the message).
    """
    path = Path(path)
    try:
        text = yamlio.read_text(path, MAX_FILE_BYTES, 'scenario file')
        data = yamlio.loads(text, str(path))
    except yamlio.YamlError as exc:
        raise ScenarioError(str(exc)) from None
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
            near = yamlio.nearest(str(key), [*_PARAM_FIELDS, *_SIM_FIELDS])
            raise ScenarioError(f'--set {key}: not a params or sim key{near} (params: '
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
