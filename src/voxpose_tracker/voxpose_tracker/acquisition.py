"""Automatic body model acquisition from voxels (paper section 3); no ROS.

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
from functools import cached_property

import numpy as np
from scipy import ndimage, signal

from voxpose_common.body import PART_ID
from voxpose_common.voxel_conversions import Grid, surface_voxels
from voxpose_tracker.body_model import CYLINDER, ELLIPSOID

UNLABELLED = 255
PART_IDS = PART_ID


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
    max_empty_fraction: float = 0.4  # growth stops when more of the new volume is empty
    min_elbow_cue: float = 0.03  # m: elbows must bend this clearly to overrule the feet
    pelvis_depth: float = 0.15  # m below the torso kept out of the limbs
    min_limb_voxels: int = 8  # smaller components (hull corners beside the torso) are not limbs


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
    R = _frame(z, x)
    s = np.sqrt(np.maximum(np.mean((d0 @ R) ** 2, axis=0), 1e-8))
    if shape == CYLINDER and name != "torso":
        s[:2] = np.sqrt(0.5 * (s[0] ** 2 + s[1] ** 2))
    half = np.sqrt(5.0) * s if shape == ELLIPSOID else np.array([2.0 * s[0], 2.0 * s[1], np.sqrt(3.0) * s[2]])
    return PartMeasurement(name, c, R, half, shape, len(pts))


def crust_kernel(r_in: float, r_out: float, vs: float) -> np.ndarray:
    n = int(np.ceil(r_out / vs))
    g = np.arange(-n, n + 1) * vs
    d = np.sqrt(g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2)
    return ((d >= r_in) & (d <= r_out)).astype(np.float32)


def crust_score_at(grid: Grid, centre: np.ndarray, p: AcquisitionParams) -> float:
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
    if np.linalg.norm(axis) < 1e-6:  # centroid at the anchor: start straight down
        axis = np.array([0.0, 0.0, -1.0])
    axis = axis / np.linalg.norm(axis)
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


def _frame(z: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """Right-handed frame (columns x, y, z) with the given z and x as near x_hint as possible."""
    z = z / np.sqrt(z @ z)
    x = x_hint - (x_hint @ z) * z
    n = np.sqrt(x @ x)
    x = _perpendicular(z) if n < 1e-6 else x / n
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]])
    return np.stack([x, y, z], axis=1)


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


def locate_head(v: Occupied, p: AcquisitionParams) -> tuple[float, np.ndarray]:
    """Head: the crust template position that holds the most surface voxels; (crust score, centre).

    At 50 mm the torso and limbs are only a few voxels thick, so the crust also fills up with
    surface voxels inside the trunk or between the legs. Two terms keep it on the head: occupied
    voxels of the crust that are not surface count against it (a head has no inside at that
    crust radius), and so do occupied voxels just outside the crust (a head stands free above
    the shoulders). Of the occupied positions within head_top_fraction of the best score, the
    highest is taken: the head is on top (measured on the studio: 62 % -> 100 % located)."""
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
    labels[is_head] = PART_IDS["head"]
    head_pts = v.centres[is_head]
    neck = locate_neck(v, is_head)
    res.joints["neck"] = neck
    rest = ~is_head
    if rest.sum() < 5:
        res.parts["head"] = measure("head", head_pts, ELLIPSOID, toward=2 * head_pts.mean(0) - neck)
        res.labels = labels
        return res
    torso = fit_torso(v, rest, is_head, neck, p)
    labels[torso.voxels] = PART_IDS["torso"]
    labels[torso.pelvis] = PART_IDS["torso"]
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
    R_t = _frame(up, np.cross(lateral, up))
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


UPPER_FRACTION = {"arm": 0.186, "leg": 0.245}  # upper arm, thigh length / body height (anthropometry)


def _split_limb(limb: dict, res: Acquisition, labels: np.ndarray, centres: np.ndarray, idx: np.ndarray,
                occ: np.ndarray, neck: np.ndarray, R_t: np.ndarray, p: AcquisitionParams, height: float) -> None:
    """Upper arm / thigh and lower arm / calf of one limb component.

    At 50 mm a limb is one or two voxels thick, and a grown box cannot tell the elbow from the
    rest of the arm (tried: the upper arms came out 2-4 voxels long). So the upper part is the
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
    labels[in_upper] = PART_IDS[f"{upper}_{side}"]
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
    labels[in_lower] = PART_IDS[f"{lower}_{side}"]
    joint2 = centres[in_lower & touch].mean(axis=0)
    res.joints[("elbow" if kind == "arm" else "knee") + f"_{side}"] = joint2
    res.parts[f"{lower}_{side}"] = measure(f"{lower}_{side}", centres[in_lower], CYLINDER, toward=joint2, forward=fwd)
