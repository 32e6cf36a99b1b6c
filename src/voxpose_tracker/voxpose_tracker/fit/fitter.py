"""Whole-body fitting of an articulated skeleton to the visual hull (and, where given, to the
silhouettes); no ROS.

Beyond the paper: in a 4-view 50 mm hull, limbs near the body merge with it and ghost volumes look
like limbs, so part-by-part measurements go wrong and never recover. Here the whole body is fitted
at once: the 14 contract joints and the body height are the unknowns, the body's surface is a set of
capsules on the kinematic chain with anthropometric radii (fit.capsules), and a robust Gauss-Newton
fit minimises (fit.terms):

- hull explained: each occupied voxel's distance outside the nearest capsule (robust: voxels far
  from every capsule, a ghost volume, hardly pull);
- model inside the hull: points along every capsule axis at most `inside_tol` from an occupied
  voxel: the hull contains the body, so this is never wrong;
- silhouettes (optional): the same two terms in every camera image, at pixel resolution: axis
  points inside every silhouette, and silhouette pixels near a projected capsule (a limb put into
  a ghost volume leaves the real limb's pixels unexplained);
- the kinematic chain: bone lengths from the body height (anthropometry), the shoulders' midpoint on
  the spine, shoulder and hip lines across the spine, knees that bend backwards only;
- motion: the joints near their prediction (tracking).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from voxpose_tracker.fit.cameras import Cameras
from voxpose_tracker.fit.capsules import IGT, IH, NJ, body_forward, capsule_coefficients
from voxpose_tracker.fit.params import FitParams
from voxpose_tracker.fit.terms import image_blocks, inside_block, keypoint_block, prior_block, voxel_block


class HullField:
    """Distance (m) from any point to the nearest occupied voxel centre, and its gradient (a k-d
    tree over the occupied centres: exact, and cheaper than a distance transform of the grid)."""

    def __init__(self, occupancy: np.ndarray, origin: np.ndarray, voxel_size: float) -> None:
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
    keypoint_distance: float = 0.0  # mean distance of the observed joints from their keypoints' rays, m


class SkeletonFitter:
    """Robust Gauss-Newton of the skeleton to one frame's hull (and silhouettes)."""

    def __init__(self, params: FitParams | None = None) -> None:
        self.p = params or FitParams()

    # -- the fit ---------------------------------------------------------------------------
    def linearise(self, X: np.ndarray, H: float, girth, pts: np.ndarray, field: HullField, vs: float,
                  cams: Cameras | None, prior: dict) -> tuple[np.ndarray, np.ndarray, FitResult]:
        """Residuals r, their Jacobian (len(r), NP) and the fit's figures at (X, H, girth). prior:
        H0, girth0, height_sigma, girth_sigma, pred, sigma_pred (pred None: no motion term)."""
        caps = capsule_coefficients(body_forward(X), H, tuple(girth))
        rv, Jv, cv, expl = voxel_block(self.p, X, H, pts, caps, vs)
        ri, Ji, ci, outside = inside_block(self.p, X, field, caps, vs)
        blocks_r, blocks_J = [rv, ri], [Jv, Ji]
        cost = cv + ci
        coverage, kp_dist = 1.0, 0.0
        if cams is not None:
            rs, Js, cc, coverage = image_blocks(self.p, X, cams, caps)
            blocks_r += rs
            blocks_J += Js
            cost += cc
            if cams.keypoints:
                rs, Js, cc, kp_dist = keypoint_block(self.p, X, cams)
                blocks_r += rs
                blocks_J += Js
                cost += cc
        sp = prior.get("sigma_pred")
        rp, Jp, cp = prior_block(self.p, X, H, prior["H0"], prior.get("pred"), sp if sp is not None else np.ones(NJ),
                                 prior["height_sigma"], girth, prior["girth0"], prior["girth_sigma"])
        res = FitResult(X.copy(), H, cost + cp, expl, outside, coverage, (float(girth[0]), float(girth[1])), kp_dist)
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
