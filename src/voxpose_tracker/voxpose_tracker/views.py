"""The silhouettes a voxel grid was carved from, for the methods that use them; no ROS.

The tracker node hears every camera's silhouette as carving does and keeps the last few of each;
a grid says which silhouette of each camera it was carved from (VoxelGrid.camera_stamps), and
`ViewsBuffer.views_for` returns exactly those.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from voxpose_tracker.contract import Views


class ViewsBuffer:
    """The last `keep` silhouettes of each rig camera, by stamp (ns)."""

    def __init__(self, cameras: dict[str, Any], keep: int = 30) -> None:
        self.cameras = cameras  # name -> camera model (.project, .width, .height)
        self.recent: dict[str, deque[tuple[int, np.ndarray]]] = {n: deque(maxlen=keep) for n in cameras}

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

    def missing(self, cameras: Sequence[str], stamps_ns: Sequence[int]) -> list[str]:
        """The rig cameras among `cameras` whose silhouette of the given stamp is not here (yet)."""
        held = self.silhouettes(cameras, stamps_ns)
        return [n for n in cameras if n in self.recent and n not in held]

    def views_for(self, cameras: Sequence[str], stamps_ns: Sequence[int], min_cameras: int = 2) -> Views | None:
        """The views of a grid carved from these cameras' silhouettes of these stamps, or None when
        fewer than `min_cameras` of them are held."""
        sils = self.silhouettes(cameras, stamps_ns)
        if len(sils) < min_cameras:
            return None
        return Views([self.cameras[n] for n in sils], list(sils.values()))
