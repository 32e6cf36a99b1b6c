"""Hostile Image and CompressedImage messages (issue 32): sizes read from PNG and JPEG headers
against the decoders' own, images over the limit or not of the expected size refused before their
data is read or decoded, and (property-based) nothing but ImageFormatError out of the conversions
whatever the message, with bounded memory."""

from __future__ import annotations

import struct
import tracemalloc
import zlib
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from voxpose_common import image_conversions
from voxpose_common.image_conversions import (
    ImageFormatError,
    ImageSizeError,
    array_to_compressed,
    compressed_size,
    compressed_to_array,
    image_to_array,
    silhouette_to_array,
    silhouette_to_compressed,
)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_header_only(width: int, height: int) -> bytes:
    """The attacker's 69-byte PNG: an IHDR claiming width x height (8-bit grey), a 12-byte IDAT
    of four zero bytes, IEND."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(bytes(4))) + _chunk(b"IEND", b"")


def png_of_zeros(width: int, height: int, rows_per_block: int) -> bytes:
    """A valid 8-bit grey PNG, all zeros, built without holding the image: the zlib stream is one
    deflate block of rows_per_block rows (full flush: no reference to earlier data), repeated, then
    an empty final block and the Adler-32 of all the rows (height a multiple of rows_per_block)."""
    assert height % rows_per_block == 0
    rows = bytes(width + 1) * rows_per_block  # filter byte 0 + the row, per row
    c = zlib.compressobj(6)
    first = c.compress(rows) + c.flush(zlib.Z_FULL_FLUSH)
    header, block = first[:2], first[2:]
    adler = 1
    for _ in range(height // rows_per_block):
        adler = zlib.adler32(rows, adler)
    stream = header + block * (height // rows_per_block) + b"\x03\x00" + struct.pack(">I", adler)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", stream) + _chunk(b"IEND", b"")


def jpeg_claiming(width: int, height: int, src: np.ndarray | None = None) -> bytes:
    """A real JPEG (16x16 unless src) whose frame header (SOF0) is patched to width x height."""
    img = np.zeros((16, 16, 3), np.uint8) if src is None else src
    data = bytearray(array_to_compressed(SimpleNamespace(format="", data=b""), img, "jpeg").data)
    i = data.find(b"\xff\xc0")
    data[i + 5:i + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def compressed(data: bytes, fmt: str = "") -> SimpleNamespace:
    return SimpleNamespace(format=fmt, data=data)


class Untouchable:
    """An Image whose data must not be read (its size is refused first)."""

    def __init__(self, encoding: str, width: int, height: int) -> None:
        self.encoding, self.width, self.height, self.step = encoding, width, height, width * 3

    @property
    def data(self):
        raise AssertionError("the image data was read")


@pytest.fixture
def imdecode_calls(monkeypatch) -> list:
    calls: list = []
    real = cv2.imdecode

    def spy(buf, flags):
        calls.append(len(buf))
        return real(buf, flags)

    monkeypatch.setattr(cv2, "imdecode", spy)
    return calls


def test_the_attackers_png_and_jpeg_are_refused_from_their_headers(imdecode_calls) -> None:
    """The 69-byte PNG claiming 100000x100000 and the JPEG claiming 65500x65500, which made
    cv2.imdecode raise cv2.error out of the nodes' callbacks: an ImageSizeError, nothing decoded."""
    png = png_header_only(100000, 100000)
    assert len(png) == 69
    jpeg = jpeg_claiming(65500, 65500)
    for data, codec in ((png, "png"), (jpeg, "jpeg")):
        with pytest.raises(cv2.error):  # what the decoder alone does with them
            cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        imdecode_calls.clear()
        assert compressed_size(data)[0] == codec
        with pytest.raises(ImageSizeError, match="over the limit") as err:
            compressed_to_array(compressed(data, f"rgb8; {codec} compressed bgr8"))
        assert err.value.reason == "too_large" and imdecode_calls == []
        with pytest.raises(ImageSizeError, match="expected 320x240") as err:
            silhouette_to_array(compressed(data, "mono8; png compressed mono8"), shape=(240, 320))
        assert err.value.reason == "wrong_size" and imdecode_calls == []
    assert compressed_size(png)[1:] == (100000, 100000) and compressed_size(jpeg)[1:] == (65500, 65500)


def test_a_valid_20000x20000_png_is_refused_without_decoding(imdecode_calls) -> None:
    """A real 400-megapixel PNG of 389 kB (which took the segmentation node to 865 MB): refused
    from its header, never decoded. The same builder at 200x200 decodes, to zeros."""
    small = png_of_zeros(200, 200, 50)
    np.testing.assert_array_equal(compressed_to_array(compressed(small, "png")), np.zeros((200, 200), np.uint8))
    assert len(imdecode_calls) == 1
    tracemalloc.start()
    big = png_of_zeros(20000, 20000, 1000)
    tracemalloc.reset_peak()
    with pytest.raises(ImageSizeError, match="20000x20000"):
        compressed_to_array(compressed(big, "mono8; png compressed mono8"))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert 300_000 < len(big) < 450_000 and len(imdecode_calls) == 1 and peak < 2 * len(big) + 100_000
    assert zlib.decompressobj().decompress(big[41:41 + 4000], 30000) == bytes(30000)  # a real zlib stream


