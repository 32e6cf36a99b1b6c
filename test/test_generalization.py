"""Tracking on sequences unlike the committed recordings (issue 14): three sequences of the
generalisation suite's tuning half, each of another motion, body and camera layout, rendered and
carved in memory from their exact silhouettes. The whole-body fit (`method: fit`, hull and
silhouettes) must hold thresholds that the default tracker (`method: ekf`) fails, and the test
checks that it does.

Measured (swap-tolerant MPJPE): dev05 fit 33 mm (the hull alone 61), ekf 569 mm / head located 26 %;
dev11 fit 32 (44), ekf 134; dev17 fit 51 (102), ekf 283 / 28 %.
"""

from __future__ import annotations

import pytest

CASES = {  # sequence: (swap-tolerant MPJPE at most, mm; head located at least, %)
    "dev05": (60.0, 95.0),  # walk, reach forward + split stance, 1.52 m, 6 wall cameras, strong distortion
    "dev11": (60.0, 95.0),  # raise both hands, guard + lifted knee, 1.56 m, 5 wall cameras, 15 Hz
    "dev17": (80.0, 90.0),  # walk, reach forward + lifted knee, 1.83 m, 4 wall cameras, low
}


@pytest.fixture(scope="module")
def sequences():
    from voxpose_bench.generalization import sequence_frames
    from voxpose_sim.variation import suite

    specs = {s.name: s for s in suite("dev", 30)}
    return {name: sequence_frames(specs[name], "truth")[1] for name in CASES}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_fit_tracker_holds_where_the_default_tracker_fails(sequences, name: str) -> None:
    from voxpose_bench.generalization import track_sequence

    max_mm, min_head = CASES[name]
    frames = sequences[name]
    fit = track_sequence(frames, "fit")
    ekf = track_sequence(frames, "ekf")
    assert fit["mpjpe_swap_tolerant_mm"] <= max_mm, f"{name}: fit {fit['mpjpe_swap_tolerant_mm']:.0f} mm"
    assert fit["head_located_percent"] >= min_head, f"{name}: fit head located {fit['head_located_percent']:.0f} %"
    assert fit["longest_lost_run"] <= 5
    # the thresholds are ones today's default tracker does not meet
    assert ekf["mpjpe_swap_tolerant_mm"] > max_mm or ekf["head_located_percent"] < min_head, \
        f"{name}: the default tracker meets the thresholds too ({ekf['mpjpe_swap_tolerant_mm']:.0f} mm)"
