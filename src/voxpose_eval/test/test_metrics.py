"""Contract section 5 metrics on hand-built cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.body import JOINT_ID, JOINT_NAMES
from voxpose_eval.metrics import evaluate_poses, f1_score, pcp_frame, silhouette_f1, voxel_iou


def _truth() -> np.ndarray:
    rng = np.random.default_rng(0)
    j = rng.uniform(-0.5, 0.5, (len(JOINT_NAMES), 3))
    j[:, 2] += 1.0
    return j


def _swap_arms(j: np.ndarray) -> np.ndarray:
    out = j.copy()
    for n in ("shoulder", "elbow", "wrist"):
        out[[JOINT_ID[f"{n}_left"], JOINT_ID[f"{n}_right"]]] = j[[JOINT_ID[f"{n}_right"], JOINT_ID[f"{n}_left"]]]
    return out


def test_constant_offset_gives_that_mpjpe() -> None:
    t = _truth()
    pred = t + np.array([0.006, 0.0, 0.008])  # 10 mm
    r = evaluate_poses([pred], [t], [pred[0]], [t[0]])
    assert r["mpjpe_mm"] == pytest.approx(10.0)
    assert r["mpjpe_swap_tolerant_mm"] == pytest.approx(10.0)
    assert r["head_located_percent"] == 100.0 and r["pcp_mean_percent"] == 100.0


def test_left_right_swap_is_forgiven_only_by_the_tolerant_metric() -> None:
    t = _truth()
    pred = _swap_arms(t)
    r = evaluate_poses([pred], [t], [t[0]], [t[0]])
    assert r["mpjpe_swap_tolerant_mm"] == pytest.approx(0.0, abs=1e-9)
    expected = np.mean(np.linalg.norm(pred - t, axis=1)) * 1000
    assert r["mpjpe_mm"] == pytest.approx(expected) and expected > 10


def test_lost_frames_are_misses_not_errors() -> None:
    t = _truth()
    r = evaluate_poses([None, t.copy()], [t, t], [None, t[0]], [t[0], t[0]])
    assert r["lost_frames"] == 1
    assert r["mpjpe_mm"] == pytest.approx(0.0)
    assert r["head_located_percent"] == 50.0 and r["pcp_mean_percent"] == 50.0


def test_missing_joints_are_left_out_of_mpjpe() -> None:
    t = _truth()
    pred = t.copy()
    pred[JOINT_ID["wrist_left"]] = np.nan
    pred[JOINT_ID["head"]] += [0.03, 0, 0]
    r = evaluate_poses([pred], [t], [pred[0]], [t[0]])
    assert r["mpjpe_mm"] == pytest.approx(30.0 / 13)


def test_pcp_uses_half_the_true_length() -> None:
    t = np.zeros((len(JOINT_NAMES), 3))
    t[JOINT_ID["hip_left"]] = [0, 0.1, 1.0]
    t[JOINT_ID["knee_left"]] = [0, 0.1, 0.6]  # thigh length 0.4 m: threshold 0.2 m
    p = t.copy()
    p[JOINT_ID["knee_left"]] += [0.39, 0, 0]  # mean endpoint error 0.195
    assert pcp_frame(p, t)["thigh_left"]
    p[JOINT_ID["knee_left"]] += [0.02, 0, 0]  # 0.205
    assert not pcp_frame(p, t)["thigh_left"]


def test_head_located_within_100_mm() -> None:
    t = _truth()
    r = evaluate_poses([t, t], [t, t], [t[0] + [0.099, 0, 0], t[0] + [0, 0.101, 0]], [t[0], t[0]])
    assert r["head_located_percent"] == 50.0


def test_f1_and_iou() -> None:
    a = np.zeros((4, 4), np.uint8)
    b = np.zeros((4, 4), np.uint8)
    a[:2, :2] = 255
    b[:2, :3] = 255
    tp, fp, fn = silhouette_f1(a, b)
    assert (tp, fp, fn) == (4, 0, 2)
    assert f1_score(tp, fp, fn) == pytest.approx(0.8)
    assert voxel_iou(a > 0, b > 0) == pytest.approx(4 / 6)
