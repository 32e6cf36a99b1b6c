"""The fitted skeleton as the paper's 10-part model: the parts' frames and sizes from the joints, and
each occupied voxel labelled with the part of its nearest capsule; no ROS."""

from __future__ import annotations

import numpy as np

from voxpose_common.body import ANTHROPOMETRY, PART_ID, PARTS, UNLABELLED, PartSpec, part
from voxpose_common.rotations import frame_from_axes, matrix_to_quaternion
from voxpose_tracker.contract import Configuration
from voxpose_tracker.fit.capsules import CAPSULE_PART, J, body_forward, capsule_coefficients, nearest_capsule


def z_axis_joints(spec: PartSpec) -> tuple[str, str]:
    """(from, to) joints along a part's local z axis (Figure 5): a limb's z points to its proximal
    joint, the head's away from the neck."""
    assert spec.joint is not None and spec.end is not None
    return (spec.joint, spec.end) if spec.kind == "head" else (spec.end, spec.joint)


def configuration_from_joints(X: np.ndarray, H: float) -> tuple[Configuration, np.ndarray]:
    """The 10 parts (Figure 5 frames: z along the part, x forward) from the joints, and their
    centroids, so that the BodyPose parts follow the fitted skeleton."""
    fwd = body_forward(X)
    q = np.zeros((len(PARTS), 4))
    half = np.zeros((len(PARTS), 3))
    cen = np.zeros((len(PARTS), 3))
    mid_hip = 0.5 * (X[J["hip_left"]] + X[J["hip_right"]])
    z = X[J["neck"]] - mid_hip
    torso = part("torso")
    cen[0], q[0] = 0.5 * (X[J["neck"]] + mid_hip), matrix_to_quaternion(frame_from_axes(z, fwd))
    half[0] = (torso.radius * H, torso.prior_half[1] * H, 0.5 * np.linalg.norm(z))
    for spec in PARTS[1:]:
        i = spec.id
        a, b = z_axis_joints(spec)
        d = X[J[b]] - X[J[a]]
        if spec.kind == "head":
            cen[i] = X[J["head"]]
            half[i] = (spec.radius * H, spec.radius * H, ANTHROPOMETRY["head_neck"] * H)
        else:
            cen[i] = 0.5 * (X[J[a]] + X[J[b]])
            r = spec.radius * H
            half[i] = (r, r, 0.5 * np.linalg.norm(d))
        q[i] = matrix_to_quaternion(frame_from_axes(d, fwd))
    return Configuration(cen[0].copy(), q, half), cen


def capsule_labels(X: np.ndarray, H: float, girth: tuple[float, float], pts: np.ndarray,
                   voxel_size: float) -> np.ndarray:
    """Per point, the part id of its nearest capsule, or UNLABELLED farther than 1.5 voxels
    outside every capsule."""
    caps = capsule_coefficients(body_forward(X), H, girth)
    a, b = caps.ends(X)
    s, _, _, surf = nearest_capsule(pts, a, b, caps.radius)
    part_of = np.array([PART_ID[CAPSULE_PART[n]] for n in caps.names], np.uint8)
    return np.where(surf <= 1.5 * voxel_size, part_of[s], UNLABELLED).astype(np.uint8)
