"""planner_node: detections + odometry → modified-APF velocity commands (thin ROS wrapper).

Subscribes ``/apf/detections`` (apf_msgs/Detections, base_link) and ``/odom`` (nav_msgs/Odometry);
publishes ``/cmd_vel``, ``/apf/status``, ``/apf/markers`` and ``/diagnostics``; services
``~/pause`` and ``~/resume`` (std_srvs/Trigger). All logic is in
:mod:`apf_planner_ros.planner.controller`; this file converts messages, declares parameters and
owns the timers. See ``docs/planner_node.md``.

The shared node idiom of :mod:`apf_common.node`: the parameters are the
:class:`~apf_planner_ros.planner.params.PlannerParams` table bound with ``ParamBinding`` (a
misspelt name is refused naming the nearest valid one; ``rate_hz:=20`` is a number), every
callback runs under a ``CallbackGuard`` (an exception is logged rate-limited, counted in
``/diagnostics``, answered with a zero command and ``FAULT`` for ``input_timeout_s``, and the node
goes on), and ``main`` is ``main_for``: SIGINT/SIGTERM end it after :meth:`PlannerNode.stop_safely`
sent the zero command; invalid parameters exit with status 2.
"""
from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from apf_common.cadence import Cadence
from apf_common.geometry import Pose2D, Twist2D
from apf_common.node import CallbackGuard, ParamBinding, main_for
from apf_common.status_text import detail_words
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from apf_common import cdr
from apf_msgs.msg import DetectedObject, Detections, PlannerStatus
from apf_planner_ros.planner.cdr import MarkerSpec, marker_array_cdr, odometry_pose
from apf_planner_ros.planner.controller import Controller, Decision, PlannerState
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.world_model import Detection, Fit, ObjectKind

_FITS = frozenset(int(f) for f in Fit)  # an unknown fit value (a newer detector) counts as FULL


# ---------------------------------------------------------------------- QoS, one place
def _reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


QOS_DETECTIONS = 5
QOS_ODOM = 10
QOS_CMD = 1
QOS_STATUS = 10
QOS_MARKERS = 1
QOS_DIAGNOSTICS = 10

_DIAG_LEVEL = {
    PlannerState.IDLE: DiagnosticStatus.OK, PlannerState.MOVING: DiagnosticStatus.OK,
    PlannerState.REACHED: DiagnosticStatus.OK, PlannerState.STOPPED: DiagnosticStatus.WARN,
    PlannerState.TARGET_LOST: DiagnosticStatus.WARN, PlannerState.TRAPPED: DiagnosticStatus.WARN,
    PlannerState.FAULT: DiagnosticStatus.ERROR, PlannerState.SEARCHING: DiagnosticStatus.OK,
}


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _yaw(q: Any) -> float:
    return _yaw_q(q.x, q.y, q.z, q.w)


def _yaw_q(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# Unit circles of the marker rings, computed once: (cos, sin) per vertex, closed.
_RING24 = np.array([(math.cos(2.0 * math.pi * k / 24), math.sin(2.0 * math.pi * k / 24))
                    for k in range(25)])
_RING32 = np.array([(math.cos(2.0 * math.pi * k / 32), math.sin(2.0 * math.pi * k / 32))
                    for k in range(33)])
_NO_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)   # a fresh Marker's pose (identity)
_NO_SCALE = (0.0, 0.0, 0.0)


def _ring(unit: npt.NDArray[np.float64], x: float, y: float, r: float
          ) -> npt.NDArray[np.float64]:
    """Points (N, 3) of a closed circle of radius ``r`` round (x, y), z = 0."""
    out = np.zeros((len(unit), 3))
    out[:, 0] = x + r * unit[:, 0]
    out[:, 1] = y + r * unit[:, 1]
    return out


