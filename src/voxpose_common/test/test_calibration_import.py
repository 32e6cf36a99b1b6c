"""Calibration import: a known rig written in every format (by writers independent of the
importer: cv2.FileStorage, cv2.Rodrigues, yaml and TOML text) and imported back projects world
points to the same pixels within 0.01 px; a y-up world becomes z up; missing fields are named."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml

from voxpose_common.calibration_import import import_rig, up_rotation
from voxpose_common.rig import CameraSpec, Rig, RigError


def look_at(centre: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, T (x_c = R x_w + T) of an optical frame at centre looking at target, z up in the world."""
    z = target - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ centre


def known_rig() -> Rig:
    cams = []
    for i, ang in enumerate(np.radians([30, 120, 210, 300])):
        R, T = look_at(np.array([3.2 * np.cos(ang), 3.2 * np.sin(ang), 1.8 + 0.2 * i]), np.array([0, 0, 1.0]))
        K = np.array([[410.0 + 5 * i, 0, 318.0 + i], [0, 405.0 + 3 * i, 242.0 - i], [0, 0, 1]])
        D = [-0.21 + 0.01 * i, 0.05, 0.001, -0.0005, -0.01]
        cams.append(CameraSpec(f"cam{i}", 640, 480, "pinhole", {"K": K, "D": D}, R, T))
    return Rig("world", cams)


def pixels(spec: CameraSpec, points: np.ndarray) -> np.ndarray:
    """Independent reference projection: OpenCV's projectPoints (plumb_bob)."""
    rvec, _ = cv2.Rodrigues(spec.R)
    uv, _ = cv2.projectPoints(points, rvec, spec.T, np.asarray(spec.intrinsics["K"]), np.asarray(spec.intrinsics["D"]))
    return uv.reshape(-1, 2)


POINTS = np.random.default_rng(3).uniform([-1, -1, 0], [1, 1, 2], (200, 3))