def test_a_4000x3000_raw_image_is_refused_before_its_data_is_read() -> None:
    for shape, max_pixels, reason in (((240, 320), 10**9, "wrong_size"), (None, 320 * 240, "too_large")):
        with pytest.raises(ImageSizeError) as err:
            image_to_array(Untouchable("rgb8", 4000, 3000), shape=shape, max_pixels=max_pixels)
        assert err.value.reason == reason
    with pytest.raises(ImageSizeError, match="4000x3000"):
        silhouette_to_array(Untouchable("mono8", 4000, 3000), shape=(240, 320))
    sil = np.zeros((240, 320), np.uint8)
    raw = SimpleNamespace(encoding="mono8", width=320, height=240, step=320, data=sil.tobytes())
    np.testing.assert_array_equal(silhouette_to_array(raw, shape=(240, 320)), sil)
    packed = silhouette_to_compressed(compressed(b""), sil)
    np.testing.assert_array_equal(silhouette_to_array(packed, shape=(240, 320)), sil)
    with pytest.raises(ImageSizeError, match="expected 32x24"):
        silhouette_to_array(packed, shape=(24, 32))


def test_jpeg_sizes_from_the_header_are_the_decoders() -> None:
    """Baseline and progressive JPEGs of several sizes, with EXIF, ICC and comment segments (and
    fill bytes) before the frame header, grey and colour: the size the header walk reads is the
    size cv2 decodes."""
    import io

    from PIL import Image as PILImage

    rng = np.random.default_rng(0)
    for w, h in ((1, 1), (17, 9), (320, 240), (641, 479), (2000, 3)):
        img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        for params in ([], [cv2.IMWRITE_JPEG_PROGRESSIVE, 1]):
            ok, enc = cv2.imencode(".jpg", img, params)
            assert ok and compressed_size(enc.tobytes()) == ("jpeg", w, h)
        out = io.BytesIO()
        PILImage.fromarray(img[..., 0]).save(out, "JPEG", exif=b"Exif\x00\x00" + bytes(3000), icc_profile=bytes(500),
                                             comment=b"hello")
        data = out.getvalue()
        data = data[:2] + b"\xff\xff" + data[2:]  # fill bytes before a marker are allowed
        assert compressed_size(data) == ("jpeg", w, h)
        assert compressed_to_array(compressed(data, "jpeg")).shape == (h, w)


