"""What the live page shows, as plain data: the robot in ``odom``, its path, the planner, the base.

The node converts messages to the small types here (:mod:`apf_view.ros_convert`) and calls the
``on_*`` methods; the page server asks for :meth:`Scene.snapshot` (a JSON-ready dict) at the page
rate. State names come from the message's own constants (passed in), so a state added to
``PlannerStatus`` shows up by name with no change here. Pure: no ROS imports; time is passed in.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from apf_common.geometry import Pose2D

Point = tuple[float, float]


def finite_or_none(v: float) -> float | None:
    """``v`` if finite, else None (JSON has no NaN; the page shows '–')."""
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class Shape:
    """One marker as the page draws it, in ``odom``.

    Attributes:
        ns: marker namespace; with ``id`` the marker's identity.
        id: marker id.
        kind: ``circle`` (cylinder/sphere seen from above), ``line`` (line strip) or ``arrow``.
        points: circle: its centre; line: its vertices; arrow: tail and head [m].
        radius_m: circle radius [m] (0 for the others).
        color: CSS ``rgba(r,g,b,a)``.
    """

    ns: str
    id: int
    kind: str
    points: tuple[Point, ...]
    radius_m: float = 0.0
    color: str = 'rgba(128,128,128,1)'

    def to_json(self) -> dict[str, Any]:
        """The shape as the page's JSON."""
        return {'ns': self.ns, 'id': self.id, 'kind': self.kind,
                'pts': [[round(x, 4), round(y, 4)] for x, y in self.points],
                'r': round(self.radius_m, 4), 'color': self.color}


@dataclass(frozen=True)
class MarkerAction:
    """One entry of a MarkerArray: ``add`` a shape, ``delete`` one, or ``deleteall`` (in ns)."""

    action: str
    ns: str = ''
    id: int = 0
    shape: Shape | None = None


@dataclass(frozen=True)
class Status:
    """The planner's status message, reduced."""

    state: int
    method: str
    detail: str
    attractive: Point
    repulsive: Point
    total: Point
    distance_m: float
    obstacles_tracked: int


@dataclass(frozen=True)
class BaseState:
    """The base driver's stepper state, reduced."""

    rates: tuple[float, ...]        # [steps/s]
    commanded: tuple[float, ...]    # [steps/s]
    link_up: bool
    enabled: bool
    estop: bool
    watchdog_tripped: bool
    crc_errors: int
    reconnects: int


@dataclass(frozen=True)
class Detection:
    """One detected object in ``odom``: ``kind`` is the message constant's name, lower case."""

    kind: str
    x: float
    y: float
    radius_m: float


