"""view_node: the robot's topics on a Foxglove WebSocket (``:8765``) and on a live page (``:8080``).

Thin ROS layer. Each configured topic is subscribed as serialized CDR (``raw=True``) only while
someone watches it (:class:`~apf_view.demand.Demand`); the same bytes go to the Foxglove clients
unchanged (images throttled to ``image_rate_hz``) and, deserialized, into the page's
:class:`~apf_view.scene.Scene`. The page's buttons call the planner's ``~/pause``, ``~/resume``
and the driver's ``~/estop``, ``~/clear_estop`` (std_srvs/Trigger), after
:class:`~apf_view.access.AccessPolicy` allowed the request. Subscriptions are best effort, so a
slow view can never hold up a publisher of the control path. See ``src/apf_view/README.md``.
"""
from __future__ import annotations

import concurrent.futures
import importlib
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from ament_index_python.packages import get_package_share_directory
from apf_common.node import CallbackGuard, ParamBinding, StartupError, main_for
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from apf_view import ros_convert
from apf_view.access import ACTIONS, AccessPolicy
from apf_view.cdr_image import parse_image
from apf_view.demand import Demand, Throttle
from apf_view.foxglove_bridge import FoxgloveBridge
from apf_view.jpeg import ImageFormatError, to_jpeg
from apf_view.msgdef import MessageDefinitions, MsgDefError, split_type
from apf_view.page_server import CallResult, PageServer
from apf_view.params import ViewParams
from apf_view.qos import VIEW_DATA, VIEW_IMAGE
from apf_view.scene import DrivenPath, Scene
from apf_view.topics import IMAGE_TYPES, parse_topics

# Message types the page draws (each topic of such a type feeds the scene).
ODOM = 'nav_msgs/msg/Odometry'
STATUS = 'apf_msgs/msg/PlannerStatus'
BASE = 'apf_msgs/msg/StepperState'
MARKERS = 'visualization_msgs/msg/MarkerArray'
DETECTIONS = 'apf_msgs/msg/Detections'
PAGE_TYPES = frozenset({ODOM, STATUS, BASE, MARKERS, DETECTIONS})
WAKE_PERIOD_S = 0.05   # how often the executor looks for the servers' requests [s]


def message_class(msg_type: str) -> Any:
    """The Python class of ``pkg/msg/Type``.

    Raises:
        MsgDefError: the package's Python messages are not installed.
    """
    pkg, name = split_type(msg_type)
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError):
        raise MsgDefError(f'message type {msg_type} has no Python class here: build and '
                          f'source the package {pkg}') from None


@dataclass
class _Topic:
    """One configured topic: resolved name, type once known, its subscription."""

    name: str
    msg_type: str = ''
    msg_class: Any = None
    throttle: Throttle | None = None
    sub: Subscription | None = None
    advertised: bool = False
    forwarded: int = 0
    warned: set[str] = field(default_factory=set)


