"""The one definition of the voxpose graph: which nodes run, in which namespaces, remapped to which
topics, with which per-node parameters, as a function of the rig and the transports.

Plain Python (no rclpy, no launch): the supervisor turns it into `--ros-args` command lines,
launch/voxpose.launch.py into launch_ros Node actions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voxpose_common.rig import Rig

TRANSPORTS = ("raw", "compressed")


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph, as `ros2 run` would start it."""

    package: str
    executable: str
    name: str  # the node's name (the executable's default)
    namespace: str = "/"
    remappings: tuple[tuple[str, str], ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)  # per-node overrides, before any params file

    @property
    def fqn(self) -> str:
        """The fully qualified node name (/cam0/segmentation, /carving)."""
        return self.namespace.rstrip("/") + "/" + self.name


def graph_nodes(rig: Rig, rig_path: str | Path, segmentation: bool = True, image_transport: str = "raw",
                silhouette_transport: str = "raw") -> list[GraphNode]:
    """One segmentation node per camera of the rig (in the camera's namespace, its image,
    silhouette (/compressed alike) and keypoints topics remapped to the rig's, given the rig file), then carving,
    then the tracker (both given the rig file and the silhouettes' transport)."""
    for what, value in (("image_transport", image_transport), ("silhouette_transport", silhouette_transport)):
        if value not in TRANSPORTS:
            raise ValueError(f"{what} must be one of {', '.join(TRANSPORTS)}, not {value!r}")
    nodes = []
    rig_file = str(Path(rig_path).resolve())
    if segmentation:
        for cam in rig.cameras:
            remaps = tuple((local + suffix, topic + suffix)
                           for local, topic in (("image_raw", cam.image_topic), ("silhouette", cam.silhouette_topic))
                           for suffix in ("", "/compressed")) + (("keypoints", cam.keypoints_topic),)
            seg: dict[str, Any] = {"rig_file": rig_file}  # the camera's image size, which every frame must have
            if image_transport == "compressed":
                seg["image_transport"] = "compressed"
            nodes.append(GraphNode("voxpose_segmentation", "segmentation_node", "segmentation", f"/{cam.name}",
                                   remaps, seg))
    carving: dict[str, Any] = {"rig_file": rig_file}
    if silhouette_transport == "compressed":
        carving["silhouette_transport"] = "compressed"
    nodes.append(GraphNode("voxpose_carving", "carving_node", "carving", parameters=carving))
    # the tracker hears the same silhouettes (the whole-body fit's image terms, method fit)
    nodes.append(GraphNode("voxpose_tracker", "tracker_node", "tracker", parameters=dict(carving)))
    return nodes


def parameter_arg(name: str, value: Any) -> str:
    """`name:=value` as `--ros-args -p` reads it (YAML: booleans lower case)."""
    text = ("true" if value else "false") if isinstance(value, bool) else str(value)
    return f"{name}:={text}"


def ros_args(node: GraphNode) -> list[str]:
    """The node's namespace, remappings and parameters as `--ros-args` arguments (without the
    leading --ros-args and without a params file)."""
    args = []
    if node.namespace != "/":
        args += ["-r", f"__ns:={node.namespace}"]
    for src, dst in node.remappings:
        args += ["-r", f"{src}:={dst}"]
    for key, value in node.parameters.items():
        args += ["-p", parameter_arg(key, value)]
    return args
