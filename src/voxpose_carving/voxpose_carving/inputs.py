"""Carving's run-time calibration input, checked before it replaces a camera's: extrinsics
(geometry_msgs/TransformStamped on <camera>/extrinsics) and intrinsics (sensor_msgs/CameraInfo).
Duck typed over the messages; no ROS. Each function raises ValueError with the reason."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from voxpose_common.rig import CameraSpec
from voxpose_common.rotations import quaternion_from_msg, quaternion_to_matrix

MAX_FOCAL_PX = 1e6  # a focal length beyond this many pixels is no lens
MAX_DISTORTION = 100.0  # plumb_bob coefficients beyond this are no lens either


def extrinsics_from(transform: Any, max_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, T) of a geometry_msgs/Transform (world -> camera, x_c = R x_w + T): a finite, non-zero
    rotation and a finite translation of at most max_distance metres (|T| is the camera centre's
    distance from the world origin)."""
    R = quaternion_to_matrix(quaternion_from_msg(transform.rotation))
    t = transform.translation
    T = np.array([t.x, t.y, t.z], float)
    if not np.all(np.isfinite(T)):
        raise ValueError(f"translation ({t.x}, {t.y}, {t.z}) is not finite")
    largest = float(np.abs(T).max())
    distance = largest * float(np.linalg.norm(T / largest)) if largest > 0 else 0.0  # no overflow at 1e300
    if distance > max_distance:
        raise ValueError(f"translation puts the camera {distance:.3g} m from the world origin (max_camera_distance "
                         f"{max_distance:g} m)")
    return R, T


def intrinsics_from(info: Any, spec: CameraSpec) -> tuple[np.ndarray, list[float]]:
    """(K, D[:5]) of a sensor_msgs/CameraInfo for the rig camera `spec`: plumb_bob (or no model),
    the camera's size, an upper-triangular K with finite positive focal lengths and its principal
    point within the image's width and height of it, finite distortion coefficients."""
    if info.distortion_model not in ("plumb_bob", "") or int(info.width) != spec.width \
            or int(info.height) != spec.height:
        raise ValueError(f"{info.distortion_model or 'no model'} {info.width}x{info.height}, the rig's camera is "
                         f"plumb_bob {spec.width}x{spec.height}")
    K = np.asarray(info.k, float)
    D = [float(v) for v in info.d] or [0.0] * 5
    if K.size != 9 or not np.all(np.isfinite(K)) or not all(math.isfinite(v) for v in D):
        raise ValueError("K or D is not finite (or K not 9 numbers)")
    K = K.reshape(3, 3)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (0 < fx <= MAX_FOCAL_PX and 0 < fy <= MAX_FOCAL_PX) or abs(K[0, 1]) > fx \
            or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise ValueError(f"K {K.ravel().tolist()} is not a camera matrix (focal lengths in (0, {MAX_FOCAL_PX:g}] px, "
                         "last row 0 0 1)")
    if not (-spec.width <= cx <= 2 * spec.width and -spec.height <= cy <= 2 * spec.height):
        raise ValueError(f"principal point ({cx:g}, {cy:g}) px is far outside the {spec.width}x{spec.height} image")
    if len(D) not in (4, 5, 8) or max(abs(v) for v in D) > MAX_DISTORTION:
        raise ValueError(f"D {D} is not plumb_bob coefficients (4, 5 or 8 of at most {MAX_DISTORTION:g})")
    return K, D[:5]
