"""The project's one quaternion convention ([w, x, y, z], Hamilton) against SciPy's Rotation
(an independent implementation, scalar last), and the message conversions by field name."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from voxpose_common.rotations import (
    matrix_to_quaternion,
    quaternion_from_msg,
    quaternion_to_matrix,
    quaternion_to_msg,
)


def test_against_scipy_and_round_trip() -> None:
    rots = Rotation.random(200, random_state=1)
    # rotations of about pi, where Shepperd's method leaves the trace branch
    rots = Rotation.concatenate([rots, Rotation.from_rotvec(np.pi * np.eye(3)), Rotation.from_rotvec([0, 0, 3.1])])
    for r in rots:
        x, y, z, w = r.as_quat()  # scipy: scalar last
        q = np.array([w, x, y, z])
        np.testing.assert_allclose(quaternion_to_matrix(q), r.as_matrix(), atol=1e-12)
        back = matrix_to_quaternion(r.as_matrix())
        assert back[0] >= 0 and abs(np.linalg.norm(back) - 1) < 1e-12
        np.testing.assert_allclose(back, q if q[0] >= 0 else -q, atol=1e-9)


def test_homogeneous_form_scales_with_the_norm() -> None:
    q = np.array([0.3, -0.5, 0.2, 0.7])
    np.testing.assert_allclose(quaternion_to_matrix(2.0 * q), 4.0 * quaternion_to_matrix(q))


def test_messages_by_field_name() -> None:
    msg = SimpleNamespace(x=0.0, y=0.0, z=2.0, w=0.0)  # 180 degrees about z, not unit length
    q = quaternion_from_msg(msg)
    np.testing.assert_allclose(q, [0, 0, 0, 1])
    np.testing.assert_allclose(quaternion_to_matrix(q), np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    out = quaternion_to_msg(np.array([0.5, 0.5, -0.5, 0.5]), SimpleNamespace())
    assert (out.w, out.x, out.y, out.z) == (0.5, 0.5, -0.5, 0.5)
    with pytest.raises(ValueError, match="not a rotation"):
        quaternion_from_msg(SimpleNamespace(x=0.0, y=0.0, z=0.0, w=0.0))
