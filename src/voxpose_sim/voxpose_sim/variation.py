"""A studio that varies what real studios vary: real motion clips blended with
procedural poses, bodies of many builds, and camera rigs of many layouts, all drawn from a seed.

A `SequenceSpec` is everything one sequence needs; `suite(half)` draws a fixed list of them
("dev": for tuning; "check": other seeds and other clips, run only to check). Nothing here is
rendered to a bag: `frames_of` yields, per frame, the true joints and the body's capsules, and
`voxpose_bench.generalization` renders, carves and tracks them in memory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from voxpose_common.camera_models import make_camera
from voxpose_common.rig import STUDIO_VOLUME, CameraSpec, Rig
from voxpose_sim.body import Capsule, Subject, capsules
from voxpose_sim.bvh import load_clip, retarget
from voxpose_sim.record import clip_path
from voxpose_sim.studio import look_at

# The capture volume the carving benchmarks use.
VOLUME_MIN, VOLUME_MAX = (np.array(c) for c in STUDIO_VOLUME)

# Clips per half: each half has walking, turning, running, waving and raising hands, in styles
# and by actors of its own (Bandai-Namco Research Motion Dataset 2; CMU subject 131).
CLIPS = {
    "dev": [
        "dataset-2_raise-up-both-hands_feminine_001.bvh", "dataset-2_raise-up-left-hand_exhausted_001.bvh",
        "dataset-2_run_active_001.bvh", "dataset-2_run_elderly_001.bvh", "dataset-2_walk-turn-left_exhausted_001.bvh",
        "dataset-2_walk_elderly_001.bvh", "dataset-2_walk_normal_001.bvh", "dataset-2_wave-both-hands_exhausted_001.bvh",
        "dataset-2_wave-left-hand_active_001.bvh", "131_01.bvh", "131_03.bvh",
    ],
    "check": [
        "dataset-2_raise-up-both-hands_youthful_001.bvh", "dataset-2_raise-up-right-hand_masculine_001.bvh",
        "dataset-2_run_feminine_001.bvh", "dataset-2_run_normal_001.bvh", "dataset-2_walk-turn-left_masculine_001.bvh",
        "dataset-2_walk-turn-right_youthful_001.bvh", "dataset-2_walk_youthful_001.bvh",
        "dataset-2_wave-both-hands_normal_001.bvh", "dataset-2_wave-right-hand_elderly_001.bvh", "131_02.bvh",
    ],
}
SEED_BASE = {"dev": 0, "check": 100_000}

# Procedural poses, as bone directions in the body frame (x forward, y to the person's left, z
# up) for the left side; the right side mirrors y. Blended with the clip's own directions.
ARM_POSES: dict[str, dict[str, Any]] = {
    "guard": {"upper_arm": (0.45, 0.15, -0.88), "forearm": (0.5, -0.3, 0.81)},  # a boxer's guard
    "hands_on_hips": {"upper_arm": (-0.3, 0.75, -0.6), "forearm": (0.3, -0.7, -0.65)},
    "arms_crossed": {"upper_arm": (0.35, 0.1, -0.93), "forearm": (0.3, -0.95, 0.1)},
    "arms_at_sides": {"upper_arm": (0.0, 0.05, -1.0), "forearm": (0.05, 0.02, -1.0)},
    "reach_forward": {"upper_arm": (0.95, 0.1, -0.3), "forearm": (1.0, 0.0, 0.0)},
}
LEG_POSES: dict[str, dict[str, Any]] = {
    "wide_stance": {"left": {"thigh": (0.0, 0.45, -0.89), "shank": (0.0, 0.2, -0.98)}},
    "split_stance": {"left": {"thigh": (0.4, 0.1, -0.91), "shank": (0.0, 0.05, -1.0)},
                     "right": {"thigh": (-0.35, -0.1, -0.93), "shank": (-0.4, -0.05, -0.92)}},
    "lifted_knee": {"left": {"thigh": (0.95, 0.1, -0.3), "shank": (0.1, 0.05, -0.99)}, "right": {}},
    "crouch": {"left": {"thigh": (0.8, 0.2, -0.55), "shank": (-0.5, 0.1, -0.86)}},
    "bend_forward": {"pitch": 0.7},
}


@dataclass
class LayoutSpec:
    """A camera rig: kind (corners, walls, ring), count, distance and height ranges, distortion."""

    kind: str = "corners"
    cameras: int = 4
    distance: float = 3.1  # m, horizontal, from the volume's centre
    height: float = 2.5  # m, mean camera height
    height_jitter: float = 0.0  # m, per camera
    kappa1: float = 2500.0  # 1/m^2 (Tsai), for f = 3 mm and 16 um pixels at 320 x 240
    phase: float = 0.0  # rad, rotation of the whole layout
    angle_jitter: float = 0.0  # rad, per camera
    aim: tuple[float, float, float] = (0.0, 0.0, 0.95)
    seed: int = 0


@dataclass
class SequenceSpec:
    name: str
    clip: str
    start_s: float
    duration_s: float
    rate_hz: float
    subject: Subject
    layout: LayoutSpec
    heading: float = 0.0  # rad, the clip turned about z
    position: tuple[float, float] = (0.0, 0.0)  # m, where the clip's centre is put
    keep_travel: float = 1.0  # fraction of the clip's own drift kept (walking clips travel far)
    arm_pose: str = ""  # an ARM_POSES name blended in (empty: none)
    leg_pose: str = ""
    pose_from_s: float = 0.0  # the procedural pose blends in from here over 0.5 s ...
    pose_until_s: float = 1e9  # ... and out from here
    mirror_pose: bool = False  # the procedural leg pose on the other side
    walk_in: bool = False  # placed so that the person starts outside the volume
    seed: int = 0
    tags: list[str] = field(default_factory=list)


def layout_rig(lay: LayoutSpec, width: int = 320, height: int = 240) -> Rig:
    """Tsai cameras for a layout, each aimed at the volume's centre."""
    rng = np.random.default_rng(7919 + lay.seed)
    n = lay.cameras
    if lay.kind == "corners":
        base = [np.pi / 4 + np.pi / 2 * i for i in range(4)] + [np.pi / 2 * i for i in range(4)]
        angles = base[:n] if n <= 8 else list(np.linspace(0, 2 * np.pi, n, endpoint=False))
    elif lay.kind == "walls":
        base = [np.pi / 2 * i for i in range(4)] + [np.pi / 4 + np.pi / 2 * i for i in range(4)]
        angles = base[:n]
    else:  # ring
        angles = list(np.linspace(0, 2 * np.pi, n, endpoint=False))
    scale = width / 320.0
    cams = []
    for i, a in enumerate(angles):
        a = a + lay.phase + rng.uniform(-1, 1) * lay.angle_jitter
        h = float(np.clip(lay.height + rng.uniform(-1, 1) * lay.height_jitter, 1.2, 3.0))
        eye = np.array([lay.distance * np.cos(a), lay.distance * np.sin(a), h])
        R, T = look_at(eye, np.array(lay.aim, float))
        intr = {"f": 0.0030, "kappa1": float(lay.kappa1 * rng.uniform(0.9, 1.1)),
                "cx": width / 2 + rng.uniform(-3, 3), "cy": height / 2 + rng.uniform(-3, 3),
                "sx": 1.0, "dx": 1.6e-5 / scale, "dy": 1.6e-5 / scale}
        cams.append(CameraSpec(f"cam{i}", width, height, "tsai", intr, R, T))
    return Rig("world", cams, volume=(VOLUME_MIN.copy(), VOLUME_MAX.copy()))


