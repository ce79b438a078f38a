"""Human-readable bag summary, laid out like ``ros2 bag info`` (no rclpy needed)."""
from __future__ import annotations

import time

from .qos import DURATION_INFINITE_NS, QosProfileRecord
from .reader import BagReader

_LABEL_WIDTH = 19


def format_size(size: int) -> str:
    """``1536`` -> ``"1.5 KiB"``."""
    value = float(size)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{int(value)} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def format_stamp(stamp_ns: int) -> str:
    """Local date and time with nanoseconds, then the raw seconds, as ros2 bag info prints."""
    seconds, nanoseconds = divmod(stamp_ns, 1_000_000_000)
    try:
        calendar = time.strftime("%b %d %Y %H:%M:%S", time.localtime(seconds))
    except (OverflowError, OSError, ValueError):
        calendar = "(out of range)"
    return f"{calendar}.{nanoseconds:09d} ({seconds}.{nanoseconds:09d})"


def format_duration(duration_ns: int) -> str:
    """``1500000000`` -> ``"1.500000000s"``."""
    seconds, nanoseconds = divmod(duration_ns, 1_000_000_000)
    return f"{seconds}.{nanoseconds:09d}s"


def _qos_text(profile: QosProfileRecord) -> str:
    def duration(ns: int) -> str:
        if ns == DURATION_INFINITE_NS:
            return "infinite"
        return "default" if ns == 0 else format_duration(ns)
    history = profile.history if profile.history != "keep_last" else f"keep_last({profile.depth})"
    return (f"{history}, {profile.reliability}, {profile.durability}, deadline {duration(profile.deadline_ns)}, "
            f"lifespan {duration(profile.lifespan_ns)}, liveliness {profile.liveliness}")


def _row(label: str, value: str) -> str:
    return f"{label + ':':<{_LABEL_WIDTH}}{value}"


def format_bag_info(reader: BagReader, verbose: bool = False) -> str:
    """The ``brm-bag info`` text for a bag.

    Parameters
    ----------
    reader : BagReader
        The bag.
    verbose : bool
        Also list each topic's offered QoS profiles.
    """
    files = [p.name for p in reader.files]
    lines = [_row("Files", files[0] if files else "")]
    lines += [" " * _LABEL_WIDTH + name for name in files[1:]]
    lines.append(_row("Bag size", format_size(reader.size_bytes)))
    lines.append(_row("Storage id", "mcap"))
    lines.append(_row("ROS Distro", reader.ros_distro or "unknown"))
    lines.append(_row("Duration", format_duration(reader.duration_ns)))
    if reader.message_count:
        lines.append(_row("Start", format_stamp(reader.start_time_ns)))
        lines.append(_row("End", format_stamp(reader.end_time_ns)))
    lines.append(_row("Messages", str(reader.message_count)))
    topics = reader.topics
    if not topics:
        lines.append(_row("Topic information", ""))
    for index, topic in enumerate(topics):
        text = (f"Topic: {topic.name} | Type: {topic.type or '(no schema)'} | Count: {topic.message_count} | "
                f"Serialization Format: {topic.serialization_format}")
        lines.append(_row("Topic information", text) if index == 0 else " " * _LABEL_WIDTH + text)
        if verbose:
            if not topic.offered_qos_profiles:
                lines.append(" " * (_LABEL_WIDTH + 4) + "QoS: none recorded")
            for profile in topic.offered_qos_profiles:
                lines.append(" " * (_LABEL_WIDTH + 4) + "QoS: " + _qos_text(profile))
    for problem in reader.problems:
        lines.append(_row("Problem", problem))
    return "\n".join(lines)
