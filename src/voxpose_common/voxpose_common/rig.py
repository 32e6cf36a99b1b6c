"""The rig calibration file (contract section 2): loading, validation and writing.

World frame REP 103 (metres, z up); camera frame optical (x right, y down, z forward);
x_c = R x_w + T. Camera models themselves (projection) live in voxpose_common.camera_models.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from voxpose_common.text import counted

TSAI_KEYS = ("f", "kappa1", "cx", "cy", "sx", "dx", "dy")

# The studio's capture volume (min, max corners, m): the committed recordings' and the benchmarks'.
STUDIO_VOLUME = ((-1.75, -1.75, 0.0), (1.75, 1.75, 2.2))


class RigError(ValueError):
    """A rig file that cannot be used; the message says which camera and which field."""


@dataclass
class CameraSpec:
    """One camera of the rig, as written in the file."""

    name: str
    width: int
    height: int
    model: str  # "tsai" or "pinhole"
    intrinsics: dict[str, Any]  # tsai: f, kappa1, cx, cy, sx, dx, dy; pinhole: K (3x3), D (list)
    R: np.ndarray  # (3, 3) world -> camera
    T: np.ndarray  # (3,) metres
    image_topic: str = ""
    silhouette_topic: str = ""
    camera_info_topic: str = ""
    keypoints_topic: str = ""  # the camera's 2D keypoints (segmentation method person), voxpose_msgs/Keypoints2D
    frame_id: str = ""  # the camera's optical frame (REP 103), default <name>_optical_frame

    def __post_init__(self) -> None:
        self.image_topic = self.image_topic or f"/{self.name}/image_raw"
        self.silhouette_topic = self.silhouette_topic or f"/{self.name}/silhouette"
        self.camera_info_topic = self.camera_info_topic or f"/{self.name}/camera_info"
        self.keypoints_topic = self.keypoints_topic or f"/{self.name}/keypoints"
        self.frame_id = self.frame_id or f"{self.name}_optical_frame"

    @property
    def centre(self) -> np.ndarray:
        """Optical centre in world coordinates: -R^T T."""
        return -self.R.T @ self.T

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "width": self.width, "height": self.height, "model": self.model}
        if self.model == "tsai":
            d.update({k: float(self.intrinsics[k]) for k in TSAI_KEYS})
        else:
            d["K"] = [float(v) for v in np.asarray(self.intrinsics["K"]).ravel()]
            d["D"] = [float(v) for v in self.intrinsics["D"]]
        d["R"] = [float(v) for v in self.R.ravel()]
        d["T"] = [float(v) for v in self.T]
        for key, default in (("image_topic", "image_raw"), ("silhouette_topic", "silhouette"),
                             ("keypoints_topic", "keypoints")):
            if getattr(self, key) != f"/{self.name}/{default}":
                d[key] = getattr(self, key)
        if self.frame_id != f"{self.name}_optical_frame":
            d["frame_id"] = self.frame_id
        return d

    def camera_info_fields(self) -> dict[str, Any]:
        """sensor_msgs/CameraInfo fields (width, height, distortion_model, d, k, r, p) of this
        camera. A Tsai camera is given as its plumb_bob approximation: fx = sx f / dx, fy = f / dy,
        (cx, cy) = (C_x, C_y), D = [-kappa1 f^2, 0, 0, 0, 0] (first-order inverse of eq. 1)."""
        if self.model == "tsai":
            p = self.intrinsics
            fx, fy = p["sx"] * p["f"] / p["dx"], p["f"] / p["dy"]
            K = np.array([[fx, 0, p["cx"]], [0, fy, p["cy"]], [0, 0, 1]], float)
            D = np.array([-p["kappa1"] * p["f"] ** 2, 0, 0, 0, 0], float)
        else:
            K = np.asarray(self.intrinsics["K"], float).reshape(3, 3)
            D = np.asarray(self.intrinsics["D"], float)
        P = np.hstack([K, np.zeros((3, 1))])
        return {"width": self.width, "height": self.height,
                "distortion_model": "plumb_bob" if len(D) <= 5 else "rational_polynomial",
                "d": D, "k": K.ravel(), "r": np.eye(3).ravel(), "p": P.ravel()}


@dataclass
class Rig:
    """All cameras plus the world frame id."""

    frame_id: str
    cameras: list[CameraSpec] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)  # other top-level keys, kept on write
    # the capture volume (min corner, max corner), metres, world frame; None: not in the file
    volume: tuple[np.ndarray, np.ndarray] | None = None

    def camera(self, name: str) -> CameraSpec:
        for c in self.cameras:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"frame_id": self.frame_id, **self.extra}
        if self.volume is not None:
            d["volume"] = {"min": [float(v) for v in self.volume[0]], "max": [float(v) for v in self.volume[1]]}
        return {**d, "cameras": [c.to_dict() for c in self.cameras]}


def _floats(value: Any, n: int, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise RigError(f"{where}: expected {counted(n, 'number')}, got {value!r}") from exc
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise RigError(f"{where}: expected {counted(n, 'finite number')}, got {value!r}")
    return arr


def parse_camera(d: Any, index: int) -> CameraSpec:
    """Validate one camera entry of the rig file."""
    if not isinstance(d, dict):
        raise RigError(f"cameras[{index}]: expected a mapping, got {type(d).__name__}")
    name = d.get("name")
    if not isinstance(name, str) or not name or "/" in name:
        raise RigError(f"cameras[{index}]: 'name' must be a non-empty string without '/', got {name!r}")
    where = f"camera '{name}'"
    missing = [k for k in ("width", "height") if k not in d]
    if missing:
        raise RigError(f"{where}: {' and '.join(repr(k) for k in missing)} {'is' if len(missing) == 1 else 'are'} "
                       "missing (the image size in pixels)")
    try:
        width, height = int(d["width"]), int(d["height"])
    except (TypeError, ValueError) as exc:
        raise RigError(f"{where}: 'width' and 'height' must be integers, got {d['width']!r} and "
                       f"{d['height']!r}") from exc
    if width <= 0 or height <= 0:
        raise RigError(f"{where}: width and height must be positive")
    model = str(d.get("model", "")).lower()
    if model == "tsai":
        missing = [k for k in TSAI_KEYS if k not in d]
        if missing:
            raise RigError(f"{where}: the Tsai model needs {', '.join(missing)}: missing")
        intr: dict[str, Any] = {k: float(_floats(d[k], 1, f"{where}: {k}")[0]) for k in TSAI_KEYS}
        for k in ("f", "sx", "dx", "dy"):
            if intr[k] <= 0:
                raise RigError(f"{where}: {k} must be positive, got {intr[k]}")
    elif model == "pinhole":
        if "K" not in d:
            raise RigError(f"{where}: the pinhole model needs K (9 numbers, row-major): missing")
        K = _floats(d["K"], 9, f"{where}: K").reshape(3, 3)
        D = [float(v) for v in d.get("D", [0, 0, 0, 0, 0])]
        if len(D) not in (4, 5, 8):
            raise RigError(f"{where}: D must have 4, 5 or 8 coefficients (plumb_bob / rational_polynomial)")
        intr = {"K": K, "D": D}
    else:
        raise RigError(f"{where}: 'model' must be 'tsai' or 'pinhole', got {d.get('model')!r}")
    missing = [k for k in ("R", "T") if k not in d]
    if missing:
        raise RigError(f"{where}: {' and '.join(missing)} missing (R: 9 numbers, row-major; T: 3 numbers)")
    R = _floats(d["R"], 9, f"{where}: R").reshape(3, 3)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise RigError(f"{where}: R is not a rotation matrix (R R^T != I or det < 0)")
    T = _floats(d["T"], 3, f"{where}: T")
    return CameraSpec(
        name=name, width=width, height=height, model=model, intrinsics=intr, R=R, T=T,
        image_topic=str(d.get("image_topic", "")), silhouette_topic=str(d.get("silhouette_topic", "")),
        camera_info_topic=str(d.get("camera_info_topic", "")), frame_id=str(d.get("frame_id", "")),
        keypoints_topic=str(d.get("keypoints_topic", "")),
    )


def parse_rig(data: Any) -> Rig:
    """Validate a parsed rig mapping (contract section 2)."""
    if not isinstance(data, dict):
        raise RigError("the rig file must be a mapping with 'frame_id' and 'cameras'")
    cams = data.get("cameras")
    if not isinstance(cams, list) or len(cams) < 2:
        raise RigError("the rig needs a 'cameras' list with two or more cameras")
    cameras = [parse_camera(c, i) for i, c in enumerate(cams)]
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise RigError(f"camera names must be unique, got {names}")
    extra = {k: v for k, v in data.items() if k not in ("frame_id", "cameras", "volume")}
    return Rig(frame_id=str(data.get("frame_id", "world")), cameras=cameras, extra=extra,
               volume=parse_volume(data["volume"]) if "volume" in data else None)


def parse_volume(d: Any) -> tuple[np.ndarray, np.ndarray]:
    """The rig's optional `volume: {min: [x, y, z], max: [x, y, z]}` (metres, world frame)."""
    if not isinstance(d, dict) or "min" not in d or "max" not in d:
        raise RigError("volume: expected a mapping with 'min' and 'max' (3 numbers each, metres)")
    lo, hi = _floats(d["min"], 3, "volume: min"), _floats(d["max"], 3, "volume: max")
    if np.any(hi <= lo):
        raise RigError(f"volume: max {hi.tolist()} must exceed min {lo.tolist()} on every axis")
    return lo, hi


def load_rig(path: str | Path) -> Rig:
    """Read and validate a rig file; RigError with a one-line reason when it cannot be used."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise RigError(f"cannot read rig file {p}: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RigError(f"rig file {p} is not valid YAML: {str(exc).splitlines()[0]}") from exc
    return parse_rig(data)


def save_rig(rig: Rig, path: str | Path) -> None:
    """Write a rig file that load_rig reads back to the same cameras."""
    Path(path).write_text(yaml.safe_dump(rig.to_dict(), sort_keys=False, default_flow_style=None))
