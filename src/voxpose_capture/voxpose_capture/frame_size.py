"""A video frame against the rig camera's size: the same, or different only by the codec's padding.

A video codec codes whole blocks (H.264: 16x16 macroblocks; VP9: 8x8 at least): a 1080-wide
frame is coded 1088 wide, and a calibration tool that read the coded size says 1088 while a
decoder gives 1080 (or the other way round). The padding is on the right and at the bottom, so
padding the smaller frame there (black: no picture) or cropping the larger one keeps every pixel's
coordinates, and with them the calibration's meaning. Any other difference is a real mismatch.
"""

from __future__ import annotations

import numpy as np

CODEC_BLOCKS = (8, 16)  # the block sizes a codec pads a dimension to a multiple of, px


class SizeMismatch(ValueError):
    """A frame whose size is not the rig's, by more than a codec's padding."""


def _rounded_up(n: int, block: int) -> int:
    return -(-n // block) * block


def padding_only(a: int, b: int) -> bool:
    """Sizes a and b (px, one dimension) are equal, or the larger is the smaller rounded up to a
    codec block."""
    lo, hi = min(a, b), max(a, b)
    return lo == hi or any(hi == _rounded_up(lo, block) for block in CODEC_BLOCKS)


def fit_note(camera: str, frame_wh: tuple[int, int], rig_wh: tuple[int, int]) -> str | None:
    """None when the frame is the rig's size; a one-line note saying how it is made so when it
    differs only by the codec's padding; SizeMismatch otherwise."""
    (w, h), (rw, rh) = frame_wh, rig_wh
    if (w, h) == (rw, rh):
        return None
    if not (padding_only(w, rw) and padding_only(h, rh)):
        raise SizeMismatch(f"{camera}: the video is {w}x{h}, the rig says {rw}x{rh}")
    what = []
    for n, side, unit in ((rw - w, "on the right", "columns"), (rh - h, "at the bottom", "rows")):
        if n > 0:
            what.append(f"padded with {n} black {unit} {side}")
        elif n < 0:
            what.append(f"cropped by {-n} {unit} {side}")
    return (f"{camera}: the video is {w}x{h}, the rig says {rw}x{rh}: taken as the codec's padding, "
            f"{' and '.join(what)} (pixel coordinates unchanged)")


def fit_to_rig(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """The frame (H, W[, C]) at width x height: cropped, or padded with zeros, on the right and at
    the bottom (check the sizes with fit_note first)."""
    out = img[:height, :width]
    h, w = out.shape[:2]
    if (w, h) == (width, height):
        return np.ascontiguousarray(out)
    pad = [(0, height - h), (0, width - w)] + [(0, 0)] * (img.ndim - 2)
    return np.pad(out, pad)
