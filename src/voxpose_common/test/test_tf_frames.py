"""TF frames of the rig's cameras and the tracked body (voxpose_common.tf_frames)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest

from voxpose_common.camera_models import make_camera
from voxpose_common.rig import load_rig
from voxpose_common.rotations import matrix_to_quaternion, quaternion_to_matrix
from voxpose_common.tf_frames import body_frames, camera_frames, fill_transform, frame_of, joint_frame, part_frame

RIG = Path(__file__).resolve().parents[3] / "bags" / "slow" / "rig.yaml"


def test_a_camera_frame_is_the_cameras_pose_in_the_world() -> None:
    """x_c = R x_w + T in the rig; the frame maps x_c back to x_w, its origin is the optical
    centre, and a point on its z axis projects to the principal point (the camera model itself)."""
    rig = load_rig(RIG)
    frames = camera_frames(rig)
    assert [(f.parent, f.child) for f in frames] == [(rig.frame_id, c.frame_id) for c in rig.cameras]
    rng = np.random.default_rng(0)
    for cam, f in zip(rig.cameras, frames, strict=True):
        x_w = rng.uniform(-1, 1, 3)
        np.testing.assert_allclose(f.apply(cam.R @ x_w + cam.T), x_w, atol=1e-9)
        np.testing.assert_allclose(f.translation, cam.centre, atol=1e-9)
        uv, depth = make_camera(cam).project(f.apply(np.array([0.0, 0.0, 3.0]))[None])
        cx, cy = (cam.intrinsics["cx"], cam.intrinsics["cy"]) if cam.model == "tsai" else cam.intrinsics["K"][:2, 2]
        np.testing.assert_allclose(uv[0], (cx, cy), atol=1e-6)
        assert depth[0] == pytest.approx(3.0)
        assert f.child.endswith("_optical_frame")


def _pose(state: int) -> NS:
    rot = quaternion_to_matrix(np.array([np.cos(0.3), np.sin(0.3), 0.0, 0.0]))
    w, x, y, z = matrix_to_quaternion(rot)
    part = NS(name="thigh_left", pose=NS(position=NS(x=0.1, y=0.2, z=0.7), orientation=NS(x=x, y=y, z=z, w=w)))
    return NS(tracking_state=state, header=NS(frame_id="world"), parts=[part],
              joint_names=["head", "knee_left"], joint_positions=[NS(x=0.0, y=0.1, z=1.7), NS(x=0.1, y=0.25, z=0.5)])


def test_a_tracked_pose_has_a_frame_per_joint_and_part() -> None:
    frames = {f.child: f for f in body_frames(_pose(2), "person/")}
    assert set(frames) == {joint_frame("person/", "head"), joint_frame("person/", "knee_left"),
                           part_frame("person/", "thigh_left")} == {"person/joint/head", "person/joint/knee_left",
                                                                      "person/part/thigh_left"}
    assert all(f.parent == "world" for f in frames.values())
    np.testing.assert_allclose(frames["person/joint/knee_left"].apply(np.zeros(3)), (0.1, 0.25, 0.5))
    np.testing.assert_allclose(frames["person/joint/head"].rotation, (1, 0, 0, 0))
    # the part's local z axis (its long axis) is its rotation's third column
    thigh = frames["person/part/thigh_left"]
    expected = np.array([0.1, 0.2, 0.7]) + quaternion_to_matrix(np.array([np.cos(0.3), np.sin(0.3), 0, 0]))[:, 2]
    np.testing.assert_allclose(thigh.apply(np.array([0.0, 0.0, 1.0])), expected, atol=1e-12)


@pytest.mark.parametrize("state", [0, 3])
def test_a_pose_without_a_person_or_lost_has_no_frames(state: int) -> None:
    assert body_frames(_pose(state)) == []
    assert len(body_frames(_pose(1))) == 3  # initializing: the model acquired in this frame


def test_a_transform_message_holds_the_frame() -> None:
    f = body_frames(_pose(2))[-1]
    msg = NS(header=NS(stamp=None, frame_id=""), child_frame_id="",
             transform=NS(translation=NS(x=0, y=0, z=0), rotation=NS(x=0, y=0, z=0, w=0)))
    back = frame_of(fill_transform(msg, f, "t"))
    assert (back.parent, back.child, msg.header.stamp) == (f.parent, f.child, "t")
    np.testing.assert_allclose(back.translation, f.translation)
    np.testing.assert_allclose(back.rotation, f.rotation)
