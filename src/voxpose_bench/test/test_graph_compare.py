"""bench graph's breakdown from traces and CPU samples, and bench compare's flags, on rows made
here with known numbers."""

import json

import numpy as np
import pytest

from voxpose_bench.compare import MARGINS, compare, compare_files, figures, slower
from voxpose_bench.graph_breakdown import (
    format_breakdown,
    node_breakdown,
    published_sets,
    stage_latency,
    window_cpu,
)
from voxpose_common.breakdown import Breakdown

MS = 1e-3


def traced_graph(n: int = 40, tracker_ms: float = 8.0) -> dict:
    """The traces of n frame sets through player, 2 segmentation nodes, carving and tracker with
    known times (s): image publications 0 and 1 ms after the set's start, segmentation 2-6 and
    3-7 ms, carving 8-9, tracker 10-(10 + tracker_ms)."""
    traces: dict[str, dict[int, tuple[float, float]]] = {"bag_player": {}, "segmentation_cam0": {},
                                                         "segmentation_cam1": {}, "carving": {}, "tracker": {}}
    for k in range(n):
        t, st = 100.0 + k / 30.0, 1_700_000_000_000_000_000 + k * 33_333_333
        traces["bag_player"][st] = (t, t + 1 * MS)
        traces["segmentation_cam0"][st] = (t + 2 * MS, t + 6 * MS)
        traces["segmentation_cam1"][st] = (t + 3 * MS, t + 7 * MS)
        traces["carving"][st] = (t + 8 * MS, t + 9 * MS)
        traces["tracker"][st] = (t + 10 * MS, t + (10 + tracker_ms) * MS)
    return traces


def test_the_way_of_a_frame_set_is_each_stage_and_each_wait() -> None:
    traces = traced_graph()
    images = published_sets(traces)
    assert all(v == [traces["bag_player"][st][1]] for st, v in images.items())  # the set's last image
    poses = {st: [traces["tracker"][st][1] + 0.5 * MS] for st in images}
    way = stage_latency(traces, images, poses, skip=5)
    expect = {"wait before segmentation": 2, "segmentation": 5, "wait before carving": 1, "carving": 1,
              "wait before tracker": 1, "tracker": 8, "to the benchmark": 0.5}
    assert set(way) == set(expect)
    for k, ms in expect.items():
        assert way[k] == pytest.approx([ms, ms], abs=1e-6), k


def test_a_set_without_a_pose_or_a_stage_is_left_out_of_the_way() -> None:
    traces = traced_graph(10)
    images = published_sets(traces)
    stamps = sorted(images)
    del traces["carving"][stamps[3]]
    poses = {st: [traces["tracker"][st][1]] for st in stamps if st != stamps[4]}
    way = stage_latency(traces, images, poses)
    assert way["tracker"] == pytest.approx([8.0, 8.0])
    assert len(stamps) == 10  # (8 sets counted: a missing carving and a missing pose left out)


def test_cpu_per_set_is_the_window_of_the_samples_divided_by_the_sets(tmp_path) -> None:
    traces = traced_graph(30)
    images = published_sets(traces)
    t0 = min(v[0] for v in images.values())
    t1 = max(v[0] for v in images.values()) + 0.5
    samples = [(t, {"/tracker": 2.0 + 0.3 * (t - t0), "/carving": 1.0}) for t in np.arange(t0 - 1, t1 + 1, 0.2)]
    assert window_cpu(samples, t0, t1)["/carving"] == pytest.approx(0.0)
    bd = Breakdown("tracker")
    bd.add("core", 0.03)
    (tmp_path / "tracker.log").write_text(bd.line() + "\n")
    out = node_breakdown(tmp_path, samples, images, len(images))
    # 0.3 CPU s per s of a window of (t1 - t0) s, over 30 sets
    assert out["cpu_ms_per_set"]["/tracker"] == pytest.approx(1000 * 0.3 * (t1 - t0) / 30, rel=0.05)
    assert out["cpu_share"]["/tracker"] == pytest.approx(0.15, rel=0.05)  # 0.3 of a core = 15 % of two
    assert out["breakdown"]["tracker"]["sections"]["core"][0] == 1
    assert "| 1 | /tracker |" in format_breakdown([{"frame_sets_sent": 30, **out, "stage_latency": {}}])


def row(latency: float = 20.0, p95: float = 40.0, tracker_wall_ms: float = 10.0, missing: int = 0) -> dict:
    """A bench graph row; tracker_wall_ms: the p10 of the tracker's callback."""
    callbacks = {"voxels": [200, 300 * tracker_wall_ms, 150 * tracker_wall_ms, tracker_wall_ms, 1.4 * tracker_wall_ms],
                 "report timer": [1, 0.1, 0.1, 0.1, 0.1]}  # (too few calls for a p10: never compared)
    return {"input_hz": 30.0, "input": "bag player", "background": "saved", "frame_sets_sent": 200,
            "latency_ms_median": latency, "steady_latency_ms_p95": p95, "no_pose": list(range(missing)),
            "breakdown": {"tracker": {"callbacks": callbacks}}, "cpu_ms_per_set": {"/tracker": 9.0}}


def beyond(kind: str, old: float, by: float) -> float:
    """A value `by` beyond old's margin of that kind (negative: within it)."""
    absolute, relative = MARGINS[kind]
    return old + max(absolute, relative * old) + by


def test_compare_flags_only_what_got_slower_than_its_margin() -> None:
    old = [row()]
    assert compare(old, [row()])[1] == []
    assert compare(old, [row(latency=19.0, tracker_wall_ms=9.0)])[1] == []  # faster is never flagged
    flagged = compare(old, [row(tracker_wall_ms=15.0)])[1]  # a 5 ms sleep in the tracker's callback
    assert len(flagged) == 1 and "tracker voxels callback p10" in flagged[0]
    assert not any("report timer" in k for _, k in figures(row()))
    flagged = compare(old, [row(latency=beyond("latency median, ms", 20.0, 0.5), tracker_wall_ms=15.0)])[1]
    assert len(flagged) == 2 and any("latency median" in f for f in flagged)
    assert compare(old, [row(missing=6)])[1] != [] and compare(old, [row(missing=4)])[1] == []
    within = beyond("latency median, ms", 20.0, -0.5)
    assert compare(old, [row(latency=within)])[1] == []
    assert compare(old, [row(latency=within)], margin_ms=1.0, margin_pct=0.0)[1] != []


def test_slower_uses_the_larger_of_the_absolute_and_the_relative_margin() -> None:
    absolute, relative = MARGINS["latency median, ms"]
    old = 100.0
    assert not slower("latency median, ms", old, old + max(absolute, relative * old) - 0.1)
    assert slower("latency median, ms", old, old + max(absolute, relative * old) + 0.1)
    assert slower("latency median, ms", 20.0, float("nan"))  # no poses at all now
    assert not slower("latency median, ms", float("nan"), 20.0)


def test_compare_files_reads_the_json_and_refuses_other_files(tmp_path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"rows": [row()]}))
    b.write_text(json.dumps({"rows": [row(p95=400.0)]}))
    table, flagged = compare_files(a, b)
    assert flagged and "**slower**" in table and "Slower than the margins" in table
    assert set(figures(row())) >= {("latency median, ms", "latency median")}
    (tmp_path / "c.json").write_text("[]")
    with pytest.raises(SystemExit, match="cannot read"):
        compare_files(a, tmp_path / "c.json")
