"""ros2 launch voxpose_tools voxpose.launch.py rig_file:=RIG.yaml [params_file:=P.yaml] [segmentation:=true]
    [image_transport:=raw|compressed] [silhouette_transport:=raw|compressed]

The same graph as `voxpose_tools supervisor` (and `voxpose process`), from the same definition
(voxpose_tools.graph): one segmentation node per camera of the rig (in the camera's namespace,
remapped to the rig's topics), the carving node and the tracker node, with the project's DDS and
BLAS-thread defaults (voxpose_common.dds: discovery on this machine only) unless the environment
already sets them.
"""

from __future__ import annotations

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from voxpose_common.dds import process_defaults
from voxpose_common.rig import load_rig
from voxpose_tools.graph import graph_nodes


def _nodes(context, *_args, **_kwargs):
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    rig_file = arg("rig_file")
    params = [arg("params_file")] if arg("params_file") else []
    nodes = graph_nodes(load_rig(rig_file), rig_file, arg("segmentation").lower() in ("1", "true", "yes"),
                        arg("image_transport"), arg("silhouette_transport"))
    return [Node(package=n.package, executable=n.executable, name=n.name, namespace=n.namespace, output="screen",
                 parameters=[*([n.parameters] if n.parameters else []), *params], remappings=list(n.remappings))
            for n in nodes]


def generate_launch_description() -> LaunchDescription:
    env = [SetEnvironmentVariable(k, os.environ.get(k, v)) for k, v in process_defaults().items()]
    return LaunchDescription([
        *env,
        DeclareLaunchArgument("rig_file", description="rig calibration file (contract section 2)"),
        DeclareLaunchArgument("params_file", default_value="", description="parameters YAML for every node"),
        DeclareLaunchArgument("segmentation", default_value="true",
                              description="false: silhouettes come from elsewhere (/<camera>/silhouette)"),
        DeclareLaunchArgument("image_transport", default_value="raw",
                              description="compressed: segmentation reads <image_topic>/compressed"),
        DeclareLaunchArgument("silhouette_transport", default_value="raw",
                              description="compressed: carving reads <silhouette_topic>/compressed (1-bit PNG)"),
        OpaqueFunction(function=_nodes),
    ])
