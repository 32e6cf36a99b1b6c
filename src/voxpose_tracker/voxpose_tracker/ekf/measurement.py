"""A part measured from its voxels (paper section 3): centroid, orientation and size from the
covariance, checked against the model of Figure 5; no ROS."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voxpose_common.body import CYLINDER, ELLIPSOID
from voxpose_common.rotations import frame_from_axes


@dataclass
class PartMeasurement:
    """Centroid, local frame (columns x, y, z in the world) and half-lengths l_i of one part."""

    name: str
    centroid: np.ndarray
    R: np.ndarray
    half_lengths: np.ndarray
    shape: int
    voxel_count: int


def measure(name: str, pts: np.ndarray, shape: int, toward: np.ndarray | None = None,
            forward: np.ndarray | None = None, elongation: float = 1.3, keep_roll: bool = False,
            round_ratio: float = 1.15) -> PartMeasurement:
    """Centroid and covariance eigen-decomposition -> orientation and size (section 3).

    Uniform voxels: ellipsoid l = sqrt(5) sigma; cylinder l = 2 sigma (base), sqrt(3) sigma (height).
    Axes in ascending order of extent (z longest), checked against the model of Figure 5:
    - z is turned to point towards `toward` (a limb's proximal joint, the torso's neck); for the
      head (toward = a point beyond the head from the neck) and for a part whose voxels are not
      elongated (sigma_z / sigma_y < `elongation`: at 50 mm a thigh can be a round blob, widest
      front to back), or whose long axis is more than 45 degrees off the direction to `toward`,
      z is the direction from the centroid to `toward` itself;
    - x is the eigenvector of least extent, turned towards `forward`; with `keep_roll`, or when
      the cross-section is round (sigma_y / sigma_x < `round_ratio`), x is `forward` made orthogonal to z;
    - a limb is round: one radius for both base axes.
    """
    c = pts.mean(axis=0)
    d0 = pts - c
    cov = d0.T @ d0 / max(len(pts) - 1, 1)
    w, v = np.linalg.eigh(cov + 1e-9 * np.eye(3))  # ascending
    sig = np.sqrt(np.maximum(w, 0))
    z = v[:, 2]
    if toward is not None:
        d = toward - c
        far = np.linalg.norm(d) > 1e-6
        if far and (name == "head" or sig[2] < elongation * sig[1] or abs(z @ d) < np.cos(np.pi / 4) * np.linalg.norm(d)):
            z = d
        elif z @ d < 0:
            z = -z
    x = v[:, 0]
    if forward is not None:
        if keep_roll or sig[1] < round_ratio * sig[0]:
            x = forward
        elif x @ forward < 0:
            x = -x
    R = frame_from_axes(z, x)
    s = np.sqrt(np.maximum(np.mean((d0 @ R) ** 2, axis=0), 1e-8))
    if shape == CYLINDER and name != "torso":
        s[:2] = np.sqrt(0.5 * (s[0] ** 2 + s[1] ** 2))
    half = np.sqrt(5.0) * s if shape == ELLIPSOID else np.array([2.0 * s[0], 2.0 * s[1], np.sqrt(3.0) * s[2]])
    return PartMeasurement(name, c, R, half, shape, len(pts))

