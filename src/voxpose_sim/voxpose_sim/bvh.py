"""A BVH parser, forward kinematics, and retargeting of real motion onto the studio's body.

Retargeting by bone directions: each bone of the studio skeleton points where the corresponding
BVH bone points in that frame, with the studio subject's own lengths, anchored at the pelvis,
whose trajectory is scaled by the ratio of leg lengths. BVH is Y up; the world is Z up (REP 103):
(x, y, z)_world = (z, x, y)_bvh, a cyclic permutation, so handedness is kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from voxpose_sim.body import Subject


@dataclass
class Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    end_site: np.ndarray | None = None


@dataclass
class Motion:
    joints: list[Joint]
    frames: np.ndarray  # (F, C) channel values
    frame_time: float

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)


def parse_bvh(text: str) -> Motion:
    """Parse HIERARCHY and MOTION sections (ROOT/JOINT/End Site, OFFSET, CHANNELS)."""
    tokens = text.split()
    pos = 0
    joints: list[Joint] = []
    stack: list[int] = []
    pending_end = False

    def take() -> str:
        nonlocal pos
        pos += 1
        return tokens[pos - 1]

    if take() != "HIERARCHY":
        raise ValueError("not a BVH file: no HIERARCHY")
    while pos < len(tokens):
        tok = take()
        if tok in ("ROOT", "JOINT"):
            joints.append(Joint(take(), stack[-1] if stack else -1, np.zeros(3)))
        elif tok == "End":
            take()  # "Site"
            pending_end = True
        elif tok == "{":
            stack.append(len(joints) - 1 if not pending_end else -2)
        elif tok == "}":
            top = stack.pop()
            if top == -2:
                pending_end = False
        elif tok == "OFFSET":
            v = np.array([float(take()) for _ in range(3)])
            if pending_end:
                joints[[s for s in stack if s >= 0][-1]].end_site = v
            else:
                joints[-1].offset = v
        elif tok == "CHANNELS":
            n = int(take())
            joints[-1].channels = [take() for _ in range(n)]
        elif tok == "MOTION":
            break
    # fix parents: the stack held joint indices; parent was recorded at creation
    if take() != "Frames:":
        raise ValueError("BVH: expected 'Frames:'")
    n_frames = int(take())
    take(), take()  # "Frame", "Time:"
    frame_time = float(take())
    n_ch = sum(len(j.channels) for j in joints)
    values = np.array(tokens[pos: pos + n_frames * n_ch], dtype=float)
    if values.size != n_frames * n_ch:
        raise ValueError(f"BVH: expected {n_frames * n_ch} motion values, found {values.size}")
    return Motion(joints, values.reshape(n_frames, n_ch), frame_time)


def _axis_rot(axis: str, deg: np.ndarray) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1
    R[..., j, j], R[..., j, k], R[..., k, j], R[..., k, k] = c, -s, s, c
    return R


def forward_kinematics(m: Motion) -> tuple[np.ndarray, np.ndarray]:
    """World positions (F, J, 3) of every joint and (F, J, 3) of end sites (NaN where none), BVH axes."""
    F = m.frames.shape[0]
    J = len(m.joints)
    pos = np.zeros((F, J, 3))
    rot = np.zeros((F, J, 3, 3))
    ends = np.full((F, J, 3), np.nan)
    col = 0
    for ji, j in enumerate(m.joints):
        R = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
        trans = np.zeros((F, 3))
        for ch in j.channels:
            v = m.frames[:, col]
            col += 1
            if ch.endswith("position"):
                trans[:, "XYZ".index(ch[0])] = v
            else:
                R = R @ _axis_rot(ch[0], v)  # channels multiply in the listed order
        if j.parent < 0:
            pos[:, ji] = j.offset + trans
            rot[:, ji] = R
        else:
            pr = rot[:, j.parent]
            # a joint with position channels (Bandai-Namco's 6-channel joints): they replace OFFSET
            off = trans if any(ch.endswith("position") for ch in j.channels) else j.offset
            pos[:, ji] = pos[:, j.parent] + np.einsum("fij,fj->fi", pr, np.broadcast_to(off, (F, 3)))
            rot[:, ji] = pr @ R
        if j.end_site is not None:
            ends[:, ji] = pos[:, ji] + rot[:, ji] @ j.end_site
    return pos, ends


def to_world(p: np.ndarray) -> np.ndarray:
    """BVH Y-up coordinates -> REP 103 Z-up: (x, y, z)_w = (z, x, y)_bvh."""
    return p[..., [2, 0, 1]]


# Joint names of the two skeletons the shared clips use, per contract joint ({S}: Left/Right or
# L/R): CMU (cgspeed conversion) and Bandai-Namco Research Motion Dataset 2.
SKELETONS: dict[str, dict[str, Any]] = {
    "cmu": {"hip": "{S}Hip", "knee": "{S}Knee", "ankle": "{S}Ankle", "toe": "{S}Toe", "shoulder": "{S}Shoulder",
            "elbow": "{S}Elbow", "wrist": "{S}Wrist", "hand": "{s}hand", "spine_top": "lowerneck", "head": "Head",
            "sides": (("Left", "l"), ("Right", "r"))},
    "bandai": {"hip": "UpperLeg_{S}", "knee": "LowerLeg_{S}", "ankle": "Foot_{S}", "toe": "Toes_{S}",
               "shoulder": "UpperArm_{S}", "elbow": "LowerArm_{S}", "wrist": "Hand_{S}", "hand": None,
               "spine_top": "Neck", "head": "Head", "sides": (("L", "l"), ("R", "r"))},
}


def skeleton_kind(m: Motion) -> str:
    """Which of SKELETONS a clip's joint names follow."""
    names = {j.name for j in m.joints}
    for kind, names_of in SKELETONS.items():
        S, s = names_of["sides"][0]
        if names_of["hip"].format(S=S, s=s) in names and names_of["spine_top"] in names:
            return kind
    raise ValueError(f"BVH skeleton not recognised (joints {sorted(names)[:8]} ...)")


