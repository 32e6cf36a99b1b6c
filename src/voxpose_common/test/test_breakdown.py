"""Breakdown: sections and callbacks add up to what was timed, the trace keeps the newest frames
in order, and the log line parses back to the same numbers."""

import time

import numpy as np
import pytest

from voxpose_common.breakdown import TRACE_ENV, Breakdown, load_trace, parse_line


def busy(seconds: float) -> None:
    """Spin for this much of the thread's CPU time (on a loaded machine, more wall time)."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_sections_and_callbacks_count_wall_and_cpu_time() -> None:
    bd = Breakdown("tracker")
    wrapped = bd.callback("voxels", lambda x: busy(0.004) or x * 2)
    for i in range(5):
        assert wrapped(i) == 2 * i  # the callback's result is passed on
    with bd.section("core"):
        busy(0.003)
    with bd.section("publish x"):
        time.sleep(0.003)  # wall time, hardly any CPU
    count, wall, cpu = bd.callbacks["voxels"]
    assert count == 5 and 0.02 <= cpu <= wall + 0.005 and wall < 2.0  # (loaded: wall beyond CPU)
    _, _, _, p10, p50 = bd.summary()["callbacks"]["voxels"]  # one call's wall time, ms
    assert 4.0 <= p10 <= p50 < 400.0
    _, wall_c, cpu_c = bd.sections["core"]
    assert 0.003 <= cpu_c <= wall_c + 0.001 and wall_c < 0.5
    _, wall_p, cpu_p = bd.sections["publish x"]
    assert wall_p >= 0.003 and cpu_p < 0.5 * wall_p  # a sleep is wall time, not CPU
    bd.add("read", 0.01)
    assert bd.sections["read"] == [1, 0.01, 0.01]


def test_a_callback_that_raises_is_counted_and_the_exception_passes() -> None:
    bd = Breakdown("n")

    def bad() -> None:
        raise ValueError("x")

    wrapped = bd.callback("bad", bad)
    with pytest.raises(ValueError):
        wrapped()
    assert bd.callbacks["bad"][0] == 1


def test_the_trace_keeps_the_newest_frames_oldest_first() -> None:
    bd = Breakdown("n", capacity=4)
    stamps = [1_700_000_000_000_000_000 + k * 33_333_333 for k in range(10)]  # beyond float64's precision
    for k, st in enumerate(stamps):
        bd.frame(st, float(k), float(k) + 0.5)
    got, times = bd.trace
    assert got.tolist() == stamps[-4:]  # exact int64 stamps
    assert times[:, 0].tolist() == [6.0, 7.0, 8.0, 9.0] and times[:, 1].tolist() == [6.5, 7.5, 8.5, 9.5]


def test_saved_trace_loads_back_by_stamp(tmp_path, monkeypatch) -> None:
    bd = Breakdown("segmentation cam0")
    bd.frame(5, 1.0, 2.0)
    bd.frame(7, 3.0, 4.0)
    monkeypatch.delenv(TRACE_ENV, raising=False)
    assert bd.save_trace() is None  # not asked for
    monkeypatch.setenv(TRACE_ENV, str(tmp_path / "trace"))
    path = bd.save_trace()
    assert path is not None and path.name == "segmentation_cam0.npz"
    assert load_trace(path) == {5: (1.0, 2.0), 7: (3.0, 4.0)}


def test_a_stamp_traced_twice_spans_its_first_start_to_its_last_end(tmp_path) -> None:
    bd = Breakdown("bag_player")
    for t in (1.0, 1.2, 1.1):  # four cameras' images of one frame set, published one after the other
        bd.frame(9, t, t)
    path = bd.save_trace(str(tmp_path))
    assert path is not None and load_trace(path) == {9: (1.0, 1.2)}


def test_the_log_line_parses_back() -> None:
    bd = Breakdown("segmentation cam1")
    bd.add("core", 0.002, 0.0015)
    bd.frame(1, 0.0, 0.1)
    text = "[INFO] [1.0] [x]: something\n" + bd.line() + "\n[carving] timing: 3 frames\n"
    parsed = parse_line(text)
    assert list(parsed) == ["segmentation cam1"]
    assert parsed["segmentation cam1"]["frames"] == 1
    assert parsed["segmentation cam1"]["sections"]["core"] == pytest.approx([1, 2.0, 1.5])
    assert parse_line("[x] breakdown: {not json") == {}
    assert np.isfinite(parsed["segmentation cam1"]["sections"]["core"][1])
