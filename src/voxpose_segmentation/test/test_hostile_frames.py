"""Hostile frames in a camera's stream (issue 32), through what the node does with a message
(frame_to_array with the node's size limit, then the core): the attacker's PNG and JPEG headers,
a real 20000x20000 PNG, a 4000x3000 raw image, single frames of 1x1, mono8 and 640x480 in the
middle of the stream. Each is one counted drop, and the silhouettes of the valid frames are bit
for bit those of the stream without them; property-based, the same for any malformed message."""

from __future__ import annotations

import struct
import tracemalloc
import zlib
from collections import Counter
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from voxpose_common.image_conversions import (
    DEFAULT_MAX_PIXELS,
    ImageFormatError,
    ImageSizeError,
    array_to_compressed,
    fill_image,
    frame_to_array,
)
from voxpose_segmentation.background import StreamParams, StreamSegmenter
from voxpose_segmentation.segmented import InlineExecutor

SHAPE = (48, 64)


def image(arr: np.ndarray, encoding: str | None = None) -> SimpleNamespace:
    msg = fill_image(SimpleNamespace(), arr, encoding or ("mono8" if arr.ndim == 2 else "rgb8"))
    msg.header = None
    return msg


def packed(arr: np.ndarray, codec: str = "png") -> SimpleNamespace:
    msg = array_to_compressed(SimpleNamespace(format="", data=b""), arr, codec)
    msg.header = None
    return msg


def raw_compressed(data: bytes, fmt: str = "rgb8; png compressed bgr8") -> SimpleNamespace:
    return SimpleNamespace(format=fmt, data=data, header=None)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def attackers_png() -> bytes:
    """69 bytes: an IHDR claiming 100000x100000, a 12-byte IDAT, IEND."""
    ihdr = struct.pack(">IIBBBBB", 100000, 100000, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(bytes(4))) + _chunk(b"IEND", b"")


