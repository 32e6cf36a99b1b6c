"""The workspace builds, and every node executable resolves as `ros2 run` resolves it."""

from __future__ import annotations

import os
from pathlib import Path
from xml.etree import ElementTree

import pytest

from graph_helpers import NODE_EXECUTABLES, PACKAGES, ROOT, executable


def test_design_card_layout() -> None:
    for pkg in ("voxpose_msgs", "voxpose_segmentation", "voxpose_carving", "voxpose_tracker"):
        assert pkg in PACKAGES
    for d in ("ros2_ws", "test", "bags"):
        assert (ROOT / d).is_dir()
    assert os.access(ROOT / "ros2_ws" / "voxpose", os.X_OK)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_is_built_and_indexed(pkg: str) -> None:
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix(pkg))
    assert prefix.parts[-2:] == ("install", pkg), prefix  # this workspace's install, not elsewhere
    manifest = ElementTree.parse(Path(get_package_share_directory(pkg)) / "package.xml").getroot()
    assert manifest.findtext("name") == pkg


def test_every_ament_python_package_has_an_executable() -> None:
    pkgs_with_exe = {p for p, _ in NODE_EXECUTABLES}
    assert {"voxpose_segmentation", "voxpose_carving", "voxpose_tracker", "voxpose_tools"} <= pkgs_with_exe


@pytest.mark.parametrize(("pkg", "exe"), NODE_EXECUTABLES)
def test_executable_resolves_like_ros2_run(pkg: str, exe: str) -> None:
    path = executable(pkg, exe)
    assert path.is_file() and os.access(path, os.X_OK), path


def test_messages_have_the_contract_fields() -> None:
    from voxpose_msgs.msg import BodyPart, BodyPose, VoxelGrid

    pose_fields = BodyPose.get_fields_and_field_types()
    for f in ("header", "tracking_state", "parts", "joint_names", "joint_positions"):
        assert f in pose_fields
    assert {BodyPose.STATE_NO_PERSON, BodyPose.STATE_INITIALIZING, BodyPose.STATE_TRACKING, BodyPose.STATE_LOST} == {0, 1, 2, 3}
    part_fields = BodyPart.get_fields_and_field_types()
    for f in ("name", "pose", "half_lengths", "shape"):
        assert f in part_fields
    grid_fields = VoxelGrid.get_fields_and_field_types()
    for f in ("header", "origin", "voxel_size", "size_x", "size_y", "size_z", "encoding", "occupancy", "labels"):
        assert f in grid_fields


def test_launch_file_is_installed_and_names_the_graph_nodes() -> None:
    """launch/voxpose.launch.py (for systems with ROS 2 launch, not installable here): installed
    in the package share, valid Python, and it starts the same executables as the supervisor."""
    import ast

    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory("voxpose_tools")) / "launch" / "voxpose.launch.py"
    tree = ast.parse(path.read_text())
    funcs = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in funcs
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Node"]
    started = {(kw["package"], kw["executable"]) for kw in
               ({k.arg: k.value.value for k in c.keywords if isinstance(k.value, ast.Constant)} for c in calls)}
    assert started == {("voxpose_segmentation", "segmentation_node"), ("voxpose_carving", "carving_node"),
                       ("voxpose_tracker", "tracker_node")}
    for pkg, exe in started:
        assert (pkg, exe) in NODE_EXECUTABLES


def test_example_parameters_file_names_declared_parameters(domain_id) -> None:
    """ros2_ws/config/voxpose_params.yaml: every parameter it sets is one the node declares, and
    the value reaches the node (nested keys are the dotted names, e.g. tracker.min_voxels)."""
    import rclpy
    import yaml

    from voxpose_carving.node import CarvingNode
    from voxpose_segmentation.node import SegmentationNode
    from voxpose_tracker.node import TrackerNode

    path = ROOT / "ros2_ws" / "config" / "voxpose_params.yaml"
    doc = yaml.safe_load(path.read_text())

    def flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    rclpy.init(args=["test", "--ros-args", "--params-file", str(path)], domain_id=domain_id)
    try:
        for cls, section in ((TrackerNode, "/tracker"), (CarvingNode, "/carving"), (SegmentationNode, "/**")):
            node = cls()
            try:
                for name, value in flat(doc[section]["ros__parameters"]).items():
                    assert node.has_parameter(name), f"{section}: {name} is not declared"
                    assert node.get_parameter(name).value == value, name
            finally:
                node.destroy_node()
    finally:
        rclpy.shutdown()


def test_parameters_apply_live_or_are_refused(domain_id) -> None:
    """`ros2 param set` (issue 15, item 3): the tracker's gates, noise and fit weights and the
    segmentation's clean-up are applied to the running node, validated; the rest is read-only."""
    import rclpy
    from rclpy.parameter import Parameter

    from voxpose_segmentation.node import SegmentationNode
    from voxpose_tracker.node import TrackerNode

    rclpy.init(args=["test"], domain_id=domain_id)
    try:
        node = TrackerNode()
        try:
            ok = node.set_parameters([Parameter("tracker.label_gate", value=4.5), Parameter("noise.r_centroid", value=0.05)])
            assert all(r.successful for r in ok)
            assert node.tracker.p.label_gate == 4.5 and node.tracker.ekf.noise.r_centroid == 0.05
            for bad in (Parameter("tracker.label_gate", value=-1.0), Parameter("tracker.label_gate", value="wide"),
                        Parameter("tracker.min_voxels", value=2.5), Parameter("method", value="fit")):
                r = node.set_parameters([bad])[0]
                assert not r.successful and r.reason, bad.name
            assert node.tracker.p.label_gate == 4.5 and node.get_parameter("method").value == "ekf"
        finally:
            node.destroy_node()
        seg = SegmentationNode()
        try:
            assert seg.set_parameters([Parameter("close_size", value=5)])[0].successful
            assert seg.cleanup.close_size == 5
            r = seg.set_parameters([Parameter("detection_rate", value=0.9)])[0]
            assert not r.successful and seg.params.detection_rate == 0.999
        finally:
            seg.destroy_node()
    finally:
        rclpy.shutdown()
