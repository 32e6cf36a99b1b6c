"""Conversions between ROS time stamps (sec, nanosec) and integer nanoseconds."""

from __future__ import annotations

from typing import Any


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time (rclpy or rosbags) -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_sec_nanosec(ns: int) -> tuple[int, int]:
    """Integer nanoseconds -> (sec, nanosec) with 0 <= nanosec < 1e9."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return sec, nanosec


def set_stamp(stamp: Any, ns: int) -> None:
    """Write integer nanoseconds into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = ns_to_sec_nanosec(ns)


def cdr_header_stamp_ns(raw: bytes | memoryview) -> int | None:
    """The header stamp (ns) of a serialized (CDR) message whose first field is a std_msgs/Header
    (Image, CompressedImage, CameraInfo, ...), read from its first bytes without deserializing it;
    None when the bytes are too short or not plain CDR."""
    import struct

    data = bytes(raw[:12])
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):  # encapsulation: CDR big or little endian
        return None
    sec, nanosec = struct.unpack("<iI" if data[1] == 1 else ">iI", data[4:12])
    return sec * 1_000_000_000 + nanosec
