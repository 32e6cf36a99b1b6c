"""The accuracy targets of one recording, defined once (the README's Status and limits quotes
them), and the verdict on a figure: good (meets the target), fair (short of it, within the fair bound) or
poor. A count of tracked poses says nothing about accuracy, so `state_lines` qualifies it by the
joint error."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Target:
    """A metric's target: `goal` or better is good, up to `fair` is fair, beyond is poor."""

    label: str
    unit: str
    goal: float
    fair: float
    higher_is_better: bool = False

    def verdict(self, value: float) -> str:
        """good, fair or poor (n/a for a value that is not a number)."""
        if value is None or not math.isfinite(value):
            return "n/a"
        sign = -1.0 if self.higher_is_better else 1.0
        if sign * value <= sign * self.goal:
            return "good"
        return "fair" if sign * value <= sign * self.fair else "poor"

    def bound(self) -> str:
        """The target as a bound: `≤ 40 mm`, `≥ 95 %` (`0 %` for a bound of zero)."""
        if self.goal == 0.0 and not self.higher_is_better:
            return f"0 {self.unit}"
        return f"{'≥' if self.higher_is_better else '≤'} {self.goal:g} {self.unit}"

    def describe(self, value: float) -> str:
        """`140.0 mm: poor, target ≤ 40 mm`."""
        return f"{value:.1f} {self.unit}: {self.verdict(value)}, target {self.bound()}"


# the targets (README: Status and limits): MPJPE (mm), PCP and head located (%), lost frames (%)
MPJPE_GOAL, MPJPE_FAIR = 40.0, 60.0
PCP_GOAL, PCP_FAIR = 95.0, 85.0
HEAD_GOAL, HEAD_FAIR = 99.0, 95.0
LOST_GOAL, LOST_FAIR = 0.0, 5.0

# result key of `voxpose eval` (studio ground truth, or a TRC reference) -> its target
TARGETS: dict[str, Target] = {
    "mpjpe_swap_tolerant_mm": Target("swap-tolerant MPJPE", "mm", MPJPE_GOAL, MPJPE_FAIR),
    "mpjpe_mm": Target("strict MPJPE", "mm", MPJPE_GOAL, MPJPE_FAIR),
    "pcp_mean_percent": Target("PCP", "%", PCP_GOAL, PCP_FAIR, higher_is_better=True),
    "pcp_swap_tolerant_mean_percent": Target("swap-tolerant PCP", "%", PCP_GOAL, PCP_FAIR, higher_is_better=True),
    "pcp_limbs_percent": Target("PCP of the limbs", "%", PCP_GOAL, PCP_FAIR, higher_is_better=True),
    "pcp_limbs_swap_tolerant_percent": Target("swap-tolerant PCP of the limbs", "%", PCP_GOAL, PCP_FAIR,
                                              higher_is_better=True),
    "head_located_percent": Target("head located", "%", HEAD_GOAL, HEAD_FAIR, higher_is_better=True),
    "lost_percent": Target("lost frames", "%", LOST_GOAL, LOST_FAIR),
}
# the figure that says how good the joints are: what a count of tracked poses is qualified by
HEADLINE = "mpjpe_swap_tolerant_mm"


def judge(result: dict, key: str) -> str:
    """`: poor, target ≤ 40 mm` for a targeted figure of the result, else ''."""
    values = {**result, "lost_percent": lost_percent(result)}
    value = values.get(key)
    if key not in TARGETS or not isinstance(value, int | float) or not math.isfinite(value):
        return ""
    return f": {TARGETS[key].verdict(float(value))}, target {TARGETS[key].bound()}"


def lost_percent(result: dict) -> float:
    """Lost or missing frames, % of the frames with a person."""
    return 100.0 * result["lost_frames"] / result["frames"] if result.get("frames") else float("nan")


def _judged(result: dict) -> list[tuple[Target, float, str]]:
    """(target, value, verdict) of every targeted figure the result holds as a number."""
    values = {**result, "lost_percent": lost_percent(result)}
    out = []
    for key, t in TARGETS.items():
        v = values.get(key)
        if isinstance(v, int | float) and math.isfinite(v):
            out.append((t, float(v), t.verdict(float(v))))
    return out


def overall(result: dict) -> str:
    """The worst verdict over the targeted figures, with those that miss their target:
    `poor: swap-tolerant MPJPE 140.0 mm (target ≤ 40 mm) poor, ...` (n/a when there is none)."""
    judged = _judged(result)
    if not judged:
        return "n/a"
    worst = min((v for _, _, v in judged), key=("poor", "fair", "good").index)
    short = [f"{t.label} {v:.1f} {t.unit} {verdict} (target {t.bound()})" for t, v, verdict in judged
             if verdict != "good"]
    return worst + (": " + "; ".join(short) if short else ": every figure meets its target")


def state_lines(result: dict, names: dict[int, str]) -> list[tuple[str, str]]:
    """(label, text) per pose state counted (`poses tracking`, `39`); the tracked count is qualified
    by the joint error when that misses its target: a tracker can hold a model that is far off."""
    target = TARGETS[HEADLINE]
    head = float(result.get(HEADLINE, float("nan")))
    verdict = target.verdict(head)
    out = []
    for key, n in sorted(result.get("states", {}).items()):
        name = names.get(int(key), key) if str(key).isdigit() else str(key)
        text = str(n)
        if name == "tracking" and n and verdict in ("fair", "poor"):
            text += f", but the tracking is {verdict}: {target.label} {head:.0f} mm, target {target.bound()}"
        out.append((f"poses {name}", text))
    return out
