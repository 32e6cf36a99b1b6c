"""Calibrations people have -> the rig file (`voxpose rig import`).

Formats (every camera becomes a `pinhole` camera: K and plumb_bob D, R and T with
x_c = R x_w + T):
- `opencv`: one OpenCV FileStorage file (YAML or XML) per camera, as cv2 calibration scripts
  write: camera_matrix (or K), distortion_coefficients (or D / dist_coeffs), image_width and
  image_height (or image_size), and the extrinsics as rvec/tvec (Rodrigues) or R/T; the camera is
  named after the file.
- `camera_info`: ROS camera_calibration's YAML (image_width, image_height, camera_name,
  camera_matrix, distortion_model plumb_bob, distortion_coefficients) per camera, plus an
  `--extrinsics` YAML mapping each camera name to R/T (or rvec/tvec).
- `toml`: the calibration TOML of Pose2Sim and anipose: a table per camera with name, size
  [w, h], matrix, distortions [k1, k2, p1, p2], rotation (Rodrigues) and translation.
- `kalibr`: Kalibr's camchain YAML: cam0, cam1, ... with intrinsics [fu, fv, pu, pv],
  distortion_coeffs (radtan), resolution and T_cn_cnm1 (this camera from the previous one); the
  world frame is cam0's.

A world frame that is not z up (many calibrations are y up; Kalibr's is cam0's optical frame) is
turned to REP 103 with `up`: the old world axis that points up (x, y, z, -x, -y, -z) becomes +z.
A missing field is an error naming the field and the camera.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from voxpose_common.rig import CameraSpec, Rig, RigError
from voxpose_common.text import counted

FORMATS = ("opencv", "camera_info", "toml", "kalibr")


def rodrigues(rvec: Any) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle, radians), as cv2.Rodrigues."""
    r = np.asarray(rvec, float).reshape(3)
    theta = float(np.linalg.norm(r))
    if theta < 1e-12:
        return np.eye(3)
    k = r / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def up_rotation(up: str) -> np.ndarray:
    """W with x_new = W x_old, turning the old world's `up` axis into +z (a proper rotation)."""
    axes = {"x": 0, "y": 1, "z": 2}
    u = up.strip().lower()
    sign = -1.0 if u.startswith("-") else 1.0
    if u.lstrip("+-") not in axes:
        raise RigError(f"--up must be one of x, y, z, -x, -y, -z, not {up!r}")
    old_up = np.zeros(3)
    old_up[axes[u.lstrip('+-')]] = sign
    z = np.array([0.0, 0.0, 1.0])
    if np.allclose(old_up, z):
        return np.eye(3)
    if np.allclose(old_up, -z):
        return np.diag([1.0, -1.0, -1.0])  # half a turn about x
    axis = np.cross(old_up, z)
    return rodrigues(axis / np.linalg.norm(axis) * np.pi / 2)


def _need(d: dict, keys: tuple[str, ...], where: str) -> Any:
    for k in keys:
        if k in d and d[k] is not None:
            return d[k]
    raise RigError(f"{where}: missing field {' / '.join(keys)}")


def _matrix(value: Any, n: int, where: str, name: str) -> np.ndarray:
    if isinstance(value, dict):  # {rows, cols, data} (camera_info, OpenCV YAML written by hand)
        value = value.get("data")
    try:
        arr = np.asarray(value, float).ravel()
    except (TypeError, ValueError) as exc:
        raise RigError(f"{where}: {name} is not numeric") from exc
    if arr.size != n:
        raise RigError(f"{where}: {name} must have {counted(n, 'number')}, has {arr.size}")
    return arr


def _distortion(value: Any, where: str) -> list[float]:
    d = [float(v) for v in np.asarray(value if not isinstance(value, dict) else value.get("data"), float).ravel()]
    if len(d) not in (4, 5, 8):
        raise RigError(f"{where}: distortion must have 4, 5 or 8 coefficients, has {len(d)}")
    return d + [0.0] * (5 - len(d)) if len(d) == 4 else d


