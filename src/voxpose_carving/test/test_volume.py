"""The faces of the capture volume a carved person touches."""

from __future__ import annotations

import numpy as np

from voxpose_carving.volume import touches_faces


def test_touches_faces_ignores_the_floor() -> None:
    lo, hi, vs = [-1, -1, 0], [1, 1, 2], 0.05
    foot = np.array([[0.0, 0.1, 0.025]])  # a foot on the floor
    assert touches_faces(foot, lo, hi, vs) == []
    assert touches_faces(np.empty((0, 3)), lo, hi, vs) == []
    arm = np.array([[0.975, 0.0, 1.2], [0.0, 0.2, 1.975]])  # in the last voxel layer at x+ and at the top
    assert touches_faces(np.vstack([foot, arm]), lo, hi, vs) == ["x+", "z+"]
    assert touches_faces(np.array([[0.9, 0.0, 1.2]]), lo, hi, vs) == []  # two voxels in from x+
