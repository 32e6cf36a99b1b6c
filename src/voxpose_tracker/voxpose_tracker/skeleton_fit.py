"""Whole-body fitting of an articulated skeleton to the visual hull (and, where given, to the
silhouettes); no ROS.

Beyond the paper (issue 14). The paper labels voxels to parts by Mahalanobis distance and measures
each part from its voxels; in a 4-view 50 mm hull, limbs near the body merge with it and ghost
volumes look like limbs, so part measurements go wrong and never recover. Here the whole body is
fitted at once: the 14 contract joints (and the body height) are the unknowns, the body's surface is
a set of capsules on the kinematic chain with anthropometric radii, and a robust Gauss-Newton fit
minimises:

- hull explained: each occupied voxel's distance outside the nearest capsule (robust: voxels far
  from every capsule, a ghost volume, hardly pull);
- model inside the hull: points along every capsule axis at most `inside_tol` from an occupied
  voxel (a distance transform of the grid): the hull contains the body, so this is never wrong;
- silhouettes (optional): the same two terms in every camera image, at pixel resolution: axis
  points inside every silhouette, and silhouette pixels near a projected capsule (a limb put into
  a ghost volume leaves the real limb's pixels unexplained);
- the kinematic chain: bone lengths from the body height (anthropometry), the shoulders' midpoint on
  the spine, shoulder and hip lines across the spine, knees that bend backwards only;
- motion: the joints near their prediction (tracking).

Joint order: voxpose_common.body.JOINT_NAMES. Parameters: x = (14 joints x 3, height).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import ndimage

from voxpose_common.body import JOINT_ID, JOINT_NAMES

NJ = len(JOINT_NAMES)
IH, IGT, IGL = 3 * NJ, 3 * NJ + 1, 3 * NJ + 2  # height, torso girth, limb girth
NP = 3 * NJ + 3
J = JOINT_ID
SIDES = ("left", "right")

# Anthropometry (fractions of body height; voxpose notes, Drillis & Contini; joint centres).
NECK_Z, SHOULDER_Z, HIP_Z = 0.870, 0.818, 0.530
SHOULDER_HW, HIP_HW = 0.5 * 0.259 * 0.82, 0.5 * 0.191 * 0.52
HEAD_NECK = 0.065
UPPER_ARM, FOREARM, HAND, THIGH, SHANK, ANKLE_Z, FOOT = 0.186, 0.146, 0.108, 0.245, 0.246, 0.039, 0.152
SPINE_SHOULDER = (SHOULDER_Z - HIP_Z) / (NECK_Z - HIP_Z)  # mid-shoulder on the hip-neck line


def _len(a: float, b: float) -> float:
    return float(np.hypot(a, b))


# (joint a, joint b, length / height)
BONES: list[tuple[str, str, float]] = [("head", "neck", HEAD_NECK)]
for _s in SIDES:
    BONES += [("neck", f"shoulder_{_s}", _len(SHOULDER_HW, NECK_Z - SHOULDER_Z)),
              (f"shoulder_{_s}", f"elbow_{_s}", UPPER_ARM), (f"elbow_{_s}", f"wrist_{_s}", FOREARM),
              ("neck", f"hip_{_s}", _len(HIP_HW, NECK_Z - HIP_Z)),
              (f"hip_{_s}", f"knee_{_s}", THIGH), (f"knee_{_s}", f"ankle_{_s}", SHANK)]
BONES += [("shoulder_left", "shoulder_right", 2 * SHOULDER_HW), ("hip_left", "hip_right", 2 * HIP_HW)]
BONE_A = np.array([JOINT_ID[a] for a, _, _ in BONES])
BONE_B = np.array([JOINT_ID[b] for _, b, _ in BONES])
BONE_F = np.array([f for _, _, f in BONES])

# Capsule radii, fractions of height (a lean adult; the hull is fatter than the body anyway).
R_HEAD, R_NECK, R_TORSO, R_UPPER_ARM, R_FOREARM, R_HAND = 0.049, 0.029, 0.057, 0.026, 0.021, 0.019
R_THIGH, R_CALF, R_FOOT = 0.043, 0.031, 0.022
TORSO_COLUMN = 0.0429  # lateral offset of the torso's two columns


@dataclass
class FitParams:
    sigma_voxel: float = 0.05  # m, voxel outside the model
    voxel_robust: float = 0.08  # m, Cauchy scale: voxels this far outside every capsule pull half as much
    voxel_tol: float = 0.0  # m beyond half a voxel outside a capsule that costs nothing
    voxel_count: int = 400  # the voxel term weighs as much as this many voxels, whatever their number
    sigma_inside: float = 0.02  # m, model axis outside the hull
    inside_tol: float = 0.4  # voxels: an axis point this near an occupied voxel centre is inside
    sigma_bone: float = 0.015  # m, bone length against anthropometry
    sigma_spine: float = 0.015  # m, mid-shoulder off the spine line
    sigma_across: float = 0.15  # cosine, shoulder / hip line against the spine
    sigma_knee: float = 0.02  # m, knee behind the hip-ankle line
    sigma_height: float = 0.03  # m, body height against its prior
    sigma_pixel_inside: float = 0.02  # m (at the point's depth), axis outside a silhouette
    sigma_pixel_cover: float = 0.04  # m, silhouette pixel outside every projected capsule
    pixel_robust: float = 0.08  # m, Cauchy scale of the coverage term
    pixel_stride: int = 4  # px, silhouette pixels sampled on this grid for coverage
    sigma_girth: float = 1e-4  # prior on the torso and limb girth factors (radii over the lean adult's);
    #                            estimating them (0.25) was worse: dev median 117 mm against 85 fixed
    iterations: int = 6
    damping: float = 1e-3


@dataclass
class Cameras:
    """Cameras (with .project(points) -> (uv, z)) and their silhouettes for the image terms."""

    models: list
    silhouettes: list[np.ndarray]
    outside_edt: list[np.ndarray] = field(default_factory=list)  # px to the silhouette, per pixel
    samples: list[np.ndarray] = field(default_factory=list)  # (M, 2) silhouette pixels (u, v)

    def prepare(self, stride: int) -> None:
        self.outside_edt, self.samples = [], []
        for s in self.silhouettes:
            fg = s > 0
            self.outside_edt.append(ndimage.distance_transform_edt(~fg).astype(np.float32))
            v, u = np.nonzero(fg[::stride, ::stride])
            self.samples.append(np.stack([u * stride, v * stride], axis=1).astype(float))


# -- the capsules as linear combinations of the joints ------------------------------------------
@dataclass
class Capsules:
    """Segment end points a = A X + a0, b = B X + b0 (X the (14, 3) joints), radii, the girth
    parameter each radius scales with (-1: none), its radius at girth 1, and the axis samples that
    must lie inside the hull (feet and hand tips, whose direction the model guesses, are left out)."""

    A: np.ndarray
    a0: np.ndarray
    B: np.ndarray
    b0: np.ndarray
    radius: np.ndarray
    girth_param: np.ndarray
    radius0: np.ndarray
    names: list[str]
    inside_mask: np.ndarray  # (S, len(AXIS_T)) bool

    def ends(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.A @ X + self.a0, self.B @ X + self.b0


AXIS_T = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


@lru_cache(maxsize=1)
def _capsule_template():
    """The constant part of the capsules: names, joint coefficients of both ends, radius
    fractions, girth parameters, inside masks; the feet's offsets are added per call."""
    rows = []

    def e(**w):
        v = np.zeros(NJ)
        for k, x in w.items():
            v[J[k]] += x
        return v

    mid_sh = e(shoulder_left=0.5, shoulder_right=0.5)
    mid_hip = e(hip_left=0.5, hip_right=0.5)
    up = mid_sh - mid_hip
    rows.append(("head", e(head=1.22, neck=-0.22), e(head=1.35, neck=-0.35), R_HEAD))
    rows.append(("neck", e(neck=1.0), mid_sh, R_NECK))
    for s in SIDES:
        bottom = mid_hip + 0.12 * up + (TORSO_COLUMN / HIP_HW) * (e(**{f"hip_{s}": 1.0}) - mid_hip)
        top = mid_sh - 0.08 * up + (TORSO_COLUMN / SHOULDER_HW) * (e(**{f"shoulder_{s}": 1.0}) - mid_sh)
        rows.append((f"torso_{s}", bottom, top, R_TORSO))
    hl, hr = e(hip_left=1.0), e(hip_right=1.0)
    rows.append(("pelvis", hl + 0.05 * up - 0.1 * (hl - hr), hr + 0.05 * up + 0.1 * (hl - hr), R_TORSO))
    k = 0.75 * HAND / FOREARM
    for s in SIDES:
        sh, el, wr = e(**{f"shoulder_{s}": 1.0}), e(**{f"elbow_{s}": 1.0}), e(**{f"wrist_{s}": 1.0})
        hip, kn, an = e(**{f"hip_{s}": 1.0}), e(**{f"knee_{s}": 1.0}), e(**{f"ankle_{s}": 1.0})
        rows += [(f"upper_arm_{s}", sh, el, R_UPPER_ARM), (f"forearm_{s}", el, wr, R_FOREARM),
                 (f"hand_{s}", wr, (1 + k) * wr - k * el, R_HAND),
                 (f"thigh_{s}", hip, kn, R_THIGH), (f"calf_{s}", kn, an, R_CALF), (f"foot_{s}", an, an, R_FOOT)]
    names = [r[0] for r in rows]
    group = np.array([-1 if n == "head" else IGT if n in ("neck", "torso_left", "torso_right", "pelvis") else IGL
                      for n in names])
    mask = np.ones((len(rows), len(AXIS_T)), bool)
    for i, n in enumerate(names):
        if n.startswith("foot"):
            mask[i] = False
        elif n.startswith("hand"):
            mask[i, AXIS_T > 0.5] = False
    feet = np.array([i for i, n in enumerate(names) if n.startswith("foot")])
    return (names, np.stack([r[1] for r in rows]), np.stack([r[2] for r in rows]), np.array([r[3] for r in rows]),
            group, mask, feet)


