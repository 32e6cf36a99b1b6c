"""Model acquisition (paper section 3): the size relations of the measurements, and the head
found by the crust template on carved studio bodies."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_tracker.acquisition import CYLINDER, ELLIPSOID, measure


def test_uniform_ellipsoid_and_cylinder_sizes() -> None:
    rng = np.random.default_rng(0)
    half = np.array([0.05, 0.08, 0.2])
    p = rng.uniform(-1, 1, (400_000, 3))
    ell = p[np.sum(p**2, axis=1) <= 1] * half
    m = measure("head", ell, ELLIPSOID)
    np.testing.assert_allclose(m.half_lengths, half, rtol=0.02)  # l = sqrt(5) sigma
    cyl = p[np.sum(p[:, :2] ** 2, axis=1) <= 1] * np.array([0.06, 0.06, 0.25])
    m = measure("thigh_left", cyl, CYLINDER, toward=np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(m.half_lengths, [0.06, 0.06, 0.25], rtol=0.02)  # 2 sigma, sqrt(3) sigma
    assert m.R[:, 2] @ [0, 0, 1] > 0.99  # z towards the proximal joint
    assert np.allclose(m.R.T @ m.R, np.eye(3), atol=1e-9) and np.linalg.det(m.R) > 0


def test_axes_in_ascending_order_and_z_turned() -> None:
    rng = np.random.default_rng(1)
    pts = rng.normal(0, 1, (5000, 3)) * [0.3, 0.1, 0.2]
    m = measure("torso", pts, CYLINDER, toward=np.array([0.0, 0.0, -5.0]), forward=np.array([0.0, 1.0, 0.0]))
    assert abs(m.R[:, 0] @ [0, 1, 0]) > 0.99 and m.R[:, 0] @ [0, 1, 0] > 0  # smallest extent, forward
    assert abs(m.R[:, 2] @ [1, 0, 0]) > 0.99  # largest extent
    assert m.half_lengths[0] < m.half_lengths[1] < m.half_lengths[2]


@pytest.mark.parametrize("motion", ["slow", "arms", "hard"])
def test_head_located_on_carved_studio_bodies(motion) -> None:
    from voxpose_carving.camera_models import make_camera
    from voxpose_carving.carve import VoxelCarver
    from voxpose_sim.record import RecordingSpec, body_at
    from voxpose_sim.studio import default_rig, make_view, render
    from voxpose_tracker.acquisition import acquire

    rig = default_rig()
    views = [make_view(c) for c in rig.cameras]
    carver = VoxelCarver([make_camera(c) for c in rig.cameras], [-1.75, -1.75, 0], [1.75, 1.75, 2.2], 0.05)
    spec = RecordingSpec("t", motion=motion, frames=40, empty_frames=0)
    located = 0
    frames = range(0, 40, 8)
    for k in frames:
        _, joints, caps = body_at(spec, k)
        grid = carver.carve({c.name: render(v, caps)[1] for c, v in zip(rig.cameras, views, strict=True)})
        a = acquire(grid)
        located += a.accepted and "head" in a.parts and np.linalg.norm(a.parts["head"].centroid - joints["head"]) < 0.1
    assert located == len(frames)
