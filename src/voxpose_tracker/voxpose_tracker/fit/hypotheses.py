"""Acquisition hypotheses of the whole-body fit: standing skeletons of several headings and arm
poses hung from the neck the crust template finds (and from the hull's top); no ROS."""

from __future__ import annotations

import numpy as np

from voxpose_common.body import ANTHROPOMETRY, JOINT_NAMES, SIDES
from voxpose_tracker.fit.capsules import (
    FOREARM,
    HIP_HW,
    HIP_Z,
    NECK_Z,
    SHANK,
    SHOULDER_HW,
    SHOULDER_Z,
    THIGH,
    UPPER_ARM,
    J,
)
from voxpose_tracker.head import Head
from voxpose_tracker.keypoints import skeleton_from_triangulated

ARM_POSES = ((0.15, 0.0, 0.1), (0.7, 0.0, 0.4), (0.2, 0.6, 1.4))  # (abduction, flexion, elbow), radians


def template(neck: np.ndarray, up: np.ndarray, fwd: np.ndarray, H: float, arm_abd: float = 0.15,
             arm_flex: float = 0.0, elbow: float = 0.1, leg_abd: float = 0.05) -> np.ndarray:
    """A standing skeleton (14, 3) hanging from the neck along `up`, facing `fwd`."""
    up = up / np.linalg.norm(up)
    f = fwd - (fwd @ up) * up
    f /= np.linalg.norm(f) + 1e-9
    left = np.cross(up, f)
    X = np.zeros((len(JOINT_NAMES), 3))
    X[J["neck"]] = neck
    X[J["head"]] = neck + up * ANTHROPOMETRY["head_neck"] * H
    mid_hip = neck - up * (NECK_Z - HIP_Z) * H
    mid_sh = neck - up * (NECK_Z - SHOULDER_Z) * H
    for s, sg in zip(SIDES, (1.0, -1.0), strict=True):
        sh = mid_sh + sg * left * SHOULDER_HW * H
        d_ua = -up * np.cos(arm_abd) + sg * left * np.sin(arm_abd)
        d_ua = d_ua * np.cos(arm_flex) + f * np.sin(arm_flex)
        el = sh + d_ua / np.linalg.norm(d_ua) * UPPER_ARM * H
        d_fa = d_ua / np.linalg.norm(d_ua) * np.cos(elbow) + f * np.sin(elbow)
        wr = el + d_fa / np.linalg.norm(d_fa) * FOREARM * H
        hip = mid_hip + sg * left * HIP_HW * H
        d_l = -up * np.cos(leg_abd) + sg * left * np.sin(leg_abd)
        kn = hip + d_l * THIGH * H
        an = kn + d_l * SHANK * H
        for n, p in (("shoulder", sh), ("elbow", el), ("wrist", wr), ("hip", hip), ("knee", kn), ("ankle", an)):
            X[J[f"{n}_{s}"]] = p
    return X



def anchors(pts: np.ndarray, head: Head | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """(head, neck) positions to hang the hypotheses from: the located head's first, then the
    hull's highest voxel and a point 0.12 m below it."""
    highest = pts[np.argmax(pts[:, 2])]
    out = [(highest, highest - np.array([0.0, 0.0, 0.12]))]
    if head is not None:
        out.insert(0, (head.centroid, head.neck))
    return out


def standing_hypotheses(pts: np.ndarray, head: Head | None, H: float, headings: int) -> list[np.ndarray]:
    """Skeletons (14, 3) of height H for every anchor, `headings` headings and the ARM_POSES; each
    hangs from the neck along the direction from the body's voxels below it to the neck."""
    cands: list[np.ndarray] = []
    for head_c, neck in anchors(pts, head):
        body = pts[pts[:, 2] < neck[2] - 0.1]
        up = neck - (body.mean(axis=0) if len(body) > 10 else neck - [0, 0, 1])
        up = up / (np.linalg.norm(up) + 1e-9)
        if up[2] < 0.3:
            up = (head_c - neck) / (np.linalg.norm(head_c - neck) + 1e-9)
        for k in range(headings):
            ang = 2 * np.pi * k / headings
            fwd = np.array([np.cos(ang), np.sin(ang), 0.0])
            for arm in ARM_POSES:
                cands.append(template(neck, up, fwd, H, *arm))
    return cands


def keypoint_hypothesis(tri: dict[int, tuple[np.ndarray, int]], H: float, min_joints: int) -> np.ndarray | None:
    """The skeleton (14, 3) of the triangulated joints, the rest from a standing template of height
    H at the shoulders' midpoint facing the way the shoulders and hips say; None with fewer than
    `min_joints` triangulated or without both shoulders."""
    sl, sr, hl, hr = (J[n] for n in ("shoulder_left", "shoulder_right", "hip_left", "hip_right"))
    if len(tri) < min_joints or sl not in tri or sr not in tri:
        return None
    P = {j: p for j, (p, _) in tri.items()}
    mid_sh = 0.5 * (P[sl] + P[sr])
    up = mid_sh - 0.5 * (P[hl] + P[hr]) if hl in P and hr in P else np.array([0.0, 0.0, 1.0])
    up = up / (np.linalg.norm(up) + 1e-9)
    left = P[sl] - P[sr] + (P[hl] - P[hr] if hl in P and hr in P else 0.0)
    fwd = np.cross(left, up)
    neck = mid_sh + up * (NECK_Z - SHOULDER_Z) * H
    return skeleton_from_triangulated(tri, template(neck, up, fwd, H))
