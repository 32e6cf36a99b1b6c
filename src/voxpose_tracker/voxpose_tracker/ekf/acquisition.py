"""Automatic body model acquisition from voxels (paper section 3): the steps after the head; no ROS.

Head by a spherical crust template, neck from the head voxels that touch the rest of the body,
torso by template fitting about the neck and then shrinking and growing a box, limbs as the
largest connected components of what remains, split into upper and lower parts at the
anthropometric upper length from the expected shoulder / hip. Parts that the pose does not
reveal are reported missing, never invented.

Left and right come from the torso frame: z from the hips to the neck; y across the body (the
widest spread of all the body's voxels across the torso axis); x = y cross z. Voxels alone do
not say which way is forward: x points where the feet point (the lowest voxels of each leg stick
out forward from the shin), unless the elbows clearly say otherwise (they bend forward); with
neither cue the sign stays arbitrary, and then so do left and right (the tracker keeps them
continuous over time).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from voxpose_common.body import ANTHROPOMETRY, CYLINDER, ELLIPSOID, PART_ID, UNLABELLED
from voxpose_common.params import live_param
from voxpose_common.rotations import frame_from_axes
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.ekf.measurement import PartMeasurement, measure
from voxpose_tracker.ekf.templates import fit_axis, grow_box
from voxpose_tracker.head import HeadParams, Occupied, locate_head, locate_neck


@dataclass
class AcquisitionParams(HeadParams):
    """The head's crust template (HeadParams) and the torso and limb templates."""

    torso_radius: float = live_param(0.14, "radius of the average-size torso template fitted about the neck, m")
    torso_length: float = live_param(0.55, "length of the torso template, m")
    seed_radius: float = live_param(0.05, "radius of the shrunk torso template that is then grown, m")
    seed_length: float = live_param(0.12, "length of the shrunk torso template, m")
    max_empty_fraction: float = live_param(0.4, "a template face stops growing when the slab it adds is this much "
                                           "emptier (fraction) than the template already is")
    min_elbow_cue: float = live_param(0.03, "how far, m, the lower arms' centroids must lie behind the upper arms' to "
                                       "overrule the feet's cue of which way is forward (elbows bend forward)")
    pelvis_depth: float = live_param(0.15, "depth below the grown torso kept out of the limbs (the hull beside the hips), m")
    min_limb_voxels: int = live_param(8, "a remaining connected component with fewer voxels is not a limb (hull corners "
                                    "beside the torso)")


@dataclass
class Acquisition:
    """The parts acquisition measured, the joints it located and its voxel labels."""

    head_score: float
    parts: dict[str, PartMeasurement] = field(default_factory=dict)
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    labels: np.ndarray | None = None  # per occupied voxel (flat index order): part id or UNLABELLED
    accepted: bool = False


@dataclass
class TorsoFit:
    """The grown torso box: frame R (columns forward, left, up), the seed centre, the box corners
    lo / hi in that frame, and the voxels it holds (torso) and keeps out of the limbs (pelvis)."""

    R: np.ndarray
    seed: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    voxels: np.ndarray  # bool per occupied voxel
    pelvis: np.ndarray  # bool per occupied voxel
    local: np.ndarray  # (N, 3) the occupied voxels in the torso frame about the seed


def fit_torso(v: Occupied, rest: np.ndarray, is_head: np.ndarray, neck: np.ndarray, p: AcquisitionParams) -> TorsoFit:
    """Torso: the template fitted about the neck, then shrunk to a seed and grown (twice: the
    axis re-aimed at the grown torso's centroid). The hull beside the hips joins arms hanging
    down to the thighs: a slab under the torso, as wide as the torso, is kept out of the limbs
    (labelled torso, but not measured as torso)."""
    occ, vs, idx, centres = v.occ, v.vs, v.idx, v.centres
    axis = fit_axis(centres[rest], neck, centres[rest].mean(axis=0), p.torso_radius, p.torso_length)
    # every grid position (occupied or not), for the growth test; head voxels are not available
    all_idx = np.stack(np.meshgrid(*[np.arange(n) for n in occ.shape], indexing="ij"), -1).reshape(-1, 3)
    all_c = v.grid.origin + (all_idx + 0.5) * vs
    avail = occ.copy()
    avail[tuple(idx[is_head].T)] = False
    for _ in range(2):
        R_t, seed_c, lo, hi, is_torso = _grow_torso(centres, rest, all_c, avail, neck, axis, p, vs, v.height)
        if is_torso.sum() < 4:
            break
        c = centres[is_torso].mean(axis=0)
        axis = (c - neck) / (np.linalg.norm(c - neck) + 1e-12)
    loc = (centres - seed_c) @ R_t
    pelvis = rest & ~is_torso & (loc[:, 2] >= lo[2] - p.pelvis_depth) & (loc[:, 2] < lo[2]) & \
        (loc[:, 1] >= lo[1] - vs) & (loc[:, 1] <= hi[1] + vs)
    return TorsoFit(R_t, seed_c, lo, hi, is_torso, pelvis, loc)


