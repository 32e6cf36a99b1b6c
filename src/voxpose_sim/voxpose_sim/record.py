"""Render a recording into a rosbag2 (mcap, zstd) with ground truth, and write its rig file beside it.

Topics per camera: /<cam>/image_raw (rgb8), /<cam>/camera_info, /<cam>/silhouette_truth (mono8,
255 = person), /<cam>/shadow_truth (mono8, 255 = background the cast shadow darkened);
and /ground_truth/body_pose (voxpose_msgs/BodyPose: the 10 parts and the 14 joints).
CameraInfo carries the plumb_bob approximation of the Tsai model: fx = sx f / dx, fy = f / dy,
(cx, cy) = (C_x, C_y), D = [-kappa1 f^2, 0, 0, 0, 0] (first order inverse of eq. 1).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import BagWriter, make_msg
from voxpose_common.body import PART_ID
from voxpose_common.rig import Rig, save_rig
from voxpose_sim.body import Subject, capsules, inside_capsules, skeleton
from voxpose_sim.motion import MOTIONS
from voxpose_sim.studio import default_rig, make_view, render
from voxpose_sim.truth import joints_truth, parts_truth

START_NS = 1_700_000_000_000_000_000


@dataclass
class RecordingSpec:
    name: str
    motion: str = "slow"
    frames: int = 60  # frames with the person, after the empty ones
    empty_frames: int = 20
    rate_hz: float = 15.0
    cameras: int = 4
    width: int = 320
    height: int = 240
    height_m: float = 1.75
    seed: int = 0
    noise_sigma: float = 2.0
    flicker: float = 0.01


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2 * np.sqrt(1 + t)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def _image(stamp_ns: int, frame: str, arr: np.ndarray, enc: str):
    msg = make_msg("sensor_msgs/msg/Image", encoding=enc, height=arr.shape[0], width=arr.shape[1],
                   step=arr.shape[1] * (3 if arr.ndim == 3 else 1), data=np.ascontiguousarray(arr).reshape(-1))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame
    return msg


def _camera_info(stamp_ns: int, cam, frame: str):
    p = cam.intrinsics
    fx, fy = p["sx"] * p["f"] / p["dx"], p["f"] / p["dy"]
    K = np.array([fx, 0, p["cx"], 0, fy, p["cy"], 0, 0, 1], float)
    P = np.array([fx, 0, p["cx"], 0, 0, fy, p["cy"], 0, 0, 0, 1, 0], float)
    msg = make_msg("sensor_msgs/msg/CameraInfo", width=cam.width, height=cam.height, distortion_model="plumb_bob",
                   d=np.array([-p["kappa1"] * p["f"] ** 2, 0, 0, 0, 0], float), k=K, r=np.eye(3).ravel(), p=P)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame
    return msg


def truth_pose_msg(stamp_ns: int, frame_id: str, joints: dict, heading: float, height: float, present: bool):
    pose = make_msg("voxpose_msgs/msg/BodyPose")
    pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    pose.header.frame_id = frame_id
    if not present:
        pose.tracking_state = 0
        return pose
    pose.tracking_state = 2
    for name, (c, R, hl, shape) in parts_truth(joints, heading, height).items():
        part = make_msg("voxpose_msgs/msg/BodyPart", name=name, id=PART_ID[name], shape=shape, measured=True)
        part.pose.position.x, part.pose.position.y, part.pose.position.z = (float(v) for v in c)
        q = rotation_to_quaternion(R)
        o = part.pose.orientation
        o.w, o.x, o.y, o.z = (float(v) for v in q)
        part.half_lengths.x, part.half_lengths.y, part.half_lengths.z = (float(v) for v in hl)
        pose.parts.append(part)
    for name, p in joints_truth(joints):
        pose.joint_names.append(name)
        pose.joint_positions.append(make_msg("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]), z=float(p[2])))
    return pose


def body_at(spec: RecordingSpec, k: int):
    """Pose parameters, joints and capsules (empty before the person enters) of frame k."""
    subject = Subject(height=spec.height_m)
    p = MOTIONS[spec.motion]((k - spec.empty_frames) / spec.rate_hz)
    joints = skeleton(subject, p)
    return p, joints, (capsules(subject, joints) if k >= spec.empty_frames else [])


def spec_from_rig(rig: Rig, name: str = "") -> RecordingSpec:
    """The recording spec that a studio rig file's 'recording' section describes."""
    r = rig.extra.get("recording")
    if not r:
        raise ValueError("this rig file does not describe a studio recording")
    return RecordingSpec(name, motion=r["motion"], frames=r["frames"] - r["empty_frames"],
                         empty_frames=r["empty_frames"], rate_hz=r["rate_hz"], height_m=r["subject_height_m"],
                         seed=r["seed"])


