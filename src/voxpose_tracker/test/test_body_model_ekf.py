"""Body model (Figure 5, eq. 3) and EKF (section 4): Jacobians against finite differences, the
model against the studio's ground truth, and a synthetic body recovered by the adjustment."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.body import FULL_MODEL_PARTS, JOINT_NAMES
from voxpose_common.rotations import matrix_to_quaternion, quaternion_to_matrix
from voxpose_tracker.contract import Configuration
from voxpose_tracker.ekf.body_model import N_PARTS, BodyModel, ModelParams, dRv_dq
from voxpose_tracker.ekf.filter import N_STATE, BodyEKF, NoiseParams, PartObservation, to_config, to_state


def random_config(rng: np.random.Generator) -> Configuration:
    q = rng.normal(size=(N_PARTS, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Configuration(rng.normal(size=3), q, rng.uniform(0.03, 0.3, size=(N_PARTS, 3)))


def test_quaternion_rotation_round_trip() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = quaternion_to_matrix(q)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
        q2 = matrix_to_quaternion(R)
        assert np.allclose(q2, q if q[0] >= 0 else -q, atol=1e-9)


def test_rotation_derivative_against_finite_differences() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, v = rng.normal(size=4), rng.normal(size=3)
        fd = np.stack([(quaternion_to_matrix(q + e) @ v - quaternion_to_matrix(q - e) @ v) / 2e-6 for e in np.eye(4) * 1e-6], axis=1)
        np.testing.assert_allclose(dRv_dq(q, v), fd, atol=1e-7)


def test_centroid_jacobian_against_finite_differences() -> None:
    rng = np.random.default_rng(2)
    model = BodyModel()
    for _ in range(5):
        cfg = random_config(rng)
        J = model.centroid_jacobian(cfg)
        x = to_state(cfg)
        fd = np.zeros_like(J)
        for k in range(73):
            e = np.zeros(N_STATE)
            e[k] = 1e-6
            fd[:, :, k] = (model.centroids(to_config(x + e)) - model.centroids(to_config(x - e))) / 2e-6
        np.testing.assert_allclose(J, fd, atol=1e-6)


def test_kinematic_chain_reproduces_studio_truth() -> None:
    """Part frames and sizes of the studio's ground truth give back its joints through eq. 3,
    with the model constants that describe the studio's body."""
    from voxpose_sim.record import RecordingSpec, body_at
    from voxpose_sim.truth import parts_truth

    spec = RecordingSpec("t", motion="arms", frames=40, empty_frames=0)
    model = BodyModel(ModelParams(w_S=1.09, d_S=0.694, d_H=0.51, ankle_fraction=1.0, wrist_fraction=0.643))
    for k in (0, 17, 33):
        fwd, joints, _ = body_at(spec, k)
        pt = parts_truth(joints, fwd)
        cfg = Configuration(pt["torso"][0], np.array([matrix_to_quaternion(pt[n][1]) for n in FULL_MODEL_PARTS]),
                            np.array([pt[n][2] for n in FULL_MODEL_PARTS]))
        mu = model.centroids(cfg)
        for i, n in enumerate(FULL_MODEL_PARTS):
            assert np.linalg.norm(mu[i] - pt[n][0]) < 0.004, n
        got = model.joints(cfg)
        for n in JOINT_NAMES:
            assert np.linalg.norm(got[n] - joints[n]) < 0.006, n


def _observations(model: BodyModel, cfg: Configuration, rng, parts=range(N_PARTS), noise: float = 0.0):
    mu = model.centroids(cfg)
    return {i: PartObservation(mu[i] + rng.normal(0, noise, 3), cfg.q[i].copy(), cfg.l[i] + rng.normal(0, noise, 3))
            for i in parts}


def _standing(model: BodyModel) -> Configuration:
    """A plausible body: torso upright, limbs hanging, head up (all frames = world axes, limbs' z up)."""
    q = np.tile([1.0, 0.0, 0.0, 0.0], (N_PARTS, 1))
    half = np.array([[0.1, 0.17, 0.3], [0.09, 0.09, 0.11]] + [[0.045, 0.045, 0.16]] * 2 + [[0.04, 0.04, 0.2]] * 2
                    + [[0.075, 0.075, 0.21]] * 2 + [[0.055, 0.055, 0.23]] * 2)
    return Configuration(np.array([0.0, 0.0, 1.2]), q, half)


