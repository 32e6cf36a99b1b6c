"""Whether a grid can be one person's hull, and whether a result can be published as a pose: the
checks `contract.FrameStart` makes for every method; no ROS.

A grid is not one person when
- its occupied volume (voxels x voxel_size^3) is more than a person's hull can fill: at most
  0.2 m^3 from four or more cameras on the studio recordings, up to 1 m^3 when two facing cameras
  carve it alone (k-of-N);
- it is not solid: a person's hull is made of parts several voxels thick, so nearly every occupied
  voxel lies in a fully occupied 2x2x2 block (at least 56 % of them at 50 mm voxels on the
  committed recordings and the varied suite, 23 % at 100 mm on the recordings), where noise has
  almost none (a random half-full grid: 4 %, a checkerboard or scattered voxels: 0). Checked only
  where it holds: voxels up to 110 mm (beyond, limbs are one voxel thick) and hulls of at least a
  torso's volume (a limb entering the volume alone is thin);
- it lies farther from the world origin than any studio (its centres are not even distinct in
  float64 at 1e30 m).
A result is not a pose when any of its numbers is not finite (the EKF diverged: voxel sizes of a
metre give NaN joints) or a joint lies that far away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from voxpose_common.params import live_param
from voxpose_common.voxel_conversions import Grid


@dataclass
class PlausibilityParams:
    """What one person's hull (voxel grid) and pose can be (node prefix `hull.`)."""

    max_volume: float = live_param(1.5, "occupied volume above which a grid is not one person, m^3 (a hull: <= 0.2 "
                                        "from 4 or more cameras, up to 1 from two facing cameras)")
    min_solid_fraction: float = live_param(0.1, "share of the occupied voxels in fully occupied 2x2x2 blocks below "
                                                "which a grid is noise, not a body (a hull: >= 0.56 at 50 mm voxels, "
                                                ">= 0.23 at 100 mm; random half-full: 0.04; checkerboard: 0)",
                                           maximum=1.0)
    solid_max_voxel_size: float = live_param(0.11, "... checked for voxels up to this size, m (beyond, limbs are one "
                                                   "voxel thick)")
    solid_min_volume: float = live_param(0.02, "... and for grids of at least this occupied volume, m^3 (a torso's; "
                                               "a limb alone is thin)")
    max_distance: float = live_param(1000.0, "a grid or a joint farther than this from the world origin is not a "
                                             "person, m")


def solid_fraction(occ: np.ndarray) -> float:
    """The share of the occupied voxels that lie in at least one fully occupied 2x2x2 block
    (the occupancy opened by a 2x2x2 cube), over the occupied voxels' bounding box."""
    nz = [np.flatnonzero(np.asarray(occ, bool).any(axis=tuple(b for b in range(3) if b != a))) for a in range(3)]
    if any(len(i) == 0 for i in nz):
        return 0.0
    o = np.asarray(occ, bool)[tuple(slice(i[0], i[-1] + 1) for i in nz)]
    if min(o.shape) < 2:
        return 0.0
    m = tuple(s - 1 for s in o.shape)
    offsets = [(dx, dy, dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
    full = np.ones(m, bool)
    for dx, dy, dz in offsets:
        full &= o[dx:dx + m[0], dy:dy + m[1], dz:dz + m[2]]
    covered = np.zeros(o.shape, bool)
    for dx, dy, dz in offsets:
        covered[dx:dx + m[0], dy:dy + m[1], dz:dz + m[2]] |= full
    return float(np.count_nonzero(covered)) / float(np.count_nonzero(o))


def implausible(grid: Grid, occupied: int, p: PlausibilityParams) -> str:
    """Why the grid (with `occupied` voxels) cannot be one person's hull, or ""."""
    vs = float(grid.voxel_size)
    origin = np.asarray(grid.origin, float)
    if not (math.isfinite(vs) and vs > 0 and np.all(np.isfinite(origin))):
        return f"voxel size {vs:g} m, origin {origin.tolist()}: not a grid"
    far = float(np.abs(origin).max() + vs * max(grid.shape))
    if far > p.max_distance:
        return f"the grid reaches {far:.3g} m from the world origin (hull.max_distance {p.max_distance:g} m)"
    volume = occupied * vs**3
    if volume > p.max_volume:
        return f"{occupied} voxels occupy {volume:.3g} m^3, more than one person (hull.max_volume {p.max_volume:g} m^3)"
    if vs <= p.solid_max_voxel_size and volume >= p.solid_min_volume:
        solid = solid_fraction(grid.occupancy)
        if solid < p.min_solid_fraction:
            return (f"not a solid: {100 * solid:.0f} % of its voxels in full 2x2x2 blocks (hull.min_solid_fraction "
                    f"{p.min_solid_fraction:g})")
    return ""


def pose_fault(values: dict[str, object], max_distance: float) -> str:
    """Why a result's numbers (name -> array or number; joints and centroids under names starting
    with "joint" or "centroid") cannot be published as a pose, or ""."""
    for name, value in values.items():
        if value is None:
            continue
        arr = np.asarray(value, float)
        if not np.all(np.isfinite(arr)):
            return f"{name} not finite"
        if name.startswith(("joint", "centroid")) and arr.size and float(np.abs(arr).max()) > max_distance:
            return f"{name} {float(np.abs(arr).max()):.3g} m from the world origin (hull.max_distance {max_distance:g} m)"
    return ""
