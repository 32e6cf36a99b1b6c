"""Pieces of `voxpose bench generalization`: ablation overrides, the no-tracker yardstick, runs of
lost frames, distributions, and one short sequence end to end (same seed, same numbers)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from voxpose_bench.generalization import (
    distribution,
    longest_run,
    make_bench_tracker,
    parse_overrides,
    sequence_frames,
    standing_skeleton,
    track_sequence,
)
from voxpose_tracker import default_params, with_overrides


def test_overrides_reach_the_right_parameter_class() -> None:
    params = default_params("fit")
    over = parse_overrides("check_every=0+headings=4+inside_tol=0.7", params)
    assert over == {"check_every": 0, "headings": 4, "inside_tol": 0.7}
    p = with_overrides(params, over)
    assert p["fit_tracker"].headings == 4 and p["fit_tracker"].check_every == 0 and p["fit"].inside_tol == 0.7
    assert params["fit_tracker"].headings == 8  # the defaults are not changed
    assert parse_overrides("", params) == {}
    tracker = make_bench_tracker("fit+headings=4")
    assert tracker.p.headings == 4  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="no parameter"):
        parse_overrides("nope=1", params)
    with pytest.raises(ValueError, match="unknown method"):
        make_bench_tracker("voxpose")


def test_standing_yardstick_stands_in_the_hull() -> None:
    rng = np.random.default_rng(1)
    # a box 0.5 m wide along y, 0.25 m deep, 1.7 m tall, standing at (0.3, -0.2)
    pts = np.stack([rng.uniform(0.175, 0.425, 2000), rng.uniform(-0.45, 0.05, 2000), rng.uniform(0.0, 1.7, 2000)], 1)
    j = standing_skeleton(pts, 0.05)
    assert abs(j["head"][2] - (1.7 - 0.065 * 1.7)) < 0.06
    assert min(j["ankle_left"][2], j["ankle_right"][2]) < 0.1
    lat = j["shoulder_left"] - j["shoulder_right"]
    assert abs(lat[1]) > 0.95 * np.linalg.norm(lat)  # the shoulders along the widest axis (y)
    mid = 0.5 * (j["hip_left"] + j["hip_right"])
    assert np.linalg.norm(mid[:2] - [0.3, -0.2]) < 0.05


def test_runs_and_distribution() -> None:
    assert longest_run([True, False, True, True, True, False, True]) == 3
    assert longest_run([]) == 0
    med, p90, worst = distribution([float(x) for x in range(1, 11)] + [float("nan")])
    assert worst == np.inf and med == 6.0 and p90 == 10.0  # a NaN sequence counts as the worst


@pytest.mark.slow
def test_short_sequence_is_reproducible() -> None:
    from voxpose_sim.variation import suite

    spec = dataclasses.replace(suite("check", 30)[3], duration_s=1.0)
    a = track_sequence(sequence_frames(spec, "truth")[1], "standing")
    b = track_sequence(sequence_frames(spec, "truth")[1], "standing")
    assert a["frames"] > 5
    assert a["mpjpe_swap_tolerant_mm"] == b["mpjpe_swap_tolerant_mm"]
    assert a["mpjpe_mm"] >= a["mpjpe_swap_tolerant_mm"]


def test_every_part_has_its_own_colour() -> None:
    """Figures and RViz markers colour parts by id: the multilevel regions too (issue 15, item 7)."""
    from voxpose_common.body import PART_NAMES
    from voxpose_eval.figures import PART_COLOURS

    assert len(PART_COLOURS) >= len(PART_NAMES)
    assert len({tuple(c) for c in PART_COLOURS[: len(PART_NAMES)]}) == len(PART_NAMES)


def test_jpeg_kind_round_trips_frames_as_a_camera_stream_would() -> None:
    """The "jpeg" silhouettes see each frame encoded and decoded at q90: close to the frame (lossy,
    a few grey levels), in the same channel order (a red patch stays red), never the frame itself."""
    from voxpose_bench.generalization import JPEG_QUALITY
    from voxpose_bench.segmentation import codec_round_trip

    rng = np.random.default_rng(3)
    img = np.clip(rng.normal(120, 2.0, (240, 320, 3)), 0, 255).astype(np.uint8)
    img[60:180, 100:200] = (200, 40, 40)
    out = codec_round_trip("jpeg", JPEG_QUALITY)(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    diff = np.abs(out.astype(int) - img.astype(int))
    assert 0.1 < diff.mean() < 4.0, diff.mean()
    assert np.abs(out[100:140, 130:170].mean(axis=(0, 1)) - (200, 40, 40)).max() < 6


@pytest.mark.slow
def test_the_default_method_gets_each_cameras_person_keypoints() -> None:
    """Method `default` is the fit with each camera's person-model keypoints of its rendered images
    (the same as a person model run on those images here), `fit` the same frames without them; the
    keypoints land on the true joints' projections."""
    from voxpose_bench.generalization import uses_keypoints, uses_views
    from voxpose_bench.tracker import frame_views
    from voxpose_sim.variation import suite

    spec = dataclasses.replace(suite("check", 30)[3], duration_s=0.6)
    _, frames = sequence_frames(spec, "computed", keypoints=True)
    _, plain = sequence_frames(spec, "computed")
    assert all(f["keypoints"] is not None and len(f["keypoints"]) == len(f["cameras"]) for f in frames)
    assert all(p["keypoints"] is None for p in plain)
    for f, p in zip(frames, plain, strict=True):  # keypoints change nothing else
        assert np.array_equal(f["grid"].occupancy, p["grid"].occupancy)
    assert uses_keypoints("default") and uses_views("default") and not uses_keypoints("fit")
    f = next(f for f in frames if f["person"])
    assert frame_views(f, True).keypoints is f["keypoints"] and frame_views(f).keypoints is None
    errors = []
    for cam, kp in zip(f["cameras"], f["keypoints"], strict=True):
        names = {n: i for i, n in enumerate(kp.names)}
        for joint, landmark in (("wrist_left", "left_wrist"), ("knee_right", "right_knee")):
            if landmark in names and kp.confidence[names[landmark]] > 0.5:
                uv, _ = cam.project(f["joints"][joint][None])
                errors.append(np.linalg.norm(uv[0] - kp.uv[names[landmark]]))
    assert errors and np.median(errors) < 15.0, errors  # pixels
