"""Names of the body model's parts and joints (contract section 4, paper Figure 5)."""

from __future__ import annotations

# Part names in BodyPart.PART_* id order (ids 0..9 are the paper's 10-part model).
PART_NAMES: tuple[str, ...] = (
    "torso",
    "head",
    "upper_arm_left",
    "upper_arm_right",
    "lower_arm_left",
    "lower_arm_right",
    "thigh_left",
    "thigh_right",
    "calf_left",
    "calf_right",
    # coarser parts of the multilevel model (paper section 6)
    "arm_left",
    "arm_right",
    "leg_left",
    "leg_right",
    "body",
)
FULL_MODEL_PARTS: tuple[str, ...] = PART_NAMES[:10]
PART_ID: dict[str, int] = {name: i for i, name in enumerate(PART_NAMES)}

JOINT_NAMES: tuple[str, ...] = (
    "head",
    "neck",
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

REGION_NAMES: tuple[str, ...] = ("arm_left", "arm_right", "leg_left", "leg_right")


# one RGB colour per part id (BodyPart.PART_*: the 10 parts, then the multilevel regions and the
# body); figures and RViz markers alike
PART_COLOURS_RGB: tuple[tuple[float, float, float], ...] = (
    (0.20, 0.45, 0.50), (0.95, 0.75, 0.20), (0.85, 0.15, 0.15), (0.15, 0.35, 0.85), (1.00, 0.55, 0.55),
    (0.45, 0.65, 1.00), (0.60, 0.10, 0.60), (0.10, 0.55, 0.30), (0.85, 0.45, 0.85), (0.40, 0.85, 0.50),
    (0.55, 0.30, 0.05), (0.00, 0.70, 0.75), (0.75, 0.75, 0.00), (0.35, 0.35, 0.35), (0.95, 0.50, 0.05),
)
# the joints a drawn skeleton joins (figures, RViz markers)
SKELETON: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "shoulder_left"), ("neck", "shoulder_right"),
    ("shoulder_left", "elbow_left"), ("elbow_left", "wrist_left"),
    ("shoulder_right", "elbow_right"), ("elbow_right", "wrist_right"),
    ("neck", "hip_left"), ("neck", "hip_right"), ("hip_left", "hip_right"),
    ("hip_left", "knee_left"), ("knee_left", "ankle_left"),
    ("hip_right", "knee_right"), ("knee_right", "ankle_right"),
)


def mirror_name(name: str) -> str:
    """The same part or joint on the other side of the body (left <-> right)."""
    if name.endswith("_left"):
        return name[: -len("_left")] + "_right"
    if name.endswith("_right"):
        return name[: -len("_right")] + "_left"
    return name