def random_subject(rng: np.random.Generator) -> Subject:
    """A person 1.50-1.95 m tall, limb and torso radii within +-25 %, torso depth, loose clothes, hair."""
    shirts = [(40, 90, 170), (170, 40, 40), (40, 130, 60), (200, 170, 50), (120, 60, 150), (220, 220, 220),
              (30, 30, 30), (240, 120, 40)]
    trousers = [(35, 35, 40), (30, 40, 80), (90, 90, 95), (70, 95, 60), (150, 120, 90)]
    skins = [(215, 170, 140), (170, 120, 90), (120, 85, 60), (235, 200, 175), (90, 60, 45)]
    hair = [(50, 35, 25), (20, 20, 20), (180, 150, 90), (120, 60, 30), (200, 200, 200)]

    def pick(opts):
        return opts[int(rng.integers(len(opts)))]

    return Subject(height=float(rng.uniform(1.50, 1.95)), girth=float(rng.uniform(0.9, 1.1)), shirt=pick(shirts),
                   trousers=pick(trousers), skin=pick(skins), hair=pick(hair),
                   limb_girth=float(rng.uniform(0.8, 1.25)), torso_girth=float(rng.uniform(0.8, 1.2)),
                   torso_depth=float(rng.uniform(0.75, 1.1)),
                   loose=float(rng.choice([0.0, 0.0, rng.uniform(0.0, 0.03)])),
                   hair_volume=float(rng.choice([0.0, rng.uniform(0.0, 1.0)])))


