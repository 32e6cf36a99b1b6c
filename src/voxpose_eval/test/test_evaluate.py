"""`voxpose eval` on prediction bags built from the ground truth with known errors."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from voxpose_common.bag_io import BagWriter, make_msg, open_reader
from voxpose_common.stamps import stamp_to_ns
from voxpose_common.voxel_conversions import Grid, grid_to_msg
from voxpose_eval.evaluate import evaluate
from voxpose_sim.record import RecordingSpec, record, truth_occupancy


@pytest.fixture(scope="module")
def truth_bag(tmp_path_factory) -> Path:
    spec = RecordingSpec("truth", motion="arms", frames=4, empty_frames=2, seed=3)
    return record(spec, tmp_path_factory.mktemp("eval"), progress=False)


def _pred_bag(truth: Path, out: Path, offset: float, lose: int = 0) -> Path:
    with open_reader(truth) as r, BagWriter(out) as w:
        w.add_topic("/voxpose/body_pose", "voxpose_msgs/msg/BodyPose")
        w.add_topic("/cam0/silhouette", "sensor_msgs/msg/Image")
        w.add_topic("/voxpose/voxels", "voxpose_msgs/msg/VoxelGrid")
        spec = RecordingSpec("truth", motion="arms", frames=4, empty_frames=2, seed=3)
        lost = 0
        for c, t, raw in r.messages():
            msg = r.deserialize(raw, c.msgtype)
            if c.topic == "/ground_truth/body_pose":
                if msg.tracking_state == 2 and lost < lose:
                    msg.tracking_state, lost = 3, lost + 1
                for p in msg.joint_positions:
                    p.x += offset
                for p in msg.parts:
                    p.pose.position.x += offset
                w.write("/voxpose/body_pose", t, msg)
                origin, shape, vs = np.array([-1.0, -1.0, 0.0]), (40, 40, 44), 0.05
                occ = truth_occupancy(spec, stamp_to_ns(msg.header.stamp), origin, shape, vs)
                g = grid_to_msg(Grid(occ, origin, vs), make_msg("voxpose_msgs/msg/VoxelGrid"))
                g.occupancy = np.frombuffer(g.occupancy, np.uint8).copy()
                g.labels = np.zeros(0, np.uint8)
                g.header = msg.header
                w.write("/voxpose/voxels", t, g)
            elif c.topic == "/cam0/silhouette_truth":
                w.write("/cam0/silhouette", t, msg)
    return out


@pytest.mark.slow
def test_known_offset_and_perfect_silhouettes(truth_bag, tmp_path) -> None:
    r = evaluate(_pred_bag(truth_bag, tmp_path / "pred", 0.02), truth_bag)
    assert r["frames"] == 4 and r["lost_frames"] == 0
    assert r["mpjpe_mm"] == pytest.approx(20.0, abs=1e-3)
    assert r["head_located_percent"] == 100.0
    assert r["silhouettes"]["cam0"]["f1"] == 1.0
    assert r["voxel_iou_mean"] == 1.0


@pytest.mark.slow
def test_lost_frames_and_cli_outputs(truth_bag, tmp_path) -> None:
    pred = _pred_bag(truth_bag, tmp_path / "pred", 0.0, lose=1)
    r = evaluate(pred, truth_bag)
    assert r["lost_frames"] == 1 and r["pcp_mean_percent"] == pytest.approx(75.0)
    root = Path(__file__).resolve().parents[3]
    out = subprocess.run([str(root / "ros2_ws" / "voxpose"), "eval", "--pred", str(pred), "--truth", str(truth_bag),
                          "--json", str(tmp_path / "m.json")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "MPJPE strict" in out.stdout
    assert json.loads((tmp_path / "m.json").read_text())["lost_frames"] == 1
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
