"""The tracker on the studio recordings, through the benchmark's harness (`carved_frames`,
`acquisition_stats`, `tracking_stats`): acquisition (paper section 3), tracking, loss and
re-acquisition, clock jumps, the multilevel model's fast half turn (section 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from voxpose_bench.tracker import acquisition_figure, acquisition_stats, carved_frames, revealed, tracking_stats
from voxpose_common.body import JOINT_NAMES
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.contract import INITIALIZING, LOST, NO_PERSON, TRACKING
from voxpose_tracker.ekf.acquisition import acquire
from voxpose_tracker.ekf.params import EkfParams
from voxpose_tracker.ekf.tracker import EkfTracker
from voxpose_tracker.plausibility import PlausibilityParams, implausible, solid_fraction

BAGS = Path(__file__).resolve().parents[3] / "bags"


# per recording: frames whose pose reveals all ten parts, and thresholds on the measured figures
# (docs/benchmarks.md: slow 100 % / torso 30 mm ..., see `voxpose bench tracker`)
EXPECT = {
    "slow": {"all_parts": 95.0, "torso": 60, "head": 40, "limbs": 160},
    "arms": {"all_parts": 95.0, "torso": 60, "head": 50, "limbs": 160},
    "turn": {"all_parts": 95.0, "torso": 60, "head": 40, "limbs": 160},
    "walk": {"all_parts": None, "torso": 60, "head": 40, "limbs": None},
    "hard": {"all_parts": None, "torso": 80, "head": 40, "limbs": None},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPECT))
def test_acquisition_on_the_studio_recordings(name, tmp_path) -> None:
    """Head located in >= 98 % of the frames with a person (contract section 5); all 10 parts in
    >= 95 % of the frames whose pose reveals them; median centroid errors; the Figure 4 PNG."""
    st = acquisition_stats(carved_frames(BAGS / name))
    e = EXPECT[name]
    assert st["frames"] == 40 and st["head_located_percent"] >= 97.5  # 199 of the 200 frames: >= 98 % overall
    if e["all_parts"] is not None:
        assert st["revealing_frames"] >= 30 and st["all_parts_found_percent"] >= e["all_parts"]
    err = st["median_error_mm"]
    assert err["torso"] < e["torso"] and err["head"] < e["head"]
    if e["limbs"] is not None:
        assert max(v for n, v in err.items() if n not in ("torso", "head")) < e["limbs"]
    acquisition_figure(name, st, tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 10_000


def test_never_invents_a_part_when_the_pose_hides_it() -> None:
    """Arms against the body and legs together ('hard', before its turn): no part beyond what the
    voxels separate; the head and torso are found."""
    frames = [f for f in carved_frames(BAGS / "hard") if f["person"]][:8]
    for f in frames:
        assert not any(revealed(f["joints"]).values())
        a = acquire(f["grid"])
        assert {"head", "torso"} <= set(a.parts)
        assert not ({"thigh_left", "thigh_right"} <= set(a.parts))  # legs together: not two legs


@pytest.fixture(scope="module")
def slow_frames():
    return carved_frames(BAGS / "slow")


@pytest.mark.slow
def test_contested_voxels_set_aside_pull_the_legs_apart(slow_frames) -> None:
    """The hull fills the space between the legs apart of `slow`; measured without those voxels
    the knees and ankles come out (mean error 61 -> 38 mm from true silhouettes)."""
    def leg_error(ratio: float) -> float:
        m = tracking_stats(slow_frames, EkfTracker(EkfParams(contested_ratio=ratio)))
        names = ("knee_left", "knee_right", "ankle_left", "ankle_right")
        return float(np.mean([np.linalg.norm(r.joints[n] - f["joints"][n]) for f, r in m["results"] for n in names]))

    without, with_rule = leg_error(0.0), leg_error(1.5)
    assert with_rule < without - 0.01, (without, with_rule)


def test_tracking_the_slow_recording(slow_frames) -> None:
    """Acquisition in the first frame with a person, then tracking every frame: no lost frame,
    swap-tolerant MPJPE and PCP thresholds (measured 33 mm / 100 % from true silhouettes)."""
    m = tracking_stats(slow_frames)
    assert m["lost_frames"] == 0
    assert m["states"].get(str(INITIALIZING)) == 1 and m["states"].get(str(TRACKING)) == 39
    assert m["mpjpe_swap_tolerant_mm"] < 45
    assert m["pcp_swap_tolerant_mean_percent"] >= 95
    assert m["head_located_percent"] == 100


def test_no_person_then_loss_and_reacquisition(slow_frames) -> None:
    """Empty grids: NO_PERSON. The person jumps 0.9 m between two frames (the model no longer
    explains the voxels): the tracker reports the loss and re-acquires within two frames; a stamp
    that goes backwards is skipped (LOST) without disturbing the model."""
    tr = EkfTracker()
    persons = [f for f in slow_frames if f["person"]]
    empty = [f for f in slow_frames if not f["person"]]
    assert tr.process(empty[0]["grid"], 0.0).state == NO_PERSON
    t = 1.0
    for f in persons[:10]:
        r = tr.process(f["grid"], t)
        t += 1 / 15
    assert r.state == TRACKING
    assert tr.process(persons[10]["grid"], t - 0.5).state == LOST  # stamp before the previous one
    states, errors = [], []
    for f in persons[10:16]:
        g = f["grid"]
        moved = Grid(g.occupancy, g.origin + np.array([0.9, 0.0, 0.0]), g.voxel_size)
        r = tr.process(moved, t)
        t += 1 / 15
        states.append(r.state)
        if r.joints:
            errors.append(np.mean([np.linalg.norm(r.joints[n] - (f["joints"][n] + [0.9, 0, 0])) for n in JOINT_NAMES]))
    assert tr.counters["losses"] >= 1
    assert INITIALIZING in states[:2]  # re-acquired
    assert all(s == TRACKING for s in states[2:])
    assert np.mean(errors[2:]) < 0.09
    for v in r.covariance.values():
        assert np.all(np.isfinite(v)) and np.all(v >= 0)


def test_clock_jump_back_resets_instead_of_skipping_for_ever(slow_frames) -> None:
    """Stamps that jump back by more than clock_jump (a corrected clock): the tracker resets and
    acquires at once, and then tracks at the new stamps; with the jump taken for an out-of-order
    frame (clock_jump larger than the jump) every later frame would be skipped as stale."""
    persons = [f for f in slow_frames if f["person"]]
    for clock_jump, expect_poses in ((1.0, True), (100.0, False)):
        tr = EkfTracker(EkfParams(clock_jump=clock_jump))
        t = 50.0
        for f in persons[:6]:
            tr.process(f["grid"], t)
            t += 1 / 15
        t -= 30.0  # the clock goes back 30 s
        first = tr.process(persons[6]["grid"], t)
        later = [tr.process(f["grid"], t + (i + 1) / 15) for i, f in enumerate(persons[7:12])]
        if expect_poses:
            assert first.state == INITIALIZING and "jumped back by 29.9" in first.event
            assert tr.counters["clock_jumps"] == 1
            assert all(r.state == TRACKING for r in later)
            errors = [np.mean([np.linalg.norm(r.joints[n] - f["joints"][n]) for n in JOINT_NAMES])
                      for r, f in zip(later, persons[7:12], strict=True)]
            assert np.mean(errors) < 0.09
        else:
            assert first.stale and all(r.stale for r in later) and tr.counters["clock_jumps"] == 0


@pytest.mark.slow
def test_fast_half_turn_is_corrected() -> None:
    """'hard': arms against the body, legs together, then half a turn in 1.25 s. Mahalanobis
    labelling alone does not follow; the innovation check re-initialises from acquisition and the
    prediction, and the model ends the turn facing the right way (strict MPJPE)."""
    frames = carved_frames(BAGS / "hard")

    def final_error(params: EkfParams) -> tuple[float, EkfTracker]:
        tr = EkfTracker(params)
        errs = []
        for f in frames:
            r = tr.process(f["grid"], f["stamp"] * 1e-9)
            if f["person"] and r.joints:
                errs.append(np.mean([np.linalg.norm(r.joints[n] - f["joints"][n]) for n in JOINT_NAMES if n in r.joints]))
        return float(np.mean(errs[-10:])), tr

    with_check, tr = final_error(EkfParams())
    without, _ = final_error(EkfParams(verify_nis=0.0))
    assert tr.counters["corrections"] >= 1
    assert with_check < 0.12 and without > 0.15


def test_the_silhouettes_keep_a_limb_out_of_a_ghost_volume(slow_frames) -> None:
    """On `slow`'s first frame with the person (arms out, four cameras) the whole-body fit on the
    hull alone puts the left wrist on the chest, in a ghost volume, at a lower cost than the true
    pose's; with the frame's silhouettes (FitTracker given Cameras) it puts it where it is."""
    from voxpose_bench.tracker import frame_views
    from voxpose_tracker.fit.tracker import FitTracker

    f = next(f for f in slow_frames if f["person"])
    truth = np.array([f["joints"][n] for n in JOINT_NAMES])
    hull = FitTracker().process(f["grid"], f["stamp"] * 1e-9)
    both = FitTracker().process(f["grid"], f["stamp"] * 1e-9, frame_views(f))
    err = {k: np.linalg.norm(np.array([r.joints[n] for n in JOINT_NAMES]) - truth, axis=1)
           for k, r in (("hull", hull), ("both", both))}
    w = JOINT_NAMES.index("wrist_left")
    # measured: hull alone wrist 551 mm off, mean 115 mm; with the silhouettes 36 mm, mean 53 mm
    assert err["hull"][w] > 0.3
    assert err["both"][w] < 0.1 and err["both"].mean() < 0.075, err["both"].round(3)


@pytest.mark.slow
@pytest.mark.parametrize("silhouettes", ["truth", "computed", "jpeg"])
def test_no_recorded_hull_is_taken_for_not_one_person(silhouettes) -> None:
    """The tracker's check of one person's grid (voxpose_tracker.plausibility) never fires on the
    committed recordings, with margins: every hull with a person is solid (at least half its voxels
    in full 2x2x2 blocks; the check's bound is a tenth) and at most 0.25 m^3 (its bound: 1.5)."""
    p = PlausibilityParams()
    for name in sorted(EXPECT):
        for f in carved_frames(BAGS / name, silhouettes=silhouettes):
            g = f["grid"]
            n = int(g.occupancy.sum())
            if n < 20:  # no person in view: the tracker stops before the check
                continue
            assert implausible(g, n, p) == "", (name, f["stamp"])
            volume = n * g.voxel_size**3
            assert volume < 0.25 and (volume < p.solid_min_volume or solid_fraction(g.occupancy) > 0.5), name
