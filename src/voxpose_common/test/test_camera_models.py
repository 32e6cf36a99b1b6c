"""Camera models against independent references: OpenCV projectPoints and eq. 1 evaluated directly."""

from __future__ import annotations

import cv2
import numpy as np

from voxpose_common.camera_models import PinholeCamera, TsaiCamera
from voxpose_common.rig import parse_camera


def _look_at(eye, target):
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ np.asarray(eye, float)


R, T = _look_at(np.array([2.5, 2.5, 2.5]), [0, 0, 1])
TSAI = {"name": "c", "width": 320, "height": 240, "model": "tsai", "f": 0.0045, "kappa1": 900.0, "cx": 161.3,
        "cy": 118.7, "sx": 1.02, "dx": 2.4e-5, "dy": 2.4e-5, "R": R.ravel().tolist(), "T": T.tolist()}
PTS = np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 2], (500, 3))


def test_pinhole_matches_opencv_project_points() -> None:
    D = [-0.21, 0.05, 0.001, -0.002, 0.01]
    K = [300.0, 0.0, 158.0, 0.0, 305.0, 122.0, 0.0, 0.0, 1.0]
    cam = PinholeCamera(parse_camera({"name": "p", "width": 320, "height": 240, "model": "pinhole", "K": K, "D": D,
                                      "R": R.ravel().tolist(), "T": T.tolist()}, 0))
    uv, z = cam.project(PTS)
    ref, _ = cv2.projectPoints(PTS, cv2.Rodrigues(R)[0], T, np.array(K).reshape(3, 3), np.array(D))
    assert np.all(z > 0)
    np.testing.assert_allclose(uv, ref[:, 0, :], atol=1e-6)
    xn, yn = cam.pixel_to_normalized(uv[:, 0], uv[:, 1])
    xn_ref, yn_ref, _ = cam.normalized(PTS)
    np.testing.assert_allclose(np.stack([xn, yn], 1), np.stack([xn_ref, yn_ref], 1), atol=1e-7)


def test_tsai_inversion_satisfies_eq1_to_a_hundredth_of_a_pixel() -> None:
    cam = TsaiCamera(parse_camera(TSAI, 0))
    uv, _ = cam.project(PTS)
    # direct evaluation of eq. 1 from the pixels back to undistorted sensor coordinates
    xd = (uv[:, 0] - TSAI["cx"]) * TSAI["dx"] / TSAI["sx"]
    yd = (uv[:, 1] - TSAI["cy"]) * TSAI["dy"]
    k = 1 + TSAI["kappa1"] * (xd**2 + yd**2)
    xu_f, yu_f, _ = cam.normalized(PTS)
    err_px = np.hypot((xd * k / TSAI["f"] - xu_f) * TSAI["f"] / TSAI["dx"], (yd * k / TSAI["f"] - yu_f) * TSAI["f"] / TSAI["dy"])
    assert err_px.max() < 0.01


def test_tsai_round_trip_and_rays() -> None:
    cam = TsaiCamera(parse_camera(TSAI, 0))
    uv, z = cam.project(PTS)
    centre, d = cam.ray(uv[:, 0], uv[:, 1])
    along = (PTS - centre) @ np.eye(3)
    t = np.sum(along * d, axis=1)
    np.testing.assert_allclose(centre + d * t[:, None], PTS, atol=1e-6)


def test_new_extrinsics_move_the_projection() -> None:
    cam = TsaiCamera(parse_camera(TSAI, 0))
    before, _ = cam.project(PTS[:5])
    R2, T2 = _look_at(np.array([-2.5, 2.5, 2.5]), [0, 0, 1])
    cam.set_extrinsics(R2, T2)
    moved, _ = cam.project(PTS[:5])
    ref = TsaiCamera(parse_camera(dict(TSAI, R=R2.ravel().tolist(), T=T2.tolist()), 0)).project(PTS[:5])[0]
    np.testing.assert_allclose(moved, ref)
    assert np.abs(moved - before).max() > 10