def find_limbs(v: Occupied, rest: np.ndarray, torso: TorsoFit, p: AcquisitionParams) -> list[dict]:
    """Limbs: the largest connected components of what remains, two arms (reaching up beside the
    torso) and two legs (from the torso's bottom to well below it) at most; a leg component with
    two feet is split in two. Each limb: its voxels (sel), where it joins the torso (joint), kind."""
    occ, vs, idx, centres = v.occ, v.vs, v.idx, v.centres
    lo, loc = torso.lo, torso.local
    remain = rest & ~torso.voxels & ~torso.pelvis
    comp_of, n = _components(occ, idx, remain)
    # an arm hanging beside a thigh can still be one component with the leg: a component reaching
    # from beside the torso to well below it is cut at the torso's bottom
    for k in range(1, n + 1):
        sel = comp_of == k
        if sel.any() and loc[sel, 2].max() > lo[2] + 0.15 and loc[sel, 2].min() < lo[2] - 0.3:
            remain &= ~(sel & (loc[:, 2] >= lo[2] - 2 * vs) & (loc[:, 2] < lo[2]))
    comp_of, n = _components(occ, idx, remain)
    sizes = np.bincount(comp_of[remain], minlength=n + 1) if n else np.zeros(1, int)
    order = [k for k in np.argsort(sizes)[::-1] if k > 0 and sizes[k] >= p.min_limb_voxels]
    torso_grid = np.zeros(occ.shape, bool)
    torso_grid[tuple(idx[torso.voxels].T)] = True
    near_torso = ndimage.binary_dilation(torso_grid, structure=np.ones((3, 3, 3), bool))[tuple(idx.T)]
    box_dist = np.linalg.norm(np.maximum(np.maximum(lo - loc, loc - torso.hi), 0.0), axis=1)
    limbs: list[dict] = []
    for k in order:
        sel = comp_of == k
        attach = sel & near_torso
        # where it joins the torso (or, detached, its voxel nearest the torso template)
        joint = centres[attach].mean(axis=0) if attach.any() else centres[sel][np.argmin(box_dist[sel])]
        # an arm reaches up beside the torso; a leg starts at the torso's bottom and reaches well
        # below it; anything else (a fragment of hull beside the torso) is neither
        top_z, low_z = loc[sel, 2].max(), loc[sel, 2].min()
        if top_z > lo[2] + 0.15:
            kind = "arm"
        elif low_z < lo[2] - 0.15:
            kind = "leg"
        else:
            continue
        if sum(limb["kind"] == kind for limb in limbs) < 2:  # the two largest of each kind
            limbs.append({"sel": sel, "joint": joint, "kind": kind})
    legs = [limb for limb in limbs if limb["kind"] == "leg"]
    if len(legs) == 1:  # the 50 mm hull often joins the thighs: split at the mid-sagittal plane
        limbs += _split_joined_legs(legs[0], limbs, centres, idx, occ, near_torso, centres[torso.voxels],
                                    torso.R[:, 1])
    return limbs


