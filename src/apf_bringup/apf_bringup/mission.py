"""Mission bookkeeping from ground truth: where the robot went, how close it came, how it ended.

Pure: no rclpy. The monitor node feeds odometry and planner states in; the world file gives the
ground truth (world = start ∘ odom, docs/CONTRACTS.md). In a moving world each odometry sample is
judged against the objects where they are at its world time (``World.at(t)``, time origin
``world_start_s``, docs/CONTRACTS.md), and a contact is told apart: the robot moving (it caused
it) or already at rest (it was struck and could not avoid it).
"""
from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any

from apf_common.geometry import Pose2D
from apf_common.status_text import detail_words
from apf_common.world import World


class Outcome(enum.Enum):
    """How a mission ended."""

    RUNNING = 'RUNNING'
    REACHED = 'REACHED'            # the planner said REACHED, no collision
    COLLISION = 'COLLISION'        # the robot's footprint touched an obstacle
    LEFT_ARENA = 'LEFT_ARENA'      # the footprint crossed the arena's wall
    TRAPPED = 'TRAPPED'            # the planner gave up (local minimum / oscillation)
    FAULT = 'FAULT'                # the planner reported a fault
    TIMEOUT = 'TIMEOUT'            # none of the above within the time bound


# PlannerStatus.state values (apf_msgs/PlannerStatus), by name.
PLANNER_STATES = {0: 'IDLE', 1: 'MOVING', 2: 'REACHED', 3: 'TRAPPED', 4: 'TARGET_LOST',
                  5: 'STOPPED', 6: 'FAULT', 7: 'SEARCHING'}


@dataclass(frozen=True)
class Footprint:
    """The robot's rectangular footprint, centred on base_link [m]."""

    length_m: float = 0.32   # along x (forward)
    width_m: float = 0.36    # along y (left)


def rectangle_clearance(pose: Pose2D, fp: Footprint, x: float, y: float, radius: float) -> float:
    """Distance [m] from the footprint at ``pose`` to a circle; negative when they overlap."""
    px, py = pose.to_body(x, y)
    hx, hy = fp.length_m / 2.0, fp.width_m / 2.0
    dx, dy = abs(px) - hx, abs(py) - hy
    if dx <= 0.0 and dy <= 0.0:
        return max(dx, dy) - radius           # centre inside the rectangle
    return math.hypot(max(dx, 0.0), max(dy, 0.0)) - radius


def footprint_corners(pose: Pose2D, fp: Footprint) -> list[tuple[float, float]]:
    """The four corners of the footprint at ``pose`` in the world [m]."""
    hx, hy = fp.length_m / 2.0, fp.width_m / 2.0
    out = []
    for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        p = pose.compose(Pose2D(sx * hx, sy * hy, 0.0))
        out.append((p.x, p.y))
    return out


@dataclass
class Sample:
    """One ground-truth sample of the run."""

    t_s: float
    x: float
    y: float
    yaw: float
    world_t: float = 0.0   # world time of the sample (moving worlds) [s]


@dataclass
class ForceSample:
    """Planner forces at one instant, rotated into the world frame."""

    t_s: float
    x: float
    y: float
    attractive: tuple[float, float]
    repulsive: tuple[float, float]
    total: tuple[float, float]
    state: str


# Robot speed at or below which it counts as at rest [m/s]: a contact then is not its doing.
AT_REST_MPS = 0.02
# Odometry span the robot's velocity at a contact is measured over [s].
_VELOCITY_SPAN_S = 0.1
# Object paths in track.json: one point per this much world time [s].
_OBJECT_SAMPLE_S = 0.1
# Between two odometry samples the clearance is also judged at poses interpolated every this
# long [s]: the minimum does not depend on the odometry rate (25 or 50 Hz), and a contact in
# the middle of an interval is not missed.
JUDGE_STEP_S = 0.01
# The planner's status details kept for track.json: a new entry when the state or the detail's
# words change (its numbers, such as "turned 40° of 360°", do not count), at most this many.
MAX_STATUS_CHANGES = 1000


@dataclass
class Contact:
    """The first touch of the footprint and an obstacle (world frame).

    ``caused_by_robot`` is False when the robot was already at rest (≤ ``AT_REST_MPS``): the
    obstacle drove into it.
    """

    time_s: float
    world_time_s: float
    obstacle: int
    robot_speed_mps: float
    robot_approach_mps: float      # the robot's own velocity component towards the obstacle
    obstacle_approach_mps: float   # the obstacle's velocity component towards the robot
    caused_by_robot: bool


