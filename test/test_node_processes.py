"""Every node executable, started as its own process, joins the ROS graph and exits 0 on SIGINT."""

from __future__ import annotations

import pytest

from graph_helpers import NODE_EXECUTABLES, executable

# (package, executable) -> (extra arguments, node name expected in the graph)
EXPECTED = {
    ("voxpose_segmentation", "segmentation_node"): (["--ros-args", "-r", "__ns:=/cam0"], "/cam0/segmentation"),
    ("voxpose_carving", "carving_node"): ([], "/carving"),
    ("voxpose_tracker", "tracker_node"): ([], "/tracker"),
    ("voxpose_tools", "bag_player"): ([], "/bag_player"),
    ("voxpose_tools", "bag_recorder"): ([], "/bag_recorder"),
}


def test_every_executable_is_covered() -> None:
    assert {(p, e) for p, e in NODE_EXECUTABLES if e != "supervisor"} == set(EXPECTED)


@pytest.mark.parametrize(("pkg", "exe"), sorted(EXPECTED))
def test_node_joins_graph_and_exits_cleanly_on_sigint(pkg, exe, domain_id, probe, start_node) -> None:
    args, name = EXPECTED[(pkg, exe)]
    proc = start_node([executable(pkg, exe), *args], domain_id, exe)
    seen = probe.spin_until(lambda: name in probe.node_names() or proc.proc.poll() is not None, timeout=20)
    assert seen and proc.proc.poll() is None, f"{name} not in graph {probe.node_names()}:\n{proc.output()}"
    assert proc.interrupt() == 0, proc.output()
    assert "Traceback" not in proc.output()
