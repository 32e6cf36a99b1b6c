"""StageTimer keeps a bounded history (issue 19): the newest `capacity` samples, the count and the
maximum of all."""

from __future__ import annotations

import re

import numpy as np

from voxpose_common.ros_node import StageTimer


def test_stage_timer_is_bounded_and_summarises_the_newest_samples() -> None:
    timer = StageTimer("stage", capacity=100)
    values = np.random.default_rng(0).permutation(np.arange(1, 251)) / 1000.0  # 1..250 ms, shuffled
    size = timer._ring.nbytes  # noqa: SLF001 - what is allocated is the point
    for v in values:
        timer.add(float(v))
    assert timer._ring.nbytes == size  # noqa: SLF001
    np.testing.assert_array_equal(timer.samples, values[-100:])  # oldest first
    m = re.match(r"\[stage\] timing: (\d+) frames, median ([\d.]+) ms, p95 ([\d.]+) ms, max ([\d.]+) ms", timer.summary())
    assert m is not None and int(m[1]) == 250
    kept = np.sort(values[-100:]) * 1000.0
    assert float(m[2]) == round(kept[50], 2) and float(m[3]) == round(kept[95], 2)
    assert float(m[4]) == 250.0  # the maximum of all, also of samples no longer kept
    assert "of the last 100" in timer.summary()


def test_stage_timer_measures_and_starts_empty() -> None:
    timer = StageTimer("t")
    assert timer.summary() == "[t] timing: 0 frames"
    with timer.measure():
        pass
    assert timer.count == 1 and len(timer.samples) == 1 and 0 <= timer.samples[0] < 0.1
    assert "of the last" not in timer.summary()
