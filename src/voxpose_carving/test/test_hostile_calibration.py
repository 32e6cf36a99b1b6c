"""Hostile run-time calibration (issue 32): extrinsics with a NaN, infinite or absurd translation
and CameraInfo that is no camera are refused with the reason; (property-based) whatever the
message, either a ValueError or a rotation, a translation and a camera matrix carving can use; new
intrinsics replace one camera's tables only, as a carver built with them carves."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from voxpose_carving.carve import VoxelCarver
from voxpose_carving.inputs import extrinsics_from, intrinsics_from
from voxpose_common.camera_models import make_camera
from voxpose_common.rig import STUDIO_VOLUME, CameraSpec, load_rig
from voxpose_common.rotations import matrix_to_quaternion

RIG = load_rig(Path(__file__).resolve().parents[3] / "bags" / "slow" / "rig.yaml")


def transform(T, q_wxyz=(1.0, 0.0, 0.0, 0.0)) -> SimpleNamespace:
    w, x, y, z = q_wxyz
    return SimpleNamespace(translation=SimpleNamespace(x=T[0], y=T[1], z=T[2]),
                           rotation=SimpleNamespace(x=x, y=y, z=z, w=w))


def camera_info(spec: CameraSpec, **changes) -> SimpleNamespace:
    f = spec.camera_info_fields()
    info = SimpleNamespace(width=f["width"], height=f["height"], distortion_model=f["distortion_model"],
                           k=list(f["k"]), d=list(f["d"]))
    for key, value in changes.items():
        setattr(info, key, value)
    return info


def test_the_rigs_own_extrinsics_pass_unchanged() -> None:
    cam = RIG.cameras[0]
    R, T = extrinsics_from(transform(cam.T, matrix_to_quaternion(cam.R)), 1000.0)
    np.testing.assert_allclose(R, cam.R, atol=1e-12)
    np.testing.assert_array_equal(T, cam.T)


@pytest.mark.parametrize(("T", "needle"), [
    ((math.nan, 0.0, 3.9), r"translation \(nan, 0.0, 3.9\) is not finite"),
    ((0.0, math.inf, 3.9), "is not finite"),
    ((1e300, 0.0, 0.0), r"translation puts the camera 1e\+300 m from the world origin \(max_camera_distance 1000 m\)"),
    ((0.0, 0.0, 2000.0), "puts the camera 2e\\+03 m from the world origin"),
])
def test_a_nan_infinite_or_absurd_translation_is_refused(T, needle) -> None:
    with pytest.raises(ValueError, match=needle):
        extrinsics_from(transform(T), 1000.0)


def test_a_bad_rotation_is_refused() -> None:
    for q in ((0.0, 0.0, 0.0, 0.0), (math.nan, 1.0, 0.0, 0.0), (math.inf, 0.0, 0.0, 0.0)):
        with pytest.raises(ValueError, match="not a rotation"):
            extrinsics_from(transform((0.0, 0.0, 3.0), q), 1000.0)


@pytest.mark.parametrize(("changes", "needle"), [
    ({"k": [math.nan] + [0.0] * 8}, "K or D is not finite"),
    ({"d": [math.inf, 0, 0, 0, 0]}, "K or D is not finite"),
    ({"k": [0.0, 0, 160, 0, 300, 120, 0, 0, 1]}, "is not a camera matrix"),
    ({"k": [300.0, 0, 160, 0, 300, 120, 0, 0, 0]}, "is not a camera matrix"),
    ({"k": [1e9, 0, 160, 0, 1e9, 120, 0, 0, 1]}, "is not a camera matrix"),
    ({"k": [300.0, 0, 1e7, 0, 300, 120, 0, 0, 1]}, r"principal point \(1e\+07, 120\) px is far outside"),
    ({"d": [1e6, 0, 0, 0, 0]}, "is not plumb_bob coefficients"),
    ({"width": 640}, "plumb_bob 640x240, the rig's camera is plumb_bob 320x240"),
    ({"distortion_model": "equidistant"}, "equidistant"),
])
def test_camera_info_that_is_no_camera_is_refused(changes, needle) -> None:
    with pytest.raises(ValueError, match=needle):
        intrinsics_from(camera_info(RIG.cameras[0], **changes), RIG.cameras[0])


def test_new_intrinsics_replace_one_cameras_tables_as_a_fresh_carver_would() -> None:
    cams = [make_camera(c) for c in RIG.cameras]
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.1)
    spec = RIG.cameras[1]
    K, D = intrinsics_from(camera_info(spec), spec)
    pinhole = CameraSpec(spec.name, spec.width, spec.height, "pinhole", {"K": K, "D": D}, spec.R, spec.T)
    carver.set_camera(make_camera(pinhole))
    fresh = VoxelCarver([make_camera(pinhole) if c.name == spec.name else make_camera(c) for c in RIG.cameras],
                        *STUDIO_VOLUME, voxel_size=0.1)
    sils = {c.name: np.zeros((c.height, c.width), np.uint8) for c in RIG.cameras}
    for s in sils.values():
        s[60:200, 120:200] = 255
    np.testing.assert_array_equal(carver.carve(sils).occupancy, fresh.carve(sils).occupancy)
    with pytest.raises(ValueError, match="not a camera of this carver"):
        carver.set_camera(make_camera(CameraSpec("cam9", 320, 240, "pinhole", {"K": K, "D": D}, spec.R, spec.T)))


def test_a_rig_of_more_cameras_than_a_voxel_grid_counts_is_refused() -> None:
    cams = [make_camera(CameraSpec(f"c{i}", 4, 4, "pinhole", {"K": np.eye(3), "D": [0.0] * 5}, np.eye(3),
                                   np.array([0.0, 0.0, 5.0]))) for i in range(256)]
    with pytest.raises(ValueError, match="256 cameras: a VoxelGrid counts at most 255"):
        VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=0.5)


# -- property-based -------------------------------------------------------------------------------

any_float = st.floats(allow_nan=True, allow_infinity=True)
PROPERTY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(st.tuples(any_float, any_float, any_float), st.tuples(any_float, any_float, any_float, any_float))
def test_any_transform_is_refused_or_a_rotation_and_a_sane_translation(T, q) -> None:
    try:
        R, t = extrinsics_from(transform(T, q), 1000.0)
    except ValueError:
        return
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) > 0 and np.all(np.isfinite(t)) and np.linalg.norm(t) <= 1000.0


@PROPERTY
@given(st.lists(any_float, min_size=9, max_size=9), st.lists(any_float, max_size=9),
       st.sampled_from([320, 640, 0]), st.sampled_from(["plumb_bob", "", "rational_polynomial"]),
       st.sets(st.integers(0, 8), max_size=9))
def test_any_camera_info_is_refused_or_a_camera_carving_can_use(k, d, width, model, keep) -> None:
    """Random numbers in some entries of the rig camera's own K (the others kept)."""
    spec = RIG.cameras[0]
    own = camera_info(spec)
    K = [own.k[i] if i in keep else k[i] for i in range(9)]
    try:
        K3, D = intrinsics_from(camera_info(spec, k=K, d=d, width=width, distortion_model=model), spec)
    except ValueError:
        return
    cam = make_camera(CameraSpec(spec.name, spec.width, spec.height, "pinhole", {"K": K3, "D": D}, spec.R, spec.T))
    uv, z = cam.project(np.array([[0.0, 0.0, 1.0]]))
    assert np.all(np.isfinite(uv)) and np.all(np.isfinite(z))