def facing_from_feet(v: Occupied, limbs: list[dict], R_t: np.ndarray) -> np.ndarray:
    """The torso frame turned (x and y negated) so that x points where the feet point: the lowest
    voxels of each leg stick out forward from its shin. The lateral axis stays."""
    up = R_t[:, 2]
    feet = []
    for limb in limbs:
        if limb["kind"] != "leg":
            continue
        pts = v.centres[limb["sel"]]
        zmin = pts[:, 2].min()
        foot = pts[pts[:, 2] < zmin + 0.08]
        shin = pts[(pts[:, 2] >= zmin + 0.15) & (pts[:, 2] < zmin + 0.40)]
        if len(foot) and len(shin):
            f = foot.mean(0) - shin.mean(0)
            feet.append(f - (f @ up) * up)
    fsum = np.sum(feet, axis=0) if feet else np.zeros(3)
    return R_t @ np.diag([-1.0, -1.0, 1.0]) if fsum @ R_t[:, 0] < 0 else R_t


def name_sides(v: Occupied, limbs: list[dict], res: Acquisition, labels: np.ndarray, neck: np.ndarray,
               R_t: np.ndarray, torso_c: np.ndarray, p: AcquisitionParams) -> tuple[np.ndarray, np.ndarray]:
    """Left and right of the limbs, and their upper and lower parts, into res; (labels, torso frame).
    Second cue after the feet: elbows bend forward (the lower arm's centroid is in front of the
    upper arm's). Measured on the studio it is right more often than the feet (which a 50 mm hull
    blurs), so when the two disagree the elbows win; nearly straight arms say nothing."""
    base_labels = labels
    for attempt in range(2):
        labels = base_labels.copy()
        res.parts, res.joints = {}, {"neck": neck}
        _name_limbs(limbs, res, labels, v.centres, v.idx, v.occ, neck, R_t, torso_c, p, v.height)
        elbow = sum((res.parts[f"lower_arm_{s}"].centroid - res.parts[f"upper_arm_{s}"].centroid) @ R_t[:, 0]
                    for s in ("left", "right") if f"lower_arm_{s}" in res.parts and f"upper_arm_{s}" in res.parts)
        if attempt == 1 or elbow >= -p.min_elbow_cue:
            break
        R_t = R_t @ np.diag([-1.0, -1.0, 1.0])
    return labels, R_t


def acquire(grid: Grid, p: AcquisitionParams | None = None) -> Acquisition:
    """Locate head, neck, torso and limbs in one voxel grid, and name left and right."""
    p = p or AcquisitionParams()
    idx = grid.occupied_indices()
    if len(idx) < 10:
        return Acquisition(0.0)
    v = Occupied(grid, idx, grid.centres(idx))
    labels = np.full(len(idx), UNLABELLED, np.uint8)
    head_score, head_c = locate_head(v, p)
    res = Acquisition(head_score)
    if head_score < p.min_head_score:
        return res
    res.accepted = True
    is_head = np.linalg.norm(v.centres - head_c, axis=1) <= p.head_diameter_max / 2
    labels[is_head] = PART_ID["head"]
    head_pts = v.centres[is_head]
    neck = locate_neck(v, is_head)
    res.joints["neck"] = neck
    rest = ~is_head
    if rest.sum() < 5:
        res.parts["head"] = measure("head", head_pts, ELLIPSOID, toward=2 * head_pts.mean(0) - neck)
        res.labels = labels
        return res
    torso = fit_torso(v, rest, is_head, neck, p)
    labels[torso.voxels] = PART_ID["torso"]
    labels[torso.pelvis] = PART_ID["torso"]
    torso_pts = v.centres[torso.voxels]
    limbs = find_limbs(v, rest, torso, p)
    R_t = facing_from_feet(v, limbs, torso.R)
    torso_c = torso_pts.mean(axis=0) if len(torso_pts) else torso.seed
    labels, R_t = name_sides(v, limbs, res, labels, neck, R_t, torso_c, p)
    fwd = R_t[:, 0]
    res.parts["head"] = measure("head", head_pts, ELLIPSOID, toward=2 * head_pts.mean(0) - neck, forward=fwd)
    if len(torso_pts) >= 4:
        # roll from the whole body's lateral spread: the hull's own cross-section is a diamond
        res.parts["torso"] = measure("torso", torso_pts, CYLINDER, toward=neck, forward=fwd, keep_roll=True)
    res.labels = labels
    return res


