"""Every committed recording through the real multi-process DDS graph (segmentation per camera,
carving, tracker, recorder), lossless, each test in its own ROS_DOMAIN_ID: one body pose per
frame set, and the tracker's accuracy thresholds (contract section 5) against ground truth."""

from __future__ import annotations

import pytest

from graph_helpers import ROOT, next_domain_id
from voxpose_eval.evaluate import evaluate
from voxpose_sim.recordings import COMMITTED
from voxpose_tools.process import run_process

PAPER = ROOT / "ros2_ws" / "config" / "paper.yaml"  # the paper's pipeline: Horprasert + ekf
# measured through the graph (docs/benchmarks.md), swap-tolerant MPJPE mm / PCP % / head located %.
# The defaults (segmentation auto: the background model's silhouettes and the person model's
# keypoints; the fit): slow 29, arms 34, turn 28, walk 44, hard 30 mm, strict the same, PCP 100 %,
# head 100 %. The paper's pipeline: slow 32 / 100 / 100, arms 34 / 100 / 100, turn 34 / 100 / 100,
# walk 140 / 80 / 98, hard 66 / 97 / 100. The lossless graph is deterministic here; the thresholds
# leave room for another machine's arithmetic
THRESHOLDS = {  # (config, recording): (swap-tolerant MPJPE below, mm; swap-tolerant PCP at least, %; head located at least, %)
    ("default", "slow"): (40.0, 95.0, 100.0),
    ("default", "arms"): (40.0, 95.0, 100.0),
    ("default", "turn"): (40.0, 95.0, 100.0),
    ("default", "walk"): (55.0, 90.0, 100.0),
    ("default", "hard"): (40.0, 95.0, 100.0),
    ("paper", "slow"): (40.0, 95.0, 100.0),
    ("paper", "arms"): (40.0, 95.0, 100.0),
    ("paper", "turn"): (40.0, 95.0, 100.0),
    ("paper", "walk"): (170.0, 72.0, 90.0),
    ("paper", "hard"): (80.0, 92.0, 100.0),
}

