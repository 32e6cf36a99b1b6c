"""The whole-body skeleton fit: analytic Jacobians against finite differences, and recovery of a
known pose from the hull of its own capsules (an independent voxelisation)."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.body import JOINT_NAMES
from voxpose_common.rotations import quaternion_to_matrix
from voxpose_tracker.fit.cameras import Cameras
from voxpose_tracker.fit.capsules import IH, NJ, body_forward, capsule_coefficients
from voxpose_tracker.fit.fitter import HullField, SkeletonFitter
from voxpose_tracker.fit.hypotheses import template
from voxpose_tracker.fit.params import FitParams
from voxpose_tracker.fit.pose import configuration_from_joints
from voxpose_tracker.fit.terms import image_blocks, inside_block, prior_block, voxel_block

H = 1.75


def _pose() -> np.ndarray:
    X = template(np.array([0.1, -0.2, 0.870 * H]), np.array([0.05, 0.0, 1.0]), np.array([1.0, 0.3, 0.0]), H,
                 arm_abd=0.6, elbow=0.7)
    X[JOINT_NAMES.index("knee_left")] += [0.08, 0.0, 0.02]  # a bent knee
    return X


def _hull(X: np.ndarray, vs: float = 0.03, pad: float = 0.02):
    """Occupancy of the voxel centres inside the model's own capsules (brute force)."""
    caps = capsule_coefficients(body_forward(X), H)
    a, b = caps.ends(X)
    lo = np.minimum(a, b).min(axis=0) - 0.15
    hi = np.maximum(a, b).max(axis=0) + 0.15
    shape = np.ceil((hi - lo) / vs).astype(int)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    c = lo + (idx + 0.5) * vs
    inside = np.zeros(len(c), bool)
    for k in range(len(a)):
        ab = b[k] - a[k]
        t = np.clip((c - a[k]) @ ab / max(ab @ ab, 1e-12), 0, 1)
        inside |= np.linalg.norm(c - (a[k] + t[:, None] * ab), axis=1) <= caps.radius[k] + pad
    return inside.reshape(shape), lo


