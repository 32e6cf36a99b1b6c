"""Keypoints as joint evidence: the landmark mapping, triangulation from the largest agreeing
subset of cameras, the fit's keypoint term (finite differences), the working resolution, and the
fit pulled to where the keypoints say (against the true joints)."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.body import JOINT_ID, JOINT_NAMES
from voxpose_common.camera_models import make_camera
from voxpose_common.rig import CameraSpec
from voxpose_sim.studio import look_at
from voxpose_tracker.contract import Keypoints, Views
from voxpose_tracker.fit.cameras import ScaledCamera, cameras_from_views, working_scale
from voxpose_tracker.fit.capsules import IH, NJ
from voxpose_tracker.fit.hypotheses import keypoint_hypothesis, template
from voxpose_tracker.fit.params import FitParams
from voxpose_tracker.fit.terms import keypoint_block
from voxpose_tracker.keypoints import LANDMARK_JOINTS, JointObservations, joint_observations, triangulate

H = 1.75
MP_NAMES = ["nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
            "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
            "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
            "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
            "right_ankle", "left_heel", "right_heel", "left_foot_index", "right_foot_index"]


def _cameras(width: int = 320, height: int = 240, f: float = 300.0) -> list:
    out = []
    for eye in ([3.0, 1.0, 2.0], [-1.0, 3.0, 1.8], [-2.5, -2.0, 1.6], [1.5, -3.0, 2.2]):
        R, T = look_at(np.array(eye), np.array([0.0, 0.0, 1.0]))
        out.append(make_camera(CameraSpec("c", width, height, "pinhole",
                                          {"K": [f, 0, width / 2, 0, f, height / 2, 0, 0, 1], "D": [0.0] * 5}, R, T)))
    return out


def _pose() -> np.ndarray:
    return template(np.array([0.1, -0.2, 0.870 * H]), np.array([0.05, 0.0, 1.0]), np.array([1.0, 0.3, 0.0]), H,
                    arm_abd=0.6, elbow=0.7)


def _keypoints(cam, X: np.ndarray, noise: float = 0.0, rng=None) -> Keypoints:
    """The model's 33 landmarks of a skeleton: each joint's landmark at its projection (the ears
    either side of the head), the rest far away with confidence 0."""
    uv = np.full((len(MP_NAMES), 2), -1000.0)
    conf = np.zeros(len(MP_NAMES))
    for joint, marks in LANDMARK_JOINTS.items():
        p, _ = cam.project(X[JOINT_ID[joint]][None])
        for m in marks:
            uv[MP_NAMES.index(m)] = p[0] + (rng.normal(0, noise, 2) if rng is not None else 0.0)
            conf[MP_NAMES.index(m)] = 0.9
    return Keypoints(MP_NAMES, uv, conf)


def test_joint_observations_map_landmarks_to_the_contracts_joints() -> None:
    cam = _cameras()[0]
    X = _pose()
    obs = joint_observations(_keypoints(cam, X), 0.5)
    assert obs is not None and set(JOINT_NAMES[j] for j in obs.joints) == set(LANDMARK_JOINTS)
    assert "neck" not in {JOINT_NAMES[j] for j in obs.joints}
    uv, _ = cam.project(X)
    np.testing.assert_allclose(obs.uv, uv[obs.joints], atol=1e-9)
    low = _keypoints(cam, X)
    low.confidence[MP_NAMES.index("left_ear")] = 0.2  # the head's least landmark decides
    assert JOINT_ID["head"] not in joint_observations(low, 0.5).joints  # type: ignore[union-attr]
    assert joint_observations(Keypoints([], np.zeros((0, 2)), np.zeros(0)), 0.5) is None


def test_triangulation_takes_the_largest_agreeing_subset() -> None:
    cams = _cameras()
    X = _pose()
    obs = [joint_observations(_keypoints(c, X), 0.5) for c in cams]
    tri = triangulate(cams, obs, agree=0.02)
    for j, (p, n) in tri.items():
        assert n == 4 and np.linalg.norm(p - X[j]) < 1e-6
    # one camera sees the left and right wrists swapped: the other three agree and win
    bad = obs[1]
    assert bad is not None
    wl, wr = (int(np.flatnonzero(bad.joints == JOINT_ID[n])[0]) for n in ("wrist_left", "wrist_right"))
    bad.uv[[wl, wr]] = bad.uv[[wr, wl]]
    tri = triangulate(cams, obs, agree=0.02)
    for n in ("wrist_left", "wrist_right"):
        p, k = tri[JOINT_ID[n]]
        assert k == 3 and np.linalg.norm(p - X[JOINT_ID[n]]) < 1e-6
    # seen by one camera only: not triangulated
    only = [obs[0], None, None, None]
    assert triangulate(cams, only, agree=0.02) == {}


def test_keypoint_hypothesis_starts_at_the_triangulated_joints() -> None:
    cams = _cameras()
    X = _pose()
    tri = triangulate(cams, [joint_observations(_keypoints(c, X), 0.5) for c in cams], agree=0.02)
    Y = keypoint_hypothesis(tri, H, min_joints=8)
    assert Y is not None
    for j in tri:
        np.testing.assert_allclose(Y[j], X[j], atol=1e-6)
    assert np.linalg.norm(Y[JOINT_ID["neck"]] - X[JOINT_ID["neck"]]) < 0.03  # placed between shoulders and head
    assert keypoint_hypothesis({j: tri[j] for j in list(tri)[:5]}, H, min_joints=8) is None


def test_keypoint_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(4)
    cams = _cameras()
    X = _pose()
    views = Views(cams, [np.zeros((240, 320), np.uint8)] * 4, [_keypoints(c, X, 3.0, rng) for c in cams])
    c = cameras_from_views(views, 640, 0.5)
    p = FitParams(keypoint_robust=1e9)  # no robust weight: the residual is smooth
    Xs = X + rng.normal(0, 0.02, X.shape)

    def kp(v):
        rs, Js, _, _ = keypoint_block(p, v[:IH].reshape(NJ, 3), c)
        return np.concatenate(rs), np.concatenate(Js)

    x = np.concatenate([Xs.ravel(), [H, 1.0, 1.0]])
    r, Jm = kp(x)
    num = np.zeros_like(Jm)
    for i in range(IH):
        d = np.zeros_like(x)
        d[i] = 1e-6
        num[:, i] = (kp(x + d)[0] - kp(x - d)[0]) / 2e-6
    # the term differentiates the projection by forward differences of 1 mm and holds the metres
    # per pixel constant: a few per cent
    np.testing.assert_allclose(Jm[:, :IH], num[:, :IH], atol=0.03 * np.abs(num).max())
    assert len(r) == 2 * 13 * 4


def test_working_resolution_resamples_the_silhouette_and_the_camera_alike() -> None:
    cam = _cameras(1080, 1920, 1600.0)[0]
    X = _pose()
    sil = np.zeros((1920, 1080), np.uint8)
    uv, _ = cam.project(X)
    for u, v in np.round(uv).astype(int):
        sil[max(v - 30, 0):v + 30, max(u - 30, 0):u + 30] = 255
    assert working_scale(1080, 1920, 640) == pytest.approx(640 / 1920) and working_scale(320, 240, 640) == 1.0
    c = cameras_from_views(Views([cam], [sil], [_keypoints(cam, X)]), 640, 0.5)
    assert c.silhouettes[0].shape == (640, 360) and isinstance(c.models[0], ScaledCamera)
    small, _ = c.models[0].project(X)
    for u, v in np.round(small).astype(int):  # every joint lands inside the resampled silhouette
        assert c.silhouettes[0][v, u] == 255
    obs = c.keypoints[0]
    assert isinstance(obs, JointObservations)
    np.testing.assert_allclose(obs.uv, small[obs.joints], atol=1e-6)  # keypoints scaled with the camera
    same = cameras_from_views(Views([_cameras()[0]], [np.zeros((240, 320), np.uint8)]), 640, 0.5)
    assert same.models[0] is not None and not isinstance(same.models[0], ScaledCamera) and same.keypoints == []


def test_a_camera_that_took_the_back_for_the_front_is_mirrored() -> None:
    from voxpose_tracker.keypoints import mirror_if_swapped

    cams = _cameras()
    X = _pose()
    obs = [joint_observations(_keypoints(c, X), 0.5) for c in cams]
    assert all(o is not None for o in obs)
    obs[2] = obs[2].mirrored()  # type: ignore[union-attr]
    assert mirror_if_swapped(cams, obs, X + 0.01, margin=0.3) == 1  # the prediction, a centimetre off
    for c, o in zip(cams, obs, strict=True):
        uv, _ = c.project(X)
        np.testing.assert_allclose(o.uv, uv[o.joints], atol=1e-6)  # every camera's labels right again
    assert mirror_if_swapped(cams, obs, X, margin=0.3) == 0


def test_most_cameras_mirrored_means_the_model_is() -> None:
    from voxpose_tracker.fit.tracker import MIRROR
    from voxpose_tracker.keypoints import mirrored_cameras, model_mirrored

    cams = _cameras()
    X = _pose()
    obs = [joint_observations(_keypoints(c, X), 0.5) for c in cams]
    assert mirrored_cameras(cams, obs, X[MIRROR], margin=0.3) == list(range(len(cams)))
    assert model_mirrored(cams, obs, X[MIRROR], margin=0.3)  # every camera sees the other side
    assert not model_mirrored(cams, obs, X, margin=0.3)
    obs[0] = obs[0].mirrored()  # type: ignore[union-attr]
    assert not model_mirrored(cams, obs, X, margin=0.3)  # one camera of several: that camera's model
    assert not model_mirrored(cams[:1], obs[:1], X, margin=0.3)  # one camera alone cannot outvote the model


def test_the_mirror_image_is_fitted_with_its_own_sides() -> None:
    """The tracker's alternatives and fresh fits score a skeleton with each camera's keypoints
    exchanged where that skeleton explains them so, when at most half the cameras need it: with the
    cameras split (a person model without a face), a skeleton and its mirror image cost the same on
    the keypoints; keypoints that agree against a skeleton keep their sides."""
    from voxpose_tracker.factory import default_params
    from voxpose_tracker.fit.cameras import Cameras
    from voxpose_tracker.fit.tracker import MIRROR, FitTracker

    cams = _cameras()
    X = _pose()
    p = default_params("fit")
    tracker = FitTracker(p["fit_tracker"], p["fit"], p["acquisition"], p["hull"])
    sils = [np.zeros((240, 320), np.uint8)] * len(cams)
    split = [joint_observations(_keypoints(c, X), 0.5) for c in cams]
    split[1], split[3] = split[1].mirrored(), split[3].mirrored()  # type: ignore[union-attr]
    cameras = Cameras(cams, sils, list(split))
    for skeleton in (X, X[MIRROR]):
        sided = tracker._sided(cameras, skeleton)
        assert sided is not None and sided is not cameras
        for c, o in zip(cams, sided.keypoints, strict=True):
            uv, _ = c.project(skeleton)
            assert o is not None
            np.testing.assert_allclose(o.uv, uv[o.joints], atol=1e-6)  # labelled as the skeleton's sides
    assert [o.uv.tolist() for o in cameras.keypoints if o] == [o.uv.tolist() for o in split if o]  # a copy
    agreeing = Cameras(cams, sils, [joint_observations(_keypoints(c, X), 0.5) for c in cams])
    assert tracker._sided(agreeing, X[MIRROR]) is agreeing  # every camera against the mirror image: kept
