"""Accuracy metrics of contract section 5 (plain numpy; no ROS).

Joint arrays are (14, 3) in JOINT_NAMES order with NaN rows for joints not estimated.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np

from voxpose_common.body import JOINT_ID, JOINT_NAMES

ARM_JOINTS = ("shoulder", "elbow", "wrist")
LEG_JOINTS = ("hip", "knee", "ankle")

# PCP parts: name -> (joint a, joint b); torso uses the mid-hip point.
PCP_PARTS: dict[str, tuple[str, str]] = {
    "upper_arm_left": ("shoulder_left", "elbow_left"), "upper_arm_right": ("shoulder_right", "elbow_right"),
    "lower_arm_left": ("elbow_left", "wrist_left"), "lower_arm_right": ("elbow_right", "wrist_right"),
    "thigh_left": ("hip_left", "knee_left"), "thigh_right": ("hip_right", "knee_right"),
    "calf_left": ("knee_left", "ankle_left"), "calf_right": ("knee_right", "ankle_right"),
    "torso": ("neck", "mid_hip"), "head": ("head", "neck"),
}


def _swap_permutation(arms: bool, legs: bool) -> np.ndarray:
    perm = np.arange(len(JOINT_NAMES))
    for names, do in ((ARM_JOINTS, arms), (LEG_JOINTS, legs)):
        if do:
            for n in names:
                a, b = JOINT_ID[f"{n}_left"], JOINT_ID[f"{n}_right"]
                perm[a], perm[b] = b, a
    return perm


SWAPS = [_swap_permutation(a, leg) for a, leg in itertools.product((False, True), repeat=2)]


def frame_errors(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-joint Euclidean error (14,), NaN where either side is missing."""
    return np.linalg.norm(pred - truth, axis=1)


def best_swap(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """The labelling (of the 4 arm/leg left-right swaps) with the lowest mean joint error."""
    best, best_err = pred, np.inf
    for perm in SWAPS:
        e = np.nanmean(frame_errors(pred[perm], truth)) if np.any(np.isfinite(pred[perm, 0])) else np.inf
        if e < best_err:
            best, best_err = pred[perm], e
    return best


def _endpoint(j: np.ndarray, name: str) -> np.ndarray:
    if name == "mid_hip":
        return 0.5 * (j[JOINT_ID["hip_left"]] + j[JOINT_ID["hip_right"]])
    return j[JOINT_ID[name]]


def pcp_frame(pred: np.ndarray, truth: np.ndarray) -> dict[str, bool]:
    """A part is correct when the mean of its two endpoint errors is at most half its true length."""
    out = {}
    for part, (a, b) in PCP_PARTS.items():
        ta, tb = _endpoint(truth, a), _endpoint(truth, b)
        pa, pb = _endpoint(pred, a), _endpoint(pred, b)
        err = 0.5 * (np.linalg.norm(pa - ta) + np.linalg.norm(pb - tb))
        out[part] = bool(np.isfinite(err) and err <= 0.5 * np.linalg.norm(ta - tb))
    return out


def evaluate_poses(preds: list[np.ndarray | None], truths: list[np.ndarray], head_pred: list[np.ndarray | None],
                   head_truth: list[np.ndarray | None]) -> dict:
    """Metrics over frames with a person in view. preds[i] None = the system reported lost."""
    strict, tolerant, per_joint = [], [], []
    pcp: dict[str, list[bool]] = {p: [] for p in PCP_PARTS}
    pcp_tol: dict[str, list[bool]] = {p: [] for p in PCP_PARTS}
    head_ok, lost = [], 0
    for pred, truth, hp, ht in zip(preds, truths, head_pred, head_truth, strict=True):
        if pred is None:
            lost += 1
            for p in PCP_PARTS:
                pcp[p].append(False)
                pcp_tol[p].append(False)
            head_ok.append(False)
            continue
        e = frame_errors(pred, truth)
        strict.append(np.nanmean(e) if np.any(np.isfinite(e)) else np.nan)
        sw = best_swap(pred, truth)
        et = frame_errors(sw, truth)
        tolerant.append(np.nanmean(et) if np.any(np.isfinite(et)) else np.nan)
        per_joint.append(e)
        for p, ok in pcp_frame(pred, truth).items():
            pcp[p].append(ok)
        for p, ok in pcp_frame(sw, truth).items():
            pcp_tol[p].append(ok)
        head_ok.append(hp is not None and ht is not None and bool(np.linalg.norm(hp - ht) <= 0.100))
    pj = np.array(per_joint) if per_joint else np.full((0, len(JOINT_NAMES)), np.nan)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nanmean of a joint never estimated: NaN
        return {
            "frames": len(truths),
            "lost_frames": lost,
            "mpjpe_mm": float(np.nanmean(strict) * 1000) if strict else float("nan"),
            "mpjpe_swap_tolerant_mm": float(np.nanmean(tolerant) * 1000) if tolerant else float("nan"),
            "per_joint_mm": {n: float(np.nanmean(pj[:, i]) * 1000) if len(pj) else float("nan") for i, n in enumerate(JOINT_NAMES)},
            "pcp_percent": {p: 100.0 * float(np.mean(v)) if v else float("nan") for p, v in pcp.items()},
            "pcp_mean_percent": 100.0 * float(np.mean([x for v in pcp.values() for x in v])) if truths else float("nan"),
            "pcp_swap_tolerant_mean_percent": 100.0 * float(np.mean([x for v in pcp_tol.values() for x in v])) if truths else float("nan"),
            "head_located_percent": 100.0 * float(np.mean(head_ok)) if head_ok else float("nan"),
            "mpjpe_per_frame_mm": [float(x * 1000) for x in strict],
            "mpjpe_swap_tolerant_per_frame_mm": [float(x * 1000) for x in tolerant],
        }


def silhouette_f1(pred: np.ndarray, truth: np.ndarray) -> tuple[int, int, int]:
    """(true positives, false positives, false negatives) of a binary silhouette."""
    p, t = pred > 0, truth > 0
    return int(np.count_nonzero(p & t)), int(np.count_nonzero(p & ~t)), int(np.count_nonzero(~p & t))


def f1_score(tp: int, fp: int, fn: int) -> float:
    return 2 * tp / (2 * tp + fp + fn) if (2 * tp + fp + fn) else 1.0


def voxel_iou(pred: np.ndarray, truth: np.ndarray) -> float:
    """Intersection over union of two boolean occupancy arrays of the same shape."""
    inter = np.count_nonzero(pred & truth)
    union = np.count_nonzero(pred | truth)
    return inter / union if union else 1.0


def joint_array(pose) -> np.ndarray:
    """(14, 3) joints of a BodyPose in JOINT_NAMES order, NaN where not estimated."""
    j = np.full((len(JOINT_NAMES), 3), np.nan)
    for name, p in zip(pose.joint_names, pose.joint_positions, strict=False):
        if name in JOINT_ID:
            j[JOINT_ID[name]] = (p.x, p.y, p.z)
    return j