def _numeric_jacobian(fn, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    r0 = fn(x)
    out = np.zeros((len(r0), len(x)))
    for i in range(len(x)):
        d = np.zeros_like(x)
        d[i] = eps
        out[:, i] = (fn(x + d) - fn(x - d)) / (2 * eps)
    return out


def test_prior_and_inside_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    X = _pose() + rng.normal(0, 0.02, (NJ, 3))
    occ, origin = _hull(_pose())
    field = HullField(occ, origin, 0.03)
    f = SkeletonFitter(FitParams())
    pred = X + rng.normal(0, 0.03, X.shape)
    sig = np.full(NJ, 0.05)

    def prior(x):
        return prior_block(f.p, x[:IH].reshape(NJ, 3), x[IH], 1.7, pred, sig, 0.03, x[IH + 1:], (1.0, 1.0), 0.2)

    x = np.concatenate([X.ravel(), [1.78, 1.1, 0.9]])
    np.testing.assert_allclose(prior(x)[1], _numeric_jacobian(lambda v: prior(v)[0], x), atol=1e-4)
    # the hull term, with the capsules (the feet's direction) held fixed as the fit does per step
    caps = capsule_coefficients(body_forward(X), H)
    X_out = X + np.array([0.0, 0.06, 0.0])  # moved partly out of the hull

    def inside(v):
        return inside_block(f.p, v[:IH].reshape(NJ, 3), field, caps, 0.03)

    xo = np.concatenate([X_out.ravel(), [H, 1.0, 1.0]])
    r, Jm, _, _ = inside(xo)
    assert np.count_nonzero(r) > 5
    num = _numeric_jacobian(lambda v: inside(v)[0], xo, eps=1e-7)
    ok = np.abs(r) > 1e-3  # away from the kink of max(0, .)
    np.testing.assert_allclose(Jm[ok], num[ok], atol=2e-3 * np.abs(Jm).max())


def test_voxel_jacobian_matches_finite_differences_without_robust_weights() -> None:
    X = _pose()
    occ, origin = _hull(X, pad=0.06)  # a fatter hull: voxels outside the thin capsules
    pts = origin + (np.argwhere(occ) + 0.5) * 0.03
    f = SkeletonFitter(FitParams(voxel_robust=1e9))
    caps = capsule_coefficients(body_forward(X), H, (1.05, 0.95))

    def vox(v):
        c = capsule_coefficients(body_forward(X), H, tuple(v[IH + 1:]))
        return voxel_block(f.p, v[:IH].reshape(NJ, 3), H, pts, c, 0.03)

    x = np.concatenate([X.ravel(), [H, 1.05, 0.95]])
    r, Jm, _, _ = vox(x)
    num = _numeric_jacobian(lambda v: vox(v)[0], x, eps=1e-7)
    ok = r > 1e-3
    assert ok.sum() > 100
    cols = np.r_[0:IH, IH + 1, IH + 2]
    np.testing.assert_allclose(Jm[np.ix_(ok, cols)], num[np.ix_(ok, cols)], atol=1e-3 * np.abs(Jm).max())
    del caps


def test_image_jacobian_matches_finite_differences() -> None:
    from voxpose_common.camera_models import make_camera
    from voxpose_common.rig import CameraSpec
    from voxpose_sim.studio import look_at

    X = _pose()
    R, T = look_at(np.array([3.0, 1.0, 2.2]), np.array([0.0, 0.0, 1.0]))
    cam = make_camera(CameraSpec("c", 320, 240, "pinhole", {"K": [300, 0, 160, 0, 300, 120, 0, 0, 1],
                                                             "D": [0, 0, 0, 0, 0]}, R, T))
    uv, _ = cam.project(_hull(X, pad=0.05)[1] + (np.argwhere(_hull(X, pad=0.05)[0]) + 0.5) * 0.03)
    sil = np.zeros((240, 320), np.uint8)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < 319) & (uv[:, 1] >= 0) & (uv[:, 1] < 239)
    sil[np.round(uv[ok, 1]).astype(int), np.round(uv[ok, 0]).astype(int)] = 255
    cams = Cameras([cam], [sil])
    cams.prepare(4)
    f = SkeletonFitter(FitParams(pixel_robust=1e9))
    caps = capsule_coefficients(body_forward(X), H)
    Xs = X + np.array([0.0, 0.0, 0.04])

    def img(v):
        rs, Js, _, _ = image_blocks(f.p, v[:IH].reshape(NJ, 3), cams, caps)
        return rs[1], Js[1]  # the coverage term

    x = np.concatenate([Xs.ravel(), [H, 1.0, 1.0]])
    r, Jm = img(x)
    num = _numeric_jacobian(lambda v: img(v)[0], x, eps=1e-6)
    sel = r > 0.05
    assert sel.sum() > 20
    # the analytic Jacobian differentiates the projection numerically (1 mm steps): 5 % agreement
    np.testing.assert_allclose(Jm[sel][:, :IH], num[sel][:, :IH], atol=0.05 * np.abs(Jm[sel]).max())


def test_fit_recovers_a_pose_from_its_own_hull() -> None:
    rng = np.random.default_rng(5)
    truth = _pose()
    occ, origin = _hull(truth)
    field = HullField(occ, origin, 0.03)
    pts = origin + (np.argwhere(occ) + 0.5) * 0.03
    start = truth + rng.normal(0, 0.04, truth.shape)
    f = SkeletonFitter(FitParams())
    before = np.linalg.norm(start - truth, axis=1).mean()
    res = f.fit(start, 1.70, pts, field, 0.03, iterations=15, height_sigma=0.1)
    after = np.linalg.norm(res.X - truth, axis=1).mean()
    assert before > 0.05
    # measured: 59 -> 24 mm (a hull leaves an elbow some room to slide); from the truth it stays
    assert after < 0.03, f"mean joint error {after * 1000:.0f} mm after the fit ({before * 1000:.0f} before)"
    assert abs(res.height - H) < 0.04
    assert res.explained > 0.95
    stay = f.fit(truth, H, pts, field, 0.03, iterations=15, height_sigma=0.1)
    assert np.linalg.norm(stay.X - truth, axis=1).max() < 0.025  # measured 19 mm (the bent knee)


def test_configuration_from_joints_puts_parts_on_the_bones() -> None:
    X = _pose()
    cfg, cen = configuration_from_joints(X, H)

    J = {n: X[i] for i, n in enumerate(JOINT_NAMES)}
    np.testing.assert_allclose(cen[2], 0.5 * (J["shoulder_left"] + J["elbow_left"]))
    z = quaternion_to_matrix(cfg.q[2])[:, 2]
    d = J["shoulder_left"] - J["elbow_left"]
    np.testing.assert_allclose(z, d / np.linalg.norm(d), atol=1e-9)  # z from the distal to the proximal joint
    np.testing.assert_allclose(cfg.l[2, 2], 0.5 * np.linalg.norm(d))


