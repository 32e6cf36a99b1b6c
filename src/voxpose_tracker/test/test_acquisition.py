"""Model acquisition (paper section 3): the size relations of the measurements, and the head
found by the crust template on carved studio bodies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from voxpose_common.rig import STUDIO_VOLUME
from voxpose_tracker.acquisition import CYLINDER, ELLIPSOID, acquire, measure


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
    m = measure("torso", pts, CYLINDER, toward=np.array([-5.0, 0.0, 0.0]), forward=np.array([0.0, 1.0, 0.0]))
    assert m.R[:, 0] @ [0, 1, 0] > 0.99  # smallest extent, turned forward
    assert m.R[:, 2] @ [-1, 0, 0] > 0.99  # largest extent, turned towards `toward`
    assert m.half_lengths[0] < m.half_lengths[1] < m.half_lengths[2]


def test_blob_takes_its_axis_from_the_joint() -> None:
    """A part whose voxels are not elongated (or whose long axis is far from the joint) is
    oriented from its centroid to its proximal joint: at 50 mm a thigh can be a round blob."""
    rng = np.random.default_rng(2)
    pts = rng.normal(0, 1, (5000, 3)) * [0.12, 0.1, 0.11]
    joint = np.array([0.0, 0.3, 0.4])
    m = measure("thigh_left", pts, CYLINDER, toward=joint)
    assert m.R[:, 2] @ (joint / np.linalg.norm(joint)) > 0.999
    long = rng.normal(0, 1, (5000, 3)) * [0.3, 0.05, 0.05]  # long along x, joint along z
    m = measure("thigh_left", long, CYLINDER, toward=np.array([0.0, 0.0, 1.0]))
    assert m.R[:, 2] @ [0, 0, 1] > 0.999


@pytest.mark.parametrize("motion", ["slow", "arms", "hard"])
def test_head_located_on_carved_studio_bodies(motion) -> None:
    from voxpose_carving.carve import VoxelCarver
    from voxpose_common.camera_models import make_camera
    from voxpose_sim.record import RecordingSpec, body_at
    from voxpose_sim.studio import default_rig, make_view, render

    rig = default_rig()
    views = [make_view(c) for c in rig.cameras]
    carver = VoxelCarver([make_camera(c) for c in rig.cameras], *STUDIO_VOLUME, 0.05)
    spec = RecordingSpec("t", motion=motion, frames=40, empty_frames=0)
    located = 0
    frames = range(0, 40, 8)
    for k in frames:
        _, joints, caps = body_at(spec, k)
        grid = carver.carve({c.name: render(v, caps)[1] for c, v in zip(rig.cameras, views, strict=True)})
        a = acquire(grid)
        located += a.accepted and "head" in a.parts and np.linalg.norm(a.parts["head"].centroid - joints["head"]) < 0.1
    assert located == len(frames)


BAGS = Path(__file__).resolve().parents[3] / "bags"


def test_crust_score_at_one_centre_equals_the_full_correlation() -> None:
    """The tracker's check of the head, against the crust template correlated over the whole grid
    (surface voxels, empty outside the grid), at centres inside, at the border and outside."""
    from scipy import ndimage

    from voxpose_common.voxel_conversions import Grid, surface_voxels
    from voxpose_tracker.acquisition import AcquisitionParams, crust_kernel, crust_score_at

    rng = np.random.default_rng(4)
    occ = np.zeros((14, 16, 20), bool)
    occ[3:11, 4:12, 2:18] = rng.random((8, 8, 16)) > 0.2
    grid = Grid(occ, np.array([-0.3, 0.2, 0.0]), 0.05)
    p = AcquisitionParams()
    kern = crust_kernel(p.head_diameter_min / 2, p.head_diameter_max / 2, 0.05)
    full = ndimage.correlate(surface_voxels(occ).astype(float), kern.astype(float), mode="constant") / kern.sum()
    for idx in [(7, 8, 10), (0, 0, 0), (13, 15, 19), (2, 9, 17), (5, 1, 3)]:
        centre = grid.origin + (np.array(idx) + 0.5) * 0.05
        assert crust_score_at(grid, centre, p) == pytest.approx(full[idx], abs=1e-6)  # float32 kernel
    assert crust_score_at(grid, grid.origin - 0.01, p) == 0.0  # outside the grid
    assert crust_score_at(grid, grid.origin + np.array(occ.shape) * 0.05 + 0.01, p) == 0.0