def assert_recorded_tf_is_the_poses(out, rig_path) -> None:
    """The recording's /tf_static holds the rig's cameras once, and its /tf one TFMessage per pose
    that is tracking or initializing, stamped as the pose, with its joints (to 1e-6 m)."""
    import numpy as np

    from voxpose_common.bag_io import open_reader, read_topics
    from voxpose_common.rig import load_rig
    from voxpose_common.stamps import stamp_to_ns
    from voxpose_common.tf_frames import camera_frames, frame_of, joint_frame

    tf: dict[str, list] = {"/tf": [], "/tf_static": []}
    with open_reader(out) as r:
        conns = [c for c in r.connections if c.topic in tf]
        for c, _, raw in r.messages(connections=conns):
            tf[c.topic].append(r.deserialize(raw, c.msgtype))
    (static,) = tf["/tf_static"]
    want = {f.child: f for f in camera_frames(load_rig(rig_path))}
    for f in map(frame_of, static.transforms):
        np.testing.assert_allclose(f.translation, want[f.child].translation, atol=1e-9)
    assert len(static.transforms) == len(want)
    poses = read_topics(out, lambda t: t == "/voxpose/body_pose")["/voxpose/body_pose"]
    framed = {t: p for t, p in poses.items() if p.tracking_state in (1, 2)}
    by_stamp = {stamp_to_ns(m.transforms[0].header.stamp): {f.child: f for f in map(frame_of, m.transforms)}
                for m in tf["/tf"]}
    assert set(by_stamp) == set(framed) and framed
    for t, pose in framed.items():
        for name, p in zip(pose.joint_names, pose.joint_positions, strict=True):
            np.testing.assert_allclose(by_stamp[t][joint_frame("body/", name)].translation, (p.x, p.y, p.z), atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("config", ["default", "paper"])
@pytest.mark.parametrize("name", sorted(COMMITTED))
def test_recording_through_the_graph(name, config, tmp_path) -> None:
    """The defaults (no parameters file) and the paper's pipeline (paper.yaml) on each recording."""
    from voxpose_bench.tracker import carved_frames, default_pipeline_stats, tracking_stats
    from voxpose_tracker import make_tracker

    bag = ROOT / "bags" / name
    spec = COMMITTED[name]
    params = PAPER if config == "paper" else None
    counts = run_process(bag, bag / "rig.yaml", tmp_path / "out", params=params, rate=2.0,
                         domain_id=next_domain_id(), quiet=True)
    # segmentation learns from the empty frames, then one output per frame set on every stage
    for stage in [f"/cam{k}/silhouette" for k in range(4)] + ["/voxpose/voxels", "/voxpose/labelled_voxels"]:
        assert counts[stage] == spec.frames, stage
    assert counts["/voxpose/body_pose"] == spec.frames
    keypoints = config == "default"
    for k in range(4):  # the person model's keypoints of every image segmented (not the empty room's)
        assert counts.get(f"/cam{k}/keypoints", 0) == (spec.frames if keypoints else 0)
    assert_recorded_tf_is_the_poses(tmp_path / "out", bag / "rig.yaml")
    r = evaluate(tmp_path / "out", bag)
    assert r["frames"] == spec.frames and r["states"].get("missing", 0) == 0
    mpjpe, pcp, head = THRESHOLDS[config, name]
    assert r["lost_frames"] == 0 and r["head_located_percent"] >= head
    assert r["mpjpe_swap_tolerant_mm"] < mpjpe
    assert r["pcp_swap_tolerant_mean_percent"] >= pcp
    assert r["mpjpe_mm"] >= r["mpjpe_swap_tolerant_mm"]
    if keypoints:  # the keypoints tell left from right
        assert r["mpjpe_mm"] < r["mpjpe_swap_tolerant_mm"] + 10.0
    # the same stages called directly, without DDS, give the same poses: the graph loses, reorders
    # or corrupts nothing, and `voxpose bench tracker`'s computed-silhouette figures are the graph's
    offline = (default_pipeline_stats(bag) if keypoints
               else tracking_stats(carved_frames(bag, silhouettes="computed"), make_tracker("ekf")))
    assert abs(offline["mpjpe_mm"] - r["mpjpe_mm"]) < 0.5, (offline["mpjpe_mm"], r["mpjpe_mm"])


@pytest.mark.slow
def test_fit_method_through_the_graph(tmp_path) -> None:
    """The fit (issue 14) in the real graph without keypoints (segmentation horprasert: no camera
    sends any), fitting the hull and the silhouettes: one pose per frame set, never lost, the node
    saying once that no camera sends keypoints, and the same poses as the FitTracker called on the
    same stages' grids and silhouettes without DDS."""
    bag = ROOT / "bags" / "slow"
    params = tmp_path / "params.yaml"
    params.write_text("/**/segmentation:\n  ros__parameters:\n    method: horprasert\n"
                      "/tracker:\n  ros__parameters:\n    method: fit\n")
    counts = run_process(bag, bag / "rig.yaml", tmp_path / "out", params=params, rate=2.0,
                         domain_id=next_domain_id(), quiet=True, log_dir=tmp_path / "logs")
    assert counts["/voxpose/body_pose"] == COMMITTED["slow"].frames
    log = (tmp_path / "logs" / "tracker.log").read_text()
    assert log.count("no camera sends keypoints") == 1, log
    r = evaluate(tmp_path / "out", bag)
    # measured: 44 mm swap-tolerant and strict, head located 100 % (the hull alone: 143 / 341 mm,
    # front and back exchanged); with the keypoints (the default) 29 mm
    assert r["lost_frames"] == 0 and r["head_located_percent"] >= 95.0
    assert r["mpjpe_swap_tolerant_mm"] < 60.0 and r["mpjpe_mm"] < 60.0
    from voxpose_bench.tracker import carved_frames, tracking_stats
    from voxpose_tracker import make_tracker

    offline = tracking_stats(carved_frames(bag, silhouettes="computed"), make_tracker("fit"))
    assert abs(offline["mpjpe_mm"] - r["mpjpe_mm"]) < 0.5, (offline["mpjpe_mm"], r["mpjpe_mm"])