class DrivenPath:
    """The path the robot drove: a point every ``step_m``, thinned to at most ``max_points``.

    ``epoch`` changes whenever earlier points change (thinning, reset), so a client that holds
    ``count`` points of the current epoch only needs the new ones (:meth:`since`).
    """

    def __init__(self, step_m: float, max_points: int, reset_jump_m: float = 1.0) -> None:
        self.step_m = step_m
        self.max_points = max_points
        self.reset_jump_m = reset_jump_m
        self.points: list[Point] = []
        self.epoch = 0
        self._last_seen: Point | None = None

    def add(self, x: float, y: float) -> None:
        """A new odometry position [m]; a jump over ``reset_jump_m`` starts a new path."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        if self._last_seen is not None and math.dist(self._last_seen, (x, y)) > self.reset_jump_m:
            self.clear()
        self._last_seen = (x, y)
        if self.points and math.dist(self.points[-1], (x, y)) < self.step_m:
            return
        self.points.append((x, y))
        if len(self.points) > self.max_points:
            # Keep every other point (and the newest): the shape stays, the count halves.
            self.points = [*self.points[:-1:2], self.points[-1]]
            self.epoch += 1

    def clear(self) -> None:
        """Forget the path (odometry was reset)."""
        self.points = []
        self.epoch += 1
        self._last_seen = None

    def since(self, epoch: int, count: int) -> tuple[int, int, list[Point]]:
        """``(epoch, start, points)``: what a client holding ``count`` points of ``epoch`` lacks."""
        if epoch != self.epoch or count > len(self.points):
            return self.epoch, 0, list(self.points)
        return self.epoch, count, self.points[count:]


@dataclass
class Scene:
    """The latest of everything the page shows.

    Args:
        state_names: planner state value → name (from the PlannerStatus constants).
        path: the driven path.
        hidden_ns: marker namespaces not drawn (the page draws footprint, path, forces itself).
    """

    state_names: Mapping[int, str]
    path: DrivenPath
    hidden_ns: frozenset[str] = frozenset()
    pose: Pose2D | None = None
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)   # vx, vy [m/s], wz [rad/s]
    status: Status | None = None
    base: BaseState | None = None
    detections: tuple[Detection, ...] = ()
    markers: dict[tuple[str, int], Shape] = field(default_factory=dict)
    stamps: dict[str, float] = field(default_factory=dict)   # topic kind → last receive [s]
    counts: dict[str, int] = field(default_factory=dict)

    def _seen(self, what: str, t: float) -> None:
        self.stamps[what] = t
        self.counts[what] = self.counts.get(what, 0) + 1

    def on_odom(self, t: float, pose: Pose2D, velocity: tuple[float, float, float]) -> None:
        """Odometry at receive time ``t`` [s]."""
        if not pose.is_finite():
            return
        self.pose, self.velocity = pose, velocity
        self.path.add(pose.x, pose.y)
        self._seen('odom', t)

    def on_status(self, t: float, status: Status) -> None:
        """A PlannerStatus."""
        self.status = status
        self._seen('status', t)

    def on_base_state(self, t: float, base: BaseState) -> None:
        """A StepperState."""
        self.base = base
        self._seen('base', t)

    def on_detections(self, t: float, frame_id: str, objects: Iterable[Detection],
                      odom_frame: str = 'odom') -> None:
        """Detections in ``frame_id``; base_link ones are placed in odom with the latest pose."""
        objs = tuple(objects)
        if frame_id != odom_frame:
            if self.pose is None:
                return
            p = self.pose
            objs = tuple(Detection(o.kind, *p.to_world(o.x, o.y), o.radius_m) for o in objs)
        self.detections = objs
        self._seen('detections', t)

    def on_markers(self, t: float, actions: Sequence[MarkerAction]) -> None:
        """A MarkerArray's actions, applied in order (as RViz does)."""
        for a in actions:
            if a.action == 'deleteall':
                if a.ns:
                    self.markers = {k: v for k, v in self.markers.items() if k[0] != a.ns}
                else:
                    self.markers.clear()
            elif a.action == 'delete':
                self.markers.pop((a.ns, a.id), None)
            elif a.action == 'add' and a.shape is not None:
                self.markers[(a.shape.ns, a.shape.id)] = a.shape
        self._seen('markers', t)

    def state_name(self, state: int) -> str:
        """The planner state's name from the message constants (``STATE_7`` if unknown)."""
        return self.state_names.get(state, f'STATE_{state}')

    def snapshot(self, now: float) -> dict[str, Any]:
        """Everything but the path as a JSON-ready dict; ``age_s`` per input (None: never)."""
        out: dict[str, Any] = {
            'age_s': {k: round(now - t, 3) for k, t in self.stamps.items()},
            'counts': dict(self.counts),
        }
        p = self.pose
        out['pose'] = None if p is None else {
            'x': round(p.x, 4), 'y': round(p.y, 4), 'yaw': round(p.yaw, 4)}
        out['velocity'] = [round(v, 3) for v in self.velocity]
        s = self.status
        out['status'] = None if s is None else {
            'state': s.state, 'state_name': self.state_name(s.state), 'method': s.method,
            'detail': s.detail, 'distance_m': finite_or_none(round(s.distance_m, 3)),
            'obstacles_tracked': s.obstacles_tracked,
            'forces': {name: [finite_or_none(v[0]), finite_or_none(v[1])] for name, v in (
                ('attractive', s.attractive), ('repulsive', s.repulsive), ('total', s.total))},
        }
        b = self.base
        out['base'] = None if b is None else {
            'rates': [round(r, 1) for r in b.rates],
            'commanded': [round(r, 1) for r in b.commanded],
            'link_up': b.link_up, 'enabled': b.enabled, 'estop': b.estop,
            'watchdog_tripped': b.watchdog_tripped, 'crc_errors': b.crc_errors,
            'reconnects': b.reconnects}
        out['detections'] = [{'kind': d.kind, 'x': round(d.x, 4), 'y': round(d.y, 4),
                              'r': round(d.radius_m, 4)} for d in self.detections]
        out['markers'] = [m.to_json() for m in self.markers.values() if m.ns not in self.hidden_ns]
        return out
