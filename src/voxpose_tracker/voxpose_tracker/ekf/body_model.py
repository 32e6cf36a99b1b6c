"""The articulated body model of the paper's Figure 5 and its kinematic chains (eq. 3); no ROS.

Parts use the ids of ``voxpose_common.body.PART_NAMES`` (0 torso, 1 head, 2/3 upper arms, 4/5 lower
arms, 6/7 thighs, 8/9 calves; the paper's 0, 1, 2a/b, 4a/b, 3a/b, 5a/b). Each part has a local
frame (columns of R: x, y, z in the world) and half-lengths l = (l^(0), l^(1), l^(2)). Joints sit
in the local frames at positions that are linear in the part dimensions (Figure 5):

    neck      J01 = [0, 0, l0z]                 J10 = [0, 0, -l1z]
    shoulder  J02 = [0, +-w_S l0y, d_S l0z]      J20 = [0, 0, l2z]
    elbow     J24 = [0, 0, -l2z]                J42 = [0, 0, l4z]
    hip       J03 = [0, +-d_H l0y, -l0z]         J30 = [0, 0, l3z]
    knee      J35 = [0, 0, -l3z]                J53 = [0, 0, l5z]

(+ for the left side: the torso's y axis points to the person's left). w_S = 1 is the paper's
model; it is a parameter because a 50 mm hull makes the torso wider than the shoulders are apart.
Every other centroid follows from the torso centroid through the chain, e.g. (eq. 3)

    mu_4 = mu_0 + R_0 J02 - R_2 J20 + R_2 J24 - R_4 J42.

Quaternions are [w, x, y, z]; R(q) uses the homogeneous form (R(s q) = s^2 R(q)), which equals the
rotation matrix for unit q and makes dR/dq a simple polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from voxpose_common.body import PART_ID, PARTS, part
from voxpose_common.params import live_param
from voxpose_tracker.contract import Configuration

N_PARTS = len(PARTS)
TORSO, HEAD = PART_ID["torso"], PART_ID["head"]
SHAPES = tuple(p.shape for p in PARTS)
# parent of each part and the joint that connects them (voxpose_common.body)
PARENT = {p.id: PART_ID[p.parent] for p in PARTS if p.parent is not None}
JOINT_OF: dict[int, str] = {p.id: p.joint for p in PARTS if p.joint is not None}
CHILDREN = {p: [c for c, q in PARENT.items() if q == p] for p in range(N_PARTS)}
# root-first order, so that a part's parent is always computed before it
CHAIN_ORDER = (0, 1, 2, 3, 6, 7, 4, 5, 8, 9)
assert all(CHAIN_ORDER.index(PARENT[i]) < CHAIN_ORDER.index(i) for i in PARENT)



@dataclass
class ModelParams:
    """Constants of the joint positions (Figure 5) and of the end joints. The defaults put the
    shoulders 0.052 H below the neck and 0.106 H to the side and the hips 0.05 H to the side for
    the torso's prior half-lengths (0.06, 0.10, 0.17) H (voxpose_common.body)."""

    d_S: float = live_param(0.694, "shoulder height on the torso axis, as a fraction of the torso's half-length l0z "
                              "(the paper's d_S)")
    w_S: float = live_param(1.06, "shoulder distance from the torso axis, as a fraction of the torso's half-width l0y "
                             "(1 in the paper; a 50 mm hull makes the torso wider than the shoulders are apart)")
    d_H: float = live_param(0.50, "hip distance from the torso axis, as a fraction of the torso's half-width l0y "
                             "(the paper's d_H)")
    wrist_fraction: float = live_param(0.64, "wrist along the lower arm from the elbow, as a fraction of its length 2 l_z "
                                        "(the hand is in the lower arm's voxels)")
    ankle_fraction: float = live_param(0.88, "ankle along the calf from the knee, as a fraction of its length 2 l_z (the "
                                        "foot is in the calf's voxels)")


def side_sign(part_id: int) -> float:
    """+1 for a part of the person's left, -1 for the right."""
    return 1.0 if PARTS[part_id].side == "left" else -1.0


