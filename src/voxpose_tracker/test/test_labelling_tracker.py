"""Mahalanobis labelling against a direct computation, the measurement's consistency checks,
tracking a studio recording, and loss and re-acquisition."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from voxpose_common.body import JOINT_NAMES
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.body_model import N_PARTS, BodyModel, Configuration, quat_to_R
from voxpose_tracker.labelling import (
    UNLABELLED,
    contested_pairs,
    label_voxels,
    labels_from_distances,
    mahalanobis_distances,
    measure_parts,
    part_sigmas,
    set_aside_contested,
)
from voxpose_tracker.tracker import INITIALIZING, LOST, NO_PERSON, TRACKING, Tracker, TrackerParams

BAGS = Path(__file__).resolve().parents[3] / "bags"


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
        R = quat_to_R(cfg.q[i])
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
        assert quat_to_R(obs[i].q)[:, 2] @ R[i][:, 2] > 0.97  # same z, same sign (Figure 5)


def _frames(name: str):
    from voxpose_tracker.benchmark import carved_frames

    return carved_frames(BAGS / name)


@pytest.fixture(scope="module")
def slow_frames():
    return _frames("slow")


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


def test_contested_voxels_set_aside_pull_the_legs_apart(slow_frames) -> None:
    """The hull fills the space between the legs apart of `slow`; measured without those voxels
    the knees and ankles come out (mean error 61 -> 38 mm from true silhouettes)."""
    from voxpose_tracker.benchmark import tracking_stats

    def leg_error(ratio: float) -> float:
        m = tracking_stats(slow_frames, Tracker(TrackerParams(contested_ratio=ratio)))
        names = ("knee_left", "knee_right", "ankle_left", "ankle_right")
        return float(np.mean([np.linalg.norm(r.joints[n] - f["joints"][n]) for f, r in m["results"] for n in names]))

    without, with_rule = leg_error(0.0), leg_error(1.5)
    assert with_rule < without - 0.01, (without, with_rule)


def test_tracking_the_slow_recording(slow_frames) -> None:
    """Acquisition in the first frame with a person, then tracking every frame: no lost frame,
    swap-tolerant MPJPE and PCP thresholds (measured 33 mm / 100 % from true silhouettes)."""
    from voxpose_tracker.benchmark import tracking_stats

    m = tracking_stats(slow_frames)
    assert m["lost_frames"] == 0
    assert m["states"].get(str(INITIALIZING)) == 1 and m["states"].get(str(TRACKING)) == 39
    assert m["mpjpe_swap_tolerant_mm"] < 45
    assert m["pcp_swap_tolerant_mean_percent"] >= 95
    assert m["head_located_percent"] == 100


def test_no_person_then_loss_and_reacquisition(slow_frames) -> None:
    """Empty grids: NO_PERSON. The person jumps 0.9 m between two frames (the model no longer
    explains the voxels): the tracker reports the loss and re-acquires within two frames; a stamp
    that goes backwards is skipped (LOST) without disturbing the model."""
    tr = Tracker()
    persons = [f for f in slow_frames if f["person"]]
    empty = [f for f in slow_frames if not f["person"]]
    assert tr.process(empty[0]["grid"], 0.0).state == NO_PERSON
    t = 1.0
    for f in persons[:10]:
        r = tr.process(f["grid"], t)
        t += 1 / 15
    assert r.state == TRACKING
    assert tr.process(persons[10]["grid"], t - 0.5).state == LOST  # stamp before the previous one
    states, errors = [], []
    for f in persons[10:16]:
        g = f["grid"]
        moved = Grid(g.occupancy, g.origin + np.array([0.9, 0.0, 0.0]), g.voxel_size)
        r = tr.process(moved, t)
        t += 1 / 15
        states.append(r.state)
        if r.joints:
            errors.append(np.mean([np.linalg.norm(r.joints[n] - (f["joints"][n] + [0.9, 0, 0])) for n in JOINT_NAMES]))
    assert tr.counters["losses"] >= 1
    assert INITIALIZING in states[:2]  # re-acquired
    assert all(s == TRACKING for s in states[2:])
    assert np.mean(errors[2:]) < 0.09
    for v in r.covariance.values():
        assert np.all(np.isfinite(v)) and np.all(v >= 0)


def test_clock_jump_back_resets_instead_of_skipping_for_ever(slow_frames) -> None:
    """Stamps that jump back by more than clock_jump (a corrected clock): the tracker resets and
    acquires at once, and then tracks at the new stamps; with the jump taken for an out-of-order
    frame (clock_jump larger than the jump) every later frame would be skipped as stale."""
    persons = [f for f in slow_frames if f["person"]]
    for clock_jump, expect_poses in ((1.0, True), (100.0, False)):
        tr = Tracker(TrackerParams(clock_jump=clock_jump))
        t = 50.0
        for f in persons[:6]:
            tr.process(f["grid"], t)
            t += 1 / 15
        t -= 30.0  # the clock goes back 30 s
        first = tr.process(persons[6]["grid"], t)
        later = [tr.process(f["grid"], t + (i + 1) / 15) for i, f in enumerate(persons[7:12])]
        if expect_poses:
            assert first.state == INITIALIZING and "jumped back by 29.9" in first.event
            assert tr.counters["clock_jumps"] == 1
            assert all(r.state == TRACKING for r in later)
            errors = [np.mean([np.linalg.norm(r.joints[n] - f["joints"][n]) for n in JOINT_NAMES])
                      for r, f in zip(later, persons[7:12], strict=True)]
            assert np.mean(errors) < 0.09
        else:
            assert first.stale and all(r.stale for r in later) and tr.counters["clock_jumps"] == 0
