"""sensor_msgs/Image <-> numpy, with the checks that keep bad input from corrupting output.

Works on rclpy messages and on rosbags messages alike (duck typed); imports no rclpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

CHANNELS = {"rgb8": 3, "bgr8": 3, "mono8": 1}


class ImageFormatError(ValueError):
    """An Image message that cannot be read as what it claims to be."""


def image_to_array(msg: Any, encodings: tuple[str, ...] = ("rgb8", "bgr8", "mono8")) -> np.ndarray:
    """Return an (H, W, 3) RGB uint8 array for colour encodings or (H, W) for mono8.

    Raises ImageFormatError on an unsupported encoding, a wrong step, or a size mismatch
    (truncated data). bgr8 is converted to RGB order.
    """
    enc = str(msg.encoding).lower()
    if enc not in CHANNELS or enc not in encodings:
        raise ImageFormatError(f"unsupported encoding '{msg.encoding}' (accepted: {', '.join(encodings)})")
    h, w = int(msg.height), int(msg.width)
    c = CHANNELS[enc]
    if h <= 0 or w <= 0:
        raise ImageFormatError(f"empty image {w}x{h}")
    row = w * c
    step = int(msg.step)
    if step < row:
        raise ImageFormatError(f"step {step} is smaller than width*channels = {row}")
    data = msg.data
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data.view(np.uint8)
    if buf.size != step * h:
        raise ImageFormatError(f"data has {buf.size} bytes, expected step*height = {step * h}")
    arr = buf.reshape(h, step)[:, :row]
    if c == 3:
        arr = arr.reshape(h, w, 3)
        if enc == "bgr8":
            arr = arr[:, :, ::-1]
    return arr


def fill_image(msg: Any, arr: np.ndarray, encoding: str) -> Any:
    """Fill an Image message (rclpy) from a contiguous uint8 array; returns msg.

    Uses bytes assignment, which is ~1000x faster than assigning an ndarray to an rclpy field.
    """
    arr = np.ascontiguousarray(arr, dtype=np.uint8)
    c = CHANNELS[encoding]
    if (c == 1 and arr.ndim != 2) or (c == 3 and (arr.ndim != 3 or arr.shape[2] != 3)):
        raise ImageFormatError(f"array of shape {arr.shape} does not fit encoding {encoding}")
    msg.height, msg.width = int(arr.shape[0]), int(arr.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(arr.shape[1]) * c
    msg.data = arr.tobytes()
    return msg
