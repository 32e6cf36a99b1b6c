"""ros2_ws/config/voxpose.rviz (RViz cannot run here): it parses, and every topic it names is one
the graph publishes, or a camera image the graph takes in; the set is derived from the code: the
nodes of `voxpose_tools.graph.graph_nodes`, each created as the graph starts it (namespace,
remappings, parameters), and their publishers and subscriptions."""

from __future__ import annotations

import ast
import importlib

import pytest
import yaml

from graph_helpers import ROOT

RVIZ = ROOT / "ros2_ws" / "config" / "voxpose.rviz"
RIG = ROOT / "bags" / "slow" / "rig.yaml"


def node_class(package: str, executable: str) -> type:
    """The rclpy Node class that an executable of setup.py's console_scripts runs (its module's
    Node subclass)."""
    from rclpy.node import Node

    for n in ast.walk(ast.parse((ROOT / "src" / package / "setup.py").read_text())):
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value.startswith(f"{executable} = "):
            module = importlib.import_module(n.value.split(" = ")[1].split(":")[0])
            (cls,) = [c for c in vars(module).values()
                      if isinstance(c, type) and issubclass(c, Node) and c.__module__ == module.__name__]
            return cls
    raise LookupError(f"{package} has no executable {executable}")


def graph_topics(domain_id: int) -> tuple[set[str], set[str]]:
    """(topics the graph's nodes publish, topics they subscribe), every node created in turn."""
    import rclpy

    from voxpose_common.rig import load_rig
    from voxpose_tools.graph import graph_nodes, ros_args

    published, subscribed = set(), set()
    for spec in graph_nodes(load_rig(RIG), RIG):
        rclpy.init(args=["graph", "--ros-args", *ros_args(spec)], domain_id=domain_id)
        try:
            node = node_class(spec.package, spec.executable)()
            try:
                published |= {p.topic_name for p in node.publishers}
                subscribed |= {s.topic_name for s in node.subscriptions}
            finally:
                node.destroy_node()
        finally:
            rclpy.shutdown()
    return published, subscribed


def named_topics(config: dict) -> dict[str, str]:
    """Display name -> topic of every display of an RViz config that has a topic."""
    return {d["Name"]: d["Topic"]["Value"] for d in config["Visualization Manager"]["Displays"] if "Topic" in d}


def unpublished(config: dict, published: set[str]) -> dict[str, str]:
    """The displays (name -> topic) whose topic is not in `published`."""
    return {n: t for n, t in named_topics(config).items() if t not in published}


def test_the_rviz_config_names_only_topics_the_graph_publishes(domain_id: int) -> None:
    from voxpose_common.rig import load_rig

    config = yaml.safe_load(RVIZ.read_text())
    published, subscribed = graph_topics(domain_id)
    assert {"/voxpose/body_pose", "/voxpose/labelled_voxels", "/tf", "/tf_static", "/cam0/silhouette"} <= published
    rig = load_rig(RIG)
    images = {c.image_topic for c in rig.cameras} & subscribed  # what capture_node or bag_player publish
    assert images == {c.image_topic for c in rig.cameras}
    topics = named_topics(config)
    assert set(topics.values()) == {"/voxpose/voxels/points", "/voxpose/labelled_voxels", "/voxpose/body_markers",
                                    "/cam0/image_raw"}
    assert unpublished(config, published | images) == {}
    classes = {d["Class"] for d in config["Visualization Manager"]["Displays"]}
    assert {"rviz_default_plugins/TF", "rviz_default_plugins/Image", "rviz_default_plugins/MarkerArray",
            "rviz_default_plugins/PointCloud2"} <= classes
    assert config["Visualization Manager"]["Global Options"]["Fixed Frame"] == rig.frame_id


def test_the_check_sees_a_topic_nobody_publishes() -> None:
    config = yaml.safe_load(RVIZ.read_text())
    config["Visualization Manager"]["Displays"][-1]["Topic"]["Value"] = "/voxpose/nothing"
    published = {"/voxpose/voxels/points", "/voxpose/labelled_voxels", "/voxpose/body_markers", "/cam0/image_raw"}
    assert unpublished(config, published) == {"cam0": "/voxpose/nothing"}
    with pytest.raises(LookupError):
        node_class("voxpose_tracker", "no_such_node")
