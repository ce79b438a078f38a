"""Conversions between recorded QoS profiles and rclpy ``QoSProfile`` (needs rclpy)."""
from __future__ import annotations

from typing import Any, Sequence

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from .qos import DURATION_INFINITE_NS, QosProfileRecord, profile_from_rclpy

__all__ = ["profile_from_rclpy", "subscription_qos_for", "to_rclpy_profile"]


def _enum(policy_class: Any, name: str, fallback: str) -> Any:
    value = getattr(policy_class, name.upper(), None)
    return getattr(policy_class, fallback) if value is None else value


def _duration(nanoseconds: int) -> Duration:
    return Duration(nanoseconds=min(nanoseconds, DURATION_INFINITE_NS))


def to_rclpy_profile(record: QosProfileRecord) -> QoSProfile:
    """An rclpy profile offering what ``record`` describes.

    Policies rclpy cannot request (``unknown``; the deprecated
    ``manual_by_node`` liveliness) become the system default; keep-last with
    depth 0 becomes depth 10.
    """
    history = _enum(HistoryPolicy, record.history, "KEEP_LAST")
    if history in (HistoryPolicy.UNKNOWN, HistoryPolicy.SYSTEM_DEFAULT):
        history = HistoryPolicy.KEEP_LAST
    depth = record.depth if record.depth > 0 else 10
    reliability = _enum(ReliabilityPolicy, record.reliability, "SYSTEM_DEFAULT")
    if reliability == ReliabilityPolicy.UNKNOWN:
        reliability = ReliabilityPolicy.SYSTEM_DEFAULT
    durability = _enum(DurabilityPolicy, record.durability, "SYSTEM_DEFAULT")
    if durability == DurabilityPolicy.UNKNOWN:
        durability = DurabilityPolicy.SYSTEM_DEFAULT
    liveliness = _enum(LivelinessPolicy, record.liveliness, "SYSTEM_DEFAULT")
    if liveliness == LivelinessPolicy.UNKNOWN:
        liveliness = LivelinessPolicy.SYSTEM_DEFAULT
    return QoSProfile(
        history=history,
        depth=depth,
        reliability=reliability,
        durability=durability,
        deadline=_duration(record.deadline_ns),
        lifespan=_duration(record.lifespan_ns),
        liveliness=liveliness,
        liveliness_lease_duration=_duration(record.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=record.avoid_ros_namespace_conventions,
    )


def subscription_qos_for(offered: Sequence[QoSProfile], depth: int = 10) -> QoSProfile:
    """The profile a recorder requests to hear every publisher (as rosbag2 adapts it).

    Reliable only if every publisher is reliable, transient local only if every
    publisher is (then latched messages are received too); otherwise best
    effort / volatile, which matches any publisher.
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    transient = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )
