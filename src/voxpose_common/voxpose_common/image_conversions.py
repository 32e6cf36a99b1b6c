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


# sensor_msgs/CompressedImage, as image_transport's compressed plugin writes it: format
# "<encoding>; <jpeg|png> compressed <encoding of the compressed data>" (older drivers: "jpeg").
def compressed_format(encoding: str, codec: str) -> str:
    """The format string for an image of `encoding` compressed with `codec` (jpeg or png)."""
    inner = "mono8" if encoding == "mono8" else "bgr8"
    return f"{encoding}; {codec} compressed {inner}"


def compressed_to_array(msg: Any) -> np.ndarray:
    """Decode a CompressedImage (JPEG or PNG) into (H, W, 3) RGB or (H, W) mono uint8, as
    image_to_array returns; ImageFormatError in one line when it cannot be decoded."""
    import cv2

    fmt = str(msg.format).lower()
    if fmt and "jpeg" not in fmt and "jpg" not in fmt and "png" not in fmt:
        raise ImageFormatError(f"unsupported compressed format '{msg.format}' (accepted: jpeg, png)")
    data = msg.data
    buf = np.frombuffer(bytes(data), np.uint8) if not isinstance(data, np.ndarray) else data.view(np.uint8)
    if buf.size == 0:
        raise ImageFormatError("empty compressed image")
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageFormatError(f"compressed image ({buf.size} bytes, '{msg.format}') does not decode")
    if img.dtype != np.uint8:
        raise ImageFormatError(f"compressed image decodes to {img.dtype}, not 8 bits")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3:
        if img.shape[2] == 4:
            img = img[:, :, :3]
        # the compressed data is bgr8 (OpenCV's order) unless the format says rgb8 inside
        inner_rgb = fmt.endswith("compressed rgb8")
        img = img if inner_rgb else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return img


def array_to_compressed(msg: Any, arr: np.ndarray, codec: str = "jpeg", quality: int = 90) -> Any:
    """Fill a CompressedImage from (H, W, 3) RGB or (H, W) mono uint8; returns msg."""
    import cv2

    if codec not in ("jpeg", "png"):
        raise ImageFormatError(f"codec must be jpeg or png, not {codec!r}")
    arr = np.ascontiguousarray(arr, dtype=np.uint8)
    encoding = "mono8" if arr.ndim == 2 else "rgb8"
    data = arr if arr.ndim == 2 else cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if codec == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    ok, enc = cv2.imencode(".jpg" if codec == "jpeg" else ".png", data, params)
    if not ok:
        raise ImageFormatError(f"cannot encode a {arr.shape} image as {codec}")
    msg.format = compressed_format(encoding, codec)
    msg.data = enc.reshape(-1) if isinstance(getattr(msg, "data", None), np.ndarray) else enc.tobytes()
    return msg


def silhouette_to_array(msg: Any) -> np.ndarray:
    """A silhouette message as (H, W): a mono8 Image, or a CompressedImage (has `format`; the 1-bit
    PNG of silhouette_to_compressed) that decodes to one channel; ImageFormatError otherwise."""
    if hasattr(msg, "format"):
        sil = compressed_to_array(msg)
        if sil.ndim != 2:
            raise ImageFormatError("compressed silhouette is colour, not mono8")
        return sil
    return image_to_array(msg, encodings=("mono8",))


def silhouette_to_compressed(msg: Any, sil: np.ndarray) -> Any:
    """A silhouette (H, W; foreground > 0) as a 1-bit PNG in a CompressedImage, format
    "mono8; png compressed mono8" as image_transport's compressed plugin names it: about 0.5 kB a
    frame instead of 77 kB at 320x240, lossless, and any PNG reader (image_transport,
    compressed_to_array) gives the 0/255 mask back; returns msg."""
    import cv2

    mask = np.where(np.asarray(sil) > 0, np.uint8(255), np.uint8(0))
    ok, enc = cv2.imencode(".png", mask, [cv2.IMWRITE_PNG_BILEVEL, 1, cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise ImageFormatError(f"cannot encode a {mask.shape} silhouette as PNG")
    msg.format = compressed_format("mono8", "png")
    msg.data = enc.reshape(-1) if isinstance(getattr(msg, "data", None), np.ndarray) else enc.tobytes()
    return msg
