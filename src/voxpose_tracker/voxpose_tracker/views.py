"""The silhouettes a voxel grid was carved from, and the keypoints of the same images, for the
methods that use them; no ROS.

The tracker node hears every camera's silhouette as carving does (and its keypoints, where a
person model runs) and keeps the last few of each; a grid says which silhouette of each camera it
was carved from (VoxelGrid.camera_stamps), and `ViewsBuffer.views_for` returns exactly those, with
the keypoints of the same stamps.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from voxpose_tracker.contract import Keypoints, Views


class ViewsBuffer:
    """The last `keep` silhouettes of each rig camera, by stamp (ns)."""

    def __init__(self, cameras: dict[str, Any], keep: int = 30) -> None:
        self.cameras = cameras  # name -> camera model (.project, .width, .height)
        self.recent: dict[str, deque[tuple[int, np.ndarray]]] = {n: deque(maxlen=keep) for n in cameras}
        self.keypoints: dict[str, deque[tuple[int, Keypoints]]] = {n: deque(maxlen=keep) for n in cameras}

    def add_keypoints(self, camera: str, stamp_ns: int, keypoints: Keypoints) -> str | None:
        """Keep one camera's keypoints of one image; a reason (and nothing kept) when they cannot
        be used."""
        if camera not in self.keypoints:
            return f"{camera}: not in the rig"
        n = len(keypoints.names)
        if keypoints.uv.shape != (n, 2) or keypoints.confidence.shape != (n,):
            return f"{camera}: {n} names for {len(keypoints.uv)} points and {len(keypoints.confidence)} confidences"
        self.keypoints[camera].append((int(stamp_ns), keypoints))
        return None

    def keypoints_for(self, cameras: Sequence[str], stamps_ns: Sequence[int]) -> dict[str, Keypoints]:
        """Of the given (camera, stamp) pairs, the keypoints held: camera -> keypoints."""
        wanted = dict(zip(cameras, stamps_ns, strict=True))
        out = {}
        for name, items in self.keypoints.items():
            if name in wanted:
                found = next((kp for s, kp in items if s == wanted[name]), None)
                if found is not None:
                    out[name] = found
        return out

    def add(self, camera: str, stamp_ns: int, silhouette: np.ndarray) -> str | None:
        """Keep one silhouette; a reason (and nothing kept) when it cannot be used."""
        if camera not in self.recent:
            return f"{camera}: not in the rig"
        cam = self.cameras[camera]
        if silhouette.shape != (cam.height, cam.width):
            return f"{camera}: {silhouette.shape[1]}x{silhouette.shape[0]}, rig says {cam.width}x{cam.height}"
        self.recent[camera].append((int(stamp_ns), silhouette))
        return None

    def silhouettes(self, cameras: Sequence[str], stamps_ns: Sequence[int]) -> dict[str, np.ndarray]:
        """Of the given (camera, stamp) pairs, the silhouettes held: camera -> silhouette, in the
        rig's order."""
        wanted = dict(zip(cameras, stamps_ns, strict=True))
        out = {}
        for name, items in self.recent.items():
            if name in wanted:
                found = next((sil for s, sil in items if s == wanted[name]), None)
                if found is not None:
                    out[name] = found
        return out

    def missing(self, cameras: Sequence[str], stamps_ns: Sequence[int], keypoints_from: set[str] | None = None
                ) -> list[str]:
        """The rig cameras among `cameras` whose silhouette of the given stamp is not here (yet), or,
        for those in `keypoints_from` (the cameras that send keypoints), whose keypoints are not."""
        held = self.silhouettes(cameras, stamps_ns)
        kps = self.keypoints_for(cameras, stamps_ns) if keypoints_from else {}
        return [n for n in cameras if n in self.recent and (n not in held or (n in (keypoints_from or ()) and n not in kps))]

    def views_for(self, cameras: Sequence[str], stamps_ns: Sequence[int], min_cameras: int = 2) -> Views | None:
        """The views of a grid carved from these cameras' silhouettes of these stamps, or None when
        fewer than `min_cameras` of them are held."""
        sils = self.silhouettes(cameras, stamps_ns)
        if len(sils) < min_cameras:
            return None
        kps = self.keypoints_for(cameras, stamps_ns)
        return Views([self.cameras[n] for n in sils], list(sils.values()),
                     [kps.get(n) for n in sils] if kps else None)


def keypoints_from_msg(msg: Any) -> Keypoints:
    """voxpose_msgs/Keypoints2D (rclpy or rosbags) -> Keypoints; ValueError when its arrays do not
    match its names or hold non-finite values (confidences are clipped to [0, 1])."""
    names = [str(n) for n in msg.names]
    u = np.asarray(msg.u, dtype=float)
    v = np.asarray(msg.v, dtype=float)
    conf = np.asarray(msg.confidence, dtype=float)
    if not (len(u) == len(v) == len(conf) == len(names)):
        raise ValueError(f"{len(names)} names for {len(u)} u, {len(v)} v and {len(conf)} confidences")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v)) and np.all(np.isfinite(conf))):
        raise ValueError("non-finite keypoint coordinates or confidences")
    return Keypoints(names, np.stack([u, v], axis=1) if names else np.zeros((0, 2)), np.clip(conf, 0.0, 1.0))
