"""The BVH parser and forward kinematics against a hand-computed two-bone example."""

from __future__ import annotations

import numpy as np

from voxpose_sim.bvh import forward_kinematics, parse_bvh, to_world

BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Knee
  {
    OFFSET 0 -0.4 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -0.4 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 0.9 0 0 0 0 0 0 0
0 0.9 0 90 0 0 0 0 -90
"""


def test_parse_and_forward_kinematics_by_hand() -> None:
    m = parse_bvh(BVH)
    assert [j.name for j in m.joints] == ["Hips", "Knee"] and m.joints[1].parent == 0
    assert m.frames.shape == (2, 9) and m.frame_time == 0.5
    pos, ends = forward_kinematics(m)
    np.testing.assert_allclose(pos[0, 1], [1, 0.5, 0], atol=1e-12)
    np.testing.assert_allclose(ends[0, 1], [1, 0.1, 0], atol=1e-12)
    # frame 1: hips rotated +90 deg about Z: the knee offset (0,-0.4,0) becomes (0.4, 0, 0);
    # the knee's -90 deg about X turns its end site (0,-0.4,0) into (0,0,0.4) before the hips' Z turn
    np.testing.assert_allclose(pos[1, 1], [0.4, 0.9, 0], atol=1e-12)
    np.testing.assert_allclose(ends[1, 1], [0.4, 0.9, 0.4], atol=1e-12)
    # Y up -> Z up: (x, y, z)_w = (z, x, y)_bvh
    np.testing.assert_allclose(to_world(pos[0, 1]), [0, 1, 0.5])
