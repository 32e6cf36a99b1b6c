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
from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import BagWriter, make_msg, recompress_mcap
from voxpose_common.body import PART_ID
from voxpose_common.rig import Rig, save_rig
from voxpose_common.rotations import matrix_to_quaternion
from voxpose_sim.body import Subject, capsules, inside_capsules, skeleton
from voxpose_sim.bvh import load_clip, retarget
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
    # Sensor noise and flicker are drawn per frame from a pool of this many pre-drawn fields per
    # camera, so that bags compress (0: fresh noise every frame, incompressible).
    noise_pool: int = 8
    drop_probability: float = 0.0  # per camera and frame: the image is not published
    jitter_ms: float = 0.0  # per camera and frame: image stamp offset, uniform in +-jitter
    subject_seed: int = 0


def _image(stamp_ns: int, frame: str, arr: np.ndarray, enc: str):
    msg = make_msg("sensor_msgs/msg/Image", encoding=enc, height=arr.shape[0], width=arr.shape[1],
                   step=arr.shape[1] * (3 if arr.ndim == 3 else 1), data=np.ascontiguousarray(arr).reshape(-1))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame
    return msg


def _camera_info(stamp_ns: int, cam, frame: str):
    msg = make_msg("sensor_msgs/msg/CameraInfo", **cam.camera_info_fields())
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame
    return msg


def truth_pose_msg(stamp_ns: int, frame_id: str, joints: dict, forward: np.ndarray, present: bool):
    pose = make_msg("voxpose_msgs/msg/BodyPose")
    pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    pose.header.frame_id = frame_id
    if not present:
        pose.tracking_state = 0
        return pose
    pose.tracking_state = 2
    for name, (c, R, hl, shape) in parts_truth(joints, forward).items():
        part = make_msg("voxpose_msgs/msg/BodyPart", name=name, id=PART_ID[name], shape=shape, measured=True)
        part.pose.position.x, part.pose.position.y, part.pose.position.z = (float(v) for v in c)
        q = matrix_to_quaternion(R)
        o = part.pose.orientation
        o.w, o.x, o.y, o.z = (float(v) for v in q)
        part.half_lengths.x, part.half_lengths.y, part.half_lengths.z = (float(v) for v in hl)
        pose.parts.append(part)
    for name, p in joints_truth(joints):
        pose.joint_names.append(name)
        pose.joint_positions.append(make_msg("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]), z=float(p[2])))
    return pose


def make_subject(spec: RecordingSpec) -> Subject:
    """The recording's person: its height, a girth within +-8 %, clothing colours from subject_seed."""
    rng = np.random.default_rng(1000 + spec.subject_seed)
    shirts = [(40, 90, 170), (170, 40, 40), (40, 130, 60), (200, 170, 50), (120, 60, 150), (220, 220, 220)]
    # no trousers of the floor's own hue at shadow depth: the segmentation method cannot tell
    # those from a shadow by design (same chromaticity, darker)
    trousers = [(35, 35, 40), (30, 40, 80), (90, 90, 95), (70, 95, 60)]
    skins = [(215, 170, 140), (170, 120, 90), (120, 85, 60), (235, 200, 175)]
    pick = lambda opts: opts[int(rng.integers(len(opts)))]  # noqa: E731
    return Subject(height=spec.height_m, girth=float(rng.uniform(0.92, 1.08)), shirt=pick(shirts),
                   trousers=pick(trousers), skin=pick(skins))


@lru_cache(maxsize=8)
def _clip_joints(clip: str, start_s: float, rate_hz: float, height_m: float, girth: float):
    subject = Subject(height=height_m, girth=girth)
    return retarget(load_clip(clip_path(clip)), subject, rate_hz, start_s=start_s).joints


def clip_path(name: str) -> Path:
    """A motion clip shipped in voxpose_sim's share/data (or the source tree)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("voxpose_sim")) / "data" / name
        if p.exists():
            return p
    except Exception:  # noqa: BLE001 - not installed: the source tree
        pass
    return Path(__file__).resolve().parents[1] / "data" / name


def body_at(spec: RecordingSpec, k: int):
    """Forward direction, joints and capsules (empty before the person enters) of frame k.

    motion is a procedural motion name, or "bvh:<clip>@<start seconds>" for real motion.
    """
    subject = make_subject(spec)
    t = (k - spec.empty_frames) / spec.rate_hz
    if spec.motion.startswith("bvh:"):
        clip, _, start = spec.motion[4:].partition("@")
        frames = _clip_joints(clip, float(start or 0.0), spec.rate_hz, subject.height, subject.girth)
        joints = frames[int(np.clip(k - spec.empty_frames, 0, len(frames) - 1))]
    else:
        joints = skeleton(subject, MOTIONS[spec.motion](t))
    lat = joints["hip_left"] - joints["hip_right"]
    fwd = np.cross(lat, [0.0, 0.0, 1.0])
    fwd /= np.linalg.norm(fwd)
    return fwd, joints, (capsules(subject, joints) if k >= spec.empty_frames else [])


def spec_from_rig(rig: Rig) -> RecordingSpec:
    """The recording spec that a studio rig file's 'recording' section describes."""
    r = rig.extra.get("recording")
    if not r:
        raise ValueError("this rig file does not describe a studio recording")
    known = {f.name for f in fields(RecordingSpec)}
    return RecordingSpec(**{k: v for k, v in r.items() if k in known})


def truth_occupancy(spec: RecordingSpec, stamp_ns: int, origin: np.ndarray, shape: tuple[int, int, int],
                    voxel_size: float) -> np.ndarray:
    """Ground-truth occupancy (voxel centre inside the body) at any voxel size, for a frame stamp."""
    k = int(round((stamp_ns - START_NS) * spec.rate_hz / 1e9))
    _, _, caps = body_at(spec, k)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    centres = origin + (idx + 0.5) * voxel_size
    return (inside_capsules(centres, caps) >= 0).reshape(shape)


def record(spec: RecordingSpec, out_dir: Path, rig: Rig | None = None, progress: bool = True,
           recompress: bool = True) -> Path:
    """Render the recording into out_dir/<name> (a rosbag2 folder with rig.yaml inside)."""
    rig = rig or default_rig(spec.cameras, spec.width, spec.height)
    bag = out_dir / spec.name
    views = [make_view(c) for c in rig.cameras]
    rng = np.random.default_rng(spec.seed)
    n_total = spec.empty_frames + spec.frames
    pool = max(1, spec.noise_pool)

    def draw_noise(view) -> np.ndarray:
        return rng.normal(0.0, spec.noise_sigma, view.background.shape).astype(np.float32)

    pools = [[draw_noise(v) for _ in range(pool)] for v in views] if spec.noise_pool > 0 else None
    gains = [1.0 + spec.flicker * np.sin(2 * np.pi * i / pool) for i in range(pool)]
    started = time.monotonic()
    with BagWriter(bag, compress=not recompress) as w:
        for c in rig.cameras:
            w.add_topic(c.image_topic, "sensor_msgs/msg/Image", reliable=False)
            w.add_topic(c.camera_info_topic, "sensor_msgs/msg/CameraInfo", reliable=False)
            w.add_topic(f"/{c.name}/silhouette_truth", "sensor_msgs/msg/Image")
            w.add_topic(f"/{c.name}/shadow_truth", "sensor_msgs/msg/Image")
        w.add_topic("/ground_truth/body_pose", "voxpose_msgs/msg/BodyPose")
        for k in range(n_total):
            stamp = START_NS + int(round(k * 1e9 / spec.rate_hz))
            fwd, joints, caps = body_at(spec, k)
            for ci, (view, c) in enumerate(zip(views, rig.cameras, strict=True)):
                if pools is not None:
                    sel = int(rng.integers(pool))
                    gain, noise = gains[sel], pools[ci][sel]
                else:
                    gain = 1.0 + spec.flicker * rng.standard_normal()
                    noise = draw_noise(view)
                img, sil, shadow = render(view, caps, gain=gain, noise=noise)
                if k >= spec.empty_frames and rng.random() < spec.drop_probability:
                    continue  # a dropped frame: this camera publishes nothing at this instant
                cam_stamp = stamp + int(rng.uniform(-1, 1) * spec.jitter_ms * 1e6) if spec.jitter_ms else stamp
                frame = c.frame_id
                w.write(c.image_topic, cam_stamp, _image(cam_stamp, frame, img, "rgb8"))
                w.write(c.camera_info_topic, cam_stamp, _camera_info(cam_stamp, c, frame))
                w.write(f"/{c.name}/silhouette_truth", cam_stamp, _image(cam_stamp, frame, sil, "mono8"))
                w.write(f"/{c.name}/shadow_truth", cam_stamp, _image(cam_stamp, frame, shadow.astype(np.uint8) * 255, "mono8"))
            w.write("/ground_truth/body_pose", stamp, truth_pose_msg(stamp, rig.frame_id, joints, fwd, k >= spec.empty_frames))
            if progress and ((k + 1) % 20 == 0 or k + 1 == n_total):
                sys.stderr.write(f"[voxpose sim] {spec.name}: frame {k + 1}/{n_total}\n")
    if recompress:
        for f in bag.glob("*.mcap"):
            recompress_mcap(f)
    if progress:
        sys.stderr.write(f"[voxpose sim] {spec.name}: {time.monotonic() - started:.1f} s\n")
    rig.extra["recording"] = {f.name: getattr(spec, f.name) for f in fields(RecordingSpec)}
    rig.extra["recording"]["start_ns"] = START_NS
    save_rig(rig, bag / "rig.yaml")
    return bag