def truth_occupancy(spec: RecordingSpec, stamp_ns: int, origin: np.ndarray, shape: tuple[int, int, int],
                    voxel_size: float) -> np.ndarray:
    """Ground-truth occupancy (voxel centre inside the body) at any voxel size, for a frame stamp."""
    k = int(round((stamp_ns - START_NS) * spec.rate_hz / 1e9))
    _, _, caps = body_at(spec, k)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    centres = origin + (idx + 0.5) * voxel_size
    return (inside_capsules(centres, caps) >= 0).reshape(shape)


def record(spec: RecordingSpec, out_dir: Path, rig: Rig | None = None, progress: bool = True) -> Path:
    """Render the recording into out_dir/<name> (a rosbag2 folder with rig.yaml inside)."""
    rig = rig or default_rig(spec.cameras, spec.width, spec.height)
    bag = out_dir / spec.name
    views = [make_view(c) for c in rig.cameras]
    rng = np.random.default_rng(spec.seed)
    t0_ns = START_NS
    n_total = spec.empty_frames + spec.frames
    started = time.monotonic()
    with BagWriter(bag) as w:
        for c in rig.cameras:
            w.add_topic(c.image_topic, "sensor_msgs/msg/Image", reliable=False)
            w.add_topic(c.camera_info_topic, "sensor_msgs/msg/CameraInfo", reliable=False)
            w.add_topic(f"/{c.name}/silhouette_truth", "sensor_msgs/msg/Image")
            w.add_topic(f"/{c.name}/shadow_truth", "sensor_msgs/msg/Image")
        w.add_topic("/ground_truth/body_pose", "voxpose_msgs/msg/BodyPose")
        for k in range(n_total):
            stamp = t0_ns + int(round(k * 1e9 / spec.rate_hz))
            present = k >= spec.empty_frames
            p, joints, caps = body_at(spec, k)
            gain = 1.0 + spec.flicker * np.sin(2 * np.pi * 0.7 * k / spec.rate_hz + 0.5) + spec.flicker * 0.5 * rng.standard_normal()
            for view, c in zip(views, rig.cameras, strict=True):
                img, sil, shadow = render(view, caps, rng, gain=gain, noise_sigma=spec.noise_sigma)
                frame = f"{c.name}_optical_frame"
                w.write(c.image_topic, stamp, _image(stamp, frame, img, "rgb8"))
                w.write(c.camera_info_topic, stamp, _camera_info(stamp, c, frame))
                w.write(f"/{c.name}/silhouette_truth", stamp, _image(stamp, frame, sil, "mono8"))
                w.write(f"/{c.name}/shadow_truth", stamp, _image(stamp, frame, shadow.astype(np.uint8) * 255, "mono8"))
            w.write("/ground_truth/body_pose", stamp, truth_pose_msg(stamp, rig.frame_id, joints, p.heading, spec.height_m, present))
            if progress:
                sys.stderr.write(f"\r[voxpose sim] {spec.name}: frame {k + 1}/{n_total}") if (k + 1) % 10 == 0 or k + 1 == n_total else None
    if progress:
        sys.stderr.write(f"  ({time.monotonic() - started:.1f} s)\n")
    rig.extra.update({"recording": {"motion": spec.motion, "frames": n_total, "empty_frames": spec.empty_frames,
                                    "rate_hz": spec.rate_hz, "subject_height_m": spec.height_m, "seed": spec.seed,
                                    "start_ns": t0_ns}})
    save_rig(rig, bag / "rig.yaml")
    return bag
