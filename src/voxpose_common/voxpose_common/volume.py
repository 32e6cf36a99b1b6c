"""The capture volume, defined once: the parameters' box, else the rig's own (`volume` in the rig
file), else where every camera sees, above the floor. Carving carves it; the tracker refuses grids
that do not lie in it; no ROS."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from voxpose_common.camera_models import CameraModel
from voxpose_common.rig import Rig


def overlap_volume(cameras: Sequence[CameraModel], step: float = 0.1, floor: float = 0.0,
                   margin_px: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of the points above the floor (z >= floor) that every camera sees (in front of
    it, inside its image by margin_px), sampled every `step` m over the box of the camera centres
    widened by half its size (the common view reaches past the cameras) and up to twice the
    highest camera. ValueError when the cameras share no view."""
    centres = np.array([c.spec.centre for c in cameras])
    span = float(np.ptp(centres[:, :2], axis=0).max()) or 1.0
    top = max(2 * centres[:, 2].max(), floor + 1.0)
    lo = np.array([centres[:, 0].min() - span / 2, centres[:, 1].min() - span / 2, floor])
    hi = np.array([centres[:, 0].max() + span / 2, centres[:, 1].max() + span / 2, top])
    axes = [np.arange(lo[a] + step / 2, hi[a], step) for a in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    seen = np.ones(len(pts), bool)
    for cam in cameras:
        idx = np.flatnonzero(seen)
        uv, z = cam.project(pts[idx])
        ok = (z > 0) & (uv[:, 0] >= margin_px) & (uv[:, 0] <= cam.width - 1 - margin_px) & \
             (uv[:, 1] >= margin_px) & (uv[:, 1] <= cam.height - 1 - margin_px)
        seen[idx[~ok]] = False
    if not seen.any():
        raise ValueError("the cameras share no view above the floor: give the rig a volume")
    inside = pts[seen]
    return inside.min(axis=0) - step / 2, inside.max(axis=0) + step / 2


def capture_volume(rig: Rig, cameras: Sequence[CameraModel], room_min: ArrayLike, room_max: ArrayLike
                   ) -> tuple[np.ndarray, np.ndarray, str]:
    """The volume to carve: the parameters if set, else the rig's `volume`, else the cameras'
    common view above the floor; and where it came from."""
    lo, hi = np.asarray(room_min, float), np.asarray(room_max, float)
    if np.any(lo != 0) or np.any(hi != 0):
        return lo, hi, "parameters room_min / room_max"
    if rig.volume is not None:
        return rig.volume[0], rig.volume[1], "the rig's volume"
    lo, hi = overlap_volume(cameras)
    return lo, hi, "computed: where every camera sees, above the floor"
