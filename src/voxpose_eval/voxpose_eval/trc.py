"""OpenSim / Pose2Sim TRC files (tab-separated marker trajectories) as reference joints.

Layout: line 1 `PathFileType ...`; line 2 the names of line 3's values (DataRate, CameraRate,
NumFrames, NumMarkers, Units, ...); line 4 `Frame#`, `Time` and the marker names (each over its X,
Y and Z columns); line 5 the X1 Y1 Z1 ... labels; then one row per frame. Empty cells are missing
values (NaN). Units m or mm (read as metres).

The TRC's axes are its own (OpenSim: y up); `axes` maps them to the world frame of the rig:
"zxy" means world = (trc_z, trc_x, trc_y); a minus sign flips one ("x-zy": (trc_x, -trc_z, trc_y)).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# the contract's joints a Pose2Sim / OpenPose TRC names (the 12 limb joints; its Head and Neck are
# OpenPose's keypoints, not the contract's head centre and neck)
TRC_JOINTS = {
    "shoulder_left": "LShoulder", "shoulder_right": "RShoulder", "elbow_left": "LElbow", "elbow_right": "RElbow",
    "wrist_left": "LWrist", "wrist_right": "RWrist", "hip_left": "LHip", "hip_right": "RHip",
    "knee_left": "LKnee", "knee_right": "RKnee", "ankle_left": "LAnkle", "ankle_right": "RAnkle",
}
UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}


class TrcError(ValueError):
    """A TRC file that cannot be used, in one line."""


@dataclass
class Trc:
    """A TRC's markers: names, positions (frames, markers, 3) in metres in the world frame (after
    the axis mapping; NaN where missing), the frame rate (Hz) and each row's time (s)."""

    markers: list[str]
    positions: np.ndarray
    rate: float
    times: np.ndarray

    def marker(self, name: str) -> np.ndarray:
        """(frames, 3) of one marker."""
        return self.positions[:, self.markers.index(name)]


def axis_mapping(axes: str) -> tuple[np.ndarray, np.ndarray]:
    """(indices, signs) with world[k] = signs[k] * trc[indices[k]], from "zxy", "x-zy", ..."""
    parts = re.fullmatch(r"\s*(-?)([xyz])\s*,?\s*(-?)([xyz])\s*,?\s*(-?)([xyz])\s*", axes.lower())
    if not parts or sorted(parts.groups()[1::2]) != ["x", "y", "z"]:
        raise TrcError(f"axes {axes!r}: give the TRC axis of world x, y and z, each once, e.g. zxy or x-zy")
    signs = np.array([-1.0 if s else 1.0 for s in parts.groups()[0::2]])
    return np.array(["xyz".index(a) for a in parts.groups()[1::2]]), signs


def _header(lines: list[str], path: Path) -> tuple[dict[str, str], list[str]]:
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise TrcError(f"{path} is not a TRC file (no PathFileType line)")
    keys, values = lines[1].rstrip("\r\n").split("\t"), lines[2].rstrip("\r\n").split("\t")
    info = dict(zip((k.strip() for k in keys), (v.strip() for v in values), strict=False))
    names = lines[3].rstrip("\r\n").split("\t")
    if names[:2] != ["Frame#", "Time"]:
        raise TrcError(f"{path}: line 4 must start with Frame# and Time")
    markers = [n.strip() for n in names[2::3]]
    return info, [m for m in markers if m]


def read_trc(path: str | Path, axes: str = "xyz") -> Trc:
    """The TRC's markers in the world frame (axes: see the module), metres. TrcError in one line."""
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise TrcError(f"cannot read {path}: {exc.strerror or exc}") from exc
    info, markers = _header(lines, path)
    scale = UNITS.get(info.get("Units", "m").lower())
    if scale is None:
        raise TrcError(f"{path}: units {info.get('Units')!r} (want m, cm or mm)")
    try:
        rate = float(info.get("DataRate", "nan"))
    except ValueError as exc:
        raise TrcError(f"{path}: DataRate {info.get('DataRate')!r} is not a number") from exc
    index, signs = axis_mapping(axes)
    rows = [ln.split("\t") for ln in lines[5:] if ln.strip()]
    data = np.full((len(rows), len(markers), 3), np.nan)
    times = np.full(len(rows), np.nan)
    width = 1 + 3 * len(markers)  # Time, then X Y Z of each marker
    for i, cells in enumerate(rows):
        try:
            values = [float(c) if c.strip() else np.nan for c in cells[1:1 + width]]
        except ValueError as exc:
            raise TrcError(f"{path}: row {i + 1} of the data: {exc}") from exc
        values += [np.nan] * (width - len(values))
        times[i] = values[0]
        data[i] = np.reshape(values[1:], (len(markers), 3))
    if not np.isfinite(rate) or rate <= 0:
        raise TrcError(f"{path}: no frame rate (DataRate)")
    return Trc(markers, data[:, :, index] * signs * scale, rate, times)