def jpeg_claiming(width: int, height: int) -> bytes:
    data = bytearray(packed(np.zeros((16, 16, 3), np.uint8), "jpeg").data)
    i = data.find(b"\xff\xc0")
    data[i + 5:i + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def big_png(width: int = 20000, height: int = 20000) -> bytes:
    """A valid all-zero 8-bit grey PNG of width x height (about 389 kB at 20000x20000), built from
    one full-flushed deflate block of 1000 rows repeated, without holding the image."""
    rows = bytes(width + 1) * 1000
    c = zlib.compressobj(6)
    first = c.compress(rows) + c.flush(zlib.Z_FULL_FLUSH)
    adler = 1
    for _ in range(height // 1000):
        adler = zlib.adler32(rows, adler)
    stream = first[:2] + first[2:] * (height // 1000) + b"\x03\x00" + struct.pack(">I", adler)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", stream) + _chunk(b"IEND", b"")


def valid_frames(seed: int = 0) -> list[np.ndarray]:
    """20 frames of the empty scene, then 6 with the person."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(26):
        img = np.clip(np.round(np.array([120, 100, 80]) + rng.normal(0, 2, (*SHAPE, 3))), 0, 255).astype(np.uint8)
        if k >= 20:
            img[10 + k - 20:40, 20:36] = (30, 160, 40)
        out.append(img)
    return out


def run(messages: list, shape: tuple[int, int] | None = None, max_pixels: int = DEFAULT_MAX_PIXELS,
        **params) -> tuple[list, Counter]:
    """What the node does with each message (its index the tag): (the frames segmented, the drops
    by reason, the conversion's and the core's)."""
    core = StreamSegmenter(StreamParams(**params), lossless=True, executor=InlineExecutor())
    out, drops = [], Counter()
    for k, msg in enumerate(messages):
        try:
            img, jpeg = frame_to_array(msg, shape, max_pixels)
        except ImageSizeError as exc:
            drops[exc.reason] += 1
            continue
        except ImageFormatError:
            drops["bad_image"] += 1
            continue
        out += core.push(k, img, jpeg=jpeg)
    out += core.poll()
    return out, drops + core.counts


def assert_same_silhouettes(got: list, reference: list, valid_tags: list[int]) -> None:
    """got's frames are reference's, in order, with tags renumbered to the valid messages'."""
    assert [s.tag for s in got] == [valid_tags[s.tag] for s in reference]
    for a, b in zip(got, reference, strict=True):
        assert np.array_equal(a.silhouette, b.silhouette)


def with_inserted(valid: list, inserts: dict[int, object]) -> tuple[list, list[int]]:
    """valid with inserts[i] placed before valid[i]; the index of each valid message in the result."""
    out, tags = [], []
    for i, msg in enumerate(valid):
        if i in inserts:
            out.append(inserts[i])
        tags.append(len(out))
        out.append(msg)
    return out, tags


@pytest.mark.parametrize("rig", [False, True])
def test_stray_raw_frames_are_dropped_and_change_no_silhouette(rig) -> None:
    """A 4000x3000 raw image, then single frames of 1x1, mono8 and 640x480, among the training
    frames and after; without the rig the core drops them (layout_mismatch), with the rig's size
    the conversion does (wrong_size) except the mono8 one of the right size."""
    frames = valid_frames()
    valid = [image(f) for f in frames]
    reference, none = run(valid)
    assert len(reference) == 6 and not none
    big = np.zeros((3000, 4000, 3), np.uint8)
    strays = {3: image(big), 10: image(frames[0][:1, :1]), 21: image(frames[0][..., 0]), 23: image(np.zeros((480, 640, 3), np.uint8)),
              25: image(big)}
    stream, tags = with_inserted(valid, strays)
    shape = SHAPE if rig else None
    tracemalloc.start()
    got, drops = run(stream, shape)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert_same_silhouettes(got, reference, tags)
    want = Counter({"wrong_size": 4, "layout_mismatch": 1}) if rig else Counter({"layout_mismatch": 5})
    assert drops == want
    assert peak < 30_000_000  # the 36 MB frames were never copied, nor learned from


@pytest.mark.parametrize("rig", [False, True])
def test_hostile_compressed_frames_are_dropped_and_change_no_silhouette(rig, monkeypatch) -> None:
    """PNG frames, among them the attacker's 69-byte PNG, the JPEG claiming 65500x65500, a real
    20000x20000 PNG (refused from its header: never decoded), and PNG frames of 1x1, mono8 and
    640x480."""
    import cv2

    frames = valid_frames(1)
    valid = [packed(f) for f in frames]
    reference, _ = run(valid)
    huge = big_png()
    assert len(huge) < 400_000
    decoded: list[int] = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda buf, flags: decoded.append(len(buf)) or real(buf, flags))
    strays = {2: raw_compressed(attackers_png()), 8: raw_compressed(jpeg_claiming(65500, 65500), "jpeg"),
              12: raw_compressed(huge, "mono8; png compressed mono8"), 20: packed(frames[0][:1, :1]),
              22: packed(frames[0][..., 0]), 24: packed(np.zeros((480, 640, 3), np.uint8))}
    stream, tags = with_inserted(valid, strays)
    got, drops = run(stream, SHAPE if rig else None)
    assert_same_silhouettes(got, reference, tags)
    assert len(attackers_png()) == 69 and len(huge) not in decoded
    if rig:
        assert drops == Counter({"wrong_size": 5, "layout_mismatch": 1})
        assert len(decoded) == 26 + 1  # the valid frames and the mono8 one of the right size
    else:
        assert drops == Counter({"too_large": 3, "layout_mismatch": 3})


def test_jpeg_frames_with_strays_keep_the_settings_for_lossy_input() -> None:
    frames = valid_frames(2)
    valid = [packed(f, "jpeg") for f in frames]
    reference, _ = run(valid)
    stream, tags = with_inserted(valid, {5: packed(frames[0][..., 0], "jpeg"), 21: raw_compressed(attackers_png())})
    got, drops = run(stream)
    assert_same_silhouettes(got, reference, tags)
    assert drops == Counter({"layout_mismatch": 1, "too_large": 1})


# -- property-based ----------------------------------------------------------------------------
FRAMES = valid_frames(3)
VALID = [image(f) for f in FRAMES]
REFERENCE, _ = run(VALID, relearn_after=30)
LIMIT = 640 * 480


def _is_a_valid_frame(msg) -> bool:
    try:
        return frame_to_array(msg, None, LIMIT)[0].shape == (*SHAPE, 3)
    except ImageFormatError:
        return False


@st.composite
def malformed(draw) -> SimpleNamespace:
    """A message that is not a valid 64x48 colour frame: a raw image of another size or encoding
    or with a wrong step or data length, or a PNG / JPEG that is truncated, garbled, claims a huge
    size or is of another size or encoding."""
    msg = draw(_messages())
    assume(not _is_a_valid_frame(msg))  # (a garbled JPEG can still decode, to garbage of its size)
    return msg


@st.composite
def _messages(draw) -> SimpleNamespace:
    kind = draw(st.sampled_from(["raw", "raw_layout", "compressed_layout", "truncated", "garbled", "huge", "bytes"]))
    rng = np.random.default_rng(draw(st.integers(0, 99)))
    if kind == "raw":
        w, h = draw(st.integers(0, 70)), draw(st.integers(0, 50))
        enc = draw(st.sampled_from(["rgb8", "bgr8", "mono8", "rgb16", "yuv422", ""]))
        step = draw(st.integers(-1, 300))
        size = draw(st.integers(0, 12000))
        return SimpleNamespace(encoding=enc, width=w, height=h, step=step, data=rng.bytes(size), header=None)
    if kind == "raw_layout":
        h, w = draw(st.sampled_from([(1, 1), (48, 64), (480, 640), (47, 64), (48, 63)]))
        mono = (h, w) == SHAPE or draw(st.booleans())
        return image(rng.integers(0, 256, (h, w) if mono else (h, w, 3), dtype=np.uint8))
    if kind == "bytes":
        prefix = draw(st.sampled_from([b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8", b"\xff\xd8\xff\xc0"]))
        return raw_compressed(prefix + draw(st.binary(max_size=200)), draw(st.sampled_from(["jpeg", "png", ""])))
    h, w = draw(st.sampled_from([(1, 1), (20, 20), (48, 64), (480, 640)]))
    mono = (h, w) == SHAPE or draw(st.booleans())  # 64x48 only as mono8: never a valid frame
    arr = rng.integers(0, 256, (h, w) if mono else (h, w, 3), dtype=np.uint8)
    data = bytes(packed(arr, draw(st.sampled_from(["png", "jpeg"]))).data)
    if kind == "truncated":
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif kind == "garbled":
        b = bytearray(data)
        for _ in range(draw(st.integers(1, 6))):
            b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
        data = bytes(b)
    elif kind == "huge":
        w, h = draw(st.integers(641, 65535)), draw(st.integers(481, 65535))
        if data.startswith(b"\x89PNG"):
            data = data[:16] + struct.pack(">II", w, h) + data[24:]
        else:
            i = data.find(b"\xff\xc0")
            data = data[:i + 5] + struct.pack(">HH", h, w) + data[i + 9:]
    return raw_compressed(data, draw(st.sampled_from(["rgb8; png compressed bgr8", "jpeg", ""])))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.integers(1, len(VALID) - 1), malformed(), max_size=8), st.booleans())
def test_any_malformed_messages_are_dropped_and_change_no_silhouette(inserts, rig) -> None:
    """Malformed messages anywhere after the first frame (fewer than relearn_after): each one
    drop, never another exception, the valid frames' silhouettes bit for bit the reference's, and
    bounded memory."""
    stream, tags = with_inserted(VALID, inserts)
    tracemalloc.start()
    got, drops = run(stream, SHAPE if rig else None, LIMIT, relearn_after=30)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert_same_silhouettes(got, REFERENCE, tags)
    assert sum(drops.values()) == len(inserts)
    assert peak < 20_000_000
