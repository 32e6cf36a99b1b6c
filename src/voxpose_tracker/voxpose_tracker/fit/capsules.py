"""The body's surface for the whole-body fit: capsules on the kinematic chain whose end points are
linear in the 14 joints, and the distances of points to them; no ROS.

Joint order: voxpose_common.body.JOINT_NAMES. The fit's parameters are x = (14 joints x 3, height,
torso girth, limb girth).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from voxpose_common.body import ANTHROPOMETRY, BONES, JOINT_ID, JOINT_NAMES, SIDES, part

NJ = len(JOINT_NAMES)
IH, IGT, IGL = 3 * NJ, 3 * NJ + 1, 3 * NJ + 2  # height, torso girth, limb girth
NP = 3 * NJ + 3
J = JOINT_ID

A = ANTHROPOMETRY
NECK_Z, SHOULDER_Z, HIP_Z = A["neck_z"], A["shoulder_z"], A["hip_z"]
SHOULDER_HW, HIP_HW = A["shoulder_half_width"], A["hip_half_width"]
UPPER_ARM, FOREARM, HAND, THIGH, SHANK = A["upper_arm"], A["forearm"], A["hand"], A["thigh"], A["shank"]
ANKLE_Z, FOOT = A["ankle_z"], A["foot"]
SPINE_SHOULDER = (SHOULDER_Z - HIP_Z) / (NECK_Z - HIP_Z)  # mid-shoulder on the hip-neck line

BONE_A = np.array([JOINT_ID[a] for a, _, _ in BONES])
BONE_B = np.array([JOINT_ID[b] for _, b, _ in BONES])
BONE_F = np.array([f for _, _, f in BONES])

# Capsule radii over height: a lean adult (the hull is fatter than the body anyway); the parts'
# from voxpose_common.body, the neck, hand and foot capsules' here.
R_HEAD, R_TORSO = part("head").radius, part("torso").radius
R_UPPER_ARM, R_FOREARM = part("upper_arm_left").radius, part("lower_arm_left").radius
R_THIGH, R_CALF = part("thigh_left").radius, part("calf_left").radius
R_NECK, R_HAND, R_FOOT = 0.029, 0.019, 0.022
TORSO_COLUMN = 0.0429  # lateral offset of the torso's two columns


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


def girth_columns(Jm: np.ndarray, caps: Capsules, s: np.ndarray, f: np.ndarray) -> None:
    """d(distance outside capsule s)/d(girth) = -radius at girth 1, into the girth columns."""
    g = caps.girth_param[s]
    for col in (IGT, IGL):
        sel = g == col
        Jm[sel, col] = f[sel] * caps.radius0[s[sel]]



# the part of the 10-part model each capsule belongs to (for the voxel labels)
CAPSULE_PART: dict[str, str] = {"head": "head", "neck": "torso", "torso_left": "torso", "torso_right": "torso",
                                "pelvis": "torso",
                                **{f"{c}_{s}": f"{p}_{s}" for s in SIDES for c, p in (
                                    ("upper_arm", "upper_arm"), ("forearm", "lower_arm"), ("hand", "lower_arm"),
                                    ("thigh", "thigh"), ("calf", "calf"), ("foot", "calf"))}}