@pytest.mark.parametrize(("data", "needle"), [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR\x00\x00", "PNG header truncated"),
    (b"\x89PNG\r\n\x1a\n" + _chunk(b"IDAT", bytes(13)), "no IHDR"),
    (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", 4, 4, 16, 0, 0, 0, 0)), "16 bits"),
    (b"\xff\xd8", "truncated before its frame header"),
    (b"\xff\xd8\xff\xe0\x00", "truncated in a marker's length"),
    (b"\xff\xd8\xff\xe0\x00\x10JFIF", "truncated before its frame header"),
    (b"\xff\xd8\xff\xc0\x00\x11\x08\x00", "truncated in its frame header"),
    (b"\xff\xd8\xff\xc0\x00\x11\x0c\x00\x10\x00\x10\x03" + bytes(9), "12 bits"),
    (b"\xff\xd8\xff\xc0\x00\x11\x08\x00\x00\x00\x10\x03" + bytes(9), "height 0"),
    (b"\xff\xd8\xff\xda\x00\x08" + bytes(6), "marker 0xda before the frame header"),
    (b"\xff\xd8\xff\xd9", "marker 0xd9"),
    (b"\xff\xd8\xff\xe0\x00\x01", "length 1"),
    (b"\xff\xd8 not a jpeg", "garbled: 0x20 at byte 2"),
    (b"GIF89a", "neither PNG nor JPEG"),
    (b"BM" + bytes(60), "neither PNG nor JPEG"),
])
def test_truncated_or_garbled_headers_name_the_problem(data, needle, imdecode_calls) -> None:
    with pytest.raises(ImageFormatError, match="does not decode") as err:
        compressed_to_array(compressed(data, "jpeg"))
    assert needle in str(err.value) and imdecode_calls == []


def test_a_decoder_exception_becomes_an_image_format_error(monkeypatch) -> None:
    def boom(buf, flags):
        raise cv2.error("OpenCV(4.14.0) loadsave.cpp:79: error: (-215:Assertion failed) something")

    monkeypatch.setattr(cv2, "imdecode", boom)
    with pytest.raises(ImageFormatError, match="does not decode: .*something"):
        compressed_to_array(compressed(jpeg_claiming(16, 16), "jpeg"))


# -- property-based: whatever the message ----------------------------------------------------
LIMIT = 64 * 64  # max_pixels in the properties: an image over it is never decoded
ENCODINGS = ["rgb8", "bgr8", "mono8", "RGB8", "rgb16", "mono16", "bayer_rggb8", "yuv422", "", "8UC3", "rgba8"]
FORMATS = ["", "jpeg", "png", "rgb8; jpeg compressed bgr8", "mono8; png compressed mono8",
           "rgb8; png compressed rgb8", "bgr8; jpeg compressed bgr8", "theora", "PNG", "rgb8; compressedDepth"]


@st.composite
def raw_images(draw) -> SimpleNamespace:
    """Image messages with any encoding, size and step, and data of the right length or not."""
    encoding = draw(st.one_of(st.sampled_from(ENCODINGS), st.text(max_size=6)))
    dims = st.one_of(st.integers(-3, 80), st.integers(0, 2**32), st.sampled_from([0, 1, 4000, 65535, 2**31]))
    width, height = draw(dims), draw(dims)
    row = max(width, 0) * (1 if "mono" in encoding else 3)
    step = draw(st.one_of(st.just(row), st.integers(-2, 2**33), st.just(row + draw(st.integers(0, 5)))))
    size = step * height if 0 <= step * height <= 20_000 else draw(st.integers(0, 20_000))
    size = draw(st.one_of(st.just(size), st.integers(0, 20_000)))
    data = draw(st.one_of(st.binary(min_size=size, max_size=size), st.just(bytes(size))))
    return SimpleNamespace(encoding=encoding, width=width, height=height, step=step, data=data)


def _encoded(draw) -> bytes:
    h, w = draw(st.integers(1, 40)), draw(st.integers(1, 40))
    img = np.random.default_rng(draw(st.integers(0, 9))).integers(0, 256, (h, w, 3), dtype=np.uint8)
    img = img[..., 0] if draw(st.booleans()) else img
    codec = draw(st.sampled_from(["png", "jpeg"]))
    return bytes(array_to_compressed(SimpleNamespace(format="", data=b""), img, codec).data)


@st.composite
def compressed_images(draw) -> SimpleNamespace:
    """CompressedImage messages: random bytes, valid PNG / JPEG truncated, garbled (bytes
    changed) or with a huge size patched into the header."""
    kind = draw(st.sampled_from(["random", "truncated", "garbled", "huge", "valid"]))
    if kind == "random":
        prefix = draw(st.sampled_from([b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8", b"\xff\xd8\xff"]))
        data = prefix + draw(st.binary(max_size=300))
    else:
        data = _encoded(draw)
        if kind == "truncated":
            data = data[:draw(st.integers(0, len(data) - 1))]
        elif kind == "garbled":
            b = bytearray(data)
            for _ in range(draw(st.integers(1, 8))):
                b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
            data = bytes(b)
        elif kind == "huge":
            w, h = draw(st.integers(1, 65535)), draw(st.integers(1, 65535))
            assume(w * h > LIMIT)
            if data.startswith(b"\x89PNG"):
                data = data[:16] + struct.pack(">II", w, h) + data[24:]
            else:
                i = data.find(b"\xff\xc0")
                data = data[:i + 5] + struct.pack(">HH", h, w) + data[i + 9:]
    return compressed(data, draw(st.sampled_from(FORMATS)))


def _bounded(fn, msg, bound: int):
    """fn(msg) under tracemalloc: (its result or the ImageFormatError, the peak bytes), the peak
    asserted under bound."""
    tracemalloc.start()
    try:
        out = fn(msg)
    except ImageFormatError as exc:
        out = exc
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < bound, peak
    return out


PROPERTY = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(raw_images())
def test_any_raw_image_converts_or_is_an_image_format_error(msg) -> None:
    out = _bounded(lambda m: image_to_array(m, max_pixels=LIMIT), msg, 200_000)
    if isinstance(out, np.ndarray):
        assert out.dtype == np.uint8 and out.shape[:2] == (msg.height, msg.width) and out.size <= 3 * LIMIT
    sil = _bounded(lambda m: silhouette_to_array(m, shape=(24, 32)), msg, 200_000)
    assert isinstance(sil, ImageFormatError) or sil.shape == (24, 32)


@PROPERTY
@given(compressed_images())
def test_any_compressed_image_decodes_or_is_an_image_format_error(msg) -> None:
    bound = 4 * 4 * LIMIT + 10 * len(msg.data) + 100_000  # a decoded image at the limit, the data's copies
    out = _bounded(lambda m: compressed_to_array(m, max_pixels=LIMIT), msg, bound)
    if isinstance(out, np.ndarray):
        assert out.dtype == np.uint8 and out.ndim in (2, 3) and out.shape[0] * out.shape[1] <= LIMIT
        assert out.ndim == 2 or out.shape[2] == 3
        assert compressed_size(msg.data)[1:] == (out.shape[1], out.shape[0])
    sil = _bounded(lambda m: silhouette_to_array(m, shape=(24, 32)), msg, bound)
    assert isinstance(sil, ImageFormatError) or (sil.shape == (24, 32) and sil.dtype == np.uint8)


def test_the_default_limit_is_a_sane_maximum() -> None:
    assert image_conversions.DEFAULT_MAX_PIXELS == 4096 * 4096
    with pytest.raises(ImageSizeError, match="over the limit"):
        image_to_array(Untouchable("rgb8", 4097, 4096))
