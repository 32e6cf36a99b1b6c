"""sensor_msgs/Image <-> numpy, with the checks that keep bad input from corrupting output.

Works on rclpy messages and on rosbags messages alike (duck typed); imports no rclpy.

Hostile input: an image's size is checked before its data is touched (raw: width and height;
PNG and JPEG: the size their header gives, read before any decoding) against the size the caller
expects (`shape`, (height, width)) or a largest pixel count (`max_pixels`), and whatever a decoder
raises becomes an ImageFormatError: a message that cannot be read is one exception the nodes count
as a drop, never one that leaves a callback, and never a decoding that takes more memory than an
image of the expected size.
"""

from __future__ import annotations

from typing import Any

import numpy as np

CHANNELS = {"rgb8": 3, "bgr8": 3, "mono8": 1}
DEFAULT_MAX_PIXELS = 4096 * 4096  # the largest image accepted when the caller gives no limit, pixels
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SOI = b"\xff\xd8"


class ImageFormatError(ValueError):
    """An Image message that cannot be read as what it claims to be."""


class ImageSizeError(ImageFormatError):
    """An image that is not of the expected size (reason wrong_size) or has more pixels than the
    limit (reason too_large): refused before its data is read or decoded."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def check_size(width: int, height: int, shape: tuple[int, int] | None = None,
               max_pixels: int = DEFAULT_MAX_PIXELS) -> None:
    """Raise ImageFormatError for an empty image, ImageSizeError for one that is not `shape`
    ((height, width), when given) or has more than max_pixels pixels."""
    if width <= 0 or height <= 0:
        raise ImageFormatError(f"empty image {width}x{height}")
    if shape is not None and (height, width) != (int(shape[0]), int(shape[1])):
        raise ImageSizeError(f"image {width}x{height}, expected {int(shape[1])}x{int(shape[0])}", "wrong_size")
    if width * height > max_pixels:
        raise ImageSizeError(f"image {width}x{height} ({width * height} pixels) is over the limit of {max_pixels} "
                             "pixels", "too_large")


def _buffer(data: Any) -> np.ndarray:
    """A message's data as a flat uint8 array (no copy for bytes, array.array and numpy data)."""
    try:
        return data.reshape(-1).view(np.uint8) if isinstance(data, np.ndarray) else np.frombuffer(data, np.uint8)
    except (TypeError, ValueError, BufferError) as exc:
        raise ImageFormatError(f"image data of type {type(data).__name__} is not a byte buffer") from exc


def _int_field(msg: Any, name: str) -> int:
    try:
        return int(getattr(msg, name))
    except (AttributeError, TypeError, ValueError, OverflowError) as exc:
        raise ImageFormatError(f"image field {name} is not an integer") from exc


