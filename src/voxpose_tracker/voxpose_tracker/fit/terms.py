"""The residual blocks of the whole-body fit, each (residuals, Jacobian rows over the fit's
parameters, cost, and a figure): the hull explained, the model inside the hull, the silhouettes
(axis points inside, pixels covered) and the body's priors and motion; no ROS."""

from __future__ import annotations

import numpy as np

from voxpose_tracker.fit.cameras import Cameras
from voxpose_tracker.fit.capsules import (
    AXIS_T,
    BONE_A,
    BONE_B,
    BONE_F,
    BONES,
    IGL,
    IGT,
    IH,
    NJ,
    NP,
    SIDES,
    SPINE_SHOULDER,
    Capsules,
    J,
    body_forward,
    girth_columns,
    nearest_capsule,
    point_segment,
)
from voxpose_tracker.fit.params import FitParams


def project_with_jacobian(cam, pts: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (n, 2) of world points and d(pixel)/d(point) (n, 2, 3) by forward differences, in
    one projection call."""
    n = len(pts)
    stacked = np.concatenate([pts] + [pts + eps * np.eye(3)[k] for k in range(3)])
    uv_all, _ = cam.project(stacked)
    uv = uv_all[:n]
    duv = np.stack([(uv_all[(k + 1) * n:(k + 2) * n] - uv) / eps for k in range(3)], axis=2)
    return uv, duv


def voxel_block(p: FitParams, X, H, pts, caps: Capsules, vs):
    A, B, rad = caps.A, caps.B, caps.radius
    a, b = caps.ends(X)
    s, t, nrm, surf_s = nearest_capsule(pts, a, b, rad)
    n = len(pts)
    out = np.maximum(surf_s - 0.5 * vs - p.voxel_tol, 0.0)
    c = p.voxel_robust
    sig = p.sigma_voxel * np.sqrt(max(n, 1) / p.voxel_count)
    w = 1.0 / np.sqrt(1.0 + (out / c) ** 2)  # IRLS weight of a Cauchy loss
    r = w * out / sig
    coef = A[s] * (1 - t)[:, None] + B[s] * t[:, None]  # (n, 14)
    f = w / sig * (out > 0)
    Jm = np.zeros((n, NP))
    Jm[:, :3 * NJ] = (-(coef[:, :, None] * nrm[:, None, :]) * f[:, None, None]).reshape(n, -1)
    girth_columns(Jm, caps, s, -f)
    cost = float(np.sum(c**2 * np.log1p((out / c) ** 2))) / sig**2
    return r, Jm, cost, float(np.mean(surf_s <= 1.5 * vs))


def axis_samples(X, caps: Capsules):
    """Points along the capsule axes that must be inside the data, and their coefficients."""
    a, b = caps.ends(X)
    tt = AXIS_T[None, :, None]
    m = caps.inside_mask.ravel()
    pts = (a[:, None] * (1 - tt) + b[:, None] * tt).reshape(-1, 3)[m]
    coef = (caps.A[:, None] * (1 - tt) + caps.B[:, None] * tt).reshape(-1, NJ)[m]
    return pts, coef


def inside_block(p: FitParams, X, field, caps: Capsules, vs):
    pts, coef = axis_samples(X, caps)
    d, g = field(pts)
    out = np.maximum(d - p.inside_tol * vs, 0.0)
    r = out / p.sigma_inside
    act = (out > 0) / p.sigma_inside
    Jm = np.zeros((len(pts), NP))
    Jm[:, :3 * NJ] = (coef[:, :, None] * (g * act[:, None])[:, None, :]).reshape(len(pts), -1)
    return r, Jm, float(np.sum(r**2)), float(np.mean(out))


def image_blocks(p: FitParams, X, cams: Cameras, caps: Capsules):
    """Axis points inside every silhouette; silhouette pixels near a projected capsule."""
    A, B, rad = caps.A, caps.B, caps.radius
    a, b = caps.ends(X)
    pts, coef_in = axis_samples(X, caps)
    rs, Js, cost, cover = [], [], 0.0, []
    eps = 1e-3
    for cam, edt, samp in zip(cams.models, cams.outside_edt, cams.samples, strict=True):
        uv, duv = project_with_jacobian(cam, pts, eps)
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
        sig = p.sigma_pixel_inside
        rs.append(out / sig)
        g3 = (gu[:, None] * duv[:, 0, :] + gv[:, None] * duv[:, 1, :]) * m_px[:, None] * ((out > 0) / sig)[:, None]
        Jm = np.zeros((len(pts), NP))
        Jm[:, :3 * NJ] = (coef_in[:, :, None] * g3[:, None, :]).reshape(len(pts), -1)
        Js.append(Jm)
        cost += float(np.sum((out / sig) ** 2))
        # coverage: every sampled silhouette pixel near some projected capsule
        if len(samp) == 0:
            continue
        uab, Pab = project_with_jacobian(cam, np.concatenate([a, b]), eps)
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
        c = p.pixel_robust
        wgt = 1.0 / np.sqrt(1.0 + (o / c) ** 2)
        sigc = p.sigma_pixel_cover * np.sqrt(max(len(samp), 1) / 300.0)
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
        girth_columns(Jm, caps, s, -f)
        Js.append(Jm)
        cost += float(np.sum(c**2 * np.log1p((o / c) ** 2))) / sigc**2
    return rs, Js, cost, (float(np.mean(cover)) if cover else 1.0)


def prior_block(p: FitParams, X, H, H0, pred, sigma_pred, height_sigma, girth, girth0, girth_sigma):
    """The body's priors (bone lengths from the height, the shoulders on the spine, shoulder and
    hip lines across it, knees that bend backwards, the height and girth near their priors) and the
    motion term (joints near `pred`)."""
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


_UV = np.arange(2)[None, :, None]
_XYZ = np.arange(3)[None, None, :]


def keypoint_block(p: FitParams, X, cams: Cameras):
    """Each camera's keypoint observations: the projected joint off its observed pixel, in metres
    at the joint's depth, robust (Cauchy, `keypoint_robust`) and weighted by the confidence;
    (residuals, Jacobian, cost, mean distance of the observed joints in metres)."""
    rs, Js, cost, dist = [], [], 0.0, []
    c, sig = p.keypoint_robust, p.sigma_keypoint
    for cam, obs in zip(cams.models, cams.keypoints, strict=True):
        if obs is None:
            continue
        uv, duv = project_with_jacobian(cam, X[obs.joints], 1e-3)
        m_px = 1.0 / np.maximum(np.linalg.norm(duv[:, 0, :], axis=1), 1e-9)  # metres per pixel at the joint
        e = (uv - obs.uv) * m_px[:, None]  # (k, 2) m
        o = np.linalg.norm(e, axis=1)
        w = obs.confidence / np.sqrt(1.0 + (o / c) ** 2) / sig  # IRLS weight of a Cauchy loss
        rs.append((e * w[:, None]).ravel())
        Jm = np.zeros((2 * len(obs.joints), NP))
        k = np.arange(len(obs.joints))  # keypoint k's two rows, its joint's three columns
        Jm[2 * k[:, None, None] + _UV, 3 * np.asarray(obs.joints)[:, None, None] + _XYZ] = duv * (m_px * w)[:, None, None]
        Js.append(Jm)
        cost += float(np.sum(obs.confidence**2 * c**2 * np.log1p((o / c) ** 2))) / sig**2
        dist.append(o)
    return rs, Js, cost, (float(np.mean(np.concatenate(dist))) if dist else 0.0)
