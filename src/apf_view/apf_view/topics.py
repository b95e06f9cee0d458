"""The bridge's topic list: ``name`` or ``name=pkg/msg/Type`` entries, parsed and checked.

A topic given with its type is advertised to Foxglove clients at once; one without a type is
advertised when the ROS graph shows its type (a publisher appeared). Pure: no ROS imports.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

# The stack's topics (docs/CONTRACTS.md) with their types: what the bridge serves by default.
DEFAULT_TOPICS = ', '.join((
    'camera/image_raw=sensor_msgs/msg/Image',
    'apf/debug_image=sensor_msgs/msg/Image',
    'apf/detections=apf_msgs/msg/Detections',
    'apf/markers=visualization_msgs/msg/MarkerArray',
    'apf/status=apf_msgs/msg/PlannerStatus',
    'odom=nav_msgs/msg/Odometry',
    'base/state=apf_msgs/msg/StepperState',
    '/diagnostics=diagnostic_msgs/msg/DiagnosticArray',
))

# Types whose messages are large camera frames: forwarded at most image_rate_hz.
IMAGE_TYPES = frozenset({'sensor_msgs/msg/Image', 'sensor_msgs/msg/CompressedImage'})

_NAME = re.compile(r'^(/|~/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$')
_TYPE = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Z][A-Za-z0-9_]*)$')


class TopicListError(ValueError):
    """The topic list parameter cannot be used."""


@dataclass(frozen=True)
class TopicSpec:
    """One topic to serve.

    Attributes:
        name: the name as configured (relative names resolve in the node's namespace).
        msg_type: ``pkg/msg/Type``, or ``''`` to take it from the ROS graph.
    """

    name: str
    msg_type: str = ''

    @property
    def is_image(self) -> bool:
        """Whether the topic carries camera frames (throttled)."""
        return self.msg_type in IMAGE_TYPES


def normalize_type(text: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` as ``pkg/msg/Type``.

    Raises:
        TopicListError: not a message type name.
    """
    m = _TYPE.match(text.strip())
    if m is None:
        raise TopicListError(f'{text!r} is not a message type: write it as pkg/msg/Type '
                             '(e.g. sensor_msgs/msg/Image)')
    return f'{m.group(1)}/msg/{m.group(2)}'


def parse_topics(text: str) -> tuple[TopicSpec, ...]:
    """The entries of a topic list: comma- or space-separated ``name`` / ``name=pkg/msg/Type``.

    Raises:
        TopicListError: a malformed name or type, a topic listed twice, or an empty list;
            the message names the entry.
    """
    out: list[TopicSpec] = []
    seen: set[str] = set()
    for entry in (e for e in re.split(r'[,\s]+', text.strip()) if e):
        name, sep, typ = entry.partition('=')
        if not _NAME.match(name):
            raise TopicListError(f'topic entry {entry!r}: {name!r} is not a ROS topic name '
                                 '(letters, digits, _ and /, e.g. apf/status)')
        msg_type = normalize_type(typ) if sep else ''
        if name in seen:
            raise TopicListError(f'topic {name!r} is listed twice: keep one entry')
        seen.add(name)
        out.append(TopicSpec(name, msg_type))
    if not out:
        raise TopicListError('the topic list is empty: give at least one topic '
                             f'(default: {DEFAULT_TOPICS})')
    return tuple(out)
