"""Segmentation on a short studio recording, through the benchmark's `accuracy`: F1 and shadows
kept out (paper section 2, contract section 5)."""

from __future__ import annotations

import pytest

from voxpose_bench.segmentation import accuracy
from voxpose_sim.record import RecordingSpec, record


@pytest.mark.slow
def test_f1_on_a_studio_recording(tmp_path) -> None:
    bag = record(RecordingSpec("seg", motion="arms", frames=6, empty_frames=20, seed=9, noise_sigma=2.0), tmp_path,
                 progress=False)
    r = accuracy(bag, "horprasert")
    assert r["f1"] > 0.95 and r["shadow_as_fg_percent"] < 5.0