def write_opencv(rig: Rig, d) -> list:
    files = []
    for c in rig.cameras:
        fs = cv2.FileStorage(str(d / f"{c.name}.yaml"), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", c.width)
        fs.write("image_height", c.height)
        fs.write("camera_matrix", np.asarray(c.intrinsics["K"]))
        fs.write("distortion_coefficients", np.asarray(c.intrinsics["D"]).reshape(1, -1))
        fs.write("rvec", cv2.Rodrigues(c.R)[0])
        fs.write("tvec", c.T.reshape(3, 1))
        fs.release()
        files.append(d / f"{c.name}.yaml")
    return files


def write_camera_info(rig: Rig, d) -> tuple[list, object]:
    files, ext = [], {}
    for c in rig.cameras:
        K = np.asarray(c.intrinsics["K"])
        info = {"image_width": c.width, "image_height": c.height, "camera_name": c.name,
                "camera_matrix": {"rows": 3, "cols": 3, "data": K.ravel().tolist()},
                "distortion_model": "plumb_bob",
                "distortion_coefficients": {"rows": 1, "cols": 5, "data": list(c.intrinsics["D"])},
                "rectification_matrix": {"rows": 3, "cols": 3, "data": np.eye(3).ravel().tolist()},
                "projection_matrix": {"rows": 3, "cols": 4, "data": np.hstack([K, np.zeros((3, 1))]).ravel().tolist()}}
        (d / f"{c.name}.yaml").write_text(yaml.safe_dump(info))
        files.append(d / f"{c.name}.yaml")
        ext[c.name] = {"R": c.R.ravel().tolist(), "T": c.T.tolist()}
    (d / "extrinsics.yaml").write_text(yaml.safe_dump(ext))
    return files, d / "extrinsics.yaml"


def write_toml(rig: Rig, d) -> list:
    text = []
    for i, c in enumerate(rig.cameras):
        K = np.asarray(c.intrinsics["K"])
        D = c.intrinsics["D"][:4]  # Pose2Sim / anipose: k1, k2, p1, p2
        text += [f"[cam_{i + 1}]", f'name = "{c.name}"', f"size = [ {c.width}.0, {c.height}.0,]",
                 "matrix = [ " + ", ".join("[ " + ", ".join(repr(float(v)) for v in row) + ",]" for row in K) + ",]",
                 "distortions = [ " + ", ".join(repr(float(v)) for v in D) + ",]",
                 "rotation = [ " + ", ".join(repr(float(v)) for v in cv2.Rodrigues(c.R)[0].ravel()) + ",]",
                 "translation = [ " + ", ".join(repr(float(v)) for v in c.T) + ",]", "fisheye = false", ""]
    text += ["[metadata]", "adjusted = false", "error = 0.0"]
    (d / "calib.toml").write_text("\n".join(text) + "\n")
    return [d / "calib.toml"]


def write_kalibr(rig: Rig, d) -> list:
    chain = {}
    for i, c in enumerate(rig.cameras):
        K = np.asarray(c.intrinsics["K"])
        entry = {"camera_model": "pinhole", "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
                 "distortion_model": "radtan", "distortion_coeffs": [float(v) for v in c.intrinsics["D"][:4]],
                 "resolution": [c.width, c.height], "rostopic": f"/{c.name}/image_raw"}
        if i > 0:  # this camera from the previous one: x_i = R_i R_{i-1}^T (x_{i-1} - T_{i-1}) + T_i
            p = rig.cameras[i - 1]
            M = np.eye(4)
            M[:3, :3] = c.R @ p.R.T
            M[:3, 3] = c.T - c.R @ p.R.T @ p.T
            entry["T_cn_cnm1"] = M.tolist()
        chain[c.name] = entry
    (d / "camchain.yaml").write_text(yaml.safe_dump(chain))
    return [d / "camchain.yaml"]


def four_coefficients(rig: Rig) -> Rig:
    for c in rig.cameras:
        c.intrinsics["D"] = list(c.intrinsics["D"][:4]) + [0.0]
    return rig


@pytest.mark.parametrize("fmt", ["opencv", "camera_info", "toml", "kalibr"])
def test_every_format_imports_to_the_same_projections(fmt, tmp_path) -> None:
    rig = known_rig() if fmt in ("opencv", "camera_info") else four_coefficients(known_rig())
    ext = None
    if fmt == "opencv":
        files = write_opencv(rig, tmp_path)
    elif fmt == "camera_info":
        files, ext = write_camera_info(rig, tmp_path)
    elif fmt == "toml":
        files = write_toml(rig, tmp_path)
    else:
        files = write_kalibr(rig, tmp_path)
    got = import_rig(fmt, files, ext)
    assert got.names == rig.names
    if fmt == "kalibr":
        # Kalibr's world is cam0's frame: compare with the known rig expressed in it
        pts_cam0 = (rig.cameras[0].R @ POINTS.T).T + rig.cameras[0].T
        for want, have in zip(rig.cameras, got.cameras, strict=True):
            assert np.abs(pixels(want, POINTS) - pixels(have, pts_cam0)).max() < 0.01
        return
    for want, have in zip(rig.cameras, got.cameras, strict=True):
        assert (have.width, have.height) == (640, 480)
        assert np.abs(pixels(want, POINTS) - pixels(have, POINTS)).max() < 0.01


def test_a_y_up_world_becomes_z_up(tmp_path) -> None:
    """The known rig written in a y-up world (x_old = (x, z, -y)) imports with --up y to the same
    projections of the same physical points, and camera heights are on z again."""
    rig = known_rig()
    W = up_rotation("y")
    assert np.allclose(W @ [0, 1, 0], [0, 0, 1]) and np.isclose(np.linalg.det(W), 1)
    for c in rig.cameras:  # x_c = R x_new + T = R W x_old + T
        c.R = c.R @ W
    files = write_opencv(rig, tmp_path)
    got = import_rig("opencv", files, up="y")
    for want, have in zip(known_rig().cameras, got.cameras, strict=True):
        assert np.abs(pixels(want, POINTS) - pixels(have, POINTS)).max() < 0.01
        assert np.allclose(have.centre, want.centre, atol=1e-9) and have.centre[2] > 1.5


def test_a_missing_field_names_the_field_and_the_camera(tmp_path) -> None:
    files = write_toml(four_coefficients(known_rig()), tmp_path)
    text = files[0].read_text().split("\n")
    text = [ln for ln in text if not (ln.startswith("rotation") and text.index(ln) < 10)]
    files[0].write_text("\n".join(text))
    with pytest.raises(RigError, match=r"camera 'cam0' \(calib.toml \[cam_1\]\): missing field rotation"):
        import_rig("toml", files)
    files, ext = write_camera_info(known_rig(), tmp_path)
    with pytest.raises(RigError, match="need --extrinsics"):
        import_rig("camera_info", files)
    with pytest.raises(RigError, match="--up must be one of"):
        import_rig("opencv", write_opencv(known_rig(), tmp_path), up="w")


def test_import_writes_a_rig_file_that_loads(tmp_path) -> None:
    """What `voxpose rig import` does: import, save, load back, same projections."""
    from voxpose_common.rig import load_rig, save_rig

    rig = four_coefficients(known_rig())
    got = import_rig("toml", write_toml(rig, tmp_path))
    save_rig(got, tmp_path / "rig.yaml")
    back = load_rig(tmp_path / "rig.yaml")
    for want, have in zip(rig.cameras, back.cameras, strict=True):
        assert np.abs(pixels(want, POINTS) - pixels(have, POINTS)).max() < 0.01
