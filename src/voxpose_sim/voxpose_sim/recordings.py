"""The committed recordings in bags/ (regenerate with `voxpose sim --committed`)."""

from __future__ import annotations

from voxpose_sim.record import RecordingSpec

DEFAULT = "slow"

COMMITTED: dict[str, RecordingSpec] = {
    "slow": RecordingSpec("slow", motion="slow", frames=20, empty_frames=20, rate_hz=15.0, seed=1, noise_sigma=1.0),
}
