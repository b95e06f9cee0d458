"""The contract of the APF core: what the simulator and the planner node use.

Pure Python + numpy; no rclpy. Units are whatever the caller uses consistently (the paper's scenes
use abstract units, the robot uses metres).

Usage (one run)::

    nav = make_navigator('robust', ApfParams(...))
    out = nav.step(position, goal, obstacles)      # every control tick / simulation step
    direction = out.direction                      # unit vector to command (zeros: stop)
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

Vec2 = npt.NDArray[np.float64]           # shape (2,)
ObstacleArray = npt.NDArray[np.float64]  # shape (N, 3): x, y, radius


class Method(enum.Enum):
    """Force models selectable by name."""

    KHATIB = 'khatib'
    KROGH = 'krogh'
    SFEIR = 'sfeir'
    SUN_GAUSS = 'sun_gauss'
    SUN = 'sun'
    ROBUST = 'robust'


@dataclass(frozen=True)
class ApfParams:
    """Parameters of every force model (the paper's symbols).

    Attributes:
        xi: attractive gain ξ.
        eta: repulsive gain η.
        rho0: influence distance ρ0 (clearance beyond which an obstacle has no effect).
        kappa: κ of eq. 8 (and R of eq. 12).
        alpha: α of eq. 9 (X component scale 1+α), in [-1, 1].
        beta: β of eq. 10 (Y component scale 1+β), in [-1, 1], β ≠ α.
        robot_radius: radius of the robot's circle; ρ is the clearance between circles.
        component_scaling: apply α, β to khatib/krogh/sfeir too (the paper's Fig. 15).
    """

    xi: float = 0.01
    eta: float = 100.0
    rho0: float = 30.0
    kappa: float = 80.0
    alpha: float = 0.5
    beta: float = -0.5
    robot_radius: float = 0.0
    component_scaling: bool = False


@dataclass(frozen=True)
class Forces:
    """Forces at one position, world frame."""

    attractive: Vec2
    repulsive: Vec2
    total: Vec2


class NavState(enum.Enum):
    """What a navigator is doing at this step."""

    MOVING = 'moving'
    RECOVERING = 'recovering'        # escaping a detected local minimum / oscillation (robust)
    LOCAL_MINIMUM = 'local_minimum'  # stuck and no recovery possible: stop
    OSCILLATION = 'oscillation'      # oscillating and no recovery possible: stop


@dataclass(frozen=True)
class NavOutput:
    """Result of one navigator step.

    Attributes:
        forces: the forces of the model at the position (for display and status).
        direction: unit vector to move along (world frame); zeros when the navigator gives up.
        state: MOVING, RECOVERING, or a terminal LOCAL_MINIMUM / OSCILLATION.
        detail: human-readable reason for the state.
    """

    forces: Forces
    direction: Vec2
    state: NavState
    detail: str = ''
    extra: dict[str, float] = field(default_factory=dict)


class Navigator(Protocol):
    """Stateful per run: remembers history for local-minimum / oscillation detection."""

    method: Method
    params: ApfParams

    def step(self, position: Vec2, goal: Vec2, obstacles: ObstacleArray) -> NavOutput:
        """Advance one step from ``position``; obstacles may change between calls."""
        ...

    def reset(self) -> None:
        """Forget the history (new goal, new run)."""
        ...


# Implemented in the core's own modules; the signatures are the contract:
#   apf_planner_ros.core.forces.compute_forces(method: Method, position, goal, obstacles,
#                                              params: ApfParams) -> Forces
#   apf_planner_ros.core.navigator.make_navigator(method: Method | str, params: ApfParams,
#                                                 step_hint: float | None = None,
#                                                 window: int = 40) -> Navigator
#   (step_hint: distance travelled per step() call; default rho0 / 60. See docs/core.md.)