# After a detections tick the timer ticks only this many periods later: the next frame is
# about due (15 fps and rate_hz 20: the frames alone set the tick rate, each tick ~2.4 ms of
# CPU in the node); slower frames are filled in by the timer. (Re-arming the timer from every
# odometry message instead, to save its wakes, made rclpy's EventsExecutor fire the node's
# 1 s diagnostics timer late, twice every 2 s, in the container: not done.)
DETECTIONS_TICK_GAP_PERIODS = 1.5
_MARKER_OBSTACLES_MAX = 200  # obstacles drawn at most (the nearest to the robot)
_MARKER_PATH_MAX = 500  # points of the travelled path drawn at most (evenly thinned beyond)


class PlannerNode(Node):
    """ROS wrapper around :class:`Controller`."""

    def __init__(self, **node_kwargs: Any) -> None:
        """Declare parameters, create the controller, publishers, subscriptions and timers.

        Args:
            **node_kwargs: passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides`` in tests).

        Raises:
            ParamError: unknown or invalid parameter overrides (e.g. alpha == beta); ``main``
                reports it and exits with status 2.
        """
        # Undeclared names reach the binding's check, which names the nearest valid one.
        node_kwargs.setdefault('allow_undeclared_parameters', True)
        super().__init__('planner_node', **node_kwargs)
        self._binding = ParamBinding(self, PlannerParams, on_change=self._apply_params)
        self._guard = CallbackGuard(self, on_fault=self._on_fault)
        g = self._guard.wrap

        self._controller = Controller(self._params)
        self._last: Decision | None = None
        self._path: deque[tuple[float, float]] = deque(maxlen=5000)
        self._seen_points = np.zeros((0, 3))     # observed floor, as marker points (x, y, z)
        self._seen_points_s = -math.inf          # when they were built [s, node clock]
        self._seen_point_m = 0.0                 # their drawn size [m]
        self._tick_ms: deque[float] = deque(maxlen=200)
        # Detections callback entry (message received) -> its /cmd_vel published [ms].
        self._react_ms: deque[float] = deque(maxlen=200)
        self._counts = {'detections': 0, 'odom': 0, 'rejected': 0, 'commands': 0, 'ticks': 0}
        self._rates_at = (time.monotonic(), 0, 0)
        self._markers_cadence = Cadence()        # /apf/markers at markers_rate_hz (node clock)
        self._status_cadence = Cadence()         # /apf/status at status_rate_hz (node clock)
        self._status_key: tuple[int, str] | None = None  # (state, detail words) last published
        self._last_input_tick_s = -math.inf      # last tick not run by the timer [s, node clock]
        self._last_input_on_detections = False   # whether a detections message ran it
        # Outgoing cmd_vel and status are written as serialized CDR (apf_common.cdr): building
        # and converting message objects cost more CPU here than the tick's work.

        self._cmd_pub = self.create_publisher(Twist, 'cmd_vel', _reliable(QOS_CMD))
        self._status_pub = self.create_publisher(PlannerStatus, 'apf/status',
                                                 _reliable(QOS_STATUS))
        self._marker_pub = self.create_publisher(MarkerArray, 'apf/markers',
                                                 _reliable(QOS_MARKERS))
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               _reliable(QOS_DIAGNOSTICS))
        self.create_subscription(Detections, 'apf/detections',
                                 g('detections', self._on_detections_raw),
                                 _reliable(QOS_DETECTIONS), raw=True)
        # Odometry (50 Hz) as serialized CDR: the stamp and pose are read from the buffer
        # (planner.cdr) instead of rclpy building a dozen message objects per message.
        self.create_subscription(Odometry, 'odom', g('odom', self._on_odom_raw),
                                 _reliable(QOS_ODOM), raw=True)
        self.create_service(Trigger, '~/pause', self._guarded_service('pause', self._on_pause))
        self.create_service(Trigger, '~/resume', self._guarded_service('resume',
                                                                      self._on_resume))
        self._timer_cb = g('tick', self._on_tick)
        self._timer = self.create_timer(self._params.period_s, self._timer_cb)
        self.create_timer(1.0, g('diagnostics', self._publish_diagnostics))
        self.get_logger().info(
            f'planner ready: method={self._params.method} drive={self._params.drive_mode} '
            f'rate={self._params.rate_hz} Hz influence={self._params.influence_radius_m} m '
            f'robot_radius={self._params.robot_radius_m} m')

    # ------------------------------------------------------------------ parameters
    @property
    def _params(self) -> PlannerParams:
        """The parameters in force (validated as a whole by the binding)."""
        return self._binding.values

    def _apply_params(self, old: PlannerParams, new: PlannerParams) -> None:
        """A change was accepted: hand it to the controller, re-arm the timer."""
        self._controller.set_params(new)
        if new.rate_hz != old.rate_hz:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(new.period_s, self._timer_cb)

    # ------------------------------------------------------------------ faults
    def _on_fault(self) -> None:
        """A callback raised: stop (one zero, ``FAULT`` for ``input_timeout_s``), go on."""
        self._controller.report_fault(self._now_s(),
                                      f'internal error, input ignored: {self._guard.last_error}')
        self._cmd_pub.publish(Twist())

    def _guarded_service(self, name: str, fn: Callable[[Any, Any], Any]
                         ) -> Callable[[Any, Any], Any]:
        """A service callback that answers ``success: false`` instead of raising."""
        def call(req: Any, resp: Any) -> Any:
            try:
                return fn(req, resp)
            except Exception as exc:  # the node boundary: CallbackGuard's policy
                self._guard.record(name, exc)
                resp.success, resp.message = False, f'failed: {exc}'[:300]
                return resp
        return call

    # ------------------------------------------------------------------ inputs
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom_raw(self, buf: bytes) -> None:
        o = odometry_pose(buf)
        if o is None:   # not plain little-endian CDR: the ordinary conversion
            self._on_odom(deserialize_message(buf, Odometry))
            return
        self._odom(o.stamp_s, Pose2D(o.x, o.y, _yaw_q(o.qx, o.qy, o.qz, o.qw)))

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        self._odom(_stamp_s(msg.header.stamp),
                   Pose2D(float(p.position.x), float(p.position.y), _yaw(p.orientation)))

    def _odom(self, stamp_s: float, pose: Pose2D) -> None:
        self._counts['odom'] += 1
        reason = self._controller.on_odometry(self._now_s(), stamp_s, pose)
        if reason is not None:
            self.get_logger().warning(f'{reason}: robot stopped (FAULT)',
                                      throttle_duration_sec=1.0)
            self._tick_now()

    def _on_detections_raw(self, buf: bytes) -> None:
        """Detections as serialized CDR, read without message objects (``apf_common.cdr``)."""
        f = cdr.detections_fields(buf)
        if f is None:   # not plain little-endian CDR: the ordinary conversion
            self._on_detections(deserialize_message(buf, Detections))
            return
        self._detections(f.frame_id, float(f.sec) + 1e-9 * float(f.nanosec),
                         [(o.kind, o.x, o.y, o.radius, o.confidence, o.truncated, o.fit)
                          for o in f.objects])

    def _on_detections(self, msg: Detections) -> None:
        self._detections(msg.header.frame_id, _stamp_s(msg.header.stamp),
                         [(o.kind, o.position.x, o.position.y, o.radius, o.confidence,
                           o.truncated, o.fit) for o in msg.objects])

    def _detections(self, frame_id: str, stamp_s: float,
                    objects: list[tuple[int, float, float, float, float, bool, int]]) -> None:
        t_in = time.perf_counter()
        self._counts['detections'] += 1
        if frame_id != self._params.base_frame:
            self._counts['rejected'] += 1
            self.get_logger().warning(
                f"detections in frame '{frame_id}' ignored: expected "
                f"'{self._params.base_frame}' (no tf2 here; the detector publishes base_link)",
                throttle_duration_sec=2.0)
            return
        dets = [Detection(ObjectKind.TARGET if kind == DetectedObject.TARGET
                          else ObjectKind.OBSTACLE,
                          float(x), float(y), float(radius), float(confidence), bool(truncated),
                          Fit(fit) if fit in _FITS else Fit.FULL)
                for kind, x, y, radius, confidence, truncated, fit in objects]
        report = self._controller.on_detections(self._now_s(), stamp_s, dets)
        if report.rejected:
            self._counts['rejected'] += len(report.rejected)
            self.get_logger().warning('; '.join(report.rejected), throttle_duration_sec=1.0)
        if self._params.react_to_detections:
            # Act on what the camera saw now rather than up to one timer period later.
            published = self._counts['commands']
            self._on_tick(from_timer=False)
            self._last_input_on_detections = True
            if self._counts['commands'] != published:
                self._react_ms.append(1e3 * (time.perf_counter() - t_in))

    def _on_pause(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self._controller.pause()
        self._tick_now()
        resp.success, resp.message = True, 'paused: robot stopped'
        return resp

    def _on_resume(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        was = self._controller.paused
        self._controller.resume()
        resp.success = True
        resp.message = 'resumed' if was else 'was not paused; trap/recovery state reset'
        return resp

    # ------------------------------------------------------------------ the loop
    def _tick_now(self) -> None:
        """Run a tick immediately (a fault or pause must not wait for the timer)."""
        self._on_tick(from_timer=False)

    def _on_tick(self, from_timer: bool = True) -> None:
        now_ns = self.get_clock().now().nanoseconds
        now = now_ns * 1e-9
        if not from_timer:
            self._last_input_tick_s = now
            self._last_input_on_detections = False   # _detections sets it after its tick
        elif self._params.react_to_detections:
            gap = DETECTIONS_TICK_GAP_PERIODS if self._last_input_on_detections else 1.0
            if now - self._last_input_tick_s < gap * self._params.period_s:
                # A detections (or immediate) tick ran lately: it replaces this one; the
                # timer covers missing or slow detections.
                return
        t0 = time.perf_counter()
        try:
            d = self._controller.tick(now)
        except Exception as exc:  # safety boundary: whatever failed, the robot must stop
            self._guard.record('tick', exc)   # logged, counted, zero command, FAULT held
            d = Decision(PlannerState.FAULT, Twist2D(), False, f'internal error: {exc!r}')
            self._last = d
            self._publish_status(d, now_ns)
            return
        self._tick_ms.append(1e3 * (time.perf_counter() - t0))
        self._counts['ticks'] += 1
        if d.publish:
            c = d.command
            self._cmd_pub.publish(cdr.twist_cdr((float(c.vx), float(c.vy), 0.0,
                                                 0.0, 0.0, float(c.wz))))
            self._counts['commands'] += 1
        prev = self._last
        if prev is None or prev.state != d.state:
            # One call site per severity: rclpy refuses mixed severities at one site.
            if d.state in (PlannerState.FAULT, PlannerState.TRAPPED, PlannerState.TARGET_LOST):
                self.get_logger().warning(f'state {d.state.name}: {d.detail}')
            else:
                self.get_logger().info(f'state {d.state.name}: {d.detail}')
        self._last = d
        if d.pose is not None and (not self._path or math.dist(self._path[-1],
                                                               (d.pose.x, d.pose.y)) > 0.02):
            self._path.append((d.pose.x, d.pose.y))
        # At status_rate_hz, and at once when the state or what the detail says changes (its
        # numbers change every tick): half the publications of one per tick, nothing missed.
        key = (int(d.state), detail_words(d.detail))
        period = 1.0 / self._params.status_rate_hz
        due = self._status_cadence.due(now, period)
        if due or key != self._status_key:
            if not due:
                self._status_cadence.restart(now, period)
            self._status_key = key
            self._publish_status(d, now_ns)
        rate = self._params.markers_rate_hz
        # On the clock, not per tick: markers_rate_hz whatever the tick rate (counting ticks
        # gave 6.25 Hz at the ~25 ticks/s of detections + timer); nobody watching: no work.
        if rate > 0.0 and self._markers_cadence.due(now, 1.0 / rate) and \
                self._marker_pub.get_subscription_count() > 0:
            self._publish_markers(d, now_ns)

    def stop_safely(self) -> None:
        """Publish a zero command and wait briefly until subscribers have it (shutdown)."""
        self._cmd_pub.publish(Twist())
        self._cmd_pub.wait_for_all_acked(Duration(seconds=0.3))

    # ------------------------------------------------------------------ outputs
    def _publish_status(self, d: Decision, now_ns: int) -> None:
        if self._status_pub.get_subscription_count() == 0:
            return
        f = d.forces
        forces = (0.0,) * 9 if f is None else (
            float(f.attractive[0]), float(f.attractive[1]), 0.0,
            float(f.repulsive[0]), float(f.repulsive[1]), 0.0,
            float(f.total[0]), float(f.total[1]), 0.0)
        sec, nanosec = divmod(now_ns, 1_000_000_000)
        self._status_pub.publish(cdr.planner_status_cdr(
            sec, nanosec, self._params.odom_frame, state=int(d.state),
            method=self._params.method, forces=forces,
            distance_to_goal=float(d.distance_to_goal_m),
            obstacles_tracked=int(d.obstacles_tracked), detail=d.detail))

    def _publish_markers(self, d: Decision, now_ns: int) -> None:
        """All markers in one MarkerArray, written as CDR bytes (``planner.cdr``).

        No ``Marker`` / ``geometry_msgs/Point`` objects: building and converting them field
        by field was ~1.4 ms of CPU per publication; the bytes are what rclpy would send.
        """
        p = self._params
        frame = p.odom_frame
        sec, nanosec = divmod(now_ns, 1_000_000_000)
        out: list[MarkerSpec] = []

        def marker(ns: str, mid: int, mtype: int, rgba: tuple[float, float, float, float], *,
                   pose: tuple[float, float, float, float, float, float, float] = _NO_POSE,
                   scale: tuple[float, float, float] = _NO_SCALE,
                   points: npt.NDArray[np.float64] | None = None) -> None:
            out.append(MarkerSpec(frame, sec, nanosec, ns, mid, mtype, Marker.ADD, pose, scale,
                                  rgba, points))

        out.append(MarkerSpec(frame, sec, nanosec, '', 0, 0, Marker.DELETEALL, _NO_POSE,
                              _NO_SCALE, (0.0, 0.0, 0.0, 0.0)))
        target = self._controller.world.target
        if target is not None:
            w = max(0.02, 2.0 * target.radius_m)
            marker('target', 0, Marker.CYLINDER, (0.9, 0.1, 0.1, 0.9),
                   pose=(target.x_m, target.y_m, 0.1, 0.0, 0.0, 0.0, 1.0), scale=(w, w, 0.2))
        obstacles = list(self._controller.world.obstacles())
        if len(obstacles) > _MARKER_OBSTACLES_MAX and d.pose is not None:
            x0, y0 = d.pose.x, d.pose.y
            obstacles.sort(key=lambda o: (o.x_m - x0) ** 2 + (o.y_m - y0) ** 2)
        for ob in obstacles[:_MARKER_OBSTACLES_MAX]:
            w = max(0.02, 2.0 * ob.radius_m)
            marker('obstacles', ob.track_id, Marker.CYLINDER,
                   (0.1, 0.8, 0.1, 0.9 if ob.in_view else 0.5),
                   pose=(ob.x_m, ob.y_m, 0.1, 0.0, 0.0, 0.0, 1.0), scale=(w, w, 0.2))
            # Where the robot's centre feels the obstacle: radius + robot radius + rho0.
            r = ob.radius_m + p.robot_radius_m + p.influence_radius_m
            marker('influence', ob.track_id, Marker.LINE_STRIP, (0.1, 0.8, 0.1, 0.4),
                   scale=(0.01, 0.0, 0.0), points=_ring(_RING24, ob.x_m, ob.y_m, r))
        if d.pose is not None:
            marker('robot', 0, Marker.LINE_STRIP, (0.2, 0.4, 1.0, 0.8), scale=(0.01, 0.0, 0.0),
                   points=_ring(_RING32, d.pose.x, d.pose.y, p.robot_radius_m))
        if d.forces is not None and d.pose is not None:
            vecs = (('attractive', d.forces.attractive, (0.2, 0.4, 1.0, 1.0)),
                    ('repulsive', d.forces.repulsive, (1.0, 0.5, 0.0, 1.0)),
                    ('total', d.forces.total, (1.0, 1.0, 0.0, 1.0)))
            norm = max(math.hypot(float(v[0]), float(v[1])) for _, v, _ in vecs)
            for i, (ns, v, rgba) in enumerate(vecs):
                if norm <= 0.0 or not math.isfinite(norm):
                    break
                # Lengths relative to the largest force: 0.4 m for it.
                k = 0.4 / norm
                marker(f'force_{ns}', i, Marker.ARROW, rgba, scale=(0.02, 0.04, 0.05),
                       points=np.array([[d.pose.x, d.pose.y, 0.05],
                                        [d.pose.x + k * float(v[0]),
                                         d.pose.y + k * float(v[1]), 0.05]]))
        if len(self._path) >= 2:
            step = -(-len(self._path) // _MARKER_PATH_MAX)
            pts = list(self._path)
            kept = pts[::step] + ([pts[-1]] if (len(pts) - 1) % step else [])
            xyz = np.zeros((len(kept), 3))
            xyz[:, :2] = kept
            marker('path', 0, Marker.LINE_STRIP, (0.2, 0.4, 1.0, 0.8), scale=(0.015, 0.0, 0.0),
                   points=xyz)
        self._issue12_markers(marker, now_ns * 1e-9)
        self._marker_pub.publish(marker_array_cdr(out))

    _SEEN_MARKER_MAX = 600  # observed-floor cells drawn at most (subsampled beyond) [cells]
    _SEEN_MARKER_PERIOD_S = 1.0  # the observed-floor points are rebuilt at most this often [s]

    def _issue12_markers(self, marker: Any, now: float) -> None:
        """Boundary polygon (``boundary``) and the observed-free floor (``seen_floor``)."""
        boundary = self._controller.boundary
        if boundary is not None:
            v = [*boundary.vertices, boundary.vertices[0]]
            xyz = np.zeros((len(v), 3))
            xyz[:, :2] = [(float(x), float(y)) for x, y in v]
            marker('boundary', 0, Marker.LINE_STRIP, (0.9, 0.6, 0.1, 0.9),
                   scale=(0.02, 0.0, 0.0), points=xyz)
        if abs(now - self._seen_points_s) >= self._SEEN_MARKER_PERIOD_S:
            # The observed floor changes slowly: its points are rebuilt once a second, not at
            # every marker publication.
            cells = self._controller.seen.cells(now)
            step = max(1, -(-len(cells) // self._SEEN_MARKER_MAX))
            thinned = cells[::step]
            self._seen_points = np.zeros((len(thinned), 3))
            self._seen_points[:, :2] = thinned
            self._seen_points_s = now
            # Thinned points drawn larger, so they still cover the observed area.
            self._seen_point_m = self._params.seen_cell_m * math.sqrt(step)
        if len(self._seen_points):
            m = self._seen_point_m
            marker('seen_floor', 0, Marker.POINTS, (0.3, 0.7, 1.0, 0.25), scale=(m, m, 0.0),
                   points=self._seen_points)

    def _world_values(self) -> dict[str, str]:
        """World model counters (issue 17/18): moving tracks, what it did to stay bounded."""
        w = self._controller.world
        st = w.stats
        return {'tracks_moving': str(w.moving_count()),
                'radius_substituted': str(st.radius_substituted),
                'frames_merged': str(st.frames_merged),
                'tracks_dropped': str(st.tracks_dropped),
                'world_model_note': st.note or '-'}

    def _react_values(self) -> dict[str, str]:
        """The planner's share of the end-to-end latency: detections in -> /cmd_vel out."""
        react = sorted(self._react_ms)
        if not react:
            return {'detection_to_cmd_ms_p50': 'nan', 'detection_to_cmd_ms_p99': 'nan'}
        p99 = react[min(len(react) - 1, int(0.99 * len(react)))]
        return {'detection_to_cmd_ms_p50': f'{react[len(react) // 2]:.3f}',
                'detection_to_cmd_ms_p99': f'{p99:.3f}'}

    def _publish_diagnostics(self) -> None:
        if self._diag_pub.get_subscription_count() == 0:
            return  # nobody listening; the rates below are then over the longer span
        d = self._last
        now_m = time.monotonic()
        t_prev, det_prev, odom_prev = self._rates_at
        span = max(1e-3, now_m - t_prev)
        det_hz = (self._counts['detections'] - det_prev) / span
        odom_hz = (self._counts['odom'] - odom_prev) / span
        self._rates_at = (now_m, self._counts['detections'], self._counts['odom'])
        st = DiagnosticStatus()
        st.name = f'{self.get_name()}: controller'
        st.hardware_id = 'apf_planner'
        state = d.state if d is not None else PlannerState.IDLE
        st.level = _DIAG_LEVEL[state]
        if state == PlannerState.STOPPED and self._controller.paused:
            st.level = DiagnosticStatus.OK
        st.message = f'{state.name}: {d.detail if d is not None else "starting"}'
        ticks = sorted(self._tick_ms)
        values = {
            'state': state.name, 'method': self._params.method,
            'drive_mode': self._params.drive_mode,
            'detections_hz': f'{det_hz:.1f}', 'odom_hz': f'{odom_hz:.1f}',
            'obstacles_tracked': str(len(self._controller.world)),
            **self._world_values(),
            'tick_ms_p50': f'{ticks[len(ticks) // 2]:.3f}' if ticks else 'nan',
            'tick_ms_max': f'{ticks[-1]:.3f}' if ticks else 'nan',
            **self._react_values(),
            'rejected_inputs': str(self._counts['rejected']),
            'commands_published': str(self._counts['commands']),
            'callback_errors': str(self._guard.total),
            'last_callback_error': self._guard.last_error or 'none',
            **self._guard.cpu_report(),   # work (callbacks) vs the process's CPU
            # Issue 12: search, observed floor, boundary.
            'search_turned_deg': f'{math.degrees(self._controller.search.turned_rad):.0f}',
            'seen_floor_fraction': f'{self._controller.seen.known_fraction(self._now_s()):.3f}',
            'boundary': 'none' if self._controller.boundary is None else
            f'{len(self._controller.boundary.vertices)}-gon',
        }
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._diag_pub.publish(arr)


#: Console script ``planner_node``: runs the node until SIGINT/SIGTERM, always leaving a zero
#: command behind (``PlannerNode.stop_safely``); exit status 2 for invalid parameters. It spins
#: on rclpy's EventsExecutor (a C++ event queue): the SingleThreadedExecutor's Python loop
#: rebuilding its wait set for every message was a large share of the node's CPU.
main = main_for(PlannerNode, 'planner_node', events_executor=True)


if __name__ == '__main__':
    main(None)
