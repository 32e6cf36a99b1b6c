"""Verdicts against the targets (voxpose_eval.targets), as `eval` and `demo` print them."""

from __future__ import annotations

import math

from voxpose_eval.evaluate import STATE_LABELS, format_table
from voxpose_eval.targets import TARGETS, judge, overall, state_lines


def _result(mpjpe: float, pcp: float = 100.0, head: float = 100.0, lost: int = 0) -> dict:
    return {"frames": 40, "pose_messages": 40, "lost_frames": lost, "mpjpe_mm": mpjpe + 5,
            "mpjpe_swap_tolerant_mm": mpjpe, "pcp_mean_percent": pcp, "head_located_percent": head,
            "states": {"1": 1, "2": 39 - lost, "3": lost}}


def test_a_figure_is_good_fair_or_poor_against_its_target() -> None:
    t = TARGETS["mpjpe_swap_tolerant_mm"]
    assert [t.verdict(v) for v in (31.6, 40.0, 40.1, 60.0, 140.0, math.nan)] == ["good", "good", "fair", "fair",
                                                                                "poor", "n/a"]
    assert t.describe(140.0) == "140.0 mm: poor, target ≤ 40 mm"
    pcp = TARGETS["pcp_mean_percent"]  # higher is better
    assert [pcp.verdict(v) for v in (100.0, 95.0, 90.0, 80.0)] == ["good", "good", "fair", "poor"]
    assert pcp.bound() == "≥ 95 %" and TARGETS["lost_percent"].bound() == "0 %"


def test_the_table_says_how_good_each_figure_is() -> None:
    text = format_table(_result(140.0, pcp=80.0, head=98.0))
    assert "MPJPE swap-tolerant (mm)  140.0: poor, target ≤ 40 mm" in text
    assert "PCP mean (%)              80.0: poor, target ≥ 95 %" in text
    assert "head located (%)          98.0: fair, target ≥ 99 %" in text
    assert text.splitlines()[-1].split(None, 1)[1].startswith("poor: swap-tolerant MPJPE 140.0 mm poor")
    good = format_table(_result(31.6))
    assert good.splitlines()[-1].endswith("good: every figure meets its target") and "poor" not in good


def test_a_tracked_count_does_not_hide_poor_joints() -> None:
    poor = dict(state_lines(_result(140.0), STATE_LABELS))
    assert poor["poses tracking"] == "39, but the tracking is poor: swap-tolerant MPJPE 140 mm, target ≤ 40 mm"
    assert poor["poses initializing"] == "1"
    assert dict(state_lines(_result(31.6), STATE_LABELS))["poses tracking"] == "39"
    assert dict(state_lines(_result(50.0), STATE_LABELS))["poses tracking"].startswith("39, but the tracking is fair")


def test_lost_frames_are_judged_as_a_share_of_the_frames() -> None:
    assert judge(_result(31.6, lost=1), "lost_percent") == ": fair, target 0 %"  # 2.5 %
    assert judge(_result(31.6, lost=4), "lost_percent") == ": poor, target 0 %"  # 10 %
    assert judge({"frames": 0, "lost_frames": 0}, "lost_percent") == ""
    assert overall({"frames": 0, "lost_frames": 0}) == "n/a"