def random_layout(rng: np.random.Generator, seed: int) -> LayoutSpec:
    kind = str(rng.choice(["corners", "walls", "ring"]))
    n = int(rng.choice([4, 4, 4, 5, 6, 8]))
    return LayoutSpec(kind=kind, cameras=n, distance=float(rng.uniform(2.5, 4.5)), height=float(rng.uniform(1.4, 2.8)),
                      height_jitter=float(rng.uniform(0.0, 0.3)), kappa1=float(rng.uniform(0.0, 8000.0)),
                      phase=float(rng.uniform(-0.3, 0.3)), angle_jitter=float(rng.uniform(0.0, 0.25)),
                      aim=(float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.2, 0.2)), float(rng.uniform(0.85, 1.1))),
                      seed=seed)


def suite(half: str = "dev", n: int = 30) -> list[SequenceSpec]:
    """A fixed, seeded list of n sequences, each differing in motion, subject and rig."""
    out = []
    clips = CLIPS[half]
    for i in range(n):
        seed = SEED_BASE[half] + i
        rng = np.random.default_rng(seed)
        clip = clips[i % len(clips)]
        clip_s = _clip_seconds(str(clip_path(clip)))
        rate = float(rng.choice([15.0, 30.0]))
        duration = float(rng.uniform(3.0, 6.0))
        start = float(rng.uniform(0.0, max(clip_s - duration, 0.0)))
        arm = str(rng.choice(list(ARM_POSES))) if rng.random() < 0.45 else ""
        leg = str(rng.choice(list(LEG_POSES))) if rng.random() < 0.35 else ""
        walking = any(k in clip for k in ("walk", "run", "131_0"))
        walk_in = walking and rng.random() < 0.2
        tags = [t for t in (arm, leg, "walk-in" if walk_in else "") if t]
        pose_from = float(rng.choice([0.0, rng.uniform(0.5, 2.0)]))
        out.append(SequenceSpec(
            name=f"{half}{i:02d}", clip=clip, start_s=start, duration_s=duration, rate_hz=rate,
            subject=random_subject(rng), layout=random_layout(rng, seed), heading=float(rng.uniform(-np.pi, np.pi)),
            position=(float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.6, 0.6))),
            keep_travel=1.0 if walk_in else float(rng.uniform(0.0, 0.5)), arm_pose=arm, leg_pose=leg,
            pose_from_s=pose_from, pose_until_s=pose_from + float(rng.uniform(1.5, 5.0)),
            mirror_pose=bool(rng.random() < 0.5), walk_in=walk_in, seed=seed, tags=tags))
    return out


@lru_cache(maxsize=32)
def _clip_seconds(path: str) -> float:
    m = load_clip(path)
    return (m.frames.shape[0] - 1) * m.frame_time


@lru_cache(maxsize=8)
def _retargeted(clip: str, rate_hz: float, subject_key: tuple) -> list[dict[str, np.ndarray]]:
    height, girth = subject_key
    return retarget(load_clip(clip_path(clip)), Subject(height=height, girth=girth), rate_hz, centre=False).joints


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.linalg.norm(v) + 1e-12)


