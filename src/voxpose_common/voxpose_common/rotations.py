"""Rotations and quaternions, one convention for the whole project.

Quaternions are Hamilton quaternions stored scalar first, ``q = [w, x, y, z]`` (numpy arrays),
and rotate column vectors: ``x_world = R(q) @ x_body``. ROS messages (geometry_msgs/Quaternion,
fields x, y, z, w) carry the same four numbers by name: convert with `quaternion_from_msg` and
`quaternion_to_msg`, never by position.
"""

from __future__ import annotations

from typing import Any

import numpy as np

CONVENTION = "wxyz"  # scalar first, Hamilton


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """3x3 matrix of a homogeneous quaternion [w, x, y, z]: a rotation when |q| = 1 (the EKF's
    measurement function uses the homogeneous form; its derivatives are body_model's)."""
    w, x, y, z = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion [w, x, y, z] with w >= 0 (Shepperd's method)."""
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-12))
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quaternion_from_msg(msg: Any) -> np.ndarray:
    """[w, x, y, z] of a geometry_msgs/Quaternion (or anything with x, y, z, w), made unit length.
    Raises ValueError for a zero quaternion."""
    q = np.array([msg.w, msg.x, msg.y, msg.z], float)
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"not a rotation: quaternion (x, y, z, w) = ({msg.x}, {msg.y}, {msg.z}, {msg.w})")
    return q / n


def quaternion_to_msg(q: np.ndarray, msg: Any) -> Any:
    """Set a geometry_msgs/Quaternion's fields from [w, x, y, z]; returns msg."""
    msg.w, msg.x, msg.y, msg.z = (float(v) for v in q)
    return msg


def perpendicular(axis: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to the unit vector `axis`."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e = ref - (ref @ axis) * axis
    return e / np.linalg.norm(e)


def frame_from_axes(z: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """The right-handed frame (columns x, y, z) with the direction of `z` and x as near `x_hint`
    as possible (any perpendicular x when `x_hint` is along z)."""
    z = z / np.sqrt(z @ z)
    x = x_hint - (x_hint @ z) * z
    n = np.sqrt(x @ x)
    x = perpendicular(z) if n < 1e-6 else x / n
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]])
    return np.stack([x, y, z], axis=1)
