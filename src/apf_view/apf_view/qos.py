"""QoS of the view's subscriptions, in one place.

Everything is best effort: a best-effort reader matches reliable and best-effort writers alike,
and a writer never waits for (or resends to) a viewer, so watching cannot slow the control path.
Images keep only the newest frame; the rest a few messages, enough to never drop one at 50 Hz.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

VIEW_IMAGE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
VIEW_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