def offset_matrices(part_id: int, p: ModelParams) -> tuple[np.ndarray, np.ndarray]:
    """(A_parent, A_child) with J_parent->part = A_parent l_parent and J_part->parent = A_child l_part."""
    A_par = np.zeros((3, 3))
    A_own = np.zeros((3, 3))
    kind = PARTS[part_id].kind
    if kind == "head":
        A_par[2, 2], A_own[2, 2] = 1.0, -1.0
        return A_par, A_own
    A_own[2, 2] = 1.0  # limbs: the proximal joint at +l_z
    s = side_sign(part_id)
    if kind == "upper_arm":
        A_par[1, 1], A_par[2, 2] = s * p.w_S, p.d_S
    elif kind == "thigh":
        A_par[1, 1], A_par[2, 2] = s * p.d_H, -1.0
    else:  # elbow / knee: the distal end of the parent
        A_par[2, 2] = -1.0
    return A_par, A_own


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def dRv_dq(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d(R(q) v)/dq, 3x4. R(q) v = (w^2 - u.u) v + 2 (u.v) u + 2 w (u x v), u = q[1:]."""
    w, a, b, c = q
    x, y, z = v
    uv = a * x + b * y + c * z
    return 2.0 * np.array([
        [w * x + b * z - c * y, uv, a * y - b * x + w * z, a * z - c * x - w * y],
        [w * y + c * x - a * z, b * x - a * y - w * z, uv, b * z - c * y + w * x],
        [w * z + a * y - b * x, c * x - a * z + w * y, c * y - b * z - w * x, uv],
    ])


class BodyModel:
    """Forward kinematics of Figure 5 and its Jacobians."""

    def __init__(self, params: ModelParams | None = None) -> None:
        self.params = params or ModelParams()
        self.A = {i: offset_matrices(i, self.params) for i in PARENT}
        self._memo: dict[tuple[str, bytes], object] = {}  # the last configurations' results

    def _cached(self, what: str, cfg: Configuration, fn):
        key = (what, cfg.mu0.tobytes() + cfg.q.tobytes() + cfg.l.tobytes())
        if key not in self._memo:
            if len(self._memo) > 32:
                self._memo.clear()
            out = fn(cfg)
            for a in out.values() if isinstance(out, dict) else (out,):
                a.flags.writeable = False  # shared: callers must copy before changing
            self._memo[key] = out
        return self._memo[key]

    def rotations(self, cfg: Configuration) -> np.ndarray:
        """(10, 3, 3) R(q_i) of every part (vectorised quaternion_to_matrix)."""
        return self._cached("R", cfg, self._rotations)

    def centroids(self, cfg: Configuration) -> np.ndarray:
        """(10, 3) part centroids through the kinematic chains (eq. 3)."""
        return self._cached("mu", cfg, self._centroids).copy()

    def joints(self, cfg: Configuration) -> dict[str, np.ndarray]:
        """The 14 anatomical joints of contract section 4, from the model."""
        return dict(self._cached("joints", cfg, self._joints))

    @staticmethod
    def _rotations(cfg: Configuration) -> np.ndarray:
        w, x, y, z = cfg.q.T
        return np.stack([
            np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
        ], 1)

    def _centroids(self, cfg: Configuration) -> np.ndarray:
        R = self.rotations(cfg)
        mu = np.zeros((N_PARTS, 3))
        mu[TORSO] = cfg.mu0
        for i in CHAIN_ORDER[1:]:
            p = PARENT[i]
            A_par, A_own = self.A[i]
            mu[i] = mu[p] + R[p] @ (A_par @ cfg.l[p]) - R[i] @ (A_own @ cfg.l[i])
        return mu

    def centroid_jacobian(self, cfg: Configuration) -> np.ndarray:
        """d mu_i / d(mu0, q_0..q_9, l_0..l_9): (10, 3, 3 + 40 + 30), analytic (the paper's linearisation of eq. 3)."""
        return self._cached("J", cfg, self._centroid_jacobian)

    def _centroid_jacobian(self, cfg: Configuration) -> np.ndarray:
        n = 3 + 4 * N_PARTS + 3 * N_PARTS
        J = np.zeros((N_PARTS, 3, n))
        J[TORSO, :, 0:3] = np.eye(3)
        R = self.rotations(cfg)
        for i in CHAIN_ORDER[1:]:
            p = PARENT[i]
            A_par, A_own = self.A[i]
            J[i] = J[p]
            qp, qi = slice(3 + 4 * p, 7 + 4 * p), slice(3 + 4 * i, 7 + 4 * i)
            lp, li = slice(43 + 3 * p, 46 + 3 * p), slice(43 + 3 * i, 46 + 3 * i)
            J[i, :, qp] += dRv_dq(cfg.q[p], A_par @ cfg.l[p])
            J[i, :, lp] += R[p] @ A_par
            J[i, :, qi] -= dRv_dq(cfg.q[i], A_own @ cfg.l[i])
            J[i, :, li] -= R[i] @ A_own
        return J

    def _joints(self, cfg: Configuration) -> dict[str, np.ndarray]:
        R = self.rotations(cfg)
        mu = self.centroids(cfg)
        out = {"head": mu[HEAD].copy()}
        for i, name in JOINT_OF.items():
            A_par, _ = self.A[i]
            out[name] = mu[PARENT[i]] + R[PARENT[i]] @ (A_par @ cfg.l[PARENT[i]])
        for name in ("lower_arm_left", "lower_arm_right", "calf_left", "calf_right"):
            spec = part(name)
            assert spec.joint is not None and spec.end is not None
            frac = self.params.wrist_fraction if spec.kind == "lower_arm" else self.params.ankle_fraction
            out[spec.end] = out[spec.joint] - R[spec.id][:, 2] * (2.0 * cfg.l[spec.id, 2] * frac)
        return out
