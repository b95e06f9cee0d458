"""Messages → the page's core types (:mod:`apf_view.scene`).

Takes message objects by duck typing (attributes only), so the functions can be tested with
plain stand-ins; the node passes the deserialized ROS messages.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from apf_common.geometry import Pose2D

from apf_view.scene import BaseState, Detection, MarkerAction, Shape, Status

# visualization_msgs/Marker type and action constants (the message's values).
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
DELETE, DELETEALL = 2, 3


def stamp_s(stamp: Any) -> float:
    """A builtin_interfaces/Time as seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def yaw_of(q: Any) -> float:
    """Yaw [rad] of a quaternion (rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odom(msg: Any) -> tuple[Pose2D, tuple[float, float, float]]:
    """nav_msgs/Odometry → pose in odom and (vx, vy, wz) in base_link."""
    p = msg.pose.pose
    t = msg.twist.twist
    return (Pose2D(float(p.position.x), float(p.position.y), yaw_of(p.orientation)),
            (float(t.linear.x), float(t.linear.y), float(t.angular.z)))


def _xy(v: Any) -> tuple[float, float]:
    return float(v.x), float(v.y)


def status(msg: Any) -> Status:
    """apf_msgs/PlannerStatus → :class:`Status`."""
    return Status(int(msg.state), str(msg.method), str(msg.detail), _xy(msg.attractive),
                  _xy(msg.repulsive), _xy(msg.total), float(msg.distance_to_goal),
                  int(msg.obstacles_tracked))


def base_state(msg: Any) -> BaseState:
    """apf_msgs/StepperState → :class:`BaseState`."""
    return BaseState(tuple(float(r) for r in msg.rate_steps_per_s),
                     tuple(float(r) for r in msg.commanded_steps_per_s), bool(msg.link_up),
                     bool(msg.enabled), bool(msg.estop), bool(msg.watchdog_tripped),
                     int(msg.crc_errors), int(msg.reconnects))


def detections(msg: Any, kind_names: Mapping[int, str]) -> tuple[str, list[Detection]]:
    """apf_msgs/Detections → (frame id, objects); kinds named by the message constants."""
    return str(msg.header.frame_id), [
        Detection(kind_names.get(int(o.kind), f'kind_{int(o.kind)}').lower(),
                  float(o.position.x), float(o.position.y), float(o.radius))
        for o in msg.objects]


def _css(c: Any) -> str:
    def ch(v: float) -> int:
        return max(0, min(255, round(255 * float(v))))
    return f'rgba({ch(c.r)},{ch(c.g)},{ch(c.b)},{max(0.0, min(1.0, float(c.a))):.2f})'


def marker_shape(mk: Any) -> Shape | None:
    """One Marker (in its own frame) as a :class:`Shape` seen from above; None if not drawn."""
    pose = Pose2D(float(mk.pose.position.x), float(mk.pose.position.y),
                  yaw_of(mk.pose.orientation))
    color = _css(mk.color)
    kind = int(mk.type)
    ns, mid = str(mk.ns), int(mk.id)
    pts = tuple(pose.to_world(float(p.x), float(p.y)) for p in mk.points)
    if kind in (CYLINDER, SPHERE):
        return Shape(ns, mid, 'circle', ((pose.x, pose.y),),
                     0.5 * max(float(mk.scale.x), float(mk.scale.y)), color)
    if kind == LINE_STRIP and len(pts) >= 2:
        return Shape(ns, mid, 'line', pts, 0.0, color)
    if kind == LINE_LIST and len(pts) >= 2:
        return Shape(ns, mid, 'segments', pts[:len(pts) // 2 * 2], 0.0, color)
    if kind == ARROW:
        if len(pts) >= 2:
            return Shape(ns, mid, 'arrow', pts[:2], 0.0, color)
        head = pose.to_world(float(mk.scale.x), 0.0)
        return Shape(ns, mid, 'arrow', ((pose.x, pose.y), head), 0.0, color)
    if kind == CUBE:
        hx, hy = 0.5 * float(mk.scale.x), 0.5 * float(mk.scale.y)
        corners = [pose.to_world(sx * hx, sy * hy)
                   for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1), (1, 1))]
        return Shape(ns, mid, 'line', tuple(corners), 0.0, color)
    return None


def markers(msg: Any, odom_frame: str) -> list[MarkerAction]:
    """visualization_msgs/MarkerArray → actions; markers not in ``odom_frame`` are skipped."""
    out: list[MarkerAction] = []
    for mk in msg.markers:
        action = int(mk.action)
        if action == DELETEALL:
            out.append(MarkerAction('deleteall', str(mk.ns)))
        elif action == DELETE:
            out.append(MarkerAction('delete', str(mk.ns), int(mk.id)))
        elif mk.header.frame_id in (odom_frame, f'/{odom_frame}'):
            shape = marker_shape(mk)
            if shape is not None:
                out.append(MarkerAction('add', shape.ns, shape.id, shape))
    return out
