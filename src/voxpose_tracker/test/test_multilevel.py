"""The multilevel body model (paper section 6) and recovery: a limb that starts straight is one
part and becomes two as the elbow bends; the fast half turn of 'hard' is caught and corrected."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.rig import STUDIO_VOLUME
from voxpose_tracker.contract import LEVEL_FULL, LEVEL_INTERMEDIATE
from voxpose_tracker.ekf.tracker import EkfTracker


def _render_sequence(elbows: list[float]):
    """Grids carved from the studio's true silhouettes of a body bending both elbows."""
    from voxpose_carving.carve import VoxelCarver
    from voxpose_common.camera_models import make_camera
    from voxpose_sim.body import Subject, capsules, skeleton
    from voxpose_sim.motion import initial_pose
    from voxpose_sim.studio import default_rig, make_view, render

    rig = default_rig()
    views = [make_view(c) for c in rig.cameras]
    carver = VoxelCarver([make_camera(c) for c in rig.cameras], *STUDIO_VOLUME, 0.05)
    subject = Subject()
    out = []
    for e in elbows:
        p = initial_pose()
        p.shoulder_abd = (0.6, 0.6)
        p.elbow = (e, e)
        caps = capsules(subject, skeleton(subject, p))
        out.append(carver.carve({c.name: render(v, caps)[1] for c, v in zip(rig.cameras, views, strict=True)}))
    return out


@pytest.mark.slow
def test_straight_arm_is_one_part_until_the_elbow_bends() -> None:
    elbows = [0.0] * 6 + list(np.linspace(0.0, 1.2, 10)) + [1.2] * 4
    tr = EkfTracker()
    levels = []
    for k, g in enumerate(_render_sequence(elbows)):
        r = tr.process(g, k / 15)
        levels.append((r.levels["arm_left"], r.levels["arm_right"]))
    assert all(lv == (LEVEL_INTERMEDIATE, LEVEL_INTERMEDIATE) for lv in levels[3:6])  # straight: one part each
    assert all(lv == (LEVEL_FULL, LEVEL_FULL) for lv in levels[-4:])  # bent: upper and lower arm
    changes = sum(a != b for a, b in zip(levels, levels[1:], strict=False))
    assert changes <= 4  # no flicker