def _body_frame(j: dict[str, np.ndarray]) -> np.ndarray:
    """Columns: forward, left, up (horizontal forward from the hip line)."""
    lat = j["hip_left"] - j["hip_right"]
    lat = _unit(np.array([lat[0], lat[1], 0.0]))
    up = np.array([0.0, 0.0, 1.0])
    return np.stack([np.cross(lat, up), lat, up], axis=1)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = _unit(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def apply_pose(j: dict[str, np.ndarray], arm: str, leg: str, w: float, mirror: bool = False) -> dict[str, np.ndarray]:
    """Blend procedural arm and leg poses (weight w in [0, 1]) into one frame's joints, keeping
    bone lengths; the body is lowered or raised so that the lower foot stays where it was."""
    if w <= 0 or not (arm or leg):
        return j
    j = {k: v.copy() for k, v in j.items()}
    B = _body_frame(j)
    low_before = min(j["ankle_left"][2], j["ankle_right"][2])
    pose = LEG_POSES.get(leg, {})
    if "pitch" in pose:  # bend the upper body forward about the hip line
        mid_hip = 0.5 * (j["hip_left"] + j["hip_right"])
        R = _rotation(B[:, 1], w * pose["pitch"])
        for k in ("neck", "head") + tuple(f"{p}_{s}" for p in ("shoulder", "elbow", "wrist", "hand_end")
                                          for s in ("left", "right")):
            j[k] = mid_hip + R @ (j[k] - mid_hip)
    before = {k: v.copy() for k, v in j.items()}  # bone directions and lengths of the clip
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        flip = np.array([1.0, sgn, 1.0])

        def blend(a: str, b: str, d_body, j=j, flip=flip) -> np.ndarray:
            bone = before[b] - before[a]
            d = _unit((1 - w) * _unit(bone) + w * (B @ (np.array(d_body) * flip)))
            return j[a] + d * np.linalg.norm(bone)

        if arm in ARM_POSES:
            p = ARM_POSES[arm]
            hand = np.linalg.norm(j[f"hand_end_{side}"] - j[f"wrist_{side}"])
            j[f"elbow_{side}"] = blend(f"shoulder_{side}", f"elbow_{side}", p["upper_arm"])
            wrist = blend(f"elbow_{side}", f"wrist_{side}", p["forearm"])
            j[f"wrist_{side}"] = wrist
            j[f"hand_end_{side}"] = wrist + _unit(wrist - j[f"elbow_{side}"]) * hand
        legs = {k: v for k, v in pose.items() if k in ("left", "right")}
        if legs:
            src = ("right" if side == "left" else "left") if mirror else side
            lp = legs.get(src, legs["left"] if "right" not in legs else {})
            if mirror:
                lp = {k: (v[0], -v[1], v[2]) for k, v in lp.items()}
            if lp:
                ankle_before = j[f"ankle_{side}"].copy()
                j[f"knee_{side}"] = blend(f"hip_{side}", f"knee_{side}", lp["thigh"])
                j[f"ankle_{side}"] = blend(f"knee_{side}", f"ankle_{side}", lp["shank"])
                moved = j[f"ankle_{side}"] - ankle_before
                j[f"toe_{side}"] = j[f"toe_{side}"] + moved
                j[f"heel_{side}"] = j[f"heel_{side}"] + moved
    if pose:
        lift = np.array([0.0, 0.0, low_before - min(j["ankle_left"][2], j["ankle_right"][2])])
        j = {k: v + lift for k, v in j.items()}
    return j


def _pose_weight(spec: SequenceSpec, t: float) -> float:
    up = np.clip((t - spec.pose_from_s) / 0.5, 0, 1) if spec.pose_from_s > 0 else 1.0
    down = np.clip((spec.pose_until_s - t) / 0.5, 0, 1)
    return float(min(up, down))


@dataclass
class Frame:
    stamp_ns: int
    joints: dict[str, np.ndarray]
    caps: list[Capsule]
    present: bool  # the whole body inside the volume and seen by every camera


def sequence_joints(spec: SequenceSpec) -> list[dict[str, np.ndarray]]:
    """Every frame's joints: the clip's window (looped back and forth when short), turned, its
    drift partly removed, placed, and blended with the procedural poses."""
    s = spec.subject
    src = _retargeted(spec.clip, spec.rate_hz, (s.height, s.girth))
    n = int(round(spec.duration_s * spec.rate_hz))
    k0 = int(round(spec.start_s * spec.rate_hz))
    period = max(len(src) - 1, 1)
    idx = []
    for k in range(k0, k0 + n):  # ping-pong past the clip's end
        m = k % (2 * period)
        idx.append(m if m <= period else 2 * period - m)
    frames = [src[i] for i in idx]
    root = np.array([0.5 * (f["hip_left"] + f["hip_right"])[:2] for f in frames])
    t = np.arange(n) / spec.rate_hz
    # the clip's progress (its root smoothed over a second) is removed but for keep_travel of it,
    # as on a treadmill: walking and running clips travel further than any capture volume
    from scipy.ndimage import uniform_filter1d

    smooth = uniform_filter1d(root, size=max(int(spec.rate_hz), 1), axis=0, mode="nearest")
    centre = root.mean(axis=0)
    drift = (smooth - centre) * (1.0 - spec.keep_travel)
    R = _rotation(np.array([0.0, 0.0, 1.0]), spec.heading)
    pos = np.array([*spec.position, 0.0])
    if spec.walk_in:  # the person ends near the placed position, having walked in from outside
        end = R @ np.array([*(root[-1] - centre), 0.0])
        pos = pos - np.array([end[0], end[1], 0.0])
    out = []
    for k, f in enumerate(frames):
        shift = np.array([*(-centre - drift[k]), 0.0])
        jj = {name: R @ (v + shift) + pos for name, v in f.items()}
        jj = apply_pose(jj, spec.arm_pose, spec.leg_pose, _pose_weight(spec, t[k]), spec.mirror_pose)
        out.append(jj)
    return out


def in_view(rig_cams, caps: list[Capsule], margin_px: float = 2.0) -> bool:
    """Every capsule end point (with its radius) inside the volume and inside every image."""
    pts = np.concatenate([[c.a, c.b] for c in caps])
    rad = np.repeat([c.radius for c in caps], 2)
    lo, hi = pts - rad[:, None], pts + rad[:, None]
    if np.any(lo[:, :2] < VOLUME_MIN[:2] + 0.05) or np.any(hi > VOLUME_MAX - 0.05):  # (feet touch the floor)
        return False
    for cam in rig_cams:
        uv, z = cam.project(pts)
        if np.any(z <= 0.1):
            return False
        if np.any(uv < margin_px) or np.any(uv[:, 0] > cam.width - 1 - margin_px) or \
                np.any(uv[:, 1] > cam.height - 1 - margin_px):
            return False
    return True


def frames_of(spec: SequenceSpec, rig_cams, start_ns: int = 1_700_000_000_000_000_000) -> list[Frame]:
    """The sequence's frames with their capsules and whether the person is wholly in view."""
    out = []
    for k, j in enumerate(sequence_joints(spec)):
        caps = capsules(spec.subject, j)
        out.append(Frame(start_ns + int(round(k * 1e9 / spec.rate_hz)), j, caps, in_view(rig_cams, caps)))
    return out


def placed(spec: SequenceSpec, rig_cams, tries: int = 12) -> tuple[SequenceSpec, list[Frame]]:
    """The spec, moved towards the centre (and its rig's distance grown) until the person is in
    view in at least 90 % of the frames (walk-in sequences: of the frames after entering)."""
    import dataclasses

    cur = spec
    frames: list[Frame] = []
    for k in range(tries):
        frames = frames_of(cur, rig_cams)
        flags = [f.present for f in frames]
        if cur.walk_in:
            first = flags.index(True) if True in flags else len(flags)
            ok = first < 0.7 * len(flags) and np.mean(flags[first:]) >= 0.9
        else:
            ok = np.mean(flags) >= 0.9
        if ok:
            return cur, frames
        shrink = 0.6 ** (k + 1)
        lay = dataclasses.replace(cur.layout, distance=min(cur.layout.distance + 0.25, 5.0)) if k % 2 else cur.layout
        cur = dataclasses.replace(cur, position=(spec.position[0] * shrink, spec.position[1] * shrink),
                                  keep_travel=cur.keep_travel * 0.7 if not cur.walk_in else 1.0, layout=lay)
        rig_cams = [make_camera(c) for c in layout_rig(cur.layout).cameras]
    return cur, frames_of(cur, rig_cams)
