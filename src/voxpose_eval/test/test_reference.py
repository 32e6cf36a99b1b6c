"""`voxpose eval --reference FILE.trc`: a TRC file's limb joints, its axes mapped to the world, against
prediction bags built from them with known errors (an offset, left and right exchanged, frames
missing), per joint; and `eval` with nothing to score against says so."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from voxpose_common.bag_io import BagWriter, make_msg
from voxpose_eval.evaluate import NoTruth, evaluate
from voxpose_eval.reference import evaluate_reference
from voxpose_eval.trc import TRC_JOINTS, TrcError, axis_mapping, read_trc

ROOT = Path(__file__).resolve().parents[3]
REAL = ROOT / "bags" / "pose2sim_balancing" / "reference_filt_butterworth.trc"
START = 1_700_000_000_000_000_000
RATE = 60.0
MARKERS = ["RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "Neck", "Head", "RShoulder", "RElbow", "RWrist",
           "LShoulder", "LElbow", "LWrist"]


def _world(frames: int) -> np.ndarray:
    """(frames, markers, 3): a standing figure (z up, left at +y), walking along x."""
    base = {"RHip": (0, -0.1, 0.9), "RKnee": (0, -0.1, 0.5), "RAnkle": (0, -0.1, 0.1), "LHip": (0, 0.1, 0.9),
            "LKnee": (0, 0.1, 0.5), "LAnkle": (0, 0.1, 0.1), "Neck": (0, 0, 1.5), "Head": (0, 0, 1.7),
            "RShoulder": (0, -0.2, 1.45), "RElbow": (0, -0.25, 1.15), "RWrist": (0, -0.3, 0.9),
            "LShoulder": (0, 0.2, 1.45), "LElbow": (0, 0.25, 1.15), "LWrist": (0, 0.3, 0.9)}
    pts = np.array([base[m] for m in MARKERS], float)
    return np.stack([pts + [0.01 * i, 0, 0] for i in range(frames)])


def _write_trc(path: Path, world: np.ndarray, units: str = "m") -> Path:
    """A Pose2Sim-style TRC (y up): trc (x, y, z) = world (y, z, x), so that world = (trc_z, trc_x, trc_y)."""
    trc = world[..., [1, 2, 0]] * (1000.0 if units == "mm" else 1.0)
    lines = ["PathFileType\t4\t(X/Y/Z)\tt.trc",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{RATE:g}\t{RATE:g}\t{len(trc)}\t{len(MARKERS)}\t{units}\t{RATE:g}\t0\t{len(trc)}",
             "Frame#\tTime\t" + "\t\t\t".join(MARKERS) + "\t\t",
             "\t\t" + "\t".join(f"{a}{k + 1}" for k in range(len(MARKERS)) for a in "XYZ")]
    for i, row in enumerate(trc):
        lines.append(f"{i + 1}\t{(i + 1) / RATE}\t" + "\t".join(f"{v:.9f}" for v in row.ravel()))
    path.write_text("\n".join(lines) + "\n")
    return path


JOINT_OF = {m: j for j, m in TRC_JOINTS.items()}


def _pred(path: Path, world: np.ndarray, offset=(0.0, 0.0, 0.0), swap_arms: set[int] = frozenset(),
          skip: set[int] = frozenset(), lost: set[int] = frozenset()) -> Path:
    """Poses of the world's limb joints plus offset, frame i stamped START + i / RATE; arms' left and
    right exchanged in swap_arms, no pose in skip, a LOST pose in lost."""
    with BagWriter(path) as w:
        w.add_topic("/voxpose/body_pose", "voxpose_msgs/msg/BodyPose")
        for i, pts in enumerate(world):
            if i in skip:
                continue
            stamp = START + round(i * 1e9 / RATE)
            m = make_msg("voxpose_msgs/msg/BodyPose", tracking_state=3 if i in lost else 2)
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            names, points = [], []
            for marker, p in zip(MARKERS, pts, strict=True):
                if marker not in JOINT_OF or i in lost:
                    continue
                name = JOINT_OF[marker]
                if i in swap_arms and name.split("_")[0] in ("shoulder", "elbow", "wrist"):
                    name = name.replace("left", "RIGHT").replace("right", "left").replace("RIGHT", "right")
                names.append(name)
                points.append(make_msg("geometry_msgs/msg/Point", x=p[0] + offset[0], y=p[1] + offset[1],
                                       z=p[2] + offset[2]))
            m.joint_names, m.joint_positions = names, points
            w.write("/voxpose/body_pose", stamp, m)
    return path


def test_the_real_reference_reads_with_its_axes_mapped() -> None:
    trc = read_trc(REAL, "zxy")
    assert trc.rate == 60.0 and trc.positions.shape == (100, 21, 3)
    assert set(TRC_JOINTS.values()) <= set(trc.markers)
    head, ankle = trc.marker("Head"), trc.marker("LAnkle")
    assert np.all(head[:, 2] - ankle[:, 2] > 1.0) and ankle[:, 2].min() < 0.2  # z up after the mapping
    assert trc.times[0] == pytest.approx(1 / 60.0)


def test_axis_mappings() -> None:
    idx, sign = axis_mapping("zxy")
    assert idx.tolist() == [2, 0, 1] and sign.tolist() == [1, 1, 1]
    idx, sign = axis_mapping("x-zy")
    assert idx.tolist() == [0, 2, 1] and sign.tolist() == [1, -1, 1]
    for bad in ("xxy", "xy", "abc", "zxyz"):
        with pytest.raises(TrcError, match="each once"):
            axis_mapping(bad)


def test_a_known_offset_per_joint_and_in_mm(tmp_path: Path) -> None:
    world = _world(10)
    trc = _write_trc(tmp_path / "r.trc", world, units="mm")
    r = evaluate_reference(_pred(tmp_path / "p", world, offset=(0.0, 0.03, 0.04)), trc, "zxy")
    assert r["frames"] == 10 and r["lost_frames"] == 0 and r["pose_messages"] == 10
    assert r["mpjpe_mm"] == pytest.approx(50.0, abs=1e-3) and r["mpjpe_swap_tolerant_mm"] == pytest.approx(50.0, abs=1e-3)
    assert set(r["per_joint_mm"]) == set(TRC_JOINTS) and all(v == pytest.approx(50.0, abs=1e-3)
                                                              for v in r["per_joint_mm"].values())
    assert r["pcp_limbs_percent"] == 100.0
    with pytest.raises(TrcError):  # the wrong axes would not be silently scored: here they are just far off
        read_trc(trc, "xxz")
    far = evaluate_reference(tmp_path / "p", trc, "xyz")
    assert far["mpjpe_mm"] > 300.0


def test_swapped_arms_missing_and_lost_frames(tmp_path: Path) -> None:
    world = _world(12)
    trc = _write_trc(tmp_path / "r.trc", world)
    r = evaluate_reference(_pred(tmp_path / "p", world, swap_arms={2, 3}, skip={5}, lost={7}), trc, "zxy")
    assert r["lost_frames"] == 2 and r["posed_frames"] == 10 and r["pose_messages"] == 11
    assert r["mpjpe_swap_tolerant_mm"] == pytest.approx(0.0, abs=1e-6)
    assert r["mpjpe_mm"] > 0.0 and r["per_joint_mm"]["hip_left"] == pytest.approx(0.0, abs=1e-6)
    # 2 of 10 frames with the arms' joints 0.4, 0.5 and 0.6 m off (shoulders, elbows, wrists)
    assert r["per_joint_mm"]["wrist_left"] == pytest.approx(600.0 * 2 / 10, rel=1e-6)
    assert r["per_joint_swap_tolerant_mm"]["wrist_left"] == pytest.approx(0.0, abs=1e-6)
    tol = np.array(r["errors_swap_tolerant_mm"])
    assert np.isnan(tol[5]).all() and np.isnan(tol[7]).all() and np.isfinite(tol[6]).all()
    # a bag cut from row 2 on: offset 2 matches its first pose to row 2
    cut = _pred(tmp_path / "cut", world[2:])
    assert evaluate_reference(cut, trc, "zxy", offset=2)["mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)


def _eval_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), "eval", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.slow
def test_eval_cli_with_a_reference_and_with_nothing_to_score_against(tmp_path: Path) -> None:
    world = _world(6)
    trc = _write_trc(tmp_path / "r.trc", world)
    pred = _pred(tmp_path / "p", world, offset=(0.01, 0.0, 0.0))
    r = _eval_cli("--pred", str(pred), "--reference", str(trc), "--reference-axes", "zxy")
    assert r.returncode == 0, r.stderr
    assert "MPJPE strict, 12 limb joints (mm)" in r.stdout and "wrist_left (LWrist)" in r.stdout
    result = json.loads((tmp_path / "p_eval.json").read_text())
    assert result["mpjpe_mm"] == pytest.approx(10.0, abs=1e-3)
    assert (tmp_path / "p_eval.png").stat().st_size > 10_000
    r = _eval_cli("--pred", str(pred))
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].startswith(
        "voxpose eval: error: nothing to score against: give --truth")
    assert "nan" not in r.stdout.lower()


def test_a_truth_bag_without_ground_truth_is_refused(tmp_path: Path) -> None:
    """A real recording given as --truth: no NaN MPJPE and perfect F1, one line saying why."""
    world = _world(3)
    pred = _pred(tmp_path / "p", world)
    with pytest.raises(NoTruth, match="holds no ground truth .* give --reference FILE.trc"):
        evaluate(pred, pred)
