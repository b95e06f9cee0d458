"""Conversion between rclpy QoS profiles and the ``rosbags`` Qos tuples stored in metadata.yaml."""
from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from .core import INFINITE_QOS_TIME, qos_time_from_ns

# The rmw enums and rosbags' enums share their numeric values (both mirror rmw_qos_*_policy_e).


def to_bag_qos(profile: QoSProfile) -> Qos:
    """The rosbags Qos of an rclpy profile (e.g. a publisher's, from the graph)."""
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               qos_time_from_ns(profile.deadline.nanoseconds),
               qos_time_from_ns(profile.lifespan.nanoseconds),
               QosLiveliness(int(profile.liveliness)),
               qos_time_from_ns(profile.liveliness_lease_duration.nanoseconds),
               bool(profile.avoid_ros_namespace_conventions))


def _duration(t: QosTime) -> Duration:
    if t == INFINITE_QOS_TIME or t.sec >= 2**31 - 1:
        return Duration(nanoseconds=0)  # 0 = rmw default (infinite) for deadline/lifespan/lease
    return Duration(seconds=t.sec, nanoseconds=t.nsec)


def to_rclpy_qos(qos: Qos) -> QoSProfile:
    """The rclpy profile of a rosbags Qos (history KEEP_LAST with depth >= 1)."""
    history = HistoryPolicy(qos.history.value)
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(history=history, depth=max(1, qos.depth),
                      reliability=ReliabilityPolicy(qos.reliability.value),
                      durability=DurabilityPolicy(qos.durability.value),
                      deadline=_duration(qos.deadline), lifespan=_duration(qos.lifespan),
                      liveliness=LivelinessPolicy(qos.liveliness.value),
                      liveliness_lease_duration=_duration(qos.liveliness_lease_duration))
