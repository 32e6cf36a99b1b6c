"""A frame against the rig's size: the codec's padding (1080 coded as 1088) is padded or cropped
on the right and at the bottom, keeping every pixel's coordinates; any other size is refused."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_capture.frame_size import SizeMismatch, fit_note, fit_to_rig, padding_only


@pytest.mark.parametrize(("a", "b", "ok"), [(1080, 1088, True), (1088, 1080, True), (1920, 1920, True),
                                            (1076, 1080, True), (1081, 1088, True), (1072, 1088, False),
                                            (1080, 1096, False), (480, 488, False), (472, 480, True),
                                            (1920, 1088, False)])
def test_only_a_rounding_up_to_a_codec_block_is_padding(a: int, b: int, ok: bool) -> None:
    assert padding_only(a, b) is ok


def test_a_narrower_video_is_padded_on_the_right_and_pixels_keep_their_place() -> None:
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (1920, 1080, 3), dtype=np.uint8)
    note = fit_note("cam_01", (1080, 1920), (1088, 1920))
    assert note == ("cam_01: the video is 1080x1920, the rig says 1088x1920: taken as the codec's padding, "
                    "padded with 8 black columns on the right (pixel coordinates unchanged)")
    out = fit_to_rig(img, 1088, 1920)
    assert out.shape == (1920, 1088, 3) and np.array_equal(out[:, :1080], img) and not out[:, 1080:].any()


def test_a_larger_video_is_cropped_and_a_same_size_one_left_alone() -> None:
    img = np.arange(1088 * 8, dtype=np.uint16).reshape(8, 1088).astype(np.uint8)
    assert "cropped by 8 columns on the right" in fit_note("c", (1088, 8), (1080, 8))
    out = fit_to_rig(img, 1080, 8)
    assert out.shape == (8, 1080) and np.array_equal(out, img[:, :1080]) and out.flags["C_CONTIGUOUS"]
    assert fit_note("c", (640, 480), (640, 480)) is None
    assert "padded with 8 black rows at the bottom" in fit_note("c", (640, 472), (640, 480))


@pytest.mark.parametrize(("video", "rig"), [((1920, 1080), (1088, 1920)), ((640, 480), (1088, 1920)),
                                            ((1080, 1900), (1088, 1920))])
def test_any_other_size_is_a_mismatch(video: tuple[int, int], rig: tuple[int, int]) -> None:
    with pytest.raises(SizeMismatch, match=rf"cam: the video is {video[0]}x{video[1]}, the rig says {rig[0]}x{rig[1]}$"):
        fit_note("cam", video, rig)
