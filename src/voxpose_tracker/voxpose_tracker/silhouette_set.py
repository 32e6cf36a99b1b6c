"""The silhouettes a voxel grid was carved from, for the whole-body fit's image terms; no ROS.

The tracker node hears every camera's silhouette as the carving node does, keeps the last few of
each, and when a grid arrives (stamped with the newest silhouette of its set) takes for each camera
the silhouette whose stamp is within `slop` of it: the set carving used.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from voxpose_tracker.skeleton_fit import Cameras


class SilhouetteBuffer:
    """The last `keep` silhouettes of each camera, by stamp (ns)."""

    def __init__(self, cameras: dict, keep: int = 30) -> None:
        self.cameras = cameras  # name -> camera model (.project, .width, .height)
        self.recent: dict[str, deque] = {n: deque(maxlen=keep) for n in cameras}

    def add(self, camera: str, stamp_ns: int, silhouette: np.ndarray) -> str | None:
        """Keep one silhouette; a reason (and nothing kept) when it cannot be used."""
        if camera not in self.recent:
            return f"{camera}: not in the rig"
        cam = self.cameras[camera]
        if silhouette.shape != (cam.height, cam.width):
            return f"{camera}: {silhouette.shape[1]}x{silhouette.shape[0]}, rig says {cam.width}x{cam.height}"
        self.recent[camera].append((int(stamp_ns), silhouette))
        return None

    def matching(self, stamp_ns: int, slop_ns: int) -> dict[str, np.ndarray]:
        """For each camera the silhouette nearest `stamp_ns`, if within `slop_ns` of it."""
        out = {}
        for name, items in self.recent.items():
            best = min(items, key=lambda it: abs(it[0] - stamp_ns), default=None)
            if best is not None and abs(best[0] - stamp_ns) <= slop_ns:
                out[name] = best[1]
        return out

    def cameras_for(self, stamp_ns: int, slop_ns: int, min_cameras: int = 2) -> Cameras | None:
        """The fit's Cameras for a grid's stamp, or None when fewer than `min_cameras` match."""
        sils = self.matching(stamp_ns, slop_ns)
        if len(sils) < min_cameras:
            return None
        return Cameras([self.cameras[n] for n in sils], list(sils.values()))
