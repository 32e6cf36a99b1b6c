"""Model acquisition (paper section 3): the size relations of the measurements, and the head
found by the crust template on carved studio bodies."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.body import CYLINDER, ELLIPSOID
from voxpose_common.rig import STUDIO_VOLUME
from voxpose_tracker.ekf.acquisition import acquire
from voxpose_tracker.ekf.measurement import measure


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


@pytest.mark.slow
@pytest.mark.parametrize("motion", ["slow", "arms", "hard"])
def test_head_located_on_carved_studio_bodies(motion) -> None:
    frames = _carved_studio_frames(motion)
    located = 0
    for _, joints, v in frames:
        a = acquire(v.grid)
        located += a.accepted and "head" in a.parts and np.linalg.norm(a.parts["head"].centroid - joints["head"]) < 0.1
    assert located == len(frames) == 5




def test_crust_score_at_one_centre_equals_the_full_correlation() -> None:
    """The tracker's check of the head, against the crust template correlated over the whole grid
    (surface voxels, empty outside the grid), at centres inside, at the border and outside."""
    from scipy import ndimage

    from voxpose_common.voxel_conversions import Grid, surface_voxels
    from voxpose_tracker.ekf.acquisition import AcquisitionParams
    from voxpose_tracker.head import crust_kernel, crust_score_at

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


# -- the steps of acquire, each on its own -------------------------------------------------------

def _carved_studio_frames(motion: str, frames=range(0, 40, 8)):
    """(true forward, true joints, Occupied) of frames carved from a studio body's true silhouettes."""
    from voxpose_carving.carve import VoxelCarver
    from voxpose_common.camera_models import make_camera
    from voxpose_sim.record import RecordingSpec, body_at
    from voxpose_sim.studio import default_rig, make_view, render
    from voxpose_tracker.head import Occupied

    rig = default_rig()
    views = [make_view(c) for c in rig.cameras]
    carver = VoxelCarver([make_camera(c) for c in rig.cameras], *STUDIO_VOLUME, 0.05)
    spec = RecordingSpec("t", motion=motion, frames=40, empty_frames=0)
    out = []
    for k in frames:
        fwd, joints, caps = body_at(spec, k)
        grid = carver.carve({c.name: render(v, caps)[1] for c, v in zip(rig.cameras, views, strict=True)})
        idx = grid.occupied_indices()
        out.append((fwd, joints, Occupied(grid, idx, grid.centres(idx))))
    return out


@pytest.fixture(scope="module")
def studio_frames():
    return _carved_studio_frames("arms") + _carved_studio_frames("walk")


def _steps_to_torso(v, p):
    from voxpose_tracker.ekf.acquisition import fit_torso
    from voxpose_tracker.head import locate_head, locate_neck

    _, head_c = locate_head(v, p)
    is_head = np.linalg.norm(v.centres - head_c, axis=1) <= p.head_diameter_max / 2
    neck = locate_neck(v, is_head)
    return head_c, is_head, neck, fit_torso(v, ~is_head, is_head, neck, p)


def test_head_neck_and_torso_steps_against_the_true_body(studio_frames) -> None:
    """locate_head within 7 cm of the true head centre (measured 4-5 cm: the crust's centre sits
    on a voxel), locate_neck within 8 cm of the true neck (5 cm), fit_torso's voxels centred
    within 5 cm of the true spine's middle (2-3 cm) with its axis within 8 degrees of it (1-3)."""
    from voxpose_tracker.ekf.acquisition import AcquisitionParams

    p = AcquisitionParams()
    for _, j, v in studio_frames:
        head_c, _, neck, torso = _steps_to_torso(v, p)
        hips = 0.5 * (j["hip_left"] + j["hip_right"])
        spine = (j["neck"] - hips) / np.linalg.norm(j["neck"] - hips)
        assert np.linalg.norm(head_c - j["head"]) < 0.07
        assert np.linalg.norm(neck - j["neck"]) < 0.08
        assert np.linalg.norm(v.centres[torso.voxels].mean(0) - 0.5 * (j["neck"] + hips)) < 0.05
        assert np.degrees(np.arccos(torso.R[:, 2] @ spine)) < 8
        assert not (torso.voxels & torso.pelvis).any()
        np.testing.assert_allclose(torso.R.T @ torso.R, np.eye(3), atol=1e-9)


def test_neck_is_the_mean_of_head_voxels_touching_the_body() -> None:
    """Against a direct loop over the 26 neighbours of every head voxel."""
    from voxpose_common.voxel_conversions import Grid
    from voxpose_tracker.head import Occupied, locate_neck

    rng = np.random.default_rng(5)
    occ = np.zeros((12, 12, 20), bool)
    occ[4:8, 4:8, 0:12] = True  # a body
    occ[3:9, 3:9, 12:17] = rng.random((6, 6, 5)) > 0.3  # a head on it
    grid = Grid(occ, np.zeros(3), 0.05)
    idx = grid.occupied_indices()
    v = Occupied(grid, idx, grid.centres(idx))
    is_head = idx[:, 2] >= 12
    head = {tuple(i) for i in idx[is_head]}
    body = {tuple(i) for i in idx[~is_head]}
    touching = [k for k, i in enumerate(idx) if is_head[k] and any(
        (i[0] + a, i[1] + b, i[2] + c) in body for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1))]
    assert touching and len(head) > len(touching)
    np.testing.assert_allclose(locate_neck(v, is_head), v.centres[touching].mean(axis=0))
    alone = Occupied(grid, idx[is_head], v.centres[is_head])  # no body: the head's lowest voxel
    assert locate_neck(alone, np.ones(len(alone.idx), bool))[2] == v.centres[is_head][:, 2].min()


