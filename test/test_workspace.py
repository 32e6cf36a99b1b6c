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


def test_run_without_an_executable_lists_the_packages_executables() -> None:
    """`voxpose run PKG` (and a wrong EXE) names what PKG can run, as the ament index has it."""
    import subprocess

    want = sorted(exe for p, exe in NODE_EXECUTABLES if p == "voxpose_tools")
    for args in (["voxpose_tools"], ["voxpose_tools", "no_such_node"]):
        r = subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), "run", *args], capture_output=True, text=True,
                           timeout=300)
        listed = sorted(ln.strip() for ln in r.stderr.splitlines() if ln.startswith("  "))
        assert r.returncode == 2 and listed == want, (r.stderr, want)
    assert "has no executable 'no_such_node'" in r.stderr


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
    from voxpose_msgs.msg import Keypoints2D

    assert Keypoints2D.get_fields_and_field_types() == {
        "header": "std_msgs/Header", "names": "sequence<string>", "u": "sequence<float>", "v": "sequence<float>",
        "confidence": "sequence<float>", "score": "float", "model": "string"}


def _stub_launch(monkeypatch) -> None:
    """Stand-ins for launch and launch_ros (not installable here) that record what they are given."""
    import sys
    import types

    class Recorder:
        def __init__(self, *args, **kwargs) -> None:
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration(Recorder):
        def perform(self, context: dict) -> str:
            return context[self.args[0]]

    mods = {name: types.ModuleType(name) for name in
            ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions")}
    mods["launch"].LaunchDescription = Recorder
    for cls in ("DeclareLaunchArgument", "OpaqueFunction", "SetEnvironmentVariable"):
        setattr(mods["launch.actions"], cls, type(cls, (Recorder,), {}))
    mods["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    mods["launch_ros.actions"].Node = type("Node", (Recorder,), {})
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)


@pytest.mark.parametrize("transports", [("raw", "raw"), ("compressed", "compressed")])
def test_launch_file_starts_the_supervisors_graph(monkeypatch, tmp_path, transports) -> None:
    """launch/voxpose.launch.py (for systems with ROS 2 launch, not installable here): installed in
    the package share; run against stand-ins for launch, it starts exactly the supervisor's nodes
    (names, namespaces, remappings, parameters, params file) and sets the project's defaults."""
    import importlib.util

    from ament_index_python.packages import get_package_share_directory

    from voxpose_common.dds import process_defaults
    from voxpose_tools.supervisor import Graph

    _stub_launch(monkeypatch)
    path = Path(get_package_share_directory("voxpose_tools")) / "launch" / "voxpose.launch.py"
    spec = importlib.util.spec_from_file_location("voxpose_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ld = module.generate_launch_description()
    actions = ld.args[0]
    env = {a.args[0]: a.args[1] for a in actions if type(a).__name__ == "SetEnvironmentVariable"}
    assert env.keys() == process_defaults().keys() and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    declared = {a.args[0] for a in actions if type(a).__name__ == "DeclareLaunchArgument"}
    (opaque,) = [a for a in actions if type(a).__name__ == "OpaqueFunction"]
    rig_file, params_file = ROOT / "bags" / "slow" / "rig.yaml", tmp_path / "p.yaml"
    context = {"rig_file": str(rig_file), "params_file": str(params_file), "segmentation": "true",
               "image_transport": transports[0], "silhouette_transport": transports[1]}
    assert declared == context.keys()
    launched = {}
    for node in opaque.kwargs["function"](context):
        k = node.kwargs
        (*inline, pfile) = k["parameters"]
        assert pfile == str(params_file)
        params = {key: str(v) for d in inline for key, v in d.items()}
        launched[(k["namespace"].rstrip("/") + "/" + k["name"])] = (
            (k["package"], k["executable"]), sorted(k["remappings"]), params)
    graph = Graph(rig_file, params_path=params_file, image_transport=transports[0],
                  silhouette_transport=transports[1])
    supervised = {}
    for s in graph.specs():
        args = s.cmd[s.cmd.index("--ros-args") + 1:]
        pairs = list(zip(args[::2], args[1::2], strict=True))
        remaps = sorted(tuple(v.split(":=")) for f, v in pairs if f == "-r" and not v.startswith("__ns:="))
        params = dict(v.split(":=") for f, v in pairs if f == "-p")
        assert ("--params-file", str(params_file)) in pairs
        supervised[s.name] = (tuple(Path(s.cmd[0]).parts[-2:]), remaps, params)  # lib/PKG/EXE
    assert len(launched) == 6 and launched.keys() == supervised.keys()
    for name, launched_node in launched.items():
        assert launched_node == supervised[name], name
        assert launched_node[0] in NODE_EXECUTABLES, name
    assert launched["/carving"][2]["rig_file"] == str(rig_file.resolve())
    assert launched["/cam0/segmentation"][2]["rig_file"] == str(rig_file.resolve())  # the camera's image size
    assert ("image_raw/compressed", "/cam0/image_raw/compressed") in launched["/cam0/segmentation"][1]
    assert ("keypoints", "/cam0/keypoints") in launched["/cam0/segmentation"][1]  # the rig's keypoints_topic


def test_example_parameters_file_names_declared_parameters(domain_id) -> None:
    """ros2_ws/config/voxpose_params.yaml (the defaults; and voxpose_params_fit.yaml, the fit's,
    real_footage.yaml, footage without an empty background, and paper.yaml): every parameter
    it sets is one the node declares, and the value reaches the node (nested keys are the dotted
    names, e.g. tracker.min_voxels)."""
    import rclpy
    import yaml

    from voxpose_carving.node import CarvingNode
    from voxpose_segmentation.node import SegmentationNode
    from voxpose_tracker.node import TrackerNode

    config = ROOT / "ros2_ws" / "config"

    def flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    for path in (config / "voxpose_params.yaml", config / "voxpose_params_fit.yaml", config / "real_footage.yaml",
                 config / "paper.yaml"):
        doc = yaml.safe_load(path.read_text())
        rclpy.init(args=["test", "--ros-args", "--params-file", str(path)], domain_id=domain_id)
        try:
            for cls, section in ((TrackerNode, "/tracker"), (CarvingNode, "/carving"), (SegmentationNode, "/**"),
                                 (SegmentationNode, "/**/segmentation")):
                if section not in doc:
                    continue
                node = cls()
                try:
                    for name, value in flat(doc[section]["ros__parameters"]).items():
                        assert node.has_parameter(name), f"{path.name} {section}: {name} is not declared"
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

    rclpy.init(args=["test", "--ros-args", "-p", "tracker:method:=ekf"], domain_id=domain_id)  # (the paper's tracker)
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


def test_tracker_node_fits_the_silhouettes_of_the_grids_set(domain_id) -> None:
    """`method: fit` with `silhouettes: true` (the default) and the rig: every grid is fitted with
    exactly the silhouettes it says it was carved from (VoxelGrid.camera_stamps), a grid waits
    (silhouette_wait) for those still on their way, a silhouette of another stamp is not taken for
    one, a bad silhouette is counted and dropped, and without a rig the hull alone is fitted."""
    import numpy as np
    import rclpy
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import Image

    from voxpose_common.image_conversions import fill_image
    from voxpose_common.rig import load_rig
    from voxpose_common.voxel_conversions import Grid, grid_to_msg
    from voxpose_msgs.msg import VoxelGrid
    from voxpose_tracker.node import TrackerNode

    rig_file = ROOT / "bags" / "slow" / "rig.yaml"
    rig = load_rig(rig_file)
    rclpy.init(args=["test", "--ros-args", "-p", "method:=fit", "-p", f"rig_file:={rig_file}"], domain_id=domain_id)
    try:
        node = TrackerNode()
        calls: list = []  # the views each grid was fitted with
        original = node.tracker.process
        node.tracker.process = lambda grid, stamp, views=None: calls.append(views) or original(grid, stamp, views)
        try:
            def silhouette(cam, ns: int, value: int = 0, shape=None) -> Image:
                msg = fill_image(Image(), np.full(shape or (cam.height, cam.width), value, np.uint8), "mono8")
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                return msg

            def grid(ns: int, stamps: list[int] | None = None) -> VoxelGrid:
                g = Grid(np.zeros((4, 4, 4), bool), np.zeros(3), 0.05, cameras_used=list(rig.names))
                msg = grid_to_msg(g, VoxelGrid())
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                if stamps is not None:
                    msg.camera_stamps = [Time(sec=s // 1_000_000_000, nanosec=s % 1_000_000_000) for s in stamps]
                return msg

            s = 1_000_000_000
            node.on_silhouette("cam0", silhouette(rig.cameras[0], s, shape=(10, 10)))
            assert node.drops.counts["bad_silhouette"] == 1
            for cam in rig.cameras:
                node.on_silhouette(cam.name, silhouette(cam, s))
            node.on_voxels(grid(s))  # no camera_stamps (an older producer): the header's stamp for all
            assert len(calls) == 1 and len(calls[0].models) == len(rig.cameras)
            # carved from cam0..2 at 2 s and cam3's frame 10 ms earlier: exactly those are taken
            for cam in rig.cameras:
                node.on_silhouette(cam.name, silhouette(cam, 2 * s, value=1))
            node.on_silhouette(rig.cameras[-1].name, silhouette(rig.cameras[-1], 2 * s - 10_000_000, value=7))
            node.on_voxels(grid(2 * s, [2 * s] * (len(rig.cameras) - 1) + [2 * s - 10_000_000]))
            assert len(calls) == 2 and [int(v[0, 0]) for v in calls[1].silhouettes] == [1, 1, 1, 7]
            for cam in rig.cameras[:-1]:  # the last camera's silhouette is late
                node.on_silhouette(cam.name, silhouette(cam, 3 * s))
            node.on_silhouette(rig.cameras[-1].name, silhouette(rig.cameras[-1], 3 * s + 1))  # another frame
            node.on_voxels(grid(3 * s))
            assert len(calls) == 2 and node.pending is not None  # waits
            node.on_silhouette(rig.cameras[-1].name, silhouette(rig.cameras[-1], 3 * s))
            assert len(calls) == 3 and node.pending is None  # fitted once its set was complete
            for cam in rig.cameras[:2]:
                node.on_silhouette(cam.name, silhouette(cam, 4 * s))
            node.on_voxels(grid(4 * s))
            node._flush_pending()  # silhouette_wait not yet passed: still waiting
            assert len(calls) == 3
            node.pending_since -= 1.0
            node._flush_pending()  # passed: fitted with the cameras that came
            assert len(calls) == 4 and len(calls[3].models) == 2
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()
    rclpy.init(args=["test", "--ros-args", "-p", "method:=fit"], domain_id=domain_id)
    try:
        node = TrackerNode()
        try:
            assert node.views is None
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


def test_tracker_node_declares_its_methods_parameters_only(domain_id, capfd) -> None:
    """The node declares the parameters of its `method` (voxpose_tracker.factory.PARAM_GROUPS) and
    no other's; one given for another method is refused in one line naming that method; every
    description says what the parameter is (no placeholder)."""
    import rclpy

    from voxpose_tracker import PARAM_GROUPS
    from voxpose_tracker.node import TrackerNode, method_parameter_names

    names = method_parameter_names()
    for method in PARAM_GROUPS:
        args = ["test", "--ros-args", "-p", f"method:={method}", "-p", "fit.inside_tol:=0.5", "-p",
                "tracker.label_gate:=3.0"]
        rclpy.init(args=args, domain_id=domain_id)
        try:
            node = TrackerNode()
            try:
                declared = set(node.list_parameters([], 10).names)
                assert names[method] <= declared
                others = set().union(*names.values()) - names[method]
                assert not (others & declared), f"{method}: declares {sorted(others & declared)[:3]}"
                descriptions = [d.description for d in node.describe_parameters(sorted(names[method]))]
                assert all(len(d) > 20 and "see README" not in d for d in descriptions)
            finally:
                node.destroy_node()
        finally:
            rclpy.shutdown()
        err = capfd.readouterr().err
        refused = "fit.inside_tol" if method != "fit" else "tracker.label_gate"
        owner = "fit" if method != "fit" else "ekf"
        assert f"parameter {refused} belongs to method '{owner}', not to this node's method '{method}'" in err, err


def test_a_sigint_while_a_node_starts_is_a_clean_stop(domain_id, monkeypatch) -> None:
    """run_node: rclpy's SIGINT handler shuts the context down under a node still declaring its
    parameters (seen in a loaded CI run: exit 1 with an RCLError); that is a clean stop (0). An
    error with the context still up is not swallowed."""
    import rclpy
    from rclpy.node import Node

    from voxpose_common.ros_node import run_node

    def interrupted() -> Node:
        node = Node("starting")
        rclpy.try_shutdown()  # what the SIGINT handler does
        node.declare_parameter("x", 1.0)  # raises: the context is gone
        return node

    args = ["test", "--ros-args", "-p", "unused:=1"]
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    assert run_node(interrupted, args) == 0

    def broken() -> Node:
        raise ValueError("a real error")

    with pytest.raises(ValueError):
        run_node(broken, args)
    assert not rclpy.ok()
