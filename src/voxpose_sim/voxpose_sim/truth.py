"""Ground truth in the 10-part model's terms: part frames and sizes, and the 14 joints."""

from __future__ import annotations

import numpy as np

from voxpose_common.body import JOINT_NAMES

LIMBS = {  # part: (proximal joint, distal joint)
    "upper_arm_left": ("shoulder_left", "elbow_left"), "upper_arm_right": ("shoulder_right", "elbow_right"),
    "lower_arm_left": ("elbow_left", "hand_end_left"), "lower_arm_right": ("elbow_right", "hand_end_right"),
    "thigh_left": ("hip_left", "knee_left"), "thigh_right": ("hip_right", "knee_right"),
    "calf_left": ("knee_left", "ankle_left"), "calf_right": ("knee_right", "ankle_right"),
}


def _frame(z: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Rotation whose columns are x (forward, made orthogonal), y = z cross x, z."""
    z = z / np.linalg.norm(z)
    x = forward - (forward @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def parts_truth(joints: dict[str, np.ndarray], fwd: np.ndarray) -> dict[str, tuple]:
    """part -> (centroid, R (columns = local axes in world), half_lengths, shape).

    Sizes follow the studio's capsules; limbs' z axes point from the distal to the proximal joint.
    """
    out = {}
    s = np.linalg.norm(joints["neck"] - joints["head"]) / (0.065 * 1.75)
    mid_hip = 0.5 * (joints["hip_left"] + joints["hip_right"])
    z = joints["neck"] - mid_hip
    out["torso"] = (0.5 * (joints["neck"] + mid_hip), _frame(z, fwd), np.array([0.1 * s, 0.17 * s, 0.5 * np.linalg.norm(z)]), 1)
    zh = joints["head"] - joints["neck"]
    out["head"] = (joints["head"], _frame(zh, fwd), np.array([0.085 * s, 0.085 * s, 0.115 * s]), 0)
    radii = {"upper_arm": 0.045, "lower_arm": 0.037, "thigh": 0.075, "calf": 0.055}
    for part, (prox, dist) in LIMBS.items():
        zl = joints[prox] - joints[dist]
        r = radii[part.rsplit("_", 1)[0]] * s
        out[part] = (0.5 * (joints[prox] + joints[dist]), _frame(zl, fwd), np.array([r, r, 0.5 * np.linalg.norm(zl)]), 1)
    return out


def joints_truth(joints: dict[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    return [(n, joints[n]) for n in JOINT_NAMES]
