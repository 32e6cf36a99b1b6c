"""Message classes and QoS from type names and rosbag2 metadata (no rosidl_runtime_py here)."""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def message_class(typename: str) -> Any:
    """'sensor_msgs/msg/Image' -> the rclpy message class."""
    parts = typename.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise ValueError(f"not a message type name: {typename!r}")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def qos_from_bag(offered: Any, depth: int = 10) -> QoSProfile:
    """rclpy QoS from a rosbags connection's offered QoS list (reliable when unknown)."""
    reliable = True
    durable = False
    try:
        q = offered[0]
        reliable = q.reliability.name.upper() != "BEST_EFFORT"
        durable = q.durability.name.upper() == "TRANSIENT_LOCAL"
    except (IndexError, AttributeError, TypeError):
        pass
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
    )
