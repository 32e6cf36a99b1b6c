"""The head by the paper's spherical crust template (section 3), shared by every method: the crust
score, the head's and the neck's location in a grid, and the score at a tracked head; no ROS."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage, signal

from voxpose_common.params import live_param
from voxpose_common.voxel_conversions import Grid, surface_voxels


@dataclass
class HeadParams:
    """The crust template and the acceptance of a located head."""

    head_diameter_min: float = live_param(0.14, "inner diameter of the crust template: the smallest head expected, m")
    head_diameter_max: float = live_param(0.28, "outer diameter of the crust template: the largest head expected, m")
    min_head_score: float = live_param(0.15, "crust score (surface voxels in the crust over its voxels) below which a "
                                        "located head is not accepted and the frame is skipped (paper section 5)")
    head_top_fraction: float = live_param(0.7, "of the positions within this fraction of the best crust score, the "
                                          "highest is the head")


@dataclass
class Head:
    """A located head: its crust score, the crust centre, the head voxels' centroid and the neck."""

    score: float
    centre: np.ndarray
    centroid: np.ndarray
    neck: np.ndarray
    is_head: np.ndarray  # bool per occupied voxel (flat order)


def crust_kernel(r_in: float, r_out: float, vs: float) -> np.ndarray:
    n = int(np.ceil(r_out / vs))
    g = np.arange(-n, n + 1) * vs
    d = np.sqrt(g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2)
    return ((d >= r_in) & (d <= r_out)).astype(np.float32)


def crust_score_at(grid: Grid, centre: np.ndarray, p: HeadParams) -> float:
    """The crust template score at one head centre: surface voxels inside the crust over crust voxels
    (the paper's measure, as used in tracking to check that the tracked head is still a head)."""
    vs = grid.voxel_size
    kern = crust_kernel(p.head_diameter_min / 2, p.head_diameter_max / 2, vs)
    n = kern.shape[0] // 2
    c = np.floor((np.asarray(centre) - grid.origin) / vs).astype(int)
    shape = np.array(grid.occupancy.shape)
    if np.any(c < 0) or np.any(c >= shape):
        return 0.0
    # the window around the centre, one voxel wider for the surface test; outside the grid is empty
    lo, hi = c - n - 1, c + n + 2
    src_lo, src_hi = np.maximum(lo, 0), np.minimum(hi, shape)
    win = np.zeros((2 * n + 3,) * 3, bool)
    win[tuple(slice(a - b, e - b) for a, e, b in zip(src_lo, src_hi, lo, strict=True))] = \
        grid.occupancy[tuple(slice(a, e) for a, e in zip(src_lo, src_hi, strict=True))]
    surf = surface_voxels(win)[1:-1, 1:-1, 1:-1]
    return float(np.sum(surf * kern) / kern.sum())


@dataclass
class Occupied:
    """The occupied voxels of one grid as every step of acquisition sees them."""

    grid: Grid
    idx: np.ndarray  # (N, 3) grid indices, flat order
    centres: np.ndarray  # (N, 3) world positions

    @property
    def occ(self) -> np.ndarray:
        return self.grid.occupancy

    @property
    def vs(self) -> float:
        return self.grid.voxel_size

    @cached_property
    def height(self) -> float:
        """Vertical extent of the body, m (the torso's growth and each limb's split read it)."""
        return float(self.centres[:, 2].max() - self.centres[:, 2].min() + self.vs)


def locate_head(v: Occupied, p: HeadParams) -> tuple[float, np.ndarray]:
    """Head: the crust template position that holds the most surface voxels; (crust score, centre).

    At 50 mm the torso and limbs are only a few voxels thick, so the crust also fills up with
    surface voxels inside the trunk or between the legs. Two terms keep it on the head: occupied
    voxels of the crust that are not surface count against it (a head has no inside at that
    crust radius), and so do occupied voxels just outside the crust (a head stands free above
    the shoulders). Of the occupied positions within head_top_fraction of the best score, the
    highest is taken: the head is on top."""
    occ, vs = v.occ, v.vs
    is_surf = surface_voxels(occ)
    kern = crust_kernel(p.head_diameter_min / 2, p.head_diameter_max / 2, vs)
    ring = crust_kernel(p.head_diameter_max / 2, p.head_diameter_max / 2 + 1.2 * vs, vs)
    fo = occ.astype(np.float32)
    score = (signal.fftconvolve(is_surf.astype(np.float32), kern, mode="same")
             - signal.fftconvolve((occ & ~is_surf).astype(np.float32), kern, mode="same")
             - 0.5 * signal.fftconvolve(fo, ring, mode="same")) / kern.sum()
    score = np.where(occ, score, -np.inf)
    top = score >= p.head_top_fraction * score.max()
    height = np.where(top, np.arange(occ.shape[2])[None, None, :] + 1e-3 * np.nan_to_num(score, neginf=0), -1)
    best = np.unravel_index(int(np.argmax(height)), occ.shape)
    return float(score[best]), v.grid.origin + (np.array(best) + 0.5) * vs


def locate_neck(v: Occupied, is_head: np.ndarray) -> np.ndarray:
    """Neck: the mean of the head voxels with a non-head body neighbour (else the head's lowest)."""
    lab_grid = np.full(v.occ.shape, -1, np.int16)
    lab_grid[tuple(v.idx.T)] = 0
    lab_grid[tuple(v.idx[is_head].T)] = 1
    body_not_head = ndimage.binary_dilation(lab_grid == 0, structure=np.ones((3, 3, 3), bool))
    touching = is_head & body_not_head[tuple(v.idx.T)]
    head_pts = v.centres[is_head]
    return v.centres[touching].mean(axis=0) if touching.any() else head_pts[np.argmin(head_pts[:, 2])]



def find_head(grid: Grid, p: HeadParams, v: Occupied | None = None) -> Head | None:
    """The head and the neck of the person in a grid (locate_head, then locate_neck on the voxels
    within the template's outer radius), or None when the crust score is below min_head_score."""
    if v is None:
        idx = grid.occupied_indices()
        if len(idx) < 10:
            return None
        v = Occupied(grid, idx, grid.centres(idx))
    score, centre = locate_head(v, p)
    if score < p.min_head_score:
        return None
    is_head = np.linalg.norm(v.centres - centre, axis=1) <= p.head_diameter_max / 2
    return Head(score, centre, v.centres[is_head].mean(axis=0), locate_neck(v, is_head), is_head)
