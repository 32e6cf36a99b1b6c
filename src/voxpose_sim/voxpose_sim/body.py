"""The studio's body: a skeleton from body height (anthropometry notes) dressed in capsules.

Richer than the 10-part model it is measured with: head, neck, a two-column torso and pelvis,
upper and lower arms with hands, thighs and calves with feet. World frame REP 103 (z up); the body
frame has x forward, y to the person's left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from voxpose_common.body import ANTHROPOMETRY


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@dataclass
class Subject:
    """Proportions from standing height H (Drillis & Contini fractions) and a girth factor."""

    height: float = 1.75
    girth: float = 1.0
    shirt: tuple[int, int, int] = (40, 90, 170)
    trousers: tuple[int, int, int] = (60, 50, 45)
    skin: tuple[int, int, int] = (215, 170, 140)
    hair: tuple[int, int, int] = (50, 35, 25)
    # build, beyond height and girth (1.0 / 0.0: the committed recordings' body)
    limb_girth: float = 1.0  # arm and leg radii, times girth
    torso_girth: float = 1.0  # torso and pelvis radii, times girth
    torso_depth: float = 1.0  # front-to-back thickness of the torso at the same width
    loose: float = 0.0  # m added to the radius of torso, upper arms and thighs (loose clothes)
    hair_volume: float = 0.0  # 0..1: from close-cropped to a large head of hair (grows back and up)

    def lengths(self) -> dict[str, float]:
        """Segment lengths and joint heights, m (voxpose_common.body.ANTHROPOMETRY times height)."""
        H, a = self.height, ANTHROPOMETRY
        out = {k: a[k] * H for k in ("neck_z", "shoulder_z", "hip_z", "upper_arm", "forearm", "hand", "thigh",
                                     "shank", "ankle_z", "foot")}
        out["head_height"] = 2 * a["head_neck"] * H
        out["shoulder_half_width"] = 0.5 * a["shoulder_width"] * H * a["shoulder_joint_fraction"]
        out["hip_half_width"] = 0.5 * a["hip_width"] * H * a["hip_joint_fraction"]
        return out


@dataclass
class PoseParams:
    """Joint angles (radians) and placement of the body for one frame."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(2))  # x, y of the pelvis on the floor
    heading: float = 0.0  # yaw of the body's x axis
    bend: float = 0.0  # torso forward pitch about the hips
    # per side: shoulder abduction (away from the body), shoulder flexion (forward), elbow flexion,
    # hip abduction, hip flexion, knee flexion
    shoulder_abd: tuple[float, float] = (0.35, 0.35)
    shoulder_flex: tuple[float, float] = (0.0, 0.0)
    elbow: tuple[float, float] = (0.35, 0.35)
    hip_abd: tuple[float, float] = (0.12, 0.12)
    hip_flex: tuple[float, float] = (0.0, 0.0)
    knee: tuple[float, float] = (0.15, 0.15)
    squat: float = 0.0  # pelvis lowered by this many metres (with knees bent by the motion)


SIDES = (("left", 0, 1.0), ("right", 1, -1.0))


def skeleton(subject: Subject, p: PoseParams) -> dict[str, np.ndarray]:
    """World positions of the anatomical joints (contract names) plus hand and toe end points."""
    L = subject.lengths()
    Rb = rot_z(p.heading)
    root = np.array([p.position[0], p.position[1], L["hip_z"] - p.squat])
    Rt = Rb @ rot_y(p.bend)  # torso pitches forward about the hip line
    j: dict[str, np.ndarray] = {}
    up_torso = L["shoulder_z"] - L["hip_z"]
    j["neck"] = root + Rt @ np.array([0.0, 0.0, L["neck_z"] - L["hip_z"]])
    j["head"] = root + Rt @ np.array([0.0, 0.0, L["neck_z"] - L["hip_z"] + 0.5 * L["head_height"]])
    down = np.array([0.0, 0.0, -1.0])
    for side, i, sgn in SIDES:
        sh = root + Rt @ np.array([0.0, sgn * L["shoulder_half_width"], up_torso])
        # arm hangs down, abducted about the body x axis and flexed about the y axis
        Ra = Rt @ rot_x(sgn * p.shoulder_abd[i]) @ rot_y(-p.shoulder_flex[i])
        el = sh + Ra @ down * L["upper_arm"]
        Rf = Ra @ rot_y(-p.elbow[i])  # elbow flexes forward
        wr = el + Rf @ down * L["forearm"]
        j[f"shoulder_{side}"], j[f"elbow_{side}"], j[f"wrist_{side}"] = sh, el, wr
        j[f"hand_end_{side}"] = wr + Rf @ down * (0.75 * L["hand"])
        hip = root + Rb @ np.array([0.0, sgn * L["hip_half_width"], 0.0])
        Rl = Rb @ rot_x(sgn * p.hip_abd[i]) @ rot_y(-p.hip_flex[i])
        kn = hip + Rl @ down * L["thigh"]
        Rc = Rl @ rot_y(p.knee[i])  # knee flexes backward
        an = kn + Rc @ down * L["shank"]
        j[f"hip_{side}"], j[f"knee_{side}"], j[f"ankle_{side}"] = hip, kn, an
        foot_dir = Rb @ np.array([1.0, 0.0, 0.0])
        j[f"toe_{side}"] = an + foot_dir * (0.75 * L["foot"]) + np.array([0, 0, -0.5 * L["ankle_z"]])
        j[f"heel_{side}"] = an - foot_dir * (0.2 * L["foot"]) + np.array([0, 0, -0.5 * L["ankle_z"]])
    return j


