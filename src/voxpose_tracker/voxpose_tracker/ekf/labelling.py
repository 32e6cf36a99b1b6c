"""Mahalanobis labelling of voxels to the predicted parts, and the measurement from labelled
voxels with the orientation consistency checks (paper section 4); no ROS."""

from __future__ import annotations

import numpy as np

from voxpose_common.body import CYLINDER, ELLIPSOID, FULL_MODEL_PARTS, UNLABELLED
from voxpose_common.rotations import matrix_to_quaternion
from voxpose_tracker.contract import Configuration
from voxpose_tracker.ekf.body_model import HEAD, JOINT_OF, N_PARTS, PARENT, SHAPES, TORSO, BodyModel
from voxpose_tracker.ekf.filter import PartObservation
from voxpose_tracker.ekf.measurement import measure

SIGMA_PER_L = {ELLIPSOID: np.full(3, 1 / np.sqrt(5.0)), CYLINDER: np.array([0.5, 0.5, 1 / np.sqrt(3.0)])}  # sigma / l


def part_sigmas(cfg: Configuration) -> np.ndarray:
    """(10, 3) standard deviations of a uniform voxel distribution inside each part (section 3)."""
    return np.stack([cfg.l[i] * SIGMA_PER_L[SHAPES[i]] for i in range(N_PARTS)])


def mahalanobis_distances(points: np.ndarray, model: BodyModel, cfg: Configuration,
                          min_sigma: float = 0.0) -> np.ndarray:
    """(N, 10) Mahalanobis distances of the points to each part's voxel distribution (sigmas
    floored at min_sigma)."""
    R = model.rotations(cfg)
    mu = model.centroids(cfg)
    sig = np.maximum(part_sigmas(cfg), min_sigma)
    d = np.empty((len(points), N_PARTS))
    for i in range(N_PARTS):
        local = (points - mu[i]) @ R[i] / sig[i]
        d[:, i] = np.sum(local**2, axis=1)
    return np.sqrt(d)


def label_voxels(points: np.ndarray, model: BodyModel, cfg: Configuration, gate: float,
                 min_sigma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Each voxel to the part of least Mahalanobis distance; farther than gate from all: UNLABELLED.
    Returns (labels uint8, distance to the chosen part)."""
    if len(points) == 0:
        return np.zeros(0, np.uint8), np.zeros(0)
    return labels_from_distances(mahalanobis_distances(points, model, cfg, min_sigma), gate)


def labels_from_distances(d: np.ndarray, gate: float) -> tuple[np.ndarray, np.ndarray]:
    """(labels, distance to the chosen part) from the (N, 10) Mahalanobis distances."""
    best = np.argmin(d, axis=1)
    dmin = d[np.arange(len(d)), best]
    labels = best.astype(np.uint8)
    labels[dmin > gate] = UNLABELLED
    return labels, dmin


def contested_pairs(parts: tuple[int, ...]) -> np.ndarray:
    """(10, 10) bool: the pairs among `parts` that are not neighbours in the kinematic chain."""
    pairs = np.zeros((N_PARTS, N_PARTS), bool)
    for a in parts:
        for b in parts:
            pairs[a, b] = a != b and PARENT.get(a) != b and PARENT.get(b) != a
    return pairs


def set_aside_contested(labels: np.ndarray, d: np.ndarray, pairs: np.ndarray, ratio: float,
                        max_share: float = 0.5) -> np.ndarray:
    """The labels for measuring: a voxel whose two nearest parts are a contested pair (say the two
    thighs) and whose second distance is within `ratio` of the first is left out. At 50 mm the hull
    fills the space between the legs; those voxels, shared by both, pull each leg towards the other.
    A part whose voxels are more than max_share contested (legs together) keeps them all."""
    if ratio <= 1.0 or len(labels) == 0:
        return labels
    best = np.argmin(d, axis=1)
    can = np.asarray(pairs.any(axis=1))
    idx = np.flatnonzero(can[best] & (labels != UNLABELLED))  # voxels of a part that can be contested
    sub = d[idx].copy()
    first = sub[np.arange(len(idx)), best[idx]]
    sub[np.arange(len(idx)), best[idx]] = np.inf
    second_part = np.argmin(sub, axis=1)
    second = sub[np.arange(len(idx)), second_part]
    contested = np.zeros(len(labels), bool)
    contested[idx] = pairs[best[idx], second_part] & (second < ratio * first)
    if not contested.any():
        return labels
    n_all = np.bincount(labels[labels != UNLABELLED], minlength=N_PARTS)
    n_contested = np.bincount(labels[contested], minlength=N_PARTS)
    keep = n_contested > max_share * np.maximum(n_all, 1)
    out = labels.copy()
    out[contested & ~keep[np.minimum(labels, N_PARTS - 1)]] = UNLABELLED
    return out


def measure_parts(points: np.ndarray, labels: np.ndarray, model: BodyModel, cfg: Configuration,
                  min_voxels: int = 3, elongation: float = 1.3, torso_roll: bool = False,
                  torso_round_ratio: float = 1.25) -> dict[int, PartObservation]:
    """Centroid, orientation and size of each labelled part (``acquisition.measure``), made
    consistent with the model of Figure 5 as predicted: the torso's z towards the predicted neck
    and its roll kept from the prediction (the arms and legs set it through the kinematic chain);
    a limb's z towards its predicted proximal joint (a thigh whose z points away from the hip is
    turned by 180 degrees) and its roll from the prediction (a limb is round); the head's z from
    the predicted neck through its centroid."""
    R_pred = model.rotations(cfg)
    joints = model.joints(cfg)
    obs: dict[int, PartObservation] = {}
    for i in range(N_PARTS):
        pts = points[labels == i]
        if len(pts) < min_voxels:
            continue
        name = FULL_MODEL_PARTS[i]
        if i == TORSO:
            toward = joints["neck"]
        elif i == HEAD:
            toward = 2.0 * pts.mean(axis=0) - joints["neck"]
        else:
            toward = joints[JOINT_OF[i]]
        m = measure(name, pts, SHAPES[i], toward=toward, forward=R_pred[i][:, 0], elongation=elongation,
                    keep_roll=i != TORSO or not torso_roll, round_ratio=torso_round_ratio)
        obs[i] = PartObservation(m.centroid, matrix_to_quaternion(m.R), m.half_lengths)
    return obs
