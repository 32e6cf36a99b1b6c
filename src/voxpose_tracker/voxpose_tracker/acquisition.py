"""Automatic body model acquisition from voxels (paper section 3); no ROS.

Head by a spherical crust template, neck from the head voxels that touch the rest of the body,
torso by template fitting about the neck and then shrinking and growing, limbs as the largest
connected components of what remains, each grown from its joint like the torso; lower arms and
calves are what is left of a limb below its upper part. Parts that the pose does not reveal are
reported missing, never invented.

Left and right come from the torso frame: z from the hips to the neck; y along the shoulders
(the widest direction across the torso axis); x = y cross z. Voxels alone do not say which way is
forward, so x is chosen to point where the feet point (the lowest voxels of each leg stick out
forward from the shin); without legs the sign stays arbitrary, and then so do left and right.

Status (work in progress, issue 5): the head is located in every studio frame tried (median
centroid error 13 mm on `slow`); the torso growth and the limb split are not yet right (torso
centroid error about 95 mm, limbs mislabelled), and nothing downstream uses this module yet.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage, signal

from voxpose_common.voxel_conversions import Grid, surface_voxels

UNLABELLED = 255
PART_IDS = {"torso": 0, "head": 1, "upper_arm_left": 2, "upper_arm_right": 3, "lower_arm_left": 4,
            "lower_arm_right": 5, "thigh_left": 6, "thigh_right": 7, "calf_left": 8, "calf_right": 9}
ELLIPSOID, CYLINDER = 0, 1


@dataclass
class AcquisitionParams:
    head_diameter_min: float = 0.14  # inner diameter of the crust template, m
    head_diameter_max: float = 0.28  # outer diameter, m
    min_head_score: float = 0.15  # below: the frame is skipped (paper section 5)
    head_top_fraction: float = 0.7  # candidates within this fraction of the best crust score
    torso_radius: float = 0.14  # average-size torso template used for fitting, m
    torso_length: float = 0.55
    seed_radius: float = 0.05  # the shrunk template, m
    seed_length: float = 0.12
    max_empty_fraction: float = 0.25  # growth stops when more of the new volume is empty
    min_limb_voxels: int = 3


@dataclass
class PartMeasurement:
    """Centroid, local frame (columns x, y, z in the world) and half-lengths l_i of one part."""

    name: str
    centroid: np.ndarray
    R: np.ndarray
    half_lengths: np.ndarray
    shape: int
    voxel_count: int


@dataclass
class Acquisition:
    head_score: float
    parts: dict[str, PartMeasurement] = field(default_factory=dict)
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    labels: np.ndarray | None = None  # per occupied voxel (flat index order): part id or UNLABELLED
    accepted: bool = False


def measure(name: str, pts: np.ndarray, shape: int, toward: np.ndarray | None = None,
            forward: np.ndarray | None = None) -> PartMeasurement:
    """Centroid and covariance eigen-decomposition -> orientation and size (section 3).

    Uniform voxels: ellipsoid l = sqrt(5) sigma; cylinder l = 2 sigma (base), sqrt(3) sigma (height).
    Axes in ascending order of extent (z longest); z turned to point towards `toward` (the
    proximal joint / the neck), x towards `forward` when given; right-handed.
    """
    c = pts.mean(axis=0)
    cov = np.cov((pts - c).T) if len(pts) > 1 else np.zeros((3, 3))
    w, v = np.linalg.eigh(cov + 1e-9 * np.eye(3))  # ascending
    sig = np.sqrt(np.maximum(w, 0))
    x, z = v[:, 0], v[:, 2]
    if toward is not None and z @ (toward - c) < 0:
        z = -z
    if forward is not None and x @ forward < 0:
        x = -x
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    cylinder = np.array([2.0 * sig[0], 2.0 * sig[1], np.sqrt(3.0) * sig[2]])
    half = np.sqrt(5.0) * sig if shape == ELLIPSOID else cylinder
    return PartMeasurement(name, c, R, half, shape, len(pts))


def crust_kernel(r_in: float, r_out: float, vs: float) -> np.ndarray:
    n = int(np.ceil(r_out / vs))
    g = np.arange(-n, n + 1) * vs
    d = np.sqrt(g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2)
    return ((d >= r_in) & (d <= r_out)).astype(np.float32)


def _cylinder_mask(centres: np.ndarray, base: np.ndarray, axis: np.ndarray, ex: np.ndarray, hx: float, hy: float,
                   length: float) -> np.ndarray:
    """Points within the elliptic cylinder from base along axis (length), half-widths hx (along ex), hy."""
    d = centres - base
    t = d @ axis
    ey = np.cross(axis, ex)
    return (t >= 0) & (t <= length) & ((d @ ex / hx) ** 2 + (d @ ey / hy) ** 2 <= 1.0)


def _perpendicular(axis: np.ndarray) -> np.ndarray:
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e = ref - (ref @ axis) * axis
    return e / np.linalg.norm(e)


def fit_axis(pts: np.ndarray, base: np.ndarray, start: np.ndarray, radius: float, length: float,
             iters: int = 30) -> np.ndarray:
    """Template anchored at base; its axis is turned through the centroid of the points inside
    until it stops moving (paper Figure 3). Returns the unit axis."""
    axis = start - base
    axis = axis / (np.linalg.norm(axis) + 1e-12)
    for _ in range(iters):
        ex = _perpendicular(axis)
        inside = _cylinder_mask(pts, base, axis, ex, radius, radius, length)
        if inside.sum() < 2:
            break
        c = pts[inside].mean(axis=0)
        new = (c - base) / (np.linalg.norm(c - base) + 1e-12)
        moved = np.degrees(np.arccos(np.clip(new @ axis, -1, 1)))
        axis = new
        if moved < 0.5:
            break
    return axis


def grow(occ_at, centres_all: np.ndarray, base: np.ndarray, axis: np.ndarray, ex: np.ndarray, p: AcquisitionParams,
         vs: float, max_length: float) -> tuple[float, float, float]:
    """Shrink the template to a small size, then grow each dimension while the added volume is
    mostly occupied (paper section 3). occ_at: bool per row of centres_all."""
    dims = [p.seed_radius, p.seed_radius, p.seed_length]
    step = 0.5 * vs
    inside = _cylinder_mask(centres_all, base, axis, ex, *dims)
    growing = [True, True, True]
    while any(growing):
        for k in range(3):
            if not growing[k]:
                continue
            trial = list(dims)
            trial[k] += step
            if trial[k] > (max_length if k == 2 else 0.5 * max_length):
                growing[k] = False
                continue
            new_inside = _cylinder_mask(centres_all, base, axis, ex, *trial)
            added = new_inside & ~inside
            if added.any() and np.mean(~occ_at[added]) > p.max_empty_fraction:
                growing[k] = False
            else:
                dims, inside = trial, new_inside
    return dims[0], dims[1], dims[2]


def acquire(grid: Grid, p: AcquisitionParams | None = None) -> Acquisition:
    """Locate head, torso and limbs in one voxel grid."""
    p = p or AcquisitionParams()
    occ = grid.occupancy
    vs = grid.voxel_size
    idx = grid.occupied_indices()
    if len(idx) < 10:
        return Acquisition(0.0)
    centres = grid.centres(idx)
    labels = np.full(len(idx), UNLABELLED, np.uint8)
    # -- head: the crust template position that holds the most surface voxels --------------
    # At 50 mm the torso and limbs are only a few voxels thick, so the crust also fills up with
    # surface voxels inside the trunk or between the legs. Two terms keep it on the head: occupied
    # voxels of the crust that are not surface count against it (a head has no inside at that
    # crust radius), and so do occupied voxels just outside the crust (a head stands free above
    # the shoulders). Of the occupied positions within head_top_fraction of the best score, the
    # highest is taken: the head is on top (measured on the studio: 62 % -> 100 % located).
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
    head_score = float(score[best])
    res = Acquisition(head_score)
    if head_score < p.min_head_score:
        return res
    res.accepted = True
    head_c = grid.origin + (np.array(best) + 0.5) * vs
    is_head = np.linalg.norm(centres - head_c, axis=1) <= p.head_diameter_max / 2
    labels[is_head] = PART_IDS["head"]
    # -- neck: head voxels with a non-head body neighbour --------------------------------------
    lab_grid = np.full(occ.shape, -1, np.int16)
    lab_grid[tuple(idx.T)] = 0
    lab_grid[tuple(idx[is_head].T)] = 1
    body_not_head = ndimage.binary_dilation(lab_grid == 0, structure=np.ones((3, 3, 3), bool))
    touching = is_head & body_not_head[tuple(idx.T)]
    head_pts = centres[is_head]
    neck = centres[touching].mean(axis=0) if touching.any() else head_pts[np.argmin(head_pts[:, 2])]
    res.joints["neck"] = neck
    rest = ~is_head
    if rest.sum() < 5:
        res.parts["head"] = measure("head", head_pts, ELLIPSOID, toward=2 * head_pts.mean(0) - neck)
        res.labels = labels
        return res
    # -- torso: fit about the neck, then shrink and grow ----------------------------------------
    axis = fit_axis(centres[rest], neck, centres[rest].mean(axis=0), p.torso_radius, p.torso_length)
    # all voxel positions of the grid (occupied or not) near the body, for the growth test
    all_idx = np.stack(np.meshgrid(*[np.arange(n) for n in occ.shape], indexing="ij"), -1).reshape(-1, 3)
    all_c = grid.origin + (all_idx + 0.5) * vs
    all_occ = occ.reshape(-1)
    inside0 = _cylinder_mask(centres[rest], neck, axis, _perpendicular(axis), p.torso_radius, p.torso_radius,
                             p.torso_length)
    tp = centres[rest][inside0]
    # lateral axis: the widest direction across the torso axis
    flat = (tp - tp.mean(0)) - np.outer((tp - tp.mean(0)) @ axis, axis)
    w, v = np.linalg.eigh(np.cov(flat.T) + 1e-9 * np.eye(3))
    ey = v[:, 2]
    ex = np.cross(ey, axis)
    hx, hy, length = grow(all_occ, all_c, neck, axis, ex / np.linalg.norm(ex), p, vs, 1.2)
    # the template axis ex carries the smaller half-width; make sure ey is the wider one
    is_torso = rest & _cylinder_mask(centres, neck, axis, ex / np.linalg.norm(ex), hx, hy, length)
    labels[is_torso] = PART_IDS["torso"]
    torso_pts = centres[is_torso]
    # -- limbs: the largest connected components of what remains -------------------------------
    remain = rest & ~is_torso
    comp_grid = np.zeros(occ.shape, bool)
    comp_grid[tuple(idx[remain].T)] = True
    comp, n = ndimage.label(comp_grid, structure=np.ones((3, 3, 3), bool))
    comp_of = comp[tuple(idx.T)]
    sizes = np.bincount(comp_of[remain], minlength=n + 1) if n else np.zeros(1, int)
    order = [k for k in np.argsort(sizes)[::-1] if k > 0 and sizes[k] >= p.min_limb_voxels][:4]
    torso_grid = np.zeros(occ.shape, bool)
    torso_grid[tuple(idx[is_torso].T)] = True
    near_torso = ndimage.binary_dilation(torso_grid, structure=np.ones((3, 3, 3), bool))[tuple(idx.T)]
    up = -axis  # from the hips to the neck
    torso_c = torso_pts.mean(axis=0) if len(torso_pts) else neck - 0.3 * up
    limbs = []
    for k in order:
        sel = comp_of == k
        attach = sel & near_torso
        pts = centres[sel]
        if attach.any():
            joint = centres[attach].mean(axis=0)
        else:  # detached: the voxel closest to the torso axis
            d = pts - neck
            radial = np.linalg.norm(d - np.outer(d @ axis, axis), axis=1)
            joint = pts[np.argmin(radial)]
        along = (joint - neck) @ axis  # distance below the neck along the torso
        limbs.append({"sel": sel, "joint": joint, "kind": "arm" if along < 0.5 * length else "leg"})
    # forward from the feet: lowest voxels of each leg against its shin
    fwd = None
    feet = []
    for limb in limbs:
        if limb["kind"] != "leg":
            continue
        pts = centres[limb["sel"]]
        zmin = pts[:, 2].min()
        foot = pts[pts[:, 2] < zmin + 0.08]
        shin = pts[(pts[:, 2] >= zmin + 0.15) & (pts[:, 2] < zmin + 0.40)]
        if len(foot) and len(shin):
            f = foot.mean(0) - shin.mean(0)
            feet.append(f - (f @ up) * up)
    if feet:
        fsum = np.sum(feet, axis=0)
        if np.linalg.norm(fsum) > 1e-6:
            fwd = fsum / np.linalg.norm(fsum)
    if fwd is not None:
        ex_f = fwd - (fwd @ up) * up
        ex_f /= np.linalg.norm(ex_f)
    else:
        ex_f = ex / np.linalg.norm(ex)
    left = np.cross(up, ex_f)  # y = z cross x: the person's left when x is forward
    res.parts["head"] = measure("head", head_pts, ELLIPSOID, toward=2 * head_pts.mean(0) - neck, forward=ex_f)
    if len(torso_pts) >= 4:
        res.parts["torso"] = measure("torso", torso_pts, CYLINDER, toward=neck, forward=ex_f)
    # side of each limb; two of a kind on the same side: the one further out keeps the side
    for kind in ("arm", "leg"):
        group = [limb for limb in limbs if limb["kind"] == kind]
        group.sort(key=lambda limb: (limb["joint"] - torso_c) @ left, reverse=True)
        if len(group) == 2:
            group[0]["side"], group[1]["side"] = "left", "right"
        elif len(group) == 1:
            group[0]["side"] = "left" if (group[0]["joint"] - torso_c) @ left > 0 else "right"
        for limb in group[2:]:
            limb["side"] = None
    for limb in limbs:
        side = limb.get("side")
        if side is None:
            continue
        upper, lower = ("upper_arm", "lower_arm") if limb["kind"] == "arm" else ("thigh", "calf")
        joint_name = ("shoulder" if limb["kind"] == "arm" else "hip") + f"_{side}"
        res.joints[joint_name] = limb["joint"]
        sel = limb["sel"]
        pts = centres[sel]
        ax = fit_axis(pts, limb["joint"], pts.mean(axis=0), 0.08, 0.45)
        e1 = _perpendicular(ax)
        r1, r2, ln = grow(all_occ, all_c, limb["joint"], ax, e1, p, vs, 0.6)
        in_upper = sel & _cylinder_mask(centres, limb["joint"], ax, e1, r1, r2, ln)
        if in_upper.sum() >= 2:
            labels[in_upper] = PART_IDS[f"{upper}_{side}"]
            res.parts[f"{upper}_{side}"] = measure(f"{upper}_{side}", centres[in_upper], CYLINDER,
                                                   toward=limb["joint"], forward=ex_f)
        low = sel & ~in_upper
        if low.sum() >= p.min_limb_voxels:
            g = np.zeros(occ.shape, bool)
            g[tuple(idx[low].T)] = True
            lc, ln_ = ndimage.label(g, structure=np.ones((3, 3, 3), bool))
            lab = lc[tuple(idx.T)]
            up_grid = np.zeros(occ.shape, bool)
            up_grid[tuple(idx[in_upper].T)] = True
            touch = ndimage.binary_dilation(up_grid, structure=np.ones((3, 3, 3), bool))[tuple(idx.T)]
            cands = [c for c in range(1, ln_ + 1) if np.any((lab == c) & touch)]
            if cands:
                best_c = max(cands, key=lambda c: int(np.sum(lab == c)))
                in_lower = lab == best_c
                if in_lower.sum() >= p.min_limb_voxels:
                    labels[in_lower] = PART_IDS[f"{lower}_{side}"]
                    joint2 = centres[in_lower & touch].mean(axis=0)
                    res.joints[("elbow" if limb["kind"] == "arm" else "knee") + f"_{side}"] = joint2
                    res.parts[f"{lower}_{side}"] = measure(f"{lower}_{side}", centres[in_lower], CYLINDER,
                                                           toward=joint2, forward=ex_f)
    res.labels = labels
    return res
