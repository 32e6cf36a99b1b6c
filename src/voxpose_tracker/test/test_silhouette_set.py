"""The tracker's silhouette buffer: the set a grid was carved from, by stamp."""

from __future__ import annotations

import numpy as np

from voxpose_tracker.silhouette_set import SilhouetteBuffer


class _Cam:
    def __init__(self, width: int = 8, height: int = 6) -> None:
        self.width, self.height = width, height


def _buffer(keep: int = 30) -> SilhouetteBuffer:
    return SilhouetteBuffer({"cam0": _Cam(), "cam1": _Cam(), "cam2": _Cam()}, keep=keep)


def _sil(value: int) -> np.ndarray:
    return np.full((6, 8), value, np.uint8)


def test_the_nearest_silhouette_within_the_slop_of_each_camera() -> None:
    b = _buffer()
    ms = 1_000_000
    for k in range(5):  # 30 Hz; cam1 3 ms behind cam0, cam2 16 ms (half a period: in no set)
        b.add("cam0", 1000 * ms + k * 33 * ms, _sil(k))
        b.add("cam1", 997 * ms + k * 33 * ms, _sil(10 + k))
        b.add("cam2", 984 * ms + k * 33 * ms, _sil(20 + k))
    got = b.matching(1000 * ms + 2 * 33 * ms, 5 * ms)
    assert sorted(got) == ["cam0", "cam1"]
    assert got["cam0"][0, 0] == 2 and got["cam1"][0, 0] == 12
    assert sorted(b.matching(1000 * ms + 2 * 33 * ms, 20 * ms)) == ["cam0", "cam1", "cam2"]
    cams = b.cameras_for(1000 * ms + 2 * 33 * ms, 5 * ms)
    assert cams is not None and len(cams.models) == 2 and cams.silhouettes[1][0, 0] == 12
    assert b.cameras_for(1000 * ms + 2 * 33 * ms, 5 * ms, min_cameras=3) is None
    assert b.matching(5000 * ms, 20 * ms) == {}


def test_a_silhouette_of_the_wrong_size_or_camera_is_refused_with_a_reason() -> None:
    b = _buffer()
    assert "8x6" in (b.add("cam0", 1, np.zeros((5, 8), np.uint8)) or "")
    assert "not in the rig" in (b.add("cam9", 1, _sil(0)) or "")
    assert b.add("cam0", 1, _sil(0)) is None
    assert b.matching(1, 0).keys() == {"cam0"}


def test_only_the_last_few_are_kept() -> None:
    b = _buffer(keep=3)
    for k in range(10):
        b.add("cam0", k, _sil(k))
    assert [s for s, _ in b.recent["cam0"]] == [7, 8, 9]
    assert b.matching(2, 1) == {}