class ViewNode(Node):
    """The Foxglove bridge and the live page of one robot.

    Args:
        web_dir: the page's files (default: ``share/apf_view/web`` from the ament index).
    """

    def __init__(self, web_dir: Path | None = None) -> None:
        super().__init__('view_node', allow_undeclared_parameters=True)
        self._guard = CallbackGuard(self)
        self._binding = ParamBinding(self, ViewParams, self._on_params)
        p = self._binding.values
        self._defs = MessageDefinitions()
        self._topics: dict[str, _Topic] = {}
        for spec in parse_topics(p.topics):
            t = _Topic(self.resolve_topic_name(spec.name))
            self._topics[t.name] = t
            if spec.msg_type:
                self._set_type(t, spec.msg_type)
        self._image_topic = self.resolve_topic_name(p.page_image_topic)
        self._state_names = self._defs.constant_names(STATUS, 'state')
        self._kind_names = self._defs.constant_names('apf_msgs/msg/DetectedObject', 'kind')
        self._scene = Scene(self._state_names, DrivenPath(p.path_step_m, p.path_max_points),
                            p.hidden_marker_namespaces)
        self._scene_lock = threading.Lock()
        self._image_lock = threading.Lock()
        self._encode_lock = threading.Lock()
        self._image: tuple[int, bytes | None] = (0, None)
        self._jpeg: tuple[int, bytes] | None = None
        self._calls: deque[tuple[str, concurrent.futures.Future[CallResult]]] = deque()
        self._service_clients = {a: self.create_client(
            Trigger, self.resolve_service_name(getattr(p, f'{a}_service')))
                         for a in ACTIONS}
        page_on = p.page_port > 0
        self._demand = Demand(always=[t.name for t in self._topics.values() if t.msg_type == ODOM
                                      and page_on and p.keep_path_without_viewers])
        self._update_page_topics()
        # Woken from the servers' threads: a flag the executor checks at 20 Hz (the
        # EventsExecutor has no guard conditions; a button waits at most 50 ms for it).
        self._wake = threading.Event()
        self.create_timer(WAKE_PERIOD_S, self._guard.wrap('wake', self._on_wake))
        # Image subscriptions live on a node no executor spins (see _reconcile).
        self._image_node = rclpy.create_node(f'{self.get_name()}_images',
                                             namespace=self.get_namespace(),
                                             context=self.context,
                                             start_parameter_services=False)
        self._poll_timer = self.create_timer(0.02, self._guard.wrap('images', self._poll_images))
        self._poll_timer.cancel()
        self.create_timer(1.0, self._guard.wrap('discover', self._discover))
        self._bridge: FoxgloveBridge | None = None
        self._page: PageServer | None = None
        try:
            if p.foxglove_port:
                self._bridge = FoxgloveBridge(p.address, p.foxglove_port, self._demand,
                                              self._wake.set, name=self._server_name())
                for t in self._topics.values():
                    self._advertise(t)
            if page_on:
                self._page = PageServer(
                    p.address, p.page_port,
                    web_dir or Path(get_package_share_directory('apf_view')) / 'web',
                    self, policy=AccessPolicy(p.token, p.loopback_only),
                    rate_hz=lambda: self._binding.values.page_rate_hz,
                    image_rate_hz=lambda: self._binding.values.page_image_rate_hz,
                    call_timeout_s=lambda: self._binding.values.service_timeout_s,
                    log=self.get_logger().warning)
                self._page.start()
        except (OSError, RuntimeError, FileNotFoundError) as exc:
            self._stop_servers()
            raise StartupError(f'view_node cannot listen on {p.address}: {exc} (another view '
                               'running? give other ports: view_port:=..., foxglove_port:=...)'
                               ) from None
        self._reconcile()
        self._announce()

    # --- set-up helpers ---------------------------------------------------------------------
    def _server_name(self) -> str:
        ns = self.get_namespace().strip('/')
        return f'apf {ns}' if ns else 'apf robot'

    def _announce(self) -> None:
        p = self._binding.values
        host = p.address if p.address not in ('0.0.0.0', '::', '') else socket.gethostname()
        log = self.get_logger()
        if self._bridge is not None:
            log.info(f'Foxglove WebSocket: ws://{host}:{self._bridge.port} (Foxglove app: Open '
                     'connection → Foxglove WebSocket; layout: share/apf_view/foxglove/'
                     'apf_view_layout.json)')
        if self._page is not None:
            policy = self._page.policy
            mode = ('buttons need the token: open it with ?token=...' if policy.token_required
                    else 'buttons enabled (this machine only)' if policy.controls_enabled
                    else 'read-only (open to the network without a token)')
            log.info(f'live page: http://{host}:{self._page.port}/ ({mode})')

    def _set_type(self, t: _Topic, msg_type: str) -> None:
        try:
            t.msg_class = message_class(msg_type)
        except MsgDefError as exc:
            self.get_logger().error(f'{t.name}: {exc}; not served')
            return
        t.msg_type = msg_type
        if msg_type in IMAGE_TYPES:
            t.throttle = Throttle(self._binding.values.image_rate_hz)

    def _advertise(self, t: _Topic) -> None:
        if self._bridge is None or t.advertised or not t.msg_type:
            return
        try:
            text = self._defs.full_text(t.msg_type)
        except MsgDefError as exc:
            self.get_logger().error(f'{t.name}: {exc}; not offered to Foxglove')
            return
        self._bridge.advertise(t.name, t.msg_type, text)
        t.advertised = True

    def _update_page_topics(self) -> None:
        if self._binding.values.page_port == 0:
            return
        self._demand.page_topics = frozenset(
            t.name for t in self._topics.values()
            if t.msg_type in PAGE_TYPES or (t.name == self._image_topic and t.msg_type))

    def _on_params(self, _old: ViewParams, new: ViewParams) -> None:
        for t in self._topics.values():
            if t.throttle is not None:
                t.throttle.set_rate(new.image_rate_hz)

    # --- subscriptions ----------------------------------------------------------------------
    def _discover(self) -> None:
        """Types of untyped topics from the graph; warn about a type that differs."""
        graph = dict(self.get_topic_names_and_types())
        changed = False
        for t in self._topics.values():
            types = graph.get(t.name, [])
            if not types:
                continue
            if not t.msg_type:
                self._set_type(t, types[0])
                self._advertise(t)
                changed = True
            elif t.msg_type not in types and 'type' not in t.warned:
                t.warned.add('type')
                self.get_logger().warning(
                    f'{t.name} is published as {", ".join(types)}, configured as '
                    f'{t.msg_type}: nothing will arrive; fix the topics parameter')
        if changed:
            self._update_page_topics()
        self._reconcile()

    def _reconcile(self) -> None:
        """Subscribe what is watched, unsubscribe what is not."""
        wanted = self._demand.wanted()
        for t in self._topics.values():
            if t.name in wanted and t.sub is None and t.msg_class is not None:
                if t.throttle is not None:
                    # Images: on the node nobody spins, taken by _poll_images at image_rate_hz;
                    # the frames in between are dropped by DDS (depth 1), never copied here.
                    t.sub = self._image_node.create_subscription(
                        t.msg_class, t.name, _ignore, VIEW_IMAGE, raw=True)
                else:
                    t.sub = self.create_subscription(
                        t.msg_class, t.name,
                        self._guard.wrap(t.name, lambda data, t=t: self._on_raw(t, data)),
                        VIEW_DATA, raw=True)
            elif t.name not in wanted and t.sub is not None:
                node = self._image_node if t.throttle is not None else self
                node.destroy_subscription(t.sub)
                t.sub = None
        if any(t.sub is not None and t.throttle is not None for t in self._topics.values()):
            if self._poll_timer.is_canceled():
                self._poll_timer.reset()
        elif not self._poll_timer.is_canceled():
            self._poll_timer.cancel()

    def _poll_images(self) -> None:
        """Take the newest frame of each watched image topic when its rate allows."""
        now = time.monotonic()
        for t in self._topics.values():
            if t.sub is None or t.throttle is None or not t.throttle.due(now):
                continue
            try:
                with t.sub.handle:
                    got = t.sub.handle.take_message(t.sub.msg_type, True)
            except InvalidHandle:
                continue
            if got is not None:
                t.throttle.allow(now)
                self._on_raw(t, got[0], rate_checked=True)

    def _on_raw(self, t: _Topic, data: bytes, rate_checked: bool = False) -> None:
        """One serialized message: to Foxglove as is, to the page deserialized (not images)."""
        bridge = self._bridge
        if bridge is not None and bridge.has_subscribers(t.name) and (
                rate_checked or t.throttle is None or t.throttle.allow(time.monotonic())):
            bridge.publish(t.name, data, time.time_ns())
            t.forwarded += 1
        if self._page is None:
            return
        if t.name == self._image_topic:
            with self._image_lock:
                self._image = (self._image[0] + 1, data)   # decoded only when a page asks
            return
        if t.msg_type not in PAGE_TYPES or not (self._demand.pages_open
                                                or t.name in self._demand.always):
            return
        msg = deserialize_message(data, t.msg_class)
        now = time.monotonic()
        odom_frame = self._binding.values.odom_frame
        with self._scene_lock:
            s = self._scene
            if t.msg_type == ODOM:
                s.on_odom(now, *ros_convert.odom(msg))
            elif t.msg_type == STATUS:
                s.on_status(now, ros_convert.status(msg))
            elif t.msg_type == BASE:
                s.on_base_state(now, ros_convert.base_state(msg))
            elif t.msg_type == DETECTIONS:
                frame, objs = ros_convert.detections(msg, self._kind_names)
                s.on_detections(now, frame, objs, odom_frame)
            elif t.msg_type == MARKERS:
                s.on_markers(now, ros_convert.markers(msg, odom_frame))

    # --- buttons ----------------------------------------------------------------------------
    def _on_wake(self) -> None:
        """After a server thread's wake-up: subscription demand changed, or a button pressed."""
        if not self._wake.is_set():
            return
        self._wake.clear()
        self._reconcile()
        while self._calls:
            action, fut = self._calls.popleft()
            self._start_call(action, fut)

    def _start_call(self, action: str, fut: concurrent.futures.Future[CallResult]) -> None:
        client = self._service_clients[action]
        if not client.service_is_ready():
            _settle(fut, (False, f'service {client.srv_name} is not available (is its node '
                                 'running?)'))
            return
        self.get_logger().info(f'page button: {action} → {client.srv_name}')
        ros_fut = client.call_async(Trigger.Request())

        def done(f: Any) -> None:
            res = f.result()
            _settle(fut, (False, f'{client.srv_name} failed') if res is None
                    else (bool(res.success), str(res.message)))

        ros_fut.add_done_callback(done)

    # --- PageBackend (called from the page server's threads) --------------------------------
    def hello(self) -> dict[str, Any]:
        """Static facts for the page."""
        p = self._binding.values
        return {'state_names': {str(k): v for k, v in self._state_names.items()},
                'robot': {'length_m': p.robot_length_m, 'width_m': p.robot_width_m},
                'actions': {a: c.srv_name for a, c in self._service_clients.items()},
                'node': self.get_fully_qualified_name(), 'image_topic': self._image_topic,
                'topics': sorted(self._topics)}

    def snapshot(self) -> dict[str, Any]:
        """The scene now and the newest image's sequence number."""
        with self._scene_lock:
            snap = self._scene.snapshot(time.monotonic())
        snap['image_seq'] = self._image[0]
        return snap

    def path_since(self, epoch: int, count: int) -> tuple[int, int, list[tuple[float, float]]]:
        """New path points for a page."""
        with self._scene_lock:
            return self._scene.path.since(epoch, count)

    def latest_jpeg(self) -> tuple[int, bytes] | None:
        """The newest page image as JPEG, encoded once per frame whatever the number of pages."""
        with self._encode_lock:        # one encoder at a time; the executor never waits on it
            with self._image_lock:
                seq, raw = self._image
            cached = self._jpeg
            if raw is None:
                return None
            if cached is not None and cached[0] == seq:
                return cached
            p = self._binding.values
            try:
                # The pixels are read in place from the CDR bytes (no deserialization copy).
                jpeg = to_jpeg(parse_image(raw), p.jpeg_quality, p.page_image_max_width_px)
            except ImageFormatError as exc:
                self._guard.record('page image', exc)
                return None
            self._jpeg = (seq, jpeg)
            return self._jpeg

    def call(self, action: str) -> concurrent.futures.Future[CallResult]:
        """Queue a button's service call for the executor thread."""
        fut: concurrent.futures.Future[CallResult] = concurrent.futures.Future()
        self._calls.append((action, fut))
        self._wake.set()
        return fut

    def pages_changed(self, opened: bool) -> None:
        """A page connected or left: subscribe or unsubscribe the page's topics."""
        n = self._demand.page_opened() if opened else self._demand.page_closed()
        self.get_logger().info(f'page {"opened" if opened else "closed"} ({n} open)')
        self._wake.set()

    # --- shutdown ---------------------------------------------------------------------------
    def _stop_servers(self) -> None:
        if self._page is not None:
            self._page.stop()
        if self._bridge is not None:
            self._bridge.stop()

    def destroy_node(self) -> None:
        """Close both servers, then the nodes."""
        self._stop_servers()
        self._image_node.destroy_node()
        super().destroy_node()


def _ignore(_msg: Any) -> None:
    """Callback of the polled image subscriptions (never called: nobody spins their node)."""


def _settle(fut: concurrent.futures.Future[CallResult], result: CallResult) -> None:
    if not fut.done():
        fut.set_result(result)


# The EventsExecutor: no per-message wait-set rebuild in Python (as the other nodes).
main = main_for(ViewNode, 'view_node', events_executor=True)
