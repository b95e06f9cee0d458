"""The view node's parameters: one table (bind address, ports, token, topics, rates). Pure."""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import ClassVar

from apf_common.params import ParamTable, param

from apf_view.topics import DEFAULT_TOPICS, TopicListError, parse_topics

LOOPBACK = '127.0.0.1'


def is_loopback(address: str) -> bool:
    """Whether ``address`` only accepts connections from this machine (127.x, ::1, localhost)."""
    if address == 'localhost':
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False  # a host name: assume it is reachable from the network


@dataclass(frozen=True)
class ViewParams(ParamTable):
    """Parameters of ``view_node`` (the Foxglove bridge and the live page)."""

    TABLE_NAME: ClassVar[str] = 'view_node'

    address: str = param(
        LOOPBACK, 'Address the Foxglove WebSocket and the page bind to: 127.0.0.1 = this '
        'machine only; 0.0.0.0 (or an interface address) opens both to the network.',
        read_only=True)
    foxglove_port: int = param(8765, 'TCP port of the Foxglove WebSocket (0 = no bridge).',
                               0, 65535, read_only=True)
    page_port: int = param(8080, 'TCP port of the live page (0 = no page).', 0, 65535,
                           read_only=True)
    token: str = param(
        '', 'Secret the page\'s buttons must send (give it on the command line). Required for '
        'the buttons when address is not loopback; without it such a page is read-only.',
        read_only=True)
    topics: str = param(
        DEFAULT_TOPICS, 'Topics the bridge serves, comma-separated: name or name=pkg/msg/Type '
        '(without a type it is taken from the ROS graph).', read_only=True)
    image_rate_hz: float = param(5.0, 'Largest rate image topics are forwarded to Foxglove at '
                                 '[Hz].', 0.1, 100.0)
    page_rate_hz: float = param(10.0, 'Rate the page\'s state is pushed at [Hz].', 0.5, 50.0)
    page_image_rate_hz: float = param(5.0, 'Largest rate of the page\'s JPEG image [Hz].',
                                      0.1, 30.0)
    page_image_topic: str = param('apf/debug_image', 'Image topic the page shows (one of '
                                  'topics).', read_only=True)
    jpeg_quality: int = param(70, 'JPEG quality of the page\'s image [1-100].', 10, 100)
    page_image_max_width_px: int = param(640, 'The page\'s image is scaled down to this width '
                                         '[px].', 64, 4096)
    pause_service: str = param('planner_node/pause', 'The planner\'s pause service '
                               '(std_srvs/Trigger).', read_only=True)
    resume_service: str = param('planner_node/resume', 'The planner\'s resume service.',
                                read_only=True)
    estop_service: str = param('driver_node/estop', 'The driver\'s emergency-stop service.',
                               read_only=True)
    clear_estop_service: str = param('driver_node/clear_estop', 'The driver\'s clear-e-stop '
                                     'service.', read_only=True)
    service_timeout_s: float = param(3.0, 'A button\'s service call fails after this long [s].',
                                     0.1, 30.0)
    odom_frame: str = param('odom', 'Frame of the top view (odometry, markers and forces are in '
                            'it; detections in another frame are placed with the odometry).',
                            read_only=True)
    robot_length_m: float = param(0.32, 'Footprint drawn on the page, along x [m].', 0.01, 5.0)
    robot_width_m: float = param(0.36, 'Footprint drawn on the page, along y [m].', 0.01, 5.0)
    path_step_m: float = param(0.02, 'The drawn path keeps a point every this far [m].',
                               0.001, 1.0)
    path_max_points: int = param(4000, 'Most points of the drawn path (older ones thinned).',
                                 10, 100_000)
    page_hidden_markers: str = param(
        'robot, force_attractive, force_repulsive, force_total',
        'Marker namespaces the page does not draw (it draws the footprint and forces itself), '
        'comma-separated.')
    keep_path_without_viewers: bool = param(
        False, 'Keep odometry subscribed while nobody watches, so the page\'s own path starts '
        'at the launch (costs a few % of a core; the planner\'s path marker, drawn too, has '
        'the whole path anyway).', read_only=True)

    def cross_errors(self) -> list[str]:
        """Topic list, page image topic and the two ports."""
        errs: list[str] = []
        try:
            specs = parse_topics(self.topics)
        except TopicListError as exc:
            return [f'topics: {exc}']
        if self.page_port and self.page_image_topic not in {s.name for s in specs}:
            errs.append(f'page_image_topic: {self.page_image_topic!r} is not in topics: add it '
                        'there or pick one of ' + ', '.join(s.name for s in specs))
        if self.foxglove_port and self.foxglove_port == self.page_port:
            errs.append(f'foxglove_port and page_port are both {self.page_port}: give them '
                        'different ports')
        if any(c.isspace() for c in self.token):
            errs.append('token: must not contain white space')
        return errs

    @property
    def loopback_only(self) -> bool:
        """Whether both servers are reachable from this machine only."""
        return is_loopback(self.address)

    @property
    def hidden_marker_namespaces(self) -> frozenset[str]:
        """Marker namespaces the page skips."""
        return frozenset(n.strip() for n in self.page_hidden_markers.split(',') if n.strip())