def _extrinsics(d: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    if any(k in d for k in ("rvec", "rotation_vector")):
        R = rodrigues(_matrix(_need(d, ("rvec", "rotation_vector"), where), 3, where, "rvec"))
    else:
        R = _matrix(_need(d, ("R", "rotation", "rotation_matrix", "rvec"), where), 9, where, "R").reshape(3, 3)
    T = _matrix(_need(d, ("T", "tvec", "translation", "translation_vector"), where), 3, where, "T")
    return R, T


def _camera(name: str, width: Any, height: Any, K: np.ndarray, D: list[float], R: np.ndarray, T: np.ndarray,
            where: str) -> CameraSpec:
    try:
        w, h = int(width), int(height)
    except (TypeError, ValueError) as exc:
        raise RigError(f"{where}: image width and height must be integers") from exc
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise RigError(f"{where}: the rotation is not a rotation matrix")
    return CameraSpec(name=name, width=w, height=h, model="pinhole", intrinsics={"K": K.reshape(3, 3), "D": D},
                      R=R, T=np.asarray(T, float))


def _read_opencv(path: Path) -> CameraSpec:
    import cv2

    where = f"camera '{path.stem}' ({path.name})"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        raise RigError(f"{where}: OpenCV cannot read the file")
    try:
        def get(key: str) -> Any:
            node = fs.getNode(key)
            if node.empty() or node.isNone():
                return None
            if node.isInt() or node.isReal():
                return node.real()
            if node.isSeq():
                return [node.at(i).real() for i in range(node.size())]
            return node.mat()  # an opencv-matrix

        values = {k: get(k) for k in ("camera_matrix", "K", "distortion_coefficients", "D", "dist_coeffs",
                                      "image_width", "image_height", "rvec", "tvec", "R", "T")}
        size = fs.getNode("image_size")
        if not size.empty():
            values["image_width"], values["image_height"] = (size.at(0).real(), size.at(1).real())
    finally:
        fs.release()
    values = {k: v for k, v in values.items() if v is not None}
    K = _matrix(_need(values, ("camera_matrix", "K"), where), 9, where, "camera_matrix")
    D = _distortion(_need(values, ("distortion_coefficients", "D", "dist_coeffs"), where), where)
    R, T = _extrinsics(values, where)
    return _camera(path.stem, _need(values, ("image_width",), where), _need(values, ("image_height",), where),
                   K, D, R, T, where)


def _read_camera_info(path: Path, extrinsics: dict) -> CameraSpec:
    d = yaml.safe_load(path.read_text()) or {}
    name = str(d.get("camera_name") or path.stem)
    where = f"camera '{name}' ({path.name})"
    model = str(d.get("distortion_model", "plumb_bob"))
    if model not in ("plumb_bob", "rational_polynomial"):
        raise RigError(f"{where}: distortion_model {model} (plumb_bob or rational_polynomial only)")
    K = _matrix(_need(d, ("camera_matrix",), where), 9, where, "camera_matrix")
    D = _distortion(_need(d, ("distortion_coefficients",), where), where)
    if name not in extrinsics:
        raise RigError(f"{where}: no extrinsics for it in the extrinsics file (names: {sorted(extrinsics)})")
    R, T = _extrinsics(extrinsics[name], f"{where} extrinsics")
    return _camera(name, _need(d, ("image_width",), where), _need(d, ("image_height",), where), K, D, R, T, where)


def _read_toml(path: Path) -> list[CameraSpec]:
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise RigError(f"{path}: not valid TOML: {exc}") from exc
    cams = []
    for key, d in data.items():
        if not isinstance(d, dict) or key == "metadata":
            continue
        name = str(d.get("name", key))
        where = f"camera '{name}' ({path.name} [{key}])"
        size = _need(d, ("size",), where)
        K = _matrix(_need(d, ("matrix",), where), 9, where, "matrix")
        D = _distortion(_need(d, ("distortions",), where), where)
        R = rodrigues(_matrix(_need(d, ("rotation",), where), 3, where, "rotation"))
        T = _matrix(_need(d, ("translation",), where), 3, where, "translation")
        cams.append(_camera(name, size[0], size[1], K, D, R, T, where))
    return cams


def _read_kalibr(path: Path) -> list[CameraSpec]:
    data = yaml.safe_load(path.read_text()) or {}
    cams = []
    R_prev, T_prev = np.eye(3), np.zeros(3)
    for i, key in enumerate(sorted((k for k in data if str(k).startswith("cam")), key=lambda k: int(str(k)[3:]))):
        d = data[key]
        where = f"camera '{key}' ({path.name})"
        model = str(d.get("camera_model", "pinhole"))
        if model != "pinhole" or str(d.get("distortion_model", "radtan")) not in ("radtan", "none"):
            raise RigError(f"{where}: {model}/{d.get('distortion_model')} (pinhole with radtan only)")
        fu, fv, pu, pv = _matrix(_need(d, ("intrinsics",), where), 4, where, "intrinsics")
        K = np.array([fu, 0, pu, 0, fv, pv, 0, 0, 1], float)
        D = _distortion(d.get("distortion_coeffs", [0, 0, 0, 0]), where)
        res = _need(d, ("resolution",), where)
        if i == 0:
            R, T = np.eye(3), np.zeros(3)  # the world frame is cam0's
        else:
            M = _matrix(_need(d, ("T_cn_cnm1",), where), 16, where, "T_cn_cnm1").reshape(4, 4)
            R, T = M[:3, :3] @ R_prev, M[:3, :3] @ T_prev + M[:3, 3]
        cams.append(_camera(str(key), res[0], res[1], K, D, R, T, where))
        R_prev, T_prev = R, T
    if not cams:
        raise RigError(f"{path}: no cam0, cam1, ... entries (not a Kalibr camchain)")
    return cams


def import_rig(fmt: str, files: list[Path], extrinsics: Path | None = None, up: str = "z",
               frame_id: str = "world") -> Rig:
    """A rig from calibration files of format `fmt` (see the module docstring)."""
    if fmt not in FORMATS:
        raise RigError(f"unknown format {fmt!r} (one of {', '.join(FORMATS)})")
    for f in files:
        if not Path(f).is_file():
            raise RigError(f"calibration file {f} not found")
    if fmt == "opencv":
        cams = [_read_opencv(Path(f)) for f in files]
    elif fmt == "camera_info":
        if extrinsics is None or not Path(extrinsics).is_file():
            raise RigError("camera_info files need --extrinsics FILE (camera name -> R/T or rvec/tvec)")
        ext = yaml.safe_load(Path(extrinsics).read_text()) or {}
        cams = [_read_camera_info(Path(f), ext) for f in files]
    elif fmt == "toml":
        cams = [c for f in files for c in _read_toml(Path(f))]
    else:
        cams = [c for f in files for c in _read_kalibr(Path(f))]
    W = up_rotation(up)
    for c in cams:  # x_c = R x_old + T = (R W^T) x_new + T
        c.R = c.R @ W.T
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise RigError(f"camera names must be unique, got {names}")
    if len(cams) < 2:
        raise RigError(f"a rig needs two or more cameras, the files hold {len(cams)}")
    return Rig(frame_id=frame_id, cameras=cams)