def test_limbs_step_finds_two_arms_and_two_legs_where_they_join_the_torso(studio_frames) -> None:
    """Two arms and two legs, disjoint, none of the head's, torso's or pelvis's voxels; each arm
    reaches one true wrist and each leg one true ankle (a voxel within 10 cm), the two of a kind
    different ones; an arm joins the torso above the true hips, a leg below them (its joint is
    where it touches the torso: within 35 cm of the true shoulder or hip, measured <= 33 cm)."""
    from voxpose_tracker.ekf.acquisition import AcquisitionParams, find_limbs

    p = AcquisitionParams()
    for _, j, v in studio_frames:
        _, is_head, _, torso = _steps_to_torso(v, p)
        limbs = find_limbs(v, ~is_head, torso, p)
        assert sorted(limb["kind"] for limb in limbs) == ["arm", "arm", "leg", "leg"]
        hip_z = 0.5 * (j["hip_left"][2] + j["hip_right"][2])
        for kind, near, end in (("arm", "shoulder", "wrist"), ("leg", "hip", "ankle")):
            reached = []
            for limb in (limb for limb in limbs if limb["kind"] == kind):
                assert not (limb["sel"] & (torso.voxels | torso.pelvis | is_head)).any()
                pts = v.centres[limb["sel"]]
                ends = [s for s in ("left", "right") if np.linalg.norm(pts - j[f"{end}_{s}"], axis=1).min() < 0.1]
                assert len(ends) == 1, (kind, ends)
                reached += ends
                assert min(np.linalg.norm(limb["joint"] - j[f"{near}_{s}"]) for s in ("left", "right")) < 0.35
                assert (limb["joint"][2] > hip_z) == (kind == "arm")
            assert sorted(reached) == ["left", "right"]


def test_forward_from_the_feet_whichever_way_the_torso_frame_starts(studio_frames) -> None:
    from voxpose_tracker.ekf.acquisition import AcquisitionParams, facing_from_feet, find_limbs

    p = AcquisitionParams()
    flip = np.diag([-1.0, -1.0, 1.0])
    for fwd, _, v in studio_frames:
        _, is_head, _, torso = _steps_to_torso(v, p)
        limbs = find_limbs(v, ~is_head, torso, p)
        for start in (torso.R, torso.R @ flip):
            R = facing_from_feet(v, limbs, start)
            assert R[:, 0] @ fwd > 0.9
            np.testing.assert_allclose(R[:, 2], torso.R[:, 2])  # only x and y turn
        assert facing_from_feet(v, [limb for limb in limbs if limb["kind"] == "arm"], torso.R) is torso.R  # no feet


def test_left_and_right_follow_the_torso_frame(studio_frames) -> None:
    """name_sides names the limb on the frame's +y side left: with the true facing the true left
    arm and leg; started backwards, either the elbows turn the frame round (and the names are
    right) or the names are mirrored with the frame: never a mix."""
    from voxpose_common.body import UNLABELLED
    from voxpose_tracker.ekf.acquisition import Acquisition, AcquisitionParams, facing_from_feet, find_limbs, name_sides

    p = AcquisitionParams()
    flip = np.diag([-1.0, -1.0, 1.0])
    for _, j, v in studio_frames:
        _, is_head, neck, torso = _steps_to_torso(v, p)
        limbs = find_limbs(v, ~is_head, torso, p)
        R = facing_from_feet(v, limbs, torso.R)
        torso_c = v.centres[torso.voxels].mean(axis=0)
        for start in (R, R @ flip):
            res = Acquisition(1.0)
            labels = np.full(len(v.idx), UNLABELLED, np.uint8)
            before = labels.copy()
            out, R_out = name_sides(v, limbs, res, labels, neck, start, torso_c, p)
            np.testing.assert_array_equal(labels, before)  # the caller's labels are left alone
            right_way = R_out[:, 0] @ R[:, 0] > 0
            for part, a, b in (("upper_arm", "shoulder", "elbow"), ("thigh", "hip", "knee")):
                m = res.parts[f"{part}_left"].centroid
                own = np.linalg.norm(m - 0.5 * (j[f"{a}_left"] + j[f"{b}_left"]))
                other = np.linalg.norm(m - 0.5 * (j[f"{a}_right"] + j[f"{b}_right"]))
                assert (own < other) == right_way, (part, own, other)
            assert set(np.unique(out)) - {UNLABELLED} <= set(range(2, 10))