@dataclass
class Retargeted:
    """Studio joint positions per frame, keys as voxpose_sim.body.skeleton returns them."""

    joints: list[dict[str, np.ndarray]]
    rate_hz: float


def retarget(m: Motion, subject: Subject, rate_hz: float, start_s: float = 0.0, duration_s: float | None = None,
             centre: bool = True) -> Retargeted:
    """Sample the clip at rate_hz from start_s and map it onto the subject's skeleton."""
    pos, ends = forward_kinematics(m)
    pos, ends = to_world(pos), to_world(ends)
    names_of = SKELETONS[skeleton_kind(m)]
    L = subject.lengths()
    n_src = pos.shape[0]
    t = np.arange(start_s, (n_src - 1) * m.frame_time if duration_s is None else start_s + duration_s, 1.0 / rate_hz)
    idx = np.clip(np.round(t / m.frame_time).astype(int), 0, n_src - 1)
    J = {j.name: i for i, j in enumerate(m.joints)}
    (SL, sl), (SR, sr) = names_of["sides"]

    def P(key: str, f: int, S: str = SL, s: str = sl) -> np.ndarray:
        return pos[f, J[names_of[key].format(S=S, s=s)]]

    def unit(v: np.ndarray) -> np.ndarray:
        return v / (np.linalg.norm(v) + 1e-12)

    f0 = idx[0]
    bvh_leg = np.linalg.norm(P("knee", f0) - P("hip", f0)) + np.linalg.norm(P("ankle", f0) - P("knee", f0))
    scale = (L["thigh"] + L["shank"]) / bvh_leg
    roots = np.array([0.5 * (P("hip", f) + P("hip", f, SR, sr)) for f in idx]) * scale
    offset = np.zeros(3)
    if centre:
        offset[:2] = -0.5 * (roots[:, :2].min(axis=0) + roots[:, :2].max(axis=0))
    head_j = J[names_of["head"]]
    # feet on the floor: the lowest ankle over the clip at the subject's ankle height
    out = []
    for k, f in enumerate(idx):
        j: dict[str, np.ndarray] = {}
        mid_hip = roots[k] + offset
        lat_hip = unit(P("hip", f) - P("hip", f, SR, sr))
        spine = unit(P("spine_top", f) - 0.5 * (P("hip", f) + P("hip", f, SR, sr)))
        lat_sh = unit(P("shoulder", f) - P("shoulder", f, SR, sr))
        j["neck"] = mid_hip + spine * (L["neck_z"] - L["hip_z"])
        if np.all(np.isfinite(ends[f, head_j])) and np.linalg.norm(ends[f, head_j] - pos[f, head_j]) > 1e-9:
            head_dir = unit(ends[f, head_j] - pos[f, head_j])
        else:  # no end site (Bandai-Namco): the head continues the neck
            head_dir = unit(pos[f, head_j] - P("spine_top", f))
        j["head"] = j["neck"] + head_dir * 0.5 * L["head_height"]
        mid_sh = mid_hip + spine * (L["shoulder_z"] - L["hip_z"])
        for side, (S, s) in (("left", (SL, sl)), ("right", (SR, sr))):
            sgn = 1.0 if side == "left" else -1.0
            j[f"shoulder_{side}"] = mid_sh + sgn * lat_sh * L["shoulder_half_width"]
            j[f"hip_{side}"] = mid_hip + sgn * lat_hip * L["hip_half_width"]

            def d(a: str, b: str, S=S, s=s, f=f) -> np.ndarray:
                return unit(P(b, f, S, s) - P(a, f, S, s))

            forearm = d("elbow", "wrist")
            hand = d("wrist", "hand") if names_of["hand"] else forearm
            j[f"elbow_{side}"] = j[f"shoulder_{side}"] + d("shoulder", "elbow") * L["upper_arm"]
            j[f"wrist_{side}"] = j[f"elbow_{side}"] + forearm * L["forearm"]
            j[f"hand_end_{side}"] = j[f"wrist_{side}"] + hand * 0.75 * L["hand"]
            j[f"knee_{side}"] = j[f"hip_{side}"] + d("hip", "knee") * L["thigh"]
            j[f"ankle_{side}"] = j[f"knee_{side}"] + d("knee", "ankle") * L["shank"]
            foot = d("ankle", "toe")
            foot_h = unit(np.array([foot[0], foot[1], 0.0]))
            j[f"toe_{side}"] = j[f"ankle_{side}"] + foot_h * 0.75 * L["foot"] + np.array([0, 0, -0.5 * L["ankle_z"]])
            j[f"heel_{side}"] = j[f"ankle_{side}"] - foot_h * 0.2 * L["foot"] + np.array([0, 0, -0.5 * L["ankle_z"]])
        out.append(j)
    low = min(min(jj["ankle_left"][2], jj["ankle_right"][2]) for jj in out)
    lift = np.array([0.0, 0.0, L["ankle_z"] - low])
    return Retargeted([{k: v + lift for k, v in jj.items()} for jj in out], rate_hz)


def load_clip(path: str | Path) -> Motion:
    return parse_bvh(Path(path).read_text())
