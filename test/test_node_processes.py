"""Every node executable, started as its own process, joins the ROS graph and exits 0 on SIGINT."""

from __future__ import annotations

import pytest

from graph_helpers import NODE_EXECUTABLES, executable

# (package, executable) -> (extra arguments, node name expected in the graph)
EXPECTED = {
    ("voxpose_segmentation", "segmentation_node"): (["--ros-args", "-r", "__ns:=/cam0"], "/cam0/segmentation"),
    ("voxpose_capture", "capture_node"): (["--ros-args", "-r", "__ns:=/cam0"], "/cam0/capture"),
    ("voxpose_carving", "carving_node"): ([], "/carving"),
    ("voxpose_tracker", "tracker_node"): ([], "/tracker"),
    ("voxpose_tools", "bag_player"): ([], "/bag_player"),
    ("voxpose_tools", "bag_recorder"): ([], "/bag_recorder"),
}


def test_every_executable_is_covered() -> None:
    assert {(p, e) for p, e in NODE_EXECUTABLES if e != "supervisor"} == set(EXPECTED)


@pytest.mark.slow
@pytest.mark.parametrize(("pkg", "exe"), sorted(EXPECTED))
def test_node_joins_graph_and_exits_cleanly_on_sigint(pkg, exe, domain_id, probe, start_node) -> None:
    args, name = EXPECTED[(pkg, exe)]
    proc = start_node([executable(pkg, exe), *args], domain_id, exe)
    seen = probe.spin_until(lambda: name in probe.node_names() or proc.proc.poll() is not None, timeout=20)
    assert seen and proc.proc.poll() is None, f"{name} not in graph {probe.node_names()}:\n{proc.output()}"
    assert proc.interrupt() == 0, proc.output()
    assert "Traceback" not in proc.output()


@pytest.mark.slow
@pytest.mark.parametrize(("pkg", "exe"), sorted(EXPECTED))
def test_help_lists_topics_and_parameters(pkg, exe, domain_id) -> None:
    """`EXE --ros-args --help` (issue 15, item 4): the node's own declarations, no traceback."""
    import subprocess

    from voxpose_common.dds import ros_env

    r = subprocess.run([str(executable(pkg, exe)), "--ros-args", "--help"], capture_output=True, text=True,
                       env=ros_env(domain_id), timeout=60)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert "parameters (--ros-args -p name:=value" in r.stdout
    if exe not in ("bag_player", "bag_recorder"):  # their topics are the bag's, or given
        assert ("subscribes" in r.stdout) or ("publishes" in r.stdout)
    if exe == "tracker_node":
        assert "  method = 'fit' (read-only)" in r.stdout and "fit_tracker.min_coverage = 0.95" in r.stdout
        assert "tracker.label_gate" not in r.stdout  # the method's parameters only
        assert "see README" not in r.stdout and "TrackerParams." not in r.stdout  # no placeholder description