def capsule_coefficients(fwd: np.ndarray, height: float, girth: tuple[float, float] = (1.0, 1.0)) -> Capsules:
    """The body's capsules for the current forward direction (the feet point along it), height
    and (torso, limb) girth factors."""
    names, A, B, frac, group, mask, feet = _capsule_template()
    f = np.array([fwd[0], fwd[1], 0.0])
    f = f / (np.linalg.norm(f) + 1e-9)
    a0 = np.zeros((len(names), 3))
    b0 = np.zeros((len(names), 3))
    drop = np.array([0.0, 0.0, 0.5 * ANKLE_Z])
    a0[feet] = height * (-0.2 * FOOT * f - drop)  # heel
    b0[feet] = height * (0.75 * FOOT * f - drop)  # toe
    r0 = frac * height
    scale = np.where(group == IGT, girth[0], np.where(group == IGL, girth[1], 1.0))
    return Capsules(A, a0, B, b0, r0 * scale, group, r0, names, mask)


def body_forward(X: np.ndarray) -> np.ndarray:
    """The body's forward direction: (left hip - right hip) x (neck - mid-hip), normalised."""
    mid_hip = 0.5 * (X[J["hip_left"]] + X[J["hip_right"]])
    lat = X[J["hip_left"]] - X[J["hip_right"]] + 0.5 * (X[J["shoulder_left"]] - X[J["shoulder_right"]])
    f = np.cross(lat, X[J["neck"]] - mid_hip)
    return f / (np.linalg.norm(f) + 1e-9)