@dataclass
class Summary:
    """What ``make demo`` prints and writes to summary.json."""

    outcome: str
    success: bool
    method: str
    world: str
    time_s: float
    path_length_m: float
    min_clearance_m: float | None   # None without obstacles
    final_distance_m: float
    final_pose: tuple[float, float, float]
    planner_state: str
    planner_detail: str
    states_seen: list[str] = field(default_factory=list)
    moving_world: bool = False
    collision: dict[str, Any] | None = None   # Contact as a dict, None without one

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable dict."""
        return asdict(self)


class MissionTracker:
    """Accumulates one run: path length, minimum clearance, planner states, the outcome."""

    def __init__(self, world: World, footprint: Footprint, world_name: str = '') -> None:
        self.world = world
        self.footprint = footprint
        self.world_name = world_name
        self.path: list[Sample] = []
        self.forces: list[ForceSample] = []
        self.path_length_m = 0.0
        self.min_clearance_m = math.inf
        self.outcome = Outcome.RUNNING
        self.planner_state = 'NONE'
        self.planner_detail = ''
        self.method = ''
        self.states_seen: list[str] = []
        # (t, state, detail) at each change of state or of the detail's words (track.json).
        self.status_changes: list[tuple[float, str, str]] = []
        self._status_key = ('', '')
        self.t_start_s: float | None = None
        self.t_end_s: float | None = None
        self.pose = world.start
        self.world_time_s = 0.0
        self.contact: Contact | None = None
        self._recent: deque[Sample] = deque()
        self.objects: list[dict[str, Any]] = [] if world.is_static else [
            {'kind': kind, 'index': i, 'radius': c.radius, 'path': []}
            for kind, i, c in ([('target', 0, world.target)] if world.target else []) +
            [('obstacle', i, o) for i, o in enumerate(world.obstacles)]]
        self._next_object_sample = 0.0

    def clearance(self, pose: Pose2D, world_time_s: float = 0.0) -> float:
        """Smallest footprint-to-obstacle distance at ``pose`` [m] (inf without obstacles).

        The obstacles are taken where they are at ``world_time_s``.
        """
        return min((rectangle_clearance(pose, self.footprint, o.x, o.y, o.radius)
                    for o in self.world.at(world_time_s).obstacles), default=math.inf)

    def inside_arena(self, pose: Pose2D) -> bool:
        """Whether the whole footprint is inside the arena."""
        a = self.world.arena
        return all(a.x_min <= x <= a.x_max and a.y_min <= y <= a.y_max
                   for x, y in footprint_corners(pose, self.footprint))

    def on_odom(self, t_s: float, x: float, y: float, yaw: float,
                world_time_s: float = 0.0) -> None:
        """Odometry (odom frame) at time ``t_s`` [s], world time ``world_time_s`` [s]."""
        pose = self.world.start.compose(Pose2D(x, y, yaw))
        last = self.path[-1] if self.path else None
        if last is not None:
            self.path_length_m += math.hypot(pose.x - last.x, pose.y - last.y)
            self._judge_between(last, t_s, pose, world_time_s)
        sample = Sample(t_s, pose.x, pose.y, pose.yaw, round(world_time_s, 4))
        self.path.append(sample)
        self._recent.append(sample)
        while len(self._recent) > 2 and self._recent[1].t_s <= t_s - _VELOCITY_SPAN_S:
            self._recent.popleft()
        self.pose = pose
        self.world_time_s = world_time_s
        self._sample_objects(world_time_s)
        clearance = self.clearance(pose, world_time_s)
        self.min_clearance_m = min(self.min_clearance_m, clearance)
        if clearance <= 0.0 and self.contact is None:
            self.contact = self._contact(t_s, world_time_s, pose)
        if self.outcome is Outcome.RUNNING:
            if self.min_clearance_m <= 0.0:
                self._finish(Outcome.COLLISION, t_s)
            elif not self.inside_arena(pose):
                self._finish(Outcome.LEFT_ARENA, t_s)

    def _judge_between(self, last: Sample, t_s: float, pose: Pose2D,
                       world_time_s: float) -> None:
        """Clearance at poses interpolated between ``last`` and this sample (``JUDGE_STEP_S``).

        The robot moves little in one odometry period (1 cm at 0.25 m/s and 25 Hz), so a
        straight line between the two poses is where it was; the world is taken at the
        interpolated world time. A gap longer than 1 s (odometry lost) is not filled in.
        """
        dt = t_s - last.t_s
        if not 0.0 < dt <= 1.0 or self.world.obstacles == ():
            return
        n = math.ceil(dt / JUDGE_STEP_S)
        dyaw = math.atan2(math.sin(pose.yaw - last.yaw), math.cos(pose.yaw - last.yaw))
        for k in range(1, n):
            u = k / n
            p = Pose2D(last.x + u * (pose.x - last.x), last.y + u * (pose.y - last.y),
                       last.yaw + u * dyaw)
            wt = last.world_t + u * (world_time_s - last.world_t)
            clearance = self.clearance(p, wt)
            self.min_clearance_m = min(self.min_clearance_m, clearance)
            if clearance <= 0.0 and self.contact is None:
                self.contact = self._contact(last.t_s + u * dt, wt, p)

    def _contact(self, t_s: float, world_time_s: float, pose: Pose2D) -> Contact:
        """Who moved towards whom at the first touch."""
        w = self.world
        i = min(range(len(w.obstacles)), key=lambda k: rectangle_clearance(
            pose, self.footprint, *w.obstacle_motions[k].position(
                w.obstacles[k].x, w.obstacles[k].y, world_time_s), w.obstacles[k].radius))
        o, m = w.obstacles[i], w.obstacle_motions[i]
        ox, oy = m.position(o.x, o.y, world_time_s)
        ux, uy = m.velocity_at(o.x, o.y, world_time_s)
        first = self._recent[0]
        span = t_s - first.t_s
        vx, vy = ((pose.x - first.x) / span, (pose.y - first.y) / span) if span > 0.0 \
            else (0.0, 0.0)
        d = max(math.hypot(pose.x - ox, pose.y - oy), 1e-9)
        nx, ny = (pose.x - ox) / d, (pose.y - oy) / d          # obstacle → robot
        speed = math.hypot(vx, vy)
        return Contact(round(t_s, 3), round(world_time_s, 3), i, round(speed, 4),
                       round(-(nx * vx + ny * vy), 4), round(nx * ux + ny * uy, 4),
                       speed > AT_REST_MPS)

    def _sample_objects(self, world_time_s: float) -> None:
        """Record where the moving world's objects are (every ``_OBJECT_SAMPLE_S``)."""
        if not self.objects or world_time_s < self._next_object_sample:
            return
        self._next_object_sample = world_time_s + _OBJECT_SAMPLE_S
        now = self.world.at(world_time_s)
        for obj in self.objects:
            c = now.target if obj['kind'] == 'target' else now.obstacles[obj['index']]
            assert c is not None
            obj['path'].append((round(world_time_s, 3), round(c.x, 4), round(c.y, 4)))

    def on_status(self, t_s: float, state: int, method: str, detail: str,
                  forces: tuple[tuple[float, float], tuple[float, float], tuple[float, float]],
                  ) -> None:
        """A PlannerStatus: state code, method, detail and the (odom-frame) forces."""
        name = PLANNER_STATES.get(state, f'UNKNOWN({state})')
        self.planner_state, self.planner_detail, self.method = name, detail, method
        if not self.states_seen or self.states_seen[-1] != name:
            self.states_seen.append(name)
        key = (name, detail_words(detail))
        if key != self._status_key and len(self.status_changes) < MAX_STATUS_CHANGES:
            self._status_key = key
            self.status_changes.append((round(t_s, 3), name, detail))
        if name == 'MOVING' and self.t_start_s is None:
            self.t_start_s = t_s
        c, s = math.cos(self.world.start.yaw), math.sin(self.world.start.yaw)

        def rot(v: tuple[float, float]) -> tuple[float, float]:
            return (c * v[0] - s * v[1], s * v[0] + c * v[1])

        self.forces.append(ForceSample(t_s, self.pose.x, self.pose.y, rot(forces[0]),
                                       rot(forces[1]), rot(forces[2]), name))
        if self.outcome is Outcome.RUNNING:
            if name == 'REACHED':
                self._finish(Outcome.REACHED, t_s)
            elif name == 'TRAPPED':
                self._finish(Outcome.TRAPPED, t_s)
            elif name == 'FAULT':
                self._finish(Outcome.FAULT, t_s)

    def on_timeout(self, t_s: float) -> None:
        """The time bound passed."""
        if self.outcome is Outcome.RUNNING:
            self._finish(Outcome.TIMEOUT, t_s)

    def _finish(self, outcome: Outcome, t_s: float) -> None:
        self.outcome = outcome
        self.t_end_s = t_s

    def final_distance_m(self) -> float:
        """Distance from the robot's centre to the target's centre now [m]."""
        t = self.world.at(self.world_time_s).target
        return math.nan if t is None else math.hypot(self.pose.x - t.x, self.pose.y - t.y)

    def summary(self) -> Summary:
        """The run so far, as printed and written by the monitor."""
        t0 = self.t_start_s if self.t_start_s is not None else (
            self.path[0].t_s if self.path else 0.0)
        t1 = self.t_end_s if self.t_end_s is not None else (
            self.path[-1].t_s if self.path else t0)
        return Summary(
            outcome=self.outcome.value,
            success=self.outcome is Outcome.REACHED and self.min_clearance_m > 0.0,
            method=self.method, world=self.world_name, time_s=round(max(0.0, t1 - t0), 3),
            path_length_m=round(self.path_length_m, 4),
            min_clearance_m=round(self.min_clearance_m, 4) if math.isfinite(
                self.min_clearance_m) else None,
            final_distance_m=round(self.final_distance_m(), 4),
            final_pose=(round(self.pose.x, 4), round(self.pose.y, 4), round(self.pose.yaw, 4)),
            planner_state=self.planner_state, planner_detail=self.planner_detail,
            states_seen=list(self.states_seen), moving_world=not self.world.is_static,
            collision=asdict(self.contact) if self.contact is not None else None)
