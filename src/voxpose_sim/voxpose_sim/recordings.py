"""The committed recordings in bags/ (regenerate with `voxpose sim --committed --out bags`)."""

from __future__ import annotations

from voxpose_sim.record import RecordingSpec

DEFAULT = "slow"

# name: what it exercises. 20 empty frames first, then the person, 4 cameras at 320x240, 15 Hz.
COMMITTED: dict[str, RecordingSpec] = {
    s.name: s
    for s in (
        RecordingSpec("slow", motion="slow", frames=40, height_m=1.75, seed=1, subject_seed=0, noise_sigma=1.5, noise_pool=4),
        RecordingSpec("walk", motion="bvh:131_02.bvh@4.0", frames=40, height_m=1.85, seed=2, subject_seed=1, noise_sigma=1.5, noise_pool=4),
        RecordingSpec("arms", motion="arms", frames=40, height_m=1.62, seed=3, subject_seed=2, noise_sigma=1.5, noise_pool=4),
        RecordingSpec("turn", motion="turn", frames=40, height_m=1.70, seed=4, subject_seed=3, noise_sigma=1.5, noise_pool=4),
        RecordingSpec("hard", motion="hard", frames=40, height_m=1.92, seed=5, subject_seed=4, noise_sigma=1.5, noise_pool=4),
    )
}
