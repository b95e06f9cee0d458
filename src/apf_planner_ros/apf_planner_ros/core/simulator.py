"""The open-loop paper simulator: one navigator run from a start to a goal, and its path metrics.

A point robot moves along the navigator's direction, with no camera, world model or ROS: what
the paper's figures and the core's benchmark (``python -m apf_planner_ros.bench``) measure, and
what the scenario CLI (``python -m apf_planner_ros.sim``) runs. Not to be confused with the
closed-loop planner simulator (:mod:`apf_planner_ros.planner.sim_loop`: the planner's
``Controller`` with a simulated camera view and latency) or the launched simulation
(``apf_bringup``'s ``sim`` launch file).

Two motion modes:

* ``paper``: a fixed step of length ``step`` along the navigator's direction (as the MATLAB APF
  code of such papers does);
* ``kinematic``: the holonomic point of ``motion.py`` (max speed, max acceleration, time step),
  the same model the planner node assumes.
"""
from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass

import numpy as np

from .api import ApfParams, Method, NavState, ObstacleArray, Vec2
from .forces import as_obstacles
from .geometry import Circles, clearances
from .motion import KinematicLimits, MotionState, desired_velocity, step_motion
from .navigator import make_navigator


class SimStatus(enum.Enum):
    """How a run ended."""

    REACHED = 'REACHED'
    COLLISION = 'COLLISION'
    LOCAL_MINIMUM = 'LOCAL_MINIMUM'
    OSCILLATION = 'OSCILLATION'
    STEP_LIMIT = 'STEP_LIMIT'


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings.

    Attributes:
        step: fixed step length (paper mode).
        goal_tolerance: reached when the distance to the goal is at most this.
        max_steps: step budget (STEP_LIMIT after it).
        mode: ``paper`` (fixed step) or ``kinematic``.
        max_speed: kinematic mode speed limit [unit/s].
        max_accel: kinematic mode acceleration limit [unit/s²].
        dt: kinematic mode period [s].
        window: steps without progress before the navigator declares it is stuck.
    """

    step: float = 0.5
    goal_tolerance: float = 0.5
    max_steps: int = 2000
    mode: str = 'paper'
    max_speed: float = 5.0
    max_accel: float = 10.0
    dt: float = 0.1
    window: int = 40

    def __post_init__(self) -> None:
        if self.mode not in ('paper', 'kinematic'):
            raise ValueError(f"sim.mode must be 'paper' or 'kinematic', got {self.mode!r}")
        for name in ('step', 'goal_tolerance', 'max_speed', 'max_accel', 'dt'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'sim.{name} must be finite and > 0, got {value}')
        if self.max_steps < 1 or self.window < 2:
            raise ValueError(f'sim.max_steps must be >= 1 and sim.window >= 2, got '
                             f'{self.max_steps}, {self.window}')

    @property
    def stop_distance(self) -> float | None:
        """Distance needed to stop from full speed (kinematic mode): v²/(2a) + v·dt."""
        if self.mode == 'paper':
            return None
        return self.max_speed**2 / (2.0 * self.max_accel) + self.max_speed * self.dt

    @property
    def step_hint(self) -> float:
        """Distance per step the navigator should expect."""
        return self.step if self.mode == 'paper' else self.max_speed * self.dt


@dataclass(frozen=True)
class SimResult:
    """Outcome and metrics of one run.

    Attributes:
        method: model name.
        status: how it ended.
        path: (K + 1, 2) positions, start first.
        steps: number of steps taken.
        path_length: length of the polyline.
        smoothness: total |heading change| / path length [rad/unit].
        min_clearance: smallest clearance to any obstacle along the swept path (inf if none).
        final_distance: distance from the last position to the goal.
        oscillation_count: heading reversals (turns of more than 90° between steps).
        recoveries: recoveries started by the navigator (robust only).
        detail: the navigator's reason when it stopped.
        elapsed_ms: wall time of the run.
    """

    method: str
    status: SimStatus
    path: np.ndarray
    steps: int
    path_length: float
    smoothness: float
    min_clearance: float
    final_distance: float
    oscillation_count: int
    recoveries: int
    detail: str
    elapsed_ms: float

    @property
    def reached(self) -> bool:
        """True when the goal was reached."""
        return self.status is SimStatus.REACHED

    def summary(self) -> dict[str, object]:
        """JSON-ready metrics (no path); pass through ``apf_common.jsonio`` for strict JSON."""
        return {'method': self.method, 'status': self.status.value, 'reached': self.reached,
                'steps': self.steps, 'path_length': self.path_length,
                'smoothness': self.smoothness,
                'min_clearance': None if math.isinf(self.min_clearance) else self.min_clearance,
                'final_distance': self.final_distance,
                'oscillation_count': self.oscillation_count, 'recoveries': self.recoveries,
                'detail': self.detail, 'elapsed_ms': self.elapsed_ms}


_NAV_TO_STATUS = {NavState.LOCAL_MINIMUM: SimStatus.LOCAL_MINIMUM,
                  NavState.OSCILLATION: SimStatus.OSCILLATION}


def simulate(method: Method | str, start: Vec2, goal: Vec2, obstacles: ObstacleArray,
             params: ApfParams, *, config: SimConfig | None = None) -> SimResult:
    """Run a fresh navigator of ``method`` from ``start`` until it ends.

    Args:
        method: model name or ``Method``.
        start: start position (2,).
        goal: goal position (2,).
        obstacles: (N, 3) x, y, radius.
        params: model parameters.
        config: simulation settings (default ``SimConfig()``).

    Returns:
        The result with its status and metrics.
    """
    t0 = time.perf_counter()
    config = config or SimConfig()
    method = Method(method)
    obs = as_obstacles(obstacles)
    g = np.asarray(goal, dtype=np.float64)
    nav = make_navigator(method, params, step_hint=config.step_hint, window=config.window,
                         stop_distance=config.stop_distance)
    circles = Circles(obs[:, :2], obs[:, 2] + params.robot_radius)
    limits = KinematicLimits(config.max_speed, config.max_accel, config.dt) \
        if config.mode == 'kinematic' else None
    state = MotionState(np.asarray(start, dtype=np.float64).copy(), np.zeros(2))
    p = state.position
    path = [p]
    min_clear = float(clearances(p, obs, params.robot_radius).min()) if obs.shape[0] \
        else math.inf
    status, detail, recoveries = SimStatus.STEP_LIMIT, '', 0
    if min_clear <= 0.0:
        status, detail = SimStatus.COLLISION, 'start overlaps an obstacle'
    elif math.hypot(*(g - p)) <= config.goal_tolerance:
        status = SimStatus.REACHED
    else:
        for _ in range(config.max_steps):
            out = nav.step(p, g, obs)
            recoveries = int(out.extra.get('recoveries', 0.0))
            if out.state in _NAV_TO_STATUS:
                status, detail = _NAV_TO_STATUS[out.state], out.detail
                break
            if limits is None:
                new_p = p + config.step * out.direction
            else:
                state = step_motion(
                    state, desired_velocity(out.direction, math.hypot(*(g - p)), limits), limits)
                new_p = state.position
            min_clear = min(min_clear, circles.segment_min_clearance(p, new_p))
            p = new_p
            path.append(p)
            if min_clear <= 0.0:
                status, detail = SimStatus.COLLISION, 'touched an obstacle'
                break
            if math.hypot(g[0] - p[0], g[1] - p[1]) <= config.goal_tolerance:
                status = SimStatus.REACHED
                break
    pts = np.asarray(path)
    length, smooth, osc = path_metrics(pts)
    return SimResult(method=method.value, status=status, path=pts, steps=len(pts) - 1,
                     path_length=length, smoothness=smooth, min_clearance=min_clear,
                     final_distance=float(math.hypot(*(g - pts[-1]))), oscillation_count=osc,
                     recoveries=recoveries, detail=detail,
                     elapsed_ms=(time.perf_counter() - t0) * 1e3)


def path_metrics(path: np.ndarray) -> tuple[float, float, int]:
    """Length, smoothness (total |heading change| / length) and heading reversals of a path."""
    seg = np.diff(path, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    total = float(lengths.sum())
    moving = seg[lengths > 1e-12]
    if len(moving) < 2 or total <= 0.0:
        return total, 0.0, 0
    heading = np.arctan2(moving[:, 1], moving[:, 0])
    turn = np.abs((np.diff(heading) + math.pi) % (2.0 * math.pi) - math.pi)
    return total, float(turn.sum() / total), int(np.count_nonzero(turn > 0.5 * math.pi))
