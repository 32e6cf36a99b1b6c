"""Every committed recording through the real multi-process DDS graph (segmentation per camera,
carving, tracker, recorder), lossless, each test in its own ROS_DOMAIN_ID: one body pose per
frame set, and the tracker's accuracy thresholds (contract section 5) against ground truth."""

from __future__ import annotations

import pytest

from graph_helpers import ROOT, next_domain_id
from voxpose_eval.evaluate import evaluate
from voxpose_sim.recordings import COMMITTED
from voxpose_tools.process import run_process

# measured through the graph (README): swap-tolerant MPJPE mm / PCP % / head located %: slow 32 / 100
# / 100, arms 34 / 100 / 100, turn 34 / 100 / 100, walk 140 / 80 / 98, hard 66 / 97 / 100. The slow
# recordings are held to the tracker issue's targets (40 mm, 95 %); the lossless graph is
# deterministic here, the others leave room
THRESHOLDS = {  # recording: (swap-tolerant MPJPE below, mm; swap-tolerant PCP at least, %; head located at least, %)
    "slow": (40.0, 95.0, 100.0),
    "arms": (40.0, 95.0, 100.0),
    "turn": (40.0, 95.0, 100.0),
    "walk": (170.0, 72.0, 90.0),
    "hard": (80.0, 92.0, 100.0),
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
@pytest.mark.parametrize("name", sorted(COMMITTED))
def test_recording_through_the_graph(name, tmp_path) -> None:
    bag = ROOT / "bags" / name
    spec = COMMITTED[name]
    counts = run_process(bag, bag / "rig.yaml", tmp_path / "out", rate=2.0, domain_id=next_domain_id(), quiet=True)
    # segmentation learns from the empty frames, then one output per frame set on every stage
    for stage in [f"/cam{k}/silhouette" for k in range(4)] + ["/voxpose/voxels", "/voxpose/labelled_voxels"]:
        assert counts[stage] == spec.frames, stage
    assert counts["/voxpose/body_pose"] == spec.frames
    assert_recorded_tf_is_the_poses(tmp_path / "out", bag / "rig.yaml")
    r = evaluate(tmp_path / "out", bag)
    assert r["frames"] == spec.frames and r["states"].get("missing", 0) == 0
    mpjpe, pcp, head = THRESHOLDS[name]
    assert r["lost_frames"] == 0 and r["head_located_percent"] >= head
    assert r["mpjpe_swap_tolerant_mm"] < mpjpe
    assert r["pcp_swap_tolerant_mean_percent"] >= pcp
    assert r["mpjpe_mm"] >= r["mpjpe_swap_tolerant_mm"]
    # the same stages called directly, without DDS, give the same poses: the graph loses, reorders
    # or corrupts nothing, and `voxpose bench tracker`'s computed-silhouette figures are the graph's
    from voxpose_bench.tracker import carved_frames, tracking_stats

    offline = tracking_stats(carved_frames(bag, silhouettes="computed"))
    assert abs(offline["mpjpe_mm"] - r["mpjpe_mm"]) < 0.5, (offline["mpjpe_mm"], r["mpjpe_mm"])


@pytest.mark.slow
def test_fit_method_through_the_graph(tmp_path) -> None:
    """The tracker node with `method: fit` (issue 14) in the real graph, fitting the hull and the
    silhouettes (its default): one pose per frame set, never lost, and the same poses as the
    FitTracker called on the same stages' grids and silhouettes without DDS."""
    bag = ROOT / "bags" / "slow"
    params = tmp_path / "params.yaml"
    params.write_text("/tracker:\n  ros__parameters:\n    method: fit\n")
    counts = run_process(bag, bag / "rig.yaml", tmp_path / "out", params=params, rate=2.0,
                         domain_id=next_domain_id(), quiet=True)
    assert counts["/voxpose/body_pose"] == COMMITTED["slow"].frames
    r = evaluate(tmp_path / "out", bag)
    # measured: 44 mm swap-tolerant and strict, head located 100 % (the hull alone: 143 / 341 mm,
    # front and back exchanged); the default tracker (ekf) gives 32 mm here
    assert r["lost_frames"] == 0 and r["head_located_percent"] >= 95.0
    assert r["mpjpe_swap_tolerant_mm"] < 60.0 and r["mpjpe_mm"] < 60.0
    from voxpose_bench.tracker import carved_frames, tracking_stats
    from voxpose_tracker import make_tracker

    offline = tracking_stats(carved_frames(bag, silhouettes="computed"), make_tracker("fit"))
    assert abs(offline["mpjpe_mm"] - r["mpjpe_mm"]) < 0.5, (offline["mpjpe_mm"], r["mpjpe_mm"])
