"""Lookup-table carving against the brute-force reference on studio ground-truth silhouettes."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_carving.carve import VoxelCarver, brute_force_carve
from voxpose_carving.lookup_table import LookupTable
from voxpose_common.camera_models import make_camera
from voxpose_common.rig import STUDIO_VOLUME
from voxpose_sim.body import Subject, capsules, inside_capsules, skeleton
from voxpose_sim.motion import MOTIONS
from voxpose_sim.studio import default_rig, look_at, make_view, render


@pytest.fixture(scope="module")
def scene():
    rig = default_rig()
    cams = [make_camera(c) for c in rig.cameras]
    subject = Subject()
    caps = capsules(subject, skeleton(subject, MOTIONS["arms"](2.5)))
    sils = {c.name: render(make_view(c), caps)[1] for c in rig.cameras}
    return rig, cams, caps, sils


def ties(cams, centres) -> np.ndarray:
    """Voxels whose centre projects within 0.001 px of a pixel border in some camera."""
    out = np.zeros(centres.shape[0], bool)
    for cam in cams:
        uv, _ = cam.project(centres)
        out |= np.any(np.abs(np.abs(uv - np.floor(uv)) - 0.5) < 1e-3, axis=1)
    return out


def _embed(grid, carver):
    full = np.zeros(carver.shape, bool)
    off = np.round((grid.origin - carver.origin) / carver.voxel_size).astype(int)
    sl = tuple(slice(o, o + n) for o, n in zip(off, grid.occupancy.shape, strict=True))
    full[sl] = grid.occupancy
    return full


def test_lookup_table_matches_the_distortion_model(scene) -> None:
    _, cams, _, _ = scene
    cam = cams[0]
    lut = LookupTable(cam)
    pts = np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 2], (5000, 3))
    uv, z = cam.project(pts)
    ref = np.round(uv).astype(int)
    inside = (ref[:, 0] >= 0) & (ref[:, 0] < cam.width) & (ref[:, 1] >= 0) & (ref[:, 1] < cam.height)
    got = lut.pixels_of(pts)
    assert np.all(got[~inside] == -1)
    gu, gv = got[inside] % cam.width, got[inside] // cam.width
    err = np.abs(gu - ref[inside, 0]) + np.abs(gv - ref[inside, 1])
    assert np.mean(err == 0) > 0.999 and err.max() <= 1  # rounding ties only
    # the interpolated table reproduces the model's continuous pixel position
    xn, yn, _ = cam.normalized(pts[inside])
    u, v = lut.lookup_continuous(xn, yn)
    assert np.abs(u - uv[inside, 0]).max() < 0.01 and np.abs(v - uv[inside, 1]).max() < 0.01


@pytest.mark.parametrize("voxel", [0.05, pytest.param(0.02, marks=pytest.mark.slow)])
def test_carving_equals_brute_force_except_ties(scene, voxel) -> None:
    _, cams, _, sils = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=voxel)
    grid = carver.carve(sils)
    full = _embed(grid, carver)
    ref = brute_force_carve(cams, sils, carver.voxel_centres())
    differ = full ^ ref
    assert ref.sum() > 100
    assert np.count_nonzero(differ) <= 0.005 * ref.sum(), (np.count_nonzero(differ), ref.sum())
    assert np.all(ties(cams, carver.voxel_centres()[differ]))  # every difference is a rounding tie


@pytest.mark.slow
def test_coarse_to_fine_equals_dense(scene) -> None:
    _, cams, _, sils = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.02, block=4)
    dense = _embed(carver.carve(sils), carver)
    c2f = _embed(carver.carve(sils, coarse_to_fine=True), carver)
    assert np.count_nonzero(dense ^ c2f) <= 0.001 * dense.sum()


def test_bounding_volume_keeps_every_voxel(scene) -> None:
    _, cams, _, sils = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.05)
    whole = carver.carve(sils, bounding=False)
    part = carver.carve(sils)
    assert part.occupancy.size < 0.3 * whole.occupancy.size
    np.testing.assert_array_equal(_embed(part, carver), whole.occupancy)


def test_reconstruction_contains_the_body(scene) -> None:
    _, cams, caps, sils = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.05)
    carved = _embed(carver.carve(sils), carver)
    body = (inside_capsules(carver.voxel_centres().reshape(-1, 3), caps) >= 0).reshape(carver.shape)
    # the visual hull contains the body (up to centres near the surface whose pixel centre misses the body) and is not much larger
    assert np.count_nonzero(body & carved) >= 0.98 * body.sum()
    assert carved.sum() < 2.5 * body.sum()


def test_k_of_n_carving_uses_only_the_given_cameras(scene) -> None:
    _, cams, _, sils = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.05)
    three = {k: v for k, v in sils.items() if k != "cam3"}
    g3 = carver.carve(three)
    assert g3.cameras_used == ["cam0", "cam1", "cam2"] and g3.cameras_expected == 4
    ref = brute_force_carve(cams, three, carver.voxel_centres())
    full = _embed(g3, carver)
    assert np.count_nonzero(full ^ ref) <= 0.005 * ref.sum()
    assert full.sum() >= _embed(carver.carve(sils), carver).sum()  # fewer cameras, larger hull


@pytest.mark.slow
def test_changed_extrinsics_without_rebuilding_the_table(scene) -> None:
    rig, cams, caps, _ = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.05)
    table = carver.tables["cam0"].table
    # pan/tilt: cam0 now looks at a point 0.3 m to the side; render from the new pose
    R, T = look_at(rig.cameras[0].centre, np.array([0.3, -0.2, 1.0]))
    carver.set_extrinsics("cam0", R, T)
    assert carver.tables["cam0"].table is table
    moved = rig.cameras[0]
    moved.R, moved.T = R, T
    sils = {c.name: render(make_view(c), caps)[1] for c in rig.cameras}
    full = _embed(carver.carve(sils), carver)
    ref = brute_force_carve(carver.cameras.values(), sils, carver.voxel_centres())
    assert ref.sum() > 100 and np.count_nonzero(full ^ ref) <= 0.005 * ref.sum()


def test_empty_silhouette_gives_an_empty_grid(scene) -> None:
    _, cams, _, sils = scene
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.05)
    blank = dict(sils, cam1=np.zeros_like(sils["cam1"]))
    assert carver.carve(blank).occupancy.sum() == 0
    with pytest.raises(ValueError, match="does not match"):
        carver.carve(dict(sils, cam2=np.zeros((10, 10), np.uint8)))
