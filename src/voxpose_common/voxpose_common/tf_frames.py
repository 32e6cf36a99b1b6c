"""TF frames of the rig's cameras and of the tracked body (no rclpy; messages are duck-typed).

The world is the rig's `frame_id` (REP 103 / 105: metres, z up); each camera's frame is its
optical frame (`CameraSpec.frame_id`: x right, y down, z forward). A rig file holds world ->
camera (x_c = R x_w + T), so the camera's pose in the world is rotation R^T, translation -R^T T.

The body's frames all hang from the world (a flat tree): one per joint, `<prefix>joint/<name>`,
at the joint's position with the world's axes, and one per part, `<prefix>part/<name>`, at the
part's centroid with its local frame (z the part's long axis). A flat tree keeps every frame the
BodyPose's own numbers, so a part or joint not estimated in a frame leaves no other frame without
its parent. Only a pose that is tracking or (re-)initializing has frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from voxpose_common.rig import Rig
from voxpose_common.rotations import matrix_to_quaternion, quaternion_from_msg, quaternion_to_matrix, quaternion_to_msg

DEFAULT_PREFIX = "body/"
# BodyPose.STATE_INITIALIZING and STATE_TRACKING: the states whose pose becomes frames
STATES_WITH_FRAMES = (1, 2)


@dataclass(frozen=True)
class Frame:
    """One transform: the child frame's pose in the parent frame."""

    parent: str
    child: str
    translation: np.ndarray  # (3,) m: the child's origin in the parent frame
    rotation: np.ndarray  # (4,) [w, x, y, z]: the child's axes in the parent frame

    def apply(self, point_in_child: np.ndarray) -> np.ndarray:
        """A point given in the child frame, in the parent frame."""
        return quaternion_to_matrix(self.rotation) @ np.asarray(point_in_child, float) + self.translation


def joint_frame(prefix: str, joint: str) -> str:
    """The TF frame of a joint (`body/joint/wrist_right`)."""
    return f"{prefix}joint/{joint}"


def part_frame(prefix: str, part: str) -> str:
    """The TF frame of a body part (`body/part/torso`)."""
    return f"{prefix}part/{part}"


def camera_frames(rig: Rig) -> list[Frame]:
    """World -> each camera's optical frame (what /tf_static carries)."""
    out = []
    for cam in rig.cameras:
        out.append(Frame(rig.frame_id, cam.frame_id, -cam.R.T @ cam.T, matrix_to_quaternion(cam.R.T)))
    return out


def body_frames(pose: Any, prefix: str = DEFAULT_PREFIX) -> list[Frame]:
    """World (the pose's header frame) -> each joint and part of a BodyPose that is tracking or
    initializing; [] for any other state (what /tf carries)."""
    if int(pose.tracking_state) not in STATES_WITH_FRAMES:
        return []
    world = pose.header.frame_id
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    out = [Frame(world, joint_frame(prefix, name), np.array([p.x, p.y, p.z], float), identity)
           for name, p in zip(pose.joint_names, pose.joint_positions, strict=True)]
    for part in pose.parts:
        c = part.pose.position
        out.append(Frame(world, part_frame(prefix, part.name), np.array([c.x, c.y, c.z], float),
                         quaternion_from_msg(part.pose.orientation)))
    return out


def fill_transform(msg: Any, frame: Frame, stamp: Any) -> Any:
    """A geometry_msgs/TransformStamped (given, filled and returned) from a frame and a stamp."""
    msg.header.stamp = stamp
    msg.header.frame_id = frame.parent
    msg.child_frame_id = frame.child
    t = msg.transform.translation
    t.x, t.y, t.z = (float(v) for v in frame.translation)
    quaternion_to_msg(frame.rotation, msg.transform.rotation)
    return msg


def frame_of(msg: Any) -> Frame:
    """The frame a geometry_msgs/TransformStamped holds (the inverse of fill_transform)."""
    t, q = msg.transform.translation, msg.transform.rotation
    return Frame(msg.header.frame_id, msg.child_frame_id, np.array([t.x, t.y, t.z], float),
                 np.array([q.w, q.x, q.y, q.z], float))
