"""What a parameters YAML (`--params`, as `ros2 run --params-file` reads it) sets for one node:
the file's sections whose node-name pattern matches the node (`/**`, `/**/segmentation`,
`/cam0/segmentation`, ...), merged in the file's order, later ones winning.

`process` and `live` read it to know what the graph will do (the volume carving carves, the frames
segmentation trains on); the nodes themselves read the file through rcl.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from voxpose_common.rig import Rig
from voxpose_segmentation import KEYPOINT_METHODS, UNTRAINED, StreamParams

DEFAULT_TRAINING_FRAMES = StreamParams().training_frames
DEFAULT_SEGMENTATION = StreamParams().method


def _pattern(key: str) -> re.Pattern:
    """A node-name pattern of a parameters file as a regular expression: `**` any number of
    name tokens, `*` one (rcl's wildcards); a name without a leading slash is absolute."""
    tokens = key.strip("/").split("/") if key.strip("/") else []
    out = ""
    for token in tokens:
        out += "(?:/[^/]+)*" if token == "**" else "/[^/]+" if token == "*" else "/" + re.escape(token)
    return re.compile(out + "$")


def sections(params: Path | None) -> list[tuple[str, dict]]:
    """(node-name pattern, ros__parameters) of each section of the file, in its order; [] for no
    file, or one that is not a parameters file (the run itself reports that)."""
    if params is None or not params.is_file():
        return []
    import yaml

    try:
        data = yaml.safe_load(params.read_text()) or {}
    except yaml.YAMLError:
        return []
    if not isinstance(data, dict):
        return []
    out = []
    for key, section in data.items():
        p = section.get("ros__parameters") if isinstance(section, dict) else None
        if isinstance(p, dict):
            out.append((str(key), p))
    return out


def node_parameters(params: Path | None, node: str) -> dict[str, Any]:
    """The parameters the file sets for the node of this fully qualified name (/cam0/segmentation)."""
    merged: dict[str, Any] = {}
    for key, p in sections(params):
        if _pattern(key).match(node):
            merged.update(p)
    return merged


def training_frames(params: Path | None, rig: Rig) -> int:
    """The frame sets segmentation learns from and gives no silhouette for: its training frames,
    0 for a method that learns nothing (learned, person) or a background model it loads; the most
    of any camera."""
    most = 0
    for cam in rig.cameras:
        p = node_parameters(params, f"/{cam.name}/segmentation")
        model = str(p.get("background_model", "") or "")
        if str(p.get("method", DEFAULT_SEGMENTATION)) in UNTRAINED or (model and Path(model).exists()):
            continue
        try:
            n = int(p.get("training_frames", DEFAULT_TRAINING_FRAMES))
        except (TypeError, ValueError):
            n = DEFAULT_TRAINING_FRAMES
        most = max(most, max(2, n))  # (the stream learns from at least 2)
    return most


def segmentation_method(params: Path | None, camera: str) -> str:
    """The segmentation method the camera's node will use."""
    return str(node_parameters(params, f"/{camera}/segmentation").get("method", DEFAULT_SEGMENTATION))


def keypoints_topics(params: Path | None, rig: Rig) -> list[str]:
    """The keypoints topics the graph will publish: those of the cameras whose segmentation is
    method person or auto."""
    return [c.keypoints_topic for c in rig.cameras if segmentation_method(params, c.name) in KEYPOINT_METHODS]


def room_bounds(params: Path | None) -> tuple[list[float], list[float]]:
    """Carving's room_min and room_max from the file ([0, 0, 0] each when it sets none)."""
    p = node_parameters(params, "/carving")
    return p.get("room_min", [0.0, 0.0, 0.0]), p.get("room_max", [0.0, 0.0, 0.0])


TF_TOPICS = ["/tf", "/tf_static"]


def tf_topics(params: Path | None) -> list[str]:
    """The TF topics the tracker will publish: /tf and /tf_static (the rig's cameras) unless the
    file sets its publish_tf false."""
    return [] if node_parameters(params, "/tracker").get("publish_tf", True) is False else list(TF_TOPICS)
