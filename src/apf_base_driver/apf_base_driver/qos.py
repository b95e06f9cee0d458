"""QoS of every topic the base driver uses (CONTRACTS.md), in one place."""
from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy


def cmd_vel() -> QoSProfile:
    """``/cmd_vel``: reliable, depth 1 (only the latest command matters)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE)


def odom() -> QoSProfile:
    """``/odom``: reliable, depth 10."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)


def state() -> QoSProfile:
    """``/base/state`` and ``/diagnostics``: reliable, depth 10."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)