@dataclass
class Capsule:
    """Points within radius of the segment a-b; label names the 10-part model part it belongs to."""

    a: np.ndarray
    b: np.ndarray
    radius: float
    colour: tuple[int, int, int]
    part: str


def capsules(subject: Subject, j: dict[str, np.ndarray]) -> list[Capsule]:
    """The body surface as a union of capsules."""
    H, g = subject.height / 1.75, subject.girth
    gt, gl, lo = g * subject.torso_girth, g * subject.limb_girth, subject.loose
    caps: list[Capsule] = []
    neck_to_head = j["head"] - j["neck"]
    axis = neck_to_head / np.linalg.norm(neck_to_head)
    r_head = 0.085 * H
    mid_sh = 0.5 * (j["shoulder_left"] + j["shoulder_right"])
    mid_hip = 0.5 * (j["hip_left"] + j["hip_right"])
    lateral = j["shoulder_left"] - j["shoulder_right"]
    lateral /= np.linalg.norm(lateral)
    up = mid_sh - mid_hip
    caps.append(Capsule(j["head"] - axis * 0.025 * H, j["head"] + axis * 0.03 * H, r_head, subject.skin, "head"))
    hv = subject.hair_volume
    back = np.cross(axis, lateral)  # towards the person's back (axis up, lateral to the left)
    caps.append(Capsule(j["head"] + axis * (0.045 + 0.01 * hv) * H + back * 0.03 * hv * H,
                        j["head"] + axis * 0.035 * H + back * 0.05 * hv * H, r_head * (1.02 + 0.1 * hv),
                        subject.hair, "head"))
    caps.append(Capsule(j["neck"], mid_sh, 0.05 * H * gt, subject.skin, "torso"))
    # two columns of the torso: radius = half its depth, spaced to keep its width
    r_col = 0.1 * H * gt * subject.torso_depth + lo
    spread = max(0.175 * H * gt - r_col + lo, 0.0)
    for s in (1.0, -1.0):
        off = lateral * s * spread
        caps.append(Capsule(mid_hip + off + 0.12 * up, mid_sh + off - 0.08 * up, r_col, subject.shirt, "torso"))
    hip_lat = j["hip_left"] - j["hip_right"]
    caps.append(Capsule(j["hip_left"] + 0.05 * up - 0.1 * hip_lat, j["hip_right"] + 0.05 * up + 0.1 * hip_lat,
                        0.1 * H * gt + lo, subject.trousers, "torso"))
    for side in ("left", "right"):
        caps.append(Capsule(j[f"shoulder_{side}"], j[f"elbow_{side}"], 0.045 * H * gl + lo, subject.shirt,
                            f"upper_arm_{side}"))
        caps.append(Capsule(j[f"elbow_{side}"], j[f"wrist_{side}"], 0.037 * H * gl, subject.skin, f"lower_arm_{side}"))
        caps.append(Capsule(j[f"wrist_{side}"], j[f"hand_end_{side}"], 0.033 * H, subject.skin, f"lower_arm_{side}"))
        caps.append(Capsule(j[f"hip_{side}"], j[f"knee_{side}"], 0.075 * H * gl + lo, subject.trousers, f"thigh_{side}"))
        caps.append(Capsule(j[f"knee_{side}"], j[f"ankle_{side}"], 0.055 * H * gl + 0.5 * lo, subject.trousers,
                            f"calf_{side}"))
        caps.append(Capsule(j[f"heel_{side}"], j[f"toe_{side}"], 0.038 * H, (30, 30, 30), f"calf_{side}"))
    return caps


def inside_capsules(points: np.ndarray, caps: list[Capsule]) -> np.ndarray:
    """Index of the first capsule containing each point, or -1 (exact point-in-capsule test)."""
    out = np.full(len(points), -1, dtype=int)
    for i, c in enumerate(caps):
        ab = c.b - c.a
        denom = float(ab @ ab)
        t = np.clip((points - c.a) @ ab / denom, 0, 1) if denom > 0 else np.zeros(len(points))
        d2 = np.sum((points - (c.a + t[:, None] * ab)) ** 2, axis=1)
        out[(d2 <= c.radius**2) & (out < 0)] = i
    return out
