"""ros2 launch voxpose_tools voxpose.launch.py rig_file:=RIG.yaml [params_file:=P.yaml] [segmentation:=true]

The same graph as `voxpose_tools supervisor` (and `voxpose process`), for systems with ROS 2
launch: one segmentation node per camera of the rig (in the camera's namespace, remapped to the
rig's topics), the carving node and the tracker node, with the project's DDS defaults (discovery
on this machine only) unless the environment already sets them.
"""

from __future__ import annotations

import os

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context, *_args, **_kwargs):
    rig_file = LaunchConfiguration("rig_file").perform(context)
    params_file = LaunchConfiguration("params_file").perform(context)
    segmentation = LaunchConfiguration("segmentation").perform(context).lower() in ("1", "true", "yes")
    with open(rig_file) as f:
        rig = yaml.safe_load(f)
    params = [params_file] if params_file else []
    nodes = []
    if segmentation:
        for cam in rig["cameras"]:
            name = cam["name"]
            nodes.append(Node(
                package="voxpose_segmentation", executable="segmentation_node", name="segmentation", namespace=name,
                parameters=params, output="screen",
                remappings=[(local + suffix, cam.get(key, f"/{name}/{local}") + suffix)
                            for local, key in (("image_raw", "image_topic"), ("silhouette", "silhouette_topic"))
                            for suffix in ("", "/compressed")]))
    nodes.append(Node(package="voxpose_carving", executable="carving_node", name="carving", output="screen",
                      parameters=[*params, {"rig_file": os.path.abspath(rig_file)}]))
    nodes.append(Node(package="voxpose_tracker", executable="tracker_node", name="tracker", output="screen",
                      parameters=params))
    return nodes


def generate_launch_description() -> LaunchDescription:
    env = [SetEnvironmentVariable(k, os.environ.get(k, v)) for k, v in (
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"), ("OPENBLAS_NUM_THREADS", "1"), ("OMP_NUM_THREADS", "1"))]
    return LaunchDescription([
        *env,
        DeclareLaunchArgument("rig_file", description="rig calibration file (contract section 2)"),
        DeclareLaunchArgument("params_file", default_value="", description="parameters YAML for every node"),
        DeclareLaunchArgument("segmentation", default_value="true",
                              description="false: silhouettes come from elsewhere (/<camera>/silhouette)"),
        OpaqueFunction(function=_nodes),
    ])