def _project_with_jacobian(cam, pts: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (n, 2) of world points and d(pixel)/d(point) (n, 2, 3) by forward differences, in
    one projection call."""
    n = len(pts)
    stacked = np.concatenate([pts] + [pts + eps * np.eye(3)[k] for k in range(3)])
    uv_all, _ = cam.project(stacked)
    uv = uv_all[:n]
    duv = np.stack([(uv_all[(k + 1) * n:(k + 2) * n] - uv) / eps for k in range(3)], axis=2)
    return uv, duv


def point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray):
    """For points p (N, d) and segments (S, d): t (N, S) in [0, 1], the nearest points (N, S, d)."""
    ab = b - a
    den = np.maximum(np.einsum("sd,sd->s", ab, ab), 1e-12)
    t = np.clip(np.einsum("nsd,sd->ns", p[:, None, :] - a[None], ab) / den, 0.0, 1.0)
    return t, a[None] + t[..., None] * ab[None]


def nearest_capsule(p: np.ndarray, a: np.ndarray, b: np.ndarray, rad: np.ndarray):
    """For points p (N, 3) and capsules (a, b, radius): the nearest capsule's index, the parameter
    t of the nearest axis point, the unit direction from it to p, and the distance outside it."""
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=1), 1e-12)
    dx, dy, dz = (p[:, None, k] - a[None, :, k] for k in range(3))
    t = np.clip((dx * ab[:, 0] + dy * ab[:, 1] + dz * ab[:, 2]) / den, 0.0, 1.0)
    ex, ey, ez = dx - t * ab[:, 0], dy - t * ab[:, 1], dz - t * ab[:, 2]
    dist = np.sqrt(ex * ex + ey * ey + ez * ez)
    surf = dist - rad
    s = np.argmin(surf, axis=1)
    ar = np.arange(len(p))
    d = np.maximum(dist[ar, s], 1e-9)
    nrm = np.stack([ex[ar, s], ey[ar, s], ez[ar, s]], axis=1) / d[:, None]
    return s, t[ar, s], nrm, surf[ar, s]


class HullField:
    """Distance (m) from any point to the nearest occupied voxel centre, and its gradient (a k-d
    tree over the occupied centres: exact, and cheaper than a distance transform of the grid)."""

    def __init__(self, occupancy: np.ndarray, origin: np.ndarray, voxel_size: float) -> None:
        from scipy.spatial import cKDTree

        idx = np.argwhere(occupancy)
        self.centres = np.asarray(origin, float) + (idx + 0.5) * voxel_size
        self.tree = cKDTree(self.centres) if len(idx) else None

    def __call__(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.tree is None:
            return np.full(len(p), 1e3), np.zeros_like(p)
        d, i = self.tree.query(p)
        grad = (p - self.centres[i]) / np.maximum(d, 1e-9)[:, None]
        return d, grad


@dataclass
class FitResult:
    X: np.ndarray  # (14, 3) joints
    height: float
    cost: float  # the data cost (no motion term), for comparing hypotheses
    explained: float  # fraction of occupied voxels within 1.5 voxels of a capsule
    outside: float  # mean distance outside the hull of the axis samples beyond the tolerance, m
    coverage: float  # fraction of sampled silhouette pixels near a projected capsule (1 without cameras)
    girth: tuple[float, float] = (1.0, 1.0)  # torso and limb radii over the lean adult's


def _girth_columns(Jm: np.ndarray, caps: Capsules, s: np.ndarray, f: np.ndarray) -> None:
    """d(distance outside capsule s)/d(girth) = -radius at girth 1, into the girth columns."""
    g = caps.girth_param[s]
    for col in (IGT, IGL):
        sel = g == col
        Jm[sel, col] = f[sel] * caps.radius0[s[sel]]


class SkeletonFitter:
    """Robust Gauss-Newton of the skeleton to one frame's hull (and silhouettes)."""

    def __init__(self, params: FitParams | None = None) -> None:
        self.p = params or FitParams()

    # -- residual blocks: (r (m,), Jac (m, NP)) ------------------------------------------------
    def _voxel_block(self, X, H, pts, caps: Capsules, vs):
        A, B, rad = caps.A, caps.B, caps.radius
        a, b = caps.ends(X)
        s, t, nrm, surf_s = nearest_capsule(pts, a, b, rad)
        n = len(pts)
        out = np.maximum(surf_s - 0.5 * vs - self.p.voxel_tol, 0.0)
        c = self.p.voxel_robust
        sig = self.p.sigma_voxel * np.sqrt(max(n, 1) / self.p.voxel_count)
        w = 1.0 / np.sqrt(1.0 + (out / c) ** 2)  # IRLS weight of a Cauchy loss
        r = w * out / sig
        coef = A[s] * (1 - t)[:, None] + B[s] * t[:, None]  # (n, 14)
        f = w / sig * (out > 0)
        Jm = np.zeros((n, NP))
        Jm[:, :3 * NJ] = (-(coef[:, :, None] * nrm[:, None, :]) * f[:, None, None]).reshape(n, -1)
        _girth_columns(Jm, caps, s, -f)
        cost = float(np.sum(c**2 * np.log1p((out / c) ** 2))) / sig**2
        return r, Jm, cost, float(np.mean(surf_s <= 1.5 * vs))

    @staticmethod
    def _axis_samples(X, caps: Capsules):
        """Points along the capsule axes that must be inside the data, and their coefficients."""
        a, b = caps.ends(X)
        tt = AXIS_T[None, :, None]
        m = caps.inside_mask.ravel()
        pts = (a[:, None] * (1 - tt) + b[:, None] * tt).reshape(-1, 3)[m]
        coef = (caps.A[:, None] * (1 - tt) + caps.B[:, None] * tt).reshape(-1, NJ)[m]
        return pts, coef

    def _inside_block(self, X, field, caps: Capsules, vs):
        pts, coef = self._axis_samples(X, caps)
        d, g = field(pts)
        out = np.maximum(d - self.p.inside_tol * vs, 0.0)
        r = out / self.p.sigma_inside
        act = (out > 0) / self.p.sigma_inside
        Jm = np.zeros((len(pts), NP))
        Jm[:, :3 * NJ] = (coef[:, :, None] * (g * act[:, None])[:, None, :]).reshape(len(pts), -1)
        return r, Jm, float(np.sum(r**2)), float(np.mean(out))

    def _image_blocks(self, X, cams: Cameras, caps: Capsules):
        """Axis points inside every silhouette; silhouette pixels near a projected capsule."""
        A, B, rad = caps.A, caps.B, caps.radius
        a, b = caps.ends(X)
        pts, coef_in = self._axis_samples(X, caps)
        rs, Js, cost, cover = [], [], 0.0, []
        eps = 1e-3
        for cam, edt, samp in zip(cams.models, cams.outside_edt, cams.samples, strict=True):
            uv, duv = _project_with_jacobian(cam, pts, eps)
            h, w = edt.shape
            u = np.clip(uv[:, 0], 0, w - 1.001)
            v = np.clip(uv[:, 1], 0, h - 1.001)
            u0, v0 = u.astype(int), v.astype(int)
            fu, fv = u - u0, v - v0
            e00, e01, e10, e11 = edt[v0, u0], edt[v0, u0 + 1], edt[v0 + 1, u0], edt[v0 + 1, u0 + 1]
            val = e00 * (1 - fu) * (1 - fv) + e01 * fu * (1 - fv) + e10 * (1 - fu) * fv + e11 * fu * fv
            gu = (e01 - e00) * (1 - fv) + (e11 - e10) * fv
            gv = (e10 - e00) * (1 - fu) + (e11 - e01) * fu
            # metres per pixel at each point's depth: 1 / |d(u)/d(x)|
            m_px = 1.0 / np.maximum(np.linalg.norm(duv[:, 0, :], axis=1), 1e-9)
            out = np.maximum(val - 1.0, 0.0) * m_px
            sig = self.p.sigma_pixel_inside
            rs.append(out / sig)
            g3 = (gu[:, None] * duv[:, 0, :] + gv[:, None] * duv[:, 1, :]) * m_px[:, None] * ((out > 0) / sig)[:, None]
            Jm = np.zeros((len(pts), NP))
            Jm[:, :3 * NJ] = (coef_in[:, :, None] * g3[:, None, :]).reshape(len(pts), -1)
            Js.append(Jm)
            cost += float(np.sum((out / sig) ** 2))
            # coverage: every sampled silhouette pixel near some projected capsule
            if len(samp) == 0:
                continue
            uab, Pab = _project_with_jacobian(cam, np.concatenate([a, b]), eps)
            ua, ub, Pa, Pb = uab[:len(a)], uab[len(a):], Pab[:len(a)], Pab[len(a):]
            mpa = 1.0 / np.maximum(np.linalg.norm(Pa[:, 0, :], axis=1), 1e-9)
            mpb = 1.0 / np.maximum(np.linalg.norm(Pb[:, 0, :], axis=1), 1e-9)
            t, near = point_segment(samp, ua, ub)
            diff = samp[:, None, :] - near
            dist = np.linalg.norm(diff, axis=2)
            mpp = mpa[None] * (1 - t) + mpb[None] * t  # metres per pixel along the segment
            surf = dist * mpp - rad[None]
            s = np.argmin(surf, axis=1)
            ar = np.arange(len(samp))
            o = np.maximum(surf[ar, s], 0.0)
            cover.append(np.mean(o <= 0.03))
            c = self.p.pixel_robust
            wgt = 1.0 / np.sqrt(1.0 + (o / c) ** 2)
            sigc = self.p.sigma_pixel_cover * np.sqrt(max(len(samp), 1) / 300.0)
            rs.append(wgt * o / sigc)
            nrm = diff[ar, s] / np.maximum(dist[ar, s], 1e-9)[:, None]  # (n, 2)
            ts = t[ar, s]
            # d(dist)/d(a3) = -n^T Pa (1 - t), d/d(b3) = -n^T Pb t; metres through mpp
            ga = -np.einsum("ni,nik->nk", nrm, Pa[s]) * ((1 - ts) * mpp[ar, s])[:, None]
            gb = -np.einsum("ni,nik->nk", nrm, Pb[s]) * (ts * mpp[ar, s])[:, None]
            f = wgt * (o > 0) / sigc
            Jx = (A[s][:, :, None] * ga[:, None, :] + B[s][:, :, None] * gb[:, None, :]) * f[:, None, None]
            Jm = np.zeros((len(samp), NP))
            Jm[:, :3 * NJ] = Jx.reshape(len(samp), -1)
            _girth_columns(Jm, caps, s, -f)
            Js.append(Jm)
            cost += float(np.sum(c**2 * np.log1p((o / c) ** 2))) / sigc**2
        return rs, Js, cost, (float(np.mean(cover)) if cover else 1.0)

    def _prior_block(self, X, H, H0, pred, sigma_pred, height_sigma, girth, girth0, girth_sigma):
        p = self.p
        rs, rows = [], []

        def row() -> np.ndarray:
            r = np.zeros(NP)
            rows.append(r)
            return r

        d = X[BONE_A] - X[BONE_B]
        L = np.linalg.norm(d, axis=1) + 1e-12
        rs.extend((L - BONE_F * H) / p.sigma_bone)
        Jb = np.zeros((len(BONES), NP))
        u = d / L[:, None] / p.sigma_bone
        for k3 in range(3):
            Jb[np.arange(len(BONES)), 3 * BONE_A + k3] = u[:, k3]
            Jb[np.arange(len(BONES)), 3 * BONE_B + k3] = -u[:, k3]
        Jb[:, IH] = -BONE_F / p.sigma_bone
        rows.extend(Jb)
        # mid-shoulder on the hip-neck line (linear)
        c = SPINE_SHOULDER
        coef = {"shoulder_left": 0.5, "shoulder_right": 0.5, "hip_left": -0.5 * (1 - c), "hip_right": -0.5 * (1 - c),
                "neck": -c}
        res = sum(w * X[J[k]] for k, w in coef.items())
        for k3 in range(3):
            rs.append(res[k3] / p.sigma_spine)
            r = row()
            for k, w in coef.items():
                r[3 * J[k] + k3] = w / p.sigma_spine
        mid_hip = 0.5 * (X[J["hip_left"]] + X[J["hip_right"]])
        spine = X[J["neck"]] - mid_hip
        ns = np.linalg.norm(spine) + 1e-9
        for la, lb in (("shoulder_left", "shoulder_right"), ("hip_left", "hip_right")):
            lat = X[J[la]] - X[J[lb]]
            nl = np.linalg.norm(lat) + 1e-9
            cosine = float(lat @ spine) / (nl * ns)
            rs.append(cosine / p.sigma_across)
            r = row()
            g_lat = (spine / (nl * ns) - cosine * lat / nl**2) / p.sigma_across
            g_sp = (lat / (nl * ns) - cosine * spine / ns**2) / p.sigma_across
            r[3 * J[la]: 3 * J[la] + 3] += g_lat
            r[3 * J[lb]: 3 * J[lb] + 3] -= g_lat
            r[3 * J["neck"]: 3 * J["neck"] + 3] += g_sp
            for h in ("hip_left", "hip_right"):
                r[3 * J[h]: 3 * J[h] + 3] -= 0.5 * g_sp
        fwd = body_forward(X)
        for s in SIDES:  # the knee in front of the hip-ankle line (it bends backwards)
            hip, kn, an = J[f"hip_{s}"], J[f"knee_{s}"], J[f"ankle_{s}"]
            m = float((X[kn] - 0.5 * (X[hip] + X[an])) @ fwd)
            out = max(-m - 0.01, 0.0)
            rs.append(out / p.sigma_knee)
            r = row()
            if out > 0:
                r[3 * kn: 3 * kn + 3] = -fwd / p.sigma_knee
                r[3 * hip: 3 * hip + 3] = 0.5 * fwd / p.sigma_knee
                r[3 * an: 3 * an + 3] = 0.5 * fwd / p.sigma_knee
        rs.append((H - H0) / height_sigma)
        r = row()
        r[IH] = 1.0 / height_sigma
        for col, g, g0 in ((IGT, girth[0], girth0[0]), (IGL, girth[1], girth0[1])):
            rs.append((g - g0) / girth_sigma)
            r = row()
            r[col] = 1.0 / girth_sigma
        prior_cost = float(np.sum(np.square(rs)))
        Jp = np.array(rows)
        r_all = np.array(rs)
        if pred is not None:
            inv = np.repeat(1.0 / sigma_pred, 3)
            r_all = np.concatenate([r_all, (X - pred).ravel() * inv])
            Jmot = np.zeros((3 * NJ, NP))
            Jmot[np.arange(3 * NJ), np.arange(3 * NJ)] = inv
            Jp = np.concatenate([Jp, Jmot])
        return r_all, Jp, prior_cost

    # -- the fit ---------------------------------------------------------------------------
    def linearise(self, X: np.ndarray, H: float, girth, pts: np.ndarray, field: HullField, vs: float,
                  cams: Cameras | None, prior: dict) -> tuple[np.ndarray, np.ndarray, FitResult]:
        """Residuals r, their Jacobian (len(r), NP) and the fit's figures at (X, H, girth). prior:
        H0, girth0, height_sigma, girth_sigma, pred, sigma_pred (pred None: no motion term)."""
        caps = capsule_coefficients(body_forward(X), H, tuple(girth))
        rv, Jv, cv, expl = self._voxel_block(X, H, pts, caps, vs)
        ri, Ji, ci, outside = self._inside_block(X, field, caps, vs)
        blocks_r, blocks_J = [rv, ri], [Jv, Ji]
        cost = cv + ci
        coverage = 1.0
        if cams is not None:
            rs, Js, cc, coverage = self._image_blocks(X, cams, caps)
            blocks_r += rs
            blocks_J += Js
            cost += cc
        sp = prior.get("sigma_pred")
        rp, Jp, cp = self._prior_block(X, H, prior["H0"], prior.get("pred"), sp if sp is not None else np.ones(NJ),
                                       prior["height_sigma"], girth, prior["girth0"], prior["girth_sigma"])
        res = FitResult(X.copy(), H, cost + cp, expl, outside, coverage, (float(girth[0]), float(girth[1])))
        return np.concatenate(blocks_r + [rp]), np.concatenate(blocks_J + [Jp]), res

    def fit(self, X0: np.ndarray, H0: float, pts: np.ndarray, field: HullField, vs: float,
            cams: Cameras | None = None, pred: np.ndarray | None = None, sigma_pred: np.ndarray | None = None,
            iterations: int | None = None, height_sigma: float | None = None,
            girth0: tuple[float, float] = (1.0, 1.0), girth_sigma: float | None = None) -> FitResult:
        """Gauss-Newton from X0 (height H0, girth factors girth0, each also the centre of its prior);
        the result describes the final parameters."""
        X, H = X0.copy(), float(H0)
        girth = np.array(girth0, float)
        prior = {"H0": float(H0), "girth0": tuple(girth0), "pred": pred, "sigma_pred": sigma_pred,
                 "height_sigma": height_sigma or self.p.sigma_height,
                 "girth_sigma": self.p.sigma_girth if girth_sigma is None else girth_sigma}
        its = self.p.iterations if iterations is None else iterations
        for it in range(max(its, 0) + 1):
            r, Jm, res = self.linearise(X, H, girth, pts, field, vs, cams, prior)
            if it == its:
                break
            JtJ = Jm.T @ Jm
            g = Jm.T @ r
            JtJ[np.diag_indices_from(JtJ)] += self.p.damping * (np.diag(JtJ) + 1.0)
            try:
                delta = -np.linalg.solve(JtJ, g)
            except np.linalg.LinAlgError:
                break
            step = np.linalg.norm(delta[:IH].reshape(NJ, 3), axis=1).max()
            if step > 0.15:  # at most 15 cm per joint and iteration
                delta *= 0.15 / step
            X = X + delta[:IH].reshape(NJ, 3)
            H = float(np.clip(H + delta[IH], 1.3, 2.2))
            girth = np.clip(girth + delta[IGT:], 0.6, 2.0)
        return res


# -- limb search: where the local fit cannot reach (fast limbs, acquisition) ---------------------
LIMBS = {f"{k}_{s}": (f"{a}_{s}", f"{b}_{s}", f"{c}_{s}") for s in SIDES
         for k, a, b, c in (("arm", "shoulder", "elbow", "wrist"), ("leg", "hip", "knee", "ankle"))}
LIMB_CAPSULES = {f"{k}_{s}": tuple(f"{n}_{s}" for n in names) for s in SIDES
                 for k, names in (("arm", ("upper_arm", "forearm", "hand")), ("leg", ("thigh", "calf", "foot")))}
LIMB_LENGTHS = {"arm": (UPPER_ARM, FOREARM), "leg": (THIGH, SHANK)}


def fibonacci_sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


DIRECTIONS = fibonacci_sphere(48)


@lru_cache(maxsize=1)
def _limb_directions() -> tuple[np.ndarray, np.ndarray]:
    """Unit directions of the upper bone (each of DIRECTIONS) and of the lower bone (straight on, or
    bent by 45 or 90 degrees towards four sides of it), one row per candidate."""
    up, low = [], []
    for d in DIRECTIONS:
        e1 = np.cross(d, [0.0, 0.0, 1.0]) if abs(d[2]) < 0.95 else np.cross(d, [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        for ang in (0.0, np.pi / 4, np.pi / 2):
            for e in ((e1, e2, -e1, -e2) if ang > 0 else (e1,)):
                up.append(d)
                low.append(np.cos(ang) * d + np.sin(ang) * e)
    return np.array(up), np.array(low)


def limb_candidates(P: np.ndarray, L1: float, L2: float, current: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(K, 2, 3) middle and end joints: the current configuration first, then the upper bone along
    each of DIRECTIONS with the lower bone straight on or bent (`_limb_directions`)."""
    up, low = _limb_directions()
    mid = P + L1 * up
    cand = np.stack([mid, mid + L2 * low], axis=1)
    return np.concatenate([np.stack(current)[None], cand])


def search_limb(limb: str, X: np.ndarray, H: float, girth: tuple[float, float], pts: np.ndarray, field: HullField,
                vs: float, tree=None) -> np.ndarray:
    """The limb's middle and end joints that best explain the voxels the rest of the body leaves
    unexplained, among `limb_candidates`, with the whole limb inside the hull."""
    from scipy.spatial import cKDTree

    prox, mid, end = (J[n] for n in LIMBS[limb])
    caps = capsule_coefficients(body_forward(X), H, girth)
    others = np.array([i for i, n in enumerate(caps.names) if n not in LIMB_CAPSULES[limb]])
    a, b = caps.ends(X)
    _, _, _, surf = nearest_capsule(pts, a[others], b[others], caps.radius[others])
    free = pts[surf > 0.5 * vs + 0.01]
    L1, L2 = (f * H for f in LIMB_LENGTHS[limb[:3]])
    cand = limb_candidates(X[prox], L1, L2, (X[mid], X[end]))
    K = len(cand)
    tt = np.linspace(0.0, 1.0, 4)[1:]
    s1 = X[prox][None, None] + tt[None, :, None] * (cand[:, 0:1] - X[prox][None, None])
    s2 = cand[:, 0:1] + tt[None, :, None] * (cand[:, 1:2] - cand[:, 0:1])
    samples = np.concatenate([s1, s2], axis=1)  # (K, 6, 3)
    d, _ = field(samples.reshape(-1, 3))
    outside = np.maximum(d.reshape(K, -1) - 0.4 * vs, 0.0).sum(axis=1)
    if len(free):
        t2 = cKDTree(free)
        r = max(L1, L2) / 6 + 0.5 * vs
        near = t2.query_ball_point(samples.reshape(-1, 3), r, return_length=True).reshape(K, -1).sum(axis=1)
    else:
        near = np.zeros(K)
    score = near - 200.0 * outside
    score[0] += 1.0  # ties keep the current configuration
    best = int(np.argmax(score))
    return cand[best]
