"""The tracker's views buffer: exactly the silhouettes a grid says it was carved from."""

from __future__ import annotations

import numpy as np

from voxpose_tracker.views import ViewsBuffer


class _Cam:
    def __init__(self, width: int = 8, height: int = 6) -> None:
        self.width, self.height = width, height


def _buffer(keep: int = 30) -> ViewsBuffer:
    return ViewsBuffer({"cam0": _Cam(), "cam1": _Cam(), "cam2": _Cam()}, keep=keep)


def _sil(value: int) -> np.ndarray:
    return np.full((6, 8), value, np.uint8)


def test_the_silhouettes_of_the_stamps_the_grid_names() -> None:
    b = _buffer()
    ms = 1_000_000
    for k in range(5):  # 30 Hz; cam1 3 ms behind cam0, cam2 16 ms
        b.add("cam0", 1000 * ms + k * 33 * ms, _sil(k))
        b.add("cam1", 997 * ms + k * 33 * ms, _sil(10 + k))
        b.add("cam2", 984 * ms + k * 33 * ms, _sil(20 + k))
    # a grid carved from cam1's frame 2 and cam0's frame 2, in that order: the rig's order comes back
    got = b.silhouettes(["cam1", "cam0"], [997 * ms + 66 * ms, 1000 * ms + 66 * ms])
    assert list(got) == ["cam0", "cam1"] and got["cam0"][0, 0] == 2 and got["cam1"][0, 0] == 12
    # a stamp one nanosecond off is another silhouette: none is taken for it
    assert b.silhouettes(["cam2"], [984 * ms + 66 * ms + 1]) == {}
    assert b.missing(["cam0", "cam2"], [1000 * ms + 66 * ms, 984 * ms + 66 * ms + 1]) == ["cam2"]
    assert b.missing(["cam0", "cam9"], [1000 * ms, 0]) == []  # a camera not in the rig is not waited for
    views = b.views_for(["cam0", "cam1", "cam2"], [1000 * ms + 66 * ms, 997 * ms + 66 * ms, 984 * ms + 66 * ms])
    assert views is not None and len(views.models) == 3 and [s[0, 0] for s in views.silhouettes] == [2, 12, 22]
    assert b.views_for(["cam0", "cam1"], [1000 * ms, 1], min_cameras=2) is None  # only one of the two held


def test_a_silhouette_of_the_wrong_size_or_camera_is_refused_with_a_reason() -> None:
    b = _buffer()
    assert "8x6" in (b.add("cam0", 1, np.zeros((5, 8), np.uint8)) or "")
    assert "not in the rig" in (b.add("cam9", 1, _sil(0)) or "")
    assert b.add("cam0", 1, _sil(0)) is None
    assert b.silhouettes(["cam0"], [1]).keys() == {"cam0"}


def test_only_the_last_few_are_kept() -> None:
    b = _buffer(keep=3)
    for k in range(10):
        b.add("cam0", k, _sil(k))
    assert [s for s, _ in b.recent["cam0"]] == [7, 8, 9]
    assert b.silhouettes(["cam0"], [2]) == {}


class _Msg:
    def __init__(self, names, u, v, conf) -> None:
        self.names, self.u, self.v, self.confidence = names, u, v, conf


def test_keypoints_of_the_grids_images_come_with_its_views() -> None:
    from voxpose_tracker.views import keypoints_from_msg

    b = _buffer()
    for cam in ("cam0", "cam1"):
        b.add(cam, 5, _sil(1))
    kp = keypoints_from_msg(_Msg(["left_wrist", "right_wrist"], [10.0, 20.0], [30.0, 40.0], [0.9, 1.2]))
    np.testing.assert_allclose(kp.uv, [[10, 30], [20, 40]])
    np.testing.assert_allclose(kp.confidence, [0.9, 1.0])  # clipped to [0, 1]
    assert b.add_keypoints("cam1", 5, kp) is None
    assert b.add_keypoints("cam1", 6, kp) is None  # another image's: not this grid's
    # cam1 sends keypoints: the grid is complete only with cam1's keypoints of stamp 5
    assert b.missing(["cam0", "cam1"], [5, 5], {"cam1"}) == []
    assert b.missing(["cam0", "cam1"], [5, 6], {"cam0", "cam1"}) == ["cam0", "cam1"]  # cam1's silhouette 6 is not here
    assert b.missing(["cam0", "cam1"], [5, 5], {"cam0"}) == ["cam0"]  # cam0's keypoints are awaited
    views = b.views_for(["cam0", "cam1"], [5, 5])
    assert views is not None and views.keypoints is not None
    assert views.keypoints[0] is None and views.keypoints[1] is kp
    assert b.views_for(["cam0"], [5], min_cameras=1).keypoints is None  # type: ignore[union-attr]
    empty = keypoints_from_msg(_Msg([], [], [], []))
    assert empty.uv.shape == (0, 2)
    for bad in (_Msg(["a"], [1.0, 2.0], [1.0], [1.0]), _Msg(["a"], [float("nan")], [1.0], [1.0])):
        try:
            keypoints_from_msg(bad)
        except ValueError:
            continue
        raise AssertionError("a malformed keypoints message was accepted")
    assert "not in the rig" in (b.add_keypoints("cam9", 1, kp) or "")
