"""The varied studio (issue 14): six-channel BVH, retargeting of the Bandai-Namco clips, the
procedural poses, and the seeded suite."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from voxpose_sim.body import Subject, capsules
from voxpose_sim.bvh import forward_kinematics, load_clip, parse_bvh, retarget, skeleton_kind
from voxpose_sim.record import clip_path
from voxpose_sim.variation import (
    CLIPS,
    apply_pose,
    layout_rig,
    placed,
    sequence_joints,
    suite,
)

SIX = """HIERARCHY
ROOT Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Child
  {
    OFFSET 0 5 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.0333333
1 2 3 90 0 0 0 2 0 0 0 0
"""


def test_six_channel_joints_take_their_position_channels() -> None:
    m = parse_bvh(SIX)
    pos, ends = forward_kinematics(m)
    # the root at (1, 2, 3) turned 90 deg about Z; the child's position channels (0, 2, 0) replace
    # its OFFSET (0, 5, 0): (0, 2, 0) turned about Z is (-2, 0, 0)
    np.testing.assert_allclose(pos[0, 1], [-1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(ends[0, 1], [-2, 2, 3], atol=1e-12)


def test_bandai_clip_retargets_with_the_persons_left_on_the_left() -> None:
    m = load_clip(clip_path("dataset-2_raise-up-left-hand_exhausted_001.bvh"))
    assert skeleton_kind(m) == "bandai"
    subject = Subject(height=1.7)
    frames = retarget(m, subject, 15.0).joints
    L = subject.lengths()
    for j in frames:
        np.testing.assert_allclose(np.linalg.norm(j["elbow_left"] - j["shoulder_left"]), L["upper_arm"], rtol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(j["ankle_right"] - j["knee_right"]), L["shank"], rtol=1e-9)
    # the raised hand is the left one, and the left hip is on the left of where the toes point
    top = max(frames, key=lambda j: j["wrist_left"][2])
    assert top["wrist_left"][2] > top["head"][2] > top["wrist_right"][2]
    lat = top["hip_left"] - top["hip_right"]
    toes = 0.5 * (top["toe_left"] + top["toe_right"]) - 0.5 * (top["ankle_left"] + top["ankle_right"])
    assert np.cross(lat, [0.0, 0.0, 1.0]) @ toes > 0  # forward = left x up points along the feet
    assert min(min(j["ankle_left"][2], j["ankle_right"][2]) for j in frames) == L["ankle_z"]


def test_procedural_poses_keep_bone_lengths_and_the_supporting_foot() -> None:
    spec = suite("dev", 30)[5]
    j = sequence_joints(dataclasses.replace(spec, arm_pose="", leg_pose=""))[10]
    bones = [("shoulder", "elbow"), ("elbow", "wrist"), ("hip", "knee"), ("knee", "ankle")]
    for arm, leg in (("guard", "crouch"), ("arms_crossed", "split_stance"), ("hands_on_hips", "lifted_knee")):
        for w in (0.5, 1.0):
            out = apply_pose(j, arm, leg, w)
            for a, b in bones:
                for s in ("left", "right"):
                    np.testing.assert_allclose(np.linalg.norm(out[f"{b}_{s}"] - out[f"{a}_{s}"]),
                                               np.linalg.norm(j[f"{b}_{s}"] - j[f"{a}_{s}"]), rtol=1e-9)
            low = min(out["ankle_left"][2], out["ankle_right"][2])
            assert abs(low - min(j["ankle_left"][2], j["ankle_right"][2])) < 1e-9
    crouched = apply_pose(j, "", "crouch", 1.0)
    assert crouched["head"][2] < j["head"][2] - 0.15


def test_suite_is_fixed_varied_and_its_halves_apart() -> None:
    dev, check = suite("dev", 30), suite("check", 30)
    assert [dataclasses.asdict(s) for s in dev] == [dataclasses.asdict(s) for s in suite("dev", 30)]
    assert not set(CLIPS["dev"]) & set(CLIPS["check"])
    assert not {s.seed for s in dev} & {s.seed for s in check}
    for half in (dev, check):
        assert len({(s.clip, round(s.subject.height, 3), s.layout.kind, s.layout.cameras, round(s.layout.distance, 3))
                    for s in half}) == len(half)
        heights = [s.subject.height for s in half]
        assert 1.50 <= min(heights) < 1.6 and 1.85 < max(heights) <= 1.95
        assert {s.layout.kind for s in half} == {"corners", "walls", "ring"}
        assert {4, 8} <= {s.layout.cameras for s in half}
        assert {15.0, 30.0} == {s.rate_hz for s in half}
        assert max(s.layout.kappa1 for s in half) > 6000
        assert all(3.0 <= s.duration_s <= 6.0 for s in half)


@pytest.mark.slow
def test_placed_sequences_keep_the_person_in_view() -> None:
    from voxpose_common.camera_models import make_camera

    for spec in suite("check", 30)[:6]:
        cams = [make_camera(c) for c in layout_rig(spec.layout).cameras]
        out, frames = placed(spec, cams)
        flags = [f.present for f in frames]
        assert len(frames) == round(out.duration_s * out.rate_hz)
        assert np.mean(flags) >= (0.1 if out.walk_in else 0.9)
        # every capsule of a frame in view projects inside every image
        f = frames[flags.index(True)]
        cams = [make_camera(c) for c in layout_rig(out.layout).cameras]
        for cam in cams:
            uv, z = cam.project(np.concatenate([[c.a, c.b] for c in capsules(out.subject, f.joints)]))
            assert np.all(z > 0) and np.all(uv >= 0) and np.all(uv[:, 0] < cam.width) and np.all(uv[:, 1] < cam.height)
