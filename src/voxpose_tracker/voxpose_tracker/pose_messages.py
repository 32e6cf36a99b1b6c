"""BodyPose, RViz markers and TF frames from a tracker's result (contract section 4); message
classes only, no rclpy."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, TransformStamped
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from voxpose_common.body import JOINT_NAMES, PART_COLOURS_RGB, PART_ID, PARTS, REGION_NAMES, REGIONS, SKELETON
from voxpose_common.rotations import quaternion_to_msg
from voxpose_common.tf_frames import Frame, fill_transform
from voxpose_msgs.msg import BodyPart, BodyPose
from voxpose_tracker.contract import LEVEL_FULL, LEVEL_INTERMEDIATE, TrackResult


def pose_message(res: TrackResult, header, voxel_count: int, cameras_used: int) -> BodyPose:
    """BodyPose (contract section 4) from a tracker result: the model's parts at each region's level
    (full: its two parts; intermediate: one part for the whole limb, PART_ARM_LEFT ...; coarse:
    none, the limb is in the torso blob) and its joints (a coarse region's distal joints are not
    estimated); parts flagged `measured` when voxels measured them."""
    msg = BodyPose(header=header)
    msg.tracking_state = res.state
    msg.head_score = float(res.head_score)
    msg.voxel_count = int(voxel_count)
    msg.unexplained_fraction = float(res.unexplained_fraction)
    msg.cameras_used = int(cameras_used)
    cfg, centroids = res.config, res.centroids
    if cfg is None or centroids is None or not res.joints:
        return msg
    levels = res.levels or dict.fromkeys(REGION_NAMES, LEVEL_FULL)
    hidden = {PART_ID[n] for r in REGIONS if levels[r.name] != LEVEL_FULL for n in (r.upper, r.lower)}
    for spec in PARTS:
        i = spec.id
        if i in hidden:
            continue
        part = BodyPart(name=spec.name, id=i, shape=spec.shape)
        _fill_part(part, centroids[i], cfg.q[i], cfg.l[i])
        part.voxel_count = int(res.measured.get(i, 0))
        part.measured = i in res.measured
        if i in res.covariance:
            part.covariance_diagonal = [float(v) for v in res.covariance[i]]
        msg.parts.append(part)
    for region in REGIONS:
        if levels[region.name] == LEVEL_INTERMEDIATE:  # one part for the whole (straight) limb
            u, lo = PART_ID[region.upper], PART_ID[region.lower]
            lu, ll = cfg.l[u, 2], cfg.l[lo, 2]
            part = BodyPart(name=region.name, id=PART_ID[region.name], shape=BodyPart.SHAPE_CYLINDER)
            c = (lu * centroids[u] + ll * centroids[lo]) / (lu + ll)
            _fill_part(part, c, cfg.q[u], np.array([cfg.l[u, 0], cfg.l[u, 1], lu + ll]))
            part.voxel_count = int(res.measured.get(u, 0) + res.measured.get(lo, 0))
            part.measured = part.voxel_count > 0
            msg.parts.append(part)
    for name in JOINT_NAMES:
        if name in res.joints:
            msg.joint_names.append(name)
            p = res.joints[name]
            msg.joint_positions.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
    msg.region_names = list(REGION_NAMES)
    msg.region_levels = [int(levels.get(r, LEVEL_FULL)) for r in REGION_NAMES]
    return msg


def _fill_part(part: BodyPart, centroid: np.ndarray, q: np.ndarray, half: np.ndarray) -> None:
    part.pose.position.x, part.pose.position.y, part.pose.position.z = (float(v) for v in centroid)
    quaternion_to_msg(q / np.linalg.norm(q), part.pose.orientation)
    part.half_lengths.x, part.half_lengths.y, part.half_lengths.z = (float(v) for v in half)


def marker_array(pose: BodyPose) -> MarkerArray:
    """RViz markers: each part as an ellipsoid (sphere marker) or cylinder, the joints and the
    skeleton; a DELETEALL first so that parts of a lost model disappear."""
    out = MarkerArray()
    out.markers.append(Marker(header=pose.header, action=Marker.DELETEALL))
    for part in pose.parts:
        m = Marker(header=pose.header, ns="parts", id=int(part.id), action=Marker.ADD)
        m.type = Marker.SPHERE if part.shape == BodyPart.SHAPE_ELLIPSOID else Marker.CYLINDER
        m.pose = part.pose
        m.scale.x, m.scale.y, m.scale.z = 2 * part.half_lengths.x, 2 * part.half_lengths.y, 2 * part.half_lengths.z
        r, g, b = PART_COLOURS_RGB[part.id % len(PART_COLOURS_RGB)]
        m.color.r, m.color.g, m.color.b, m.color.a = float(r), float(g), float(b), 0.6 if part.measured else 0.3
        out.markers.append(m)
    if pose.joint_names:
        joints = dict(zip(pose.joint_names, pose.joint_positions, strict=True))
        pts = Marker(header=pose.header, ns="joints", id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
        pts.scale.x = pts.scale.y = pts.scale.z = 0.04
        pts.color.r, pts.color.g, pts.color.b, pts.color.a = 0.1, 0.1, 0.1, 1.0
        pts.pose.orientation.w = 1.0
        pts.points = list(pose.joint_positions)
        lines = Marker(header=pose.header, ns="skeleton", id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        lines.scale.x = 0.015
        lines.color.r, lines.color.g, lines.color.b, lines.color.a = 1.0, 1.0, 1.0, 1.0
        lines.pose.orientation.w = 1.0
        for a, b in SKELETON:
            if a in joints and b in joints:
                lines.points += [joints[a], joints[b]]
        out.markers += [pts, lines]
    return out


def tf_message(frames: list[Frame], stamp) -> TFMessage:
    """A tf2_msgs/TFMessage of the frames (voxpose_common.tf_frames), every transform stamped `stamp`."""
    return TFMessage(transforms=[fill_transform(TransformStamped(), f, stamp) for f in frames])