def image_to_array(msg: Any, encodings: tuple[str, ...] = ("rgb8", "bgr8", "mono8"),
                   shape: tuple[int, int] | None = None, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """Return an (H, W, 3) RGB uint8 array for colour encodings or (H, W) for mono8.

    Raises ImageFormatError on an unsupported encoding, a wrong step, or a size mismatch
    (truncated data); ImageSizeError when the size is not `shape` ((height, width)) or is over
    max_pixels (checked before the data is touched). bgr8 is converted to RGB order.
    """
    enc = str(msg.encoding).lower()
    if enc not in CHANNELS or enc not in encodings:
        raise ImageFormatError(f"unsupported encoding '{msg.encoding}' (accepted: {', '.join(encodings)})")
    h, w = _int_field(msg, "height"), _int_field(msg, "width")
    c = CHANNELS[enc]
    check_size(w, h, shape, max_pixels)
    row = w * c
    step = _int_field(msg, "step")
    if step < row:
        raise ImageFormatError(f"step {step} is smaller than width*channels = {row}")
    buf = _buffer(msg.data)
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


def compressed_size(data: Any) -> tuple[str, int, int]:
    """(codec, width, height) from a PNG's or JPEG's header, without decoding: PNG's IHDR chunk
    (right after the signature), JPEG's first frame header (SOF0..SOF15, not the DHT, JPG and DAC
    markers C4, C8, CC). ImageFormatError for data that is neither, or whose header is truncated
    or garbled, or that is not 8 bits a sample."""
    b = np.ascontiguousarray(_buffer(data)).data  # a memoryview: no copy of the data
    if bytes(b[:8]) == PNG_SIGNATURE:
        return ("png", *_png_size(b))
    if bytes(b[:2]) == JPEG_SOI:
        return ("jpeg", *_jpeg_size(b))
    raise ImageFormatError("neither PNG nor JPEG")


def _png_size(b: memoryview) -> tuple[int, int]:
    if len(b) < 8 + 8 + 13:
        raise ImageFormatError(f"PNG header truncated ({len(b)} bytes, its IHDR chunk ends at 29)")
    if int.from_bytes(b[8:12], "big") != 13 or bytes(b[12:16]) != b"IHDR":
        raise ImageFormatError("PNG header garbled: no IHDR chunk after the signature")
    width, height, depth = int.from_bytes(b[16:20], "big"), int.from_bytes(b[20:24], "big"), b[24]
    if depth > 8:
        raise ImageFormatError(f"PNG of {depth} bits a sample, not 8")
    return width, height


def _jpeg_size(b: memoryview) -> tuple[int, int]:
    i, n = 2, len(b)
    while True:
        if i >= n:
            raise ImageFormatError("JPEG header truncated before its frame header (SOF)")
        if b[i] != 0xFF:
            raise ImageFormatError(f"JPEG header garbled: 0x{b[i]:02x} at byte {i}, not a marker")
        while i < n and b[i] == 0xFF:  # fill bytes
            i += 1
        if i >= n:
            raise ImageFormatError("JPEG header truncated before its frame header (SOF)")
        marker = b[i]
        i += 1
        if marker == 0x01 or 0xD0 <= marker <= 0xD7:  # TEM, RSTn: no length
            continue
        if marker in (0x00, 0xD8, 0xD9, 0xDA):
            raise ImageFormatError(f"JPEG header garbled: marker 0x{marker:02x} before the frame header (SOF)")
        if i + 2 > n:
            raise ImageFormatError("JPEG header truncated in a marker's length")
        length = b[i] << 8 | b[i + 1]
        if length < 2:
            raise ImageFormatError(f"JPEG header garbled: marker 0x{marker:02x} of length {length}")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # SOFn: P, Y, X, Nf, ...
            if length < 8:
                raise ImageFormatError(f"JPEG header garbled: frame header of length {length}")
            if i + 7 > n:
                raise ImageFormatError("JPEG header truncated in its frame header (SOF)")
            if b[i + 2] != 8:
                raise ImageFormatError(f"JPEG of {b[i + 2]} bits a sample, not 8")
            height, width = b[i + 3] << 8 | b[i + 4], b[i + 5] << 8 | b[i + 6]
            if height == 0:
                raise ImageFormatError("JPEG of height 0 (given later, by a DNL marker): not supported")
            return width, height
        i += length


def compressed_to_array(msg: Any, shape: tuple[int, int] | None = None,
                        max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """Decode a CompressedImage (JPEG or PNG) into (H, W, 3) RGB or (H, W) mono uint8, as
    image_to_array returns; ImageFormatError in one line when it cannot be decoded (whatever the
    decoder raised), ImageSizeError when its header's size is not `shape` ((height, width)) or is
    over max_pixels: then nothing is decoded."""
    import cv2

    fmt = str(msg.format).lower()
    if fmt and "jpeg" not in fmt and "jpg" not in fmt and "png" not in fmt:
        raise ImageFormatError(f"unsupported compressed format '{msg.format}' (accepted: jpeg, png)")
    buf = _buffer(msg.data)
    if buf.size == 0:
        raise ImageFormatError("empty compressed image")
    what = f"compressed image ({buf.size} bytes, '{msg.format}')"
    try:
        codec, width, height = compressed_size(buf)
    except ImageFormatError as exc:
        raise ImageFormatError(f"{what} does not decode: {exc}") from None
    try:
        check_size(width, height, shape, max_pixels)
    except ImageSizeError as exc:
        raise ImageSizeError(f"{what}: {codec} header says {exc}", exc.reason) from None
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except Exception as exc:  # noqa: BLE001 - whatever the decoder raises is a bad image
        raise ImageFormatError(f"{what} does not decode: {str(exc).strip().splitlines()[-1]}") from None
    if img is None:
        raise ImageFormatError(f"{what} does not decode")
    if img.shape[:2] != (height, width):
        raise ImageFormatError(f"{what} decodes to {img.shape[1]}x{img.shape[0]}, its header says {width}x{height}")
    if img.dtype != np.uint8:
        raise ImageFormatError(f"compressed image decodes to {img.dtype}, not 8 bits")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3:
        if img.shape[2] not in (3, 4):
            raise ImageFormatError(f"{what} decodes to {img.shape[2]} channels")
        img = img[:, :, :3]
        # the compressed data is bgr8 (OpenCV's order) unless the format says rgb8 inside
        inner_rgb = fmt.endswith("compressed rgb8")
        img = img if inner_rgb else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return img


def frame_to_array(msg: Any, shape: tuple[int, int] | None = None,
                   max_pixels: int = DEFAULT_MAX_PIXELS) -> tuple[np.ndarray, bool]:
    """A camera frame, an Image or a CompressedImage (has `format`), as (the array image_to_array
    or compressed_to_array gives, whether it arrived as JPEG); their errors likewise."""
    if hasattr(msg, "format"):
        img = compressed_to_array(msg, shape, max_pixels)
        return img, bytes(_buffer(msg.data)[:2]) == JPEG_SOI
    return image_to_array(msg, shape=shape, max_pixels=max_pixels), False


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


def silhouette_to_array(msg: Any, shape: tuple[int, int] | None = None,
                        max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """A silhouette message as (H, W): a mono8 Image, or a CompressedImage (has `format`; the 1-bit
    PNG of silhouette_to_compressed) that decodes to one channel; ImageFormatError otherwise.
    shape: the camera's (height, width), which a silhouette must be (ImageSizeError, checked
    before the data is read or decoded); without it at most max_pixels."""
    if hasattr(msg, "format"):
        sil = compressed_to_array(msg, shape, max_pixels)
        if sil.ndim != 2:
            raise ImageFormatError("compressed silhouette is colour, not mono8")
        return sil
    return image_to_array(msg, ("mono8",), shape, max_pixels)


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
