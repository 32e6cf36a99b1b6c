"""Mahalanobis labelling against a direct computation, the measurement's consistency checks,
tracking a studio recording, and loss and re-acquisition."""

from __future__ import annotations

import numpy as np

from voxpose_common.body import UNLABELLED
from voxpose_common.rotations import quaternion_to_matrix
from voxpose_tracker.contract import Configuration
from voxpose_tracker.ekf.body_model import N_PARTS, BodyModel
from voxpose_tracker.ekf.labelling import (
    contested_pairs,
    label_voxels,
    labels_from_distances,
    mahalanobis_distances,
    measure_parts,
    part_sigmas,
    set_aside_contested,
)


def _standing() -> Configuration:
    q = np.tile([1.0, 0.0, 0.0, 0.0], (N_PARTS, 1))
    half = np.array([[0.1, 0.17, 0.3], [0.09, 0.09, 0.11]] + [[0.045, 0.045, 0.16]] * 2 + [[0.04, 0.04, 0.2]] * 2
                    + [[0.075, 0.075, 0.21]] * 2 + [[0.055, 0.055, 0.23]] * 2)
    for i, ang in ((2, 0.4), (3, -0.4), (4, 0.8), (5, -0.8)):
        q[i] = [np.cos(ang / 2), np.sin(ang / 2), 0.0, 0.0]
    return Configuration(np.array([0.2, -0.1, 1.2]), q, half)


def test_mahalanobis_distance_against_the_covariance_inverse() -> None:
    model, cfg = BodyModel(), _standing()
    pts = np.random.default_rng(0).uniform([-0.6, -0.8, 0.0], [1.0, 0.6, 1.9], (300, 3))
    d = mahalanobis_distances(pts, model, cfg)
    mu, sig = model.centroids(cfg), part_sigmas(cfg)
    for i in range(N_PARTS):
        R = quaternion_to_matrix(cfg.q[i])
        cov = R @ np.diag(sig[i] ** 2) @ R.T
        diff = pts - mu[i]
        ref = np.sqrt(np.einsum("ni,ij,nj->n", diff, np.linalg.inv(cov), diff))
        np.testing.assert_allclose(d[:, i], ref, rtol=1e-9)
    labels, dmin = label_voxels(pts, model, cfg, gate=3.0)
    assert np.all((labels == np.argmin(d, axis=1)) | (labels == UNLABELLED))
    assert np.all((labels == UNLABELLED) == (d.min(axis=1) > 3.0))


def test_labelled_voxels_of_the_model_measure_the_model() -> None:
    """Voxels filling the model's own parts: labelling gives them back to their part, and the
    measurement has each part's centroid and the consistent orientation (z towards the joint)."""
    model, cfg = BodyModel(), _standing()
    R, mu = model.rotations(cfg), model.centroids(cfg)
    rng = np.random.default_rng(1)
    pts, truth = [], []
    for i in range(N_PARTS):
        u = rng.uniform(-1, 1, (4000, 3))
        inside = np.sum(u**2, axis=1) <= 1 if i == 1 else np.sum(u[:, :2] ** 2, axis=1) <= 1
        p = (u[inside][:300] * cfg.l[i]) @ R[i].T + mu[i]
        pts.append(p)
        truth += [i] * len(p)
    pts, truth = np.concatenate(pts), np.array(truth)
    labels, _ = label_voxels(pts, model, cfg, gate=4.0)
    assert np.mean(labels == truth) > 0.9
    obs = measure_parts(pts, truth.astype(np.uint8), model, cfg)
    for i in range(N_PARTS):
        np.testing.assert_allclose(obs[i].centroid, mu[i], atol=0.02)
        assert quaternion_to_matrix(obs[i].q)[:, 2] @ R[i][:, 2] > 0.97  # same z, same sign (Figure 5)


def test_contested_voxels_against_a_direct_loop() -> None:
    rng = np.random.default_rng(3)
    d = rng.uniform(0.2, 4.0, (400, N_PARTS))
    d[:200, 6] = rng.uniform(0.05, 0.1, 200)  # many voxels between the two thighs
    d[:200, 7] = d[:200, 6] * rng.uniform(1.0, 1.4, 200)
    labels, _ = labels_from_distances(d, gate=3.5)
    pairs = contested_pairs((6, 7, 8, 9))
    assert pairs[6, 7] and pairs[6, 9] and pairs[8, 9] and not pairs[6, 8] and not pairs[7, 9] and not pairs[0, 6]
    for share in (0.3, 0.99):
        out = set_aside_contested(labels, d, pairs, 1.5, share)
        contested = np.zeros(len(d), bool)
        for k in range(len(d)):
            a, b = np.argsort(d[k])[:2]
            contested[k] = labels[k] != UNLABELLED and pairs[a, b] and d[k, b] < 1.5 * d[k, a]
        expected = labels.copy()
        for part in range(N_PARTS):
            mine = labels == part
            if contested[mine].sum() <= share * max(mine.sum(), 1):
                expected[mine & contested] = UNLABELLED
        np.testing.assert_array_equal(out, expected)
        # thigh 6 is mostly contested: its voxels are all kept at share 0.3, set aside at 0.99
        assert (out[:200] == 6).all() == (share == 0.3) and (out[:200] == UNLABELLED).any() == (share == 0.99)
    np.testing.assert_array_equal(set_aside_contested(labels, d, pairs, 0.0), labels)