def _components(occ: np.ndarray, idx: np.ndarray, sel: np.ndarray) -> tuple[np.ndarray, int]:
    """26-connected components of the selected occupied voxels: (component per voxel, 0 = none; count)."""
    g = np.zeros(occ.shape, bool)
    g[tuple(idx[sel].T)] = True
    comp, n = ndimage.label(g, structure=np.ones((3, 3, 3), bool))
    return np.where(sel, comp[tuple(idx.T)], 0), n


def _name_limbs(limbs: list[dict], res: Acquisition, labels: np.ndarray, centres: np.ndarray, idx: np.ndarray,
                occ: np.ndarray, neck: np.ndarray, R_t: np.ndarray, torso_c: np.ndarray, p: AcquisitionParams,
                height: float) -> None:
    """Side of each limb from the torso frame (y = z cross x: the person's left when x is
    forward); of two of a kind the one further to the left is the left one. Then each is split
    into its upper and lower part."""
    left = R_t[:, 1]
    for limb in limbs:
        limb["side"] = None
    for kind in ("arm", "leg"):
        group = [limb for limb in limbs if limb["kind"] == kind]
        group.sort(key=lambda limb: (limb["joint"] - torso_c) @ left, reverse=True)
        if len(group) == 2:
            group[0]["side"], group[1]["side"] = "left", "right"
        elif len(group) == 1:
            group[0]["side"] = "left" if (group[0]["joint"] - torso_c) @ left > 0 else "right"
    for limb in limbs:
        if limb["side"] is not None:
            _split_limb(limb, res, labels, centres, idx, occ, neck, R_t, p, height)


def _grow_torso(centres: np.ndarray, rest: np.ndarray, all_c: np.ndarray, avail: np.ndarray, neck: np.ndarray,
                axis: np.ndarray, p: AcquisitionParams, vs: float, height: float):
    """The torso box: lateral axis = widest spread across the axis of all the body's voxels (arms
    and legs apart make it reliable; the torso's own 4-view hull is a diamond, no better front to
    back than side to side), seed half-way down the template,
    grown across and then down, its top anchored at the neck."""
    up = -axis  # torso z: from the hips towards the neck
    tp = centres[rest]
    flat = (tp - tp.mean(0)) - np.outer((tp - tp.mean(0)) @ up, up)
    lateral = np.linalg.eigh(np.cov(flat.T) + 1e-9 * np.eye(3))[1][:, 2]
    R_t = frame_from_axes(up, np.cross(lateral, up))
    seed_c = neck + axis * 0.5 * p.torso_length
    local = (all_c - seed_c) @ R_t
    seed = np.array([p.seed_radius, p.seed_radius, p.seed_length])
    # from the neck at most down to the crotch (0.40 H below it): a 4-view hull fills in between
    # the thighs, which would otherwise grow into the torso
    top = (neck - seed_c) @ R_t[:, 2]
    lo, hi = grow_box(avail.reshape(-1), local, -seed, seed, vs, -np.array([0.35, 0.35, 0.40 * height - top]),
                      np.array([0.35, 0.35, top]), p.max_empty_fraction)
    hi[2] = top  # anchored to the neck: the shoulder girdle above the grown box is torso too
    # front to back, a 4-view hull is no evidence of where the torso ends (and the voxels left in
    # front of the box would join the two arms into one component): the torso takes that depth
    lo[0], hi[0] = min(lo[0], -0.35), max(hi[0], 0.35)
    loc_v = (centres - seed_c) @ R_t
    is_torso = rest & np.all((loc_v >= lo - 1e-9) & (loc_v <= hi + 1e-9), axis=1)
    return R_t, seed_c, lo, hi, is_torso