def test_first_frame_adjustment_recovers_a_synthetic_body() -> None:
    """Measurements of a known valid body; the filter starts from a disturbed one (F = I,
    iterated update) and ends within a few millimetres of the truth, every joint connected."""
    rng = np.random.default_rng(3)
    model = BodyModel()
    truth = _standing(model)
    for i, ang in ((2, 0.5), (3, -0.5), (4, 0.9), (5, -0.7), (6, 0.2), (8, -0.3)):
        truth.q[i] = [np.cos(ang / 2), np.sin(ang / 2), 0.0, 0.0]  # limbs swung about x
    obs = _observations(model, truth, rng)
    start = truth.copy()
    start.mu0 += [0.05, -0.04, 0.03]
    start.q += rng.normal(0, 0.15, start.q.shape)
    start.q /= np.linalg.norm(start.q, axis=1, keepdims=True)
    start.l *= rng.uniform(0.8, 1.2, start.l.shape)
    ekf = BodyEKF(model, NoiseParams(r_centroid=0.01, r_quaternion=0.05, r_size=0.01))
    ekf.reset(start, np.diag(np.r_[np.full(3, 0.1**2), np.full(40, 0.5**2), np.full(30, 0.05**2), np.full(3, 0.1**2)]))
    assert ekf.update(obs, iterations=30)
    got, want = model.joints(ekf.config), model.joints(truth)
    err = np.mean([np.linalg.norm(got[n] - want[n]) for n in JOINT_NAMES])
    assert err < 0.005
    np.linalg.cholesky(ekf.P)  # still positive definite


def test_missing_parts_drop_rows_and_the_chain_still_places_them() -> None:
    rng = np.random.default_rng(4)
    model = BodyModel()
    truth = _standing(model)
    ekf = BodyEKF(model)
    ekf.reset(truth, np.eye(N_STATE) * 0.01)
    obs = _observations(model, truth, rng, parts=[0, 1, 2, 6])
    z, h, H, r = ekf.measurement(ekf.x, obs)
    assert H.shape == (4 * 10, N_STATE) and len(z) == len(h) == len(r) == 40
    moved = truth.copy()
    moved.mu0 = moved.mu0 + [0.1, 0.0, 0.0]  # the whole body 10 cm along x, seen only by 4 parts
    assert ekf.update(_observations(model, moved, rng, parts=[0, 1, 2, 6]), iterations=10)
    mu = model.centroids(ekf.config)
    assert np.all(np.abs(mu[:, 0] - model.centroids(truth)[:, 0] - 0.1) < 0.02)  # unmeasured parts follow


def test_bad_measurement_is_rejected_and_state_stays_finite() -> None:
    model = BodyModel()
    truth = _standing(model)
    ekf = BodyEKF(model)
    ekf.reset(truth, np.eye(N_STATE) * 0.01)
    x0 = ekf.x.copy()
    obs = _observations(model, truth, np.random.default_rng(5))
    obs[3] = PartObservation(np.array([np.nan, 0.0, 0.0]), obs[3].q, obs[3].half_lengths)
    assert not ekf.update(obs)
    assert np.array_equal(ekf.x, x0)
    far = {i: PartObservation(o.centroid + 3.0, o.q, o.half_lengths) for i, o in _observations(
        model, truth, np.random.default_rng(6)).items()}
    assert not ekf.update(far, gate=25.0)  # innovation gate
    assert np.array_equal(ekf.x, x0)


@pytest.mark.parametrize("dt", [0.0, 1 / 15, 0.5])
def test_prediction_is_constant_velocity_and_keeps_covariance_positive_definite(dt) -> None:
    model = BodyModel()
    ekf = BodyEKF(model)
    ekf.reset(_standing(model), np.eye(N_STATE) * 1e-4)
    ekf.x[73:76] = [0.3, -0.1, 0.0]
    mu0 = ekf.x[0:3].copy()
    ekf.predict(dt)
    np.testing.assert_allclose(ekf.x[0:3], mu0 + dt * np.array([0.3, -0.1, 0.0]))  # eq. 5
    np.linalg.cholesky(ekf.P)