@pytest.mark.slow
def test_fit_tracker_states_on_bad_input() -> None:
    from voxpose_common.voxel_conversions import Grid
    from voxpose_tracker.contract import INITIALIZING, LOST, NO_PERSON, TRACKING
    from voxpose_tracker.fit.tracker import FitTracker
    from voxpose_tracker.plausibility import PlausibilityParams

    tr = FitTracker()
    empty = np.zeros((20, 20, 20), bool)
    empty[0, 0, :5] = True
    assert tr.process(Grid(empty, np.zeros(3), 0.05), 1.0).state == NO_PERSON
    # a scatter that no body explains: skipped with a reason, not a confident pose (by the check all
    # methods share; without it, by the fit itself)
    rng = np.random.default_rng(0)
    scatter = Grid(rng.random((60, 60, 44)) < 0.02, np.array([-1.5, -1.5, 0.0]), 0.05)
    r = tr.process(scatter, 2.0)
    assert r.state == LOST and r.event.startswith("not one person: not a solid") and not r.joints
    r = FitTracker(person=PlausibilityParams(min_solid_fraction=0.0)).process(scatter, 2.0)
    assert r.state == LOST and "no model explains" in r.event and not r.joints
    # the body's own hull: acquired, then tracked; a stamp that goes back is skipped
    occ, origin = _hull(_pose(), vs=0.05)
    grid = Grid(occ, origin, 0.05)
    assert tr.process(grid, 3.0).state == INITIALIZING
    r = tr.process(grid, 3.1)
    assert r.state == TRACKING and set(r.joints) == set(JOINT_NAMES)
    assert r.labels is not None and len(r.labels) == int(occ.sum())
    stale = tr.process(grid, 3.05)
    assert stale.state == LOST and stale.stale
    # a clock that jumps back (more than clock_jump): a reset and a fresh acquisition, then tracking
    jumped = tr.process(grid, 1.0)
    assert jumped.state == INITIALIZING and "jumped back by 2.100 s" in jumped.event
    assert tr.counters["clock_jumps"] == 1 and tr.process(grid, 1.1).state == TRACKING


@pytest.mark.slow
def test_fit_tracker_fits_afresh_when_the_silhouettes_are_poorly_covered() -> None:
    """min_coverage: silhouette pixels far from the tracked model (a limb it lost) start a fresh
    whole-body fit in that very frame; silhouettes the model covers do not."""
    from voxpose_common.camera_models import make_camera
    from voxpose_common.rig import CameraSpec
    from voxpose_common.voxel_conversions import Grid
    from voxpose_sim.studio import look_at
    from voxpose_tracker.contract import Views
    from voxpose_tracker.fit.params import FitTrackerParams
    from voxpose_tracker.fit.tracker import FitTracker

    X = _pose()
    occ, origin = _hull(X, vs=0.05, pad=0.0)
    grid = Grid(occ, origin, 0.05)
    fine, lo = _hull(X, vs=0.01, pad=0.0)
    surface = lo + (np.argwhere(fine) + 0.5) * 0.01
    models, sils = [], []
    for eye in ([3.0, 1.0, 2.2], [-1.0, 3.0, 2.0], [-2.5, -2.0, 1.8]):
        R, T = look_at(np.array(eye), np.array([0.0, 0.0, 1.0]))
        cam = make_camera(CameraSpec("c", 320, 240, "pinhole", {"K": [300, 0, 160, 0, 300, 120, 0, 0, 1],
                                                                 "D": [0, 0, 0, 0, 0]}, R, T))
        uv, _ = cam.project(surface)
        sil = np.zeros((240, 320), np.uint8)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < 319) & (uv[:, 1] >= 0) & (uv[:, 1] < 239)
        sil[np.round(uv[ok, 1]).astype(int), np.round(uv[ok, 0]).astype(int)] = 255
        models.append(cam)
        sils.append(sil)
    tr = FitTracker(FitTrackerParams(reacquire_every=0, check_every=0))
    fresh = []  # the candidates of a whole-body fit from scratch: acquisition's and each fresh fit's
    original = tr._candidates
    tr._candidates = lambda *a, **k: fresh.append(1) or original(*a, **k)
    tr.process(grid, 1.0, Views(models, sils))
    assert len(fresh) == 1  # the acquisition
    r = tr.process(grid, 1.1, Views(models, sils))
    assert r.joints and len(fresh) == 1, "a covered model fitted afresh"
    blob = [s.copy() for s in sils]
    for s in blob:
        s[:60, :80] = 255  # pixels no capsule is near
    tr.process(grid, 1.2, Views(models, blob))
    assert len(fresh) == 2, "poorly covered silhouettes did not start a fresh fit"