def _split_joined_legs(leg: dict, limbs: list[dict], centres: np.ndarray, idx: np.ndarray, occ: np.ndarray,
                       near_torso: np.ndarray, torso_pts: np.ndarray, lateral: np.ndarray) -> list[dict]:
    """One leg component with two separate feet is two legs: split it by the vertical plane
    half-way between the feet (across the lateral axis when they stand side by side, across the
    forward axis in a stride). Returns the second piece (the input keeps the first), or nothing
    when the feet are together (then it stays one piece)."""
    sel = leg["sel"]
    pts = centres[sel]
    low = sel & (centres[:, 2] < pts[:, 2].min() + 0.25)
    feet, n_feet = _components(occ, idx, low)
    if n_feet < 2 or len(torso_pts) == 0:
        return []
    sizes = np.bincount(feet[low], minlength=n_feet + 1)
    a, b = np.argsort(sizes)[::-1][:2]
    fa, fb = centres[feet == a].mean(axis=0), centres[feet == b].mean(axis=0)
    normal = (fa - fb) * np.array([1.0, 1.0, 0.0])
    if np.linalg.norm(normal) < 1e-6:
        return []
    side = (centres - 0.5 * (fa + fb)) @ normal
    out = []
    for piece in (sel & (side >= 0), sel & (side < 0)):
        att = piece & near_torso
        top = centres[piece][np.argmax(centres[piece, 2])] if piece.any() else None
        out.append({"sel": piece, "joint": centres[att].mean(axis=0) if att.any() else top, "kind": "leg"})
    if any(o["joint"] is None for o in out):
        return []
    leg.update(out[0])
    return [out[1]]


UPPER_FRACTION = {"arm": ANTHROPOMETRY["upper_arm"], "leg": ANTHROPOMETRY["thigh"]}  # over body height


def _split_limb(limb: dict, res: Acquisition, labels: np.ndarray, centres: np.ndarray, idx: np.ndarray,
                occ: np.ndarray, neck: np.ndarray, R_t: np.ndarray, p: AcquisitionParams, height: float) -> None:
    """Upper arm / thigh and lower arm / calf of one limb component.

    At 50 mm a limb is one or two voxels thick, and a grown box cannot tell the elbow from the
    rest of the arm (grown boxes come out 2-4 voxels long). So the upper part is the
    component's voxels within the anthropometric upper length of the expected proximal joint
    (placed on the torso template: shoulders 0.05 H below the neck and 0.10 H to the side, hips
    0.34 H below it and 0.05 H to the side), and the lower part is the largest remaining piece
    that touches it. The EKF adjustment then fits the articulated model to these measurements."""
    kind, side, sel = limb["kind"], limb["side"], limb["sel"]
    upper, lower = ("upper_arm", "lower_arm") if kind == "arm" else ("thigh", "calf")
    sgn = 1.0 if side == "left" else -1.0
    below, out = (0.05, 0.10) if kind == "arm" else (0.34, 0.05)
    joint = neck - R_t[:, 2] * below * height + R_t[:, 1] * sgn * out * height
    res.joints[("shoulder" if kind == "arm" else "hip") + f"_{side}"] = joint
    fwd = R_t[:, 0]
    in_upper = sel & (np.linalg.norm(centres - joint, axis=1) <= UPPER_FRACTION[kind] * height)
    if in_upper.sum() < 2:
        return
    labels[in_upper] = PART_ID[f"{upper}_{side}"]
    res.parts[f"{upper}_{side}"] = measure(f"{upper}_{side}", centres[in_upper], CYLINDER, toward=joint, forward=fwd)
    low = sel & ~in_upper
    if low.sum() < p.min_limb_voxels:
        return
    g = np.zeros(occ.shape, bool)
    g[tuple(idx[low].T)] = True
    lc, _ = ndimage.label(g, structure=np.ones((3, 3, 3), bool))
    lab = lc[tuple(idx.T)]
    up_grid = np.zeros(occ.shape, bool)
    up_grid[tuple(idx[in_upper].T)] = True
    touch = ndimage.binary_dilation(up_grid, structure=np.ones((3, 3, 3), bool))[tuple(idx.T)]
    cands = np.unique(lab[low & touch])
    if len(cands) == 0:
        return
    best_c = max(cands, key=lambda c: int(np.sum(lab == c)))
    in_lower = lab == best_c
    if in_lower.sum() < p.min_limb_voxels:
        return
    labels[in_lower] = PART_ID[f"{lower}_{side}"]
    joint2 = centres[in_lower & touch].mean(axis=0)
    res.joints[("elbow" if kind == "arm" else "knee") + f"_{side}"] = joint2
    res.parts[f"{lower}_{side}"] = measure(f"{lower}_{side}", centres[in_lower], CYLINDER, toward=joint2, forward=fwd)
