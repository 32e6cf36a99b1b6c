"""The templates of acquisition (paper section 3, Figure 3): a cylinder anchored at a joint whose
axis is turned through the centroid of the voxels inside it, and a box grown face by face until
growth takes in empty voxels; no ROS."""

from __future__ import annotations

import numpy as np

from voxpose_common.rotations import perpendicular


def cylinder_mask(centres: np.ndarray, base: np.ndarray, axis: np.ndarray, ex: np.ndarray, hx: float, hy: float,
                   length: float) -> np.ndarray:
    """Points within the elliptic cylinder from base along axis (length), half-widths hx (along ex), hy."""
    d = centres - base
    t = d @ axis
    ey = np.cross(axis, ex)
    return (t >= 0) & (t <= length) & ((d @ ex / hx) ** 2 + (d @ ey / hy) ** 2 <= 1.0)


def fit_axis(pts: np.ndarray, base: np.ndarray, start: np.ndarray, radius: float, length: float,
             iters: int = 30) -> np.ndarray:
    """Template anchored at base; its axis is turned through the centroid of the points inside
    until it stops moving (paper Figure 3). Returns the unit axis."""
    axis = start - base
    if np.linalg.norm(axis) < 1e-6:  # centroid at the anchor: start straight down
        axis = np.array([0.0, 0.0, -1.0])
    axis = axis / np.linalg.norm(axis)
    for _ in range(iters):
        ex = perpendicular(axis)
        inside = cylinder_mask(pts, base, axis, ex, radius, radius, length)
        if inside.sum() < 2:
            break
        c = pts[inside].mean(axis=0)
        new = (c - base) / (np.linalg.norm(c - base) + 1e-12)
        moved = np.degrees(np.arccos(np.clip(new @ axis, -1, 1)))
        axis = new
        if moved < 0.5:
            break
    return axis


def grow_box(avail: np.ndarray, local: np.ndarray, lo: np.ndarray, hi: np.ndarray, step: float,
             lo_max: np.ndarray, hi_max: np.ndarray, max_empty: float) -> tuple[np.ndarray, np.ndarray]:
    """Grow a box template face by face (paper section 3: shrink, then grow in every dimension
    until growth starts taking in empty voxels).

    local: (M, 3) every grid position in the template frame; avail: which of them are occupied
    and not taken by another part. lo/hi: the seed's extents. A face moves out by `step` while the
    slab it adds is at most `max_empty` emptier than the template already is (a relative test: the
    4-view hull of a torso is a rounded diamond, so even the best box is partly empty), and never
    beyond lo_max / hi_max."""
    lo, hi = lo.astype(float).copy(), hi.astype(float).copy()
    inside = np.all((local >= lo) & (local <= hi), axis=1)
    # across the axis first, while the template is still short, then along it: grown together,
    # a long template's side slabs reach past the torso's ends (neck, between the legs) and stop
    # the width early, while its end slabs grow into the limbs
    for faces in ((0, 1, 2, 3), (4, 5)):
        growing = {f: True for f in faces}
        while any(growing.values()):
            for face in [f for f, g in growing.items() if g]:
                k, upper = face // 2, face % 2 == 1
                tlo, thi = lo.copy(), hi.copy()
                if upper:
                    thi[k] += step
                    beyond = thi[k] > hi_max[k]
                else:
                    tlo[k] -= step
                    beyond = tlo[k] < lo_max[k]
                if beyond:
                    growing[face] = False
                    continue
                new = np.all((local >= tlo) & (local <= thi), axis=1)
                added = new & ~inside
                if added.any() and np.mean(avail[added]) < (1.0 - max_empty) * np.mean(avail[inside]):
                    growing[face] = False
                else:
                    lo, hi, inside = tlo, thi, new
    return lo, hi

