"""The articulated body, defined once: joints, the 10 parts of the paper's Figure 5 and their
kinematic tree, the multilevel regions (paper section 6), left/right pairs, body proportions and
the size priors both trackers, the labelling, the markers, the figures and the studio derive from.

Names are the contract's (section 4); ids are BodyPart.PART_* (0..9 the 10-part model, 10..14 the
coarser parts of the multilevel model). Lengths are fractions of standing height H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "ANTHROPOMETRY", "BONES", "CYLINDER", "ELLIPSOID", "FULL_MODEL_PARTS", "JOINT_ID", "JOINT_NAMES", "PARTS",
    "PART_COLOURS_RGB", "PART_ID", "PART_NAMES", "REGIONS", "REGION_NAMES", "SIDES", "SKELETON", "UNLABELLED",
    "PartSpec", "Region", "mirror_name", "part", "parts_of_kind", "side_of",
]

SIDES: tuple[str, str] = ("left", "right")
UNLABELLED = 255  # a voxel no part explains (VoxelGrid.LABEL_UNLABELLED)
ELLIPSOID, CYLINDER = 0, 1  # BodyPart.SHAPE_*

JOINT_NAMES: tuple[str, ...] = (
    "head",  # the centre of the head
    "neck",  # where the head meets the neck (the paper's neck joint)
    "shoulder_left",
    "shoulder_right",
    "elbow_left",
    "elbow_right",
    "wrist_left",
    "wrist_right",
    "hip_left",
    "hip_right",
    "knee_left",
    "knee_right",
    "ankle_left",
    "ankle_right",
)
JOINT_ID: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

# Fractions of standing height H: Drillis & Contini as tabulated by Winter (notes/anthropometry.md);
# heights are of joint centres above the floor, widths between joint centres.
ANTHROPOMETRY: dict[str, float] = {
    "neck_z": 0.870,  # chin height: the neck joint
    "shoulder_z": 0.818,
    "hip_z": 0.530,
    "shoulder_width": 0.259,  # biacromial
    "shoulder_joint_fraction": 0.82,  # the shoulder joint centres' spread over the biacromial width
    "hip_width": 0.191,
    "hip_joint_fraction": 0.52,  # the hip joint centres' spread over the hip width
    "head_neck": 0.065,  # head centre above the neck: half the head height 0.130
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    "thigh": 0.245,
    "shank": 0.246,
    "ankle_z": 0.039,
    "foot": 0.152,
}
ANTHROPOMETRY["shoulder_half_width"] = 0.5 * ANTHROPOMETRY["shoulder_width"] * ANTHROPOMETRY["shoulder_joint_fraction"]
ANTHROPOMETRY["hip_half_width"] = 0.5 * ANTHROPOMETRY["hip_width"] * ANTHROPOMETRY["hip_joint_fraction"]


@dataclass(frozen=True)
class PartSpec:
    """One part of the 10-part model (paper Figure 5).

    parent: the part it hangs from in the kinematic tree; joint: the joint to its parent;
    end: the joint its far end carries (the part's axis runs from `end` to `joint`, or from the
    neck to the head centre for the head); kind: the part without its side; shape: its solid
    (ELLIPSOID or CYLINDER); prior_half: half-lengths (x, y, z) over H for a part not measured
    (a lower arm includes the hand, a calf the foot); radius: the lean adult's limb radius over H
    (the whole-body fit's capsules)."""

    name: str
    kind: str
    side: str | None
    parent: str | None
    joint: str | None
    end: str | None
    shape: int
    prior_half: tuple[float, float, float]
    radius: float = 0.0

    @property
    def id(self) -> int:
        return PART_ID[self.name]


def _limb(kind: str, side: str, parent: str, joint: str, end: str, half: tuple[float, float, float],
          radius: float) -> PartSpec:
    return PartSpec(f"{kind}_{side}", kind, side, parent, f"{joint}_{side}", f"{end}_{side}", CYLINDER, half, radius)


PARTS: tuple[PartSpec, ...] = (
    PartSpec("torso", "torso", None, None, None, "neck", CYLINDER, (0.06, 0.10, 0.17), 0.057),
    PartSpec("head", "head", None, "torso", "neck", "head", ELLIPSOID, (0.05, 0.05, 0.065), 0.049),
    *(_limb("upper_arm", s, "torso", "shoulder", "elbow", (0.035, 0.035, 0.093), 0.026) for s in SIDES),
    *(_limb("lower_arm", s, f"upper_arm_{s}", "elbow", "wrist", (0.03, 0.03, 0.113), 0.021) for s in SIDES),
    *(_limb("thigh", s, "torso", "hip", "knee", (0.045, 0.045, 0.1225), 0.043) for s in SIDES),
    *(_limb("calf", s, f"thigh_{s}", "knee", "ankle", (0.035, 0.035, 0.142), 0.031) for s in SIDES),
)


@dataclass(frozen=True)
class Region:
    """A limb of the multilevel model (paper section 6): its upper and lower part, the coarser
    part that stands for the whole limb at the intermediate level, and the joints a coarse
    (merged into the torso) limb does not estimate."""

    name: str
    upper: str
    lower: str
    distal_joints: tuple[str, str]


REGIONS: tuple[Region, ...] = tuple(
    Region(f"{limb}_{s}", f"{u}_{s}", f"{lo}_{s}", (f"{a}_{s}", f"{b}_{s}"))
    for limb, u, lo, a, b in (("arm", "upper_arm", "lower_arm", "elbow", "wrist"),
                              ("leg", "thigh", "calf", "knee", "ankle"))
    for s in SIDES)
REGION_NAMES: tuple[str, ...] = tuple(r.name for r in REGIONS)

# Part names in BodyPart.PART_* id order: the 10-part model, the regions' whole-limb parts, the body.
PART_NAMES: tuple[str, ...] = tuple(p.name for p in PARTS) + REGION_NAMES + ("body",)
FULL_MODEL_PARTS: tuple[str, ...] = PART_NAMES[:len(PARTS)]
PART_ID: dict[str, int] = {name: i for i, name in enumerate(PART_NAMES)}
_BY_NAME: dict[str, PartSpec] = {p.name: p for p in PARTS}

# (joint a, joint b, length over H): the bones of the skeleton, shoulder and hip lines included
BONES: tuple[tuple[str, str, float], ...] = (
    ("head", "neck", ANTHROPOMETRY["head_neck"]),
    *(bone for s in SIDES for bone in (
        ("neck", f"shoulder_{s}", float(np.hypot(ANTHROPOMETRY["shoulder_half_width"],
                                                 ANTHROPOMETRY["neck_z"] - ANTHROPOMETRY["shoulder_z"]))),
        (f"shoulder_{s}", f"elbow_{s}", ANTHROPOMETRY["upper_arm"]),
        (f"elbow_{s}", f"wrist_{s}", ANTHROPOMETRY["forearm"]),
        ("neck", f"hip_{s}", float(np.hypot(ANTHROPOMETRY["hip_half_width"],
                                            ANTHROPOMETRY["neck_z"] - ANTHROPOMETRY["hip_z"]))),
        (f"hip_{s}", f"knee_{s}", ANTHROPOMETRY["thigh"]),
        (f"knee_{s}", f"ankle_{s}", ANTHROPOMETRY["shank"]))),
    ("shoulder_left", "shoulder_right", 2 * ANTHROPOMETRY["shoulder_half_width"]),
    ("hip_left", "hip_right", 2 * ANTHROPOMETRY["hip_half_width"]),
)

# one RGB colour per part id (BodyPart.PART_*: the 10 parts, then the multilevel regions and the
# body); figures and RViz markers alike
PART_COLOURS_RGB: tuple[tuple[float, float, float], ...] = (
    (0.20, 0.45, 0.50), (0.95, 0.75, 0.20), (0.85, 0.15, 0.15), (0.15, 0.35, 0.85), (1.00, 0.55, 0.55),
    (0.45, 0.65, 1.00), (0.60, 0.10, 0.60), (0.10, 0.55, 0.30), (0.85, 0.45, 0.85), (0.40, 0.85, 0.50),
    (0.55, 0.30, 0.05), (0.00, 0.70, 0.75), (0.75, 0.75, 0.00), (0.35, 0.35, 0.35), (0.95, 0.50, 0.05),
)
# the joints a drawn skeleton joins (figures, RViz markers): the bones, neck to hips for the trunk
SKELETON: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "shoulder_left"), ("neck", "shoulder_right"),
    ("shoulder_left", "elbow_left"), ("elbow_left", "wrist_left"),
    ("shoulder_right", "elbow_right"), ("elbow_right", "wrist_right"),
    ("neck", "hip_left"), ("neck", "hip_right"), ("hip_left", "hip_right"),
    ("hip_left", "knee_left"), ("knee_left", "ankle_left"),
    ("hip_right", "knee_right"), ("knee_right", "ankle_right"),
)


def part(name: str) -> PartSpec:
    """The part of the 10-part model called `name` (KeyError for another name)."""
    return _BY_NAME[name]


def parts_of_kind(*kinds: str) -> tuple[PartSpec, ...]:
    """The parts of the given kinds (e.g. "thigh", "calf"), left before right."""
    return tuple(p for p in PARTS if p.kind in kinds)


def side_of(name: str) -> str | None:
    """"left" or "right" for a part or joint of one side, else None."""
    return next((s for s in SIDES if name.endswith("_" + s)), None)


def mirror_name(name: str) -> str:
    """The same part or joint on the other side of the body (left <-> right)."""
    if name.endswith("_left"):
        return name[: -len("_left")] + "_right"
    if name.endswith("_right"):
        return name[: -len("_right")] + "_left"
    return name
