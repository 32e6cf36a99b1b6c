"""The supervisor taken down by a signal at any moment (issue 15, item 2): during start-up, while
running, and with a second signal during its shutdown; every node of its graph is gone after."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from graph_helpers import ROOT, next_domain_id
from voxpose_common.dds import ros_env


def _graph_pids(marker: str) -> list[int]:
    """Processes whose command line names the test's own parameters file (every node's does)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if marker in cmd and "supervisor" not in cmd and "voxpose_tools.cli" not in cmd:
            out.append(int(d.name))
    return out


def _start(tmp_path: Path) -> tuple[subprocess.Popen, str]:
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    training_frames: 20\n")
    sup = [sys.executable, "-m", "voxpose_tools.supervisor", "--rig", str(ROOT / "bags" / "slow" / "rig.yaml"),
           "--params", str(params), "--log-dir", str(tmp_path / "logs")]
    p = subprocess.Popen(sup, env=ros_env(next_domain_id()), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True)
    return p, str(params)


def _gone(marker: str, timeout: float = 40.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not _graph_pids(marker):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
@pytest.mark.parametrize(("moment", "sig"), [("start-up", signal.SIGINT), ("running", signal.SIGTERM),
                                             ("running", signal.SIGHUP), ("shutdown", signal.SIGINT)])
def test_no_node_outlives_the_supervisor(tmp_path, moment: str, sig: int) -> None:
    p, marker = _start(tmp_path)
    try:
        if moment == "start-up":
            end = time.monotonic() + 20
            while not _graph_pids(marker) and time.monotonic() < end:  # the first nodes are starting
                time.sleep(0.05)
            assert _graph_pids(marker)
        else:
            line = p.stdout.readline()
            while line and "graph up" not in line:
                line = p.stdout.readline()
            assert "graph up" in line
        p.send_signal(sig)
        if moment == "shutdown":
            time.sleep(0.3)
            p.send_signal(signal.SIGINT)  # a second Ctrl-C while it takes the graph down
        out, _ = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            p.kill()
    assert "Traceback" not in out, out
    assert "supervisor: stopped" in out, out
    assert _gone(marker), f"left running: {_graph_pids(marker)}"


@pytest.mark.slow
def test_process_stopped_by_sigterm_leaves_no_node(tmp_path) -> None:
    """`voxpose process` sent SIGTERM while it plays: the graph is taken down, one line, exit 130."""
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    training_frames: 20\n")
    bag = ROOT / "bags" / "slow"
    env = {k: v for k, v in ros_env().items() if k != "ROS_DOMAIN_ID"}
    env["VOXPOSE_LOCK_DIR"] = str(tmp_path / "locks")
    p = subprocess.Popen([sys.executable, "-m", "voxpose_tools.cli", "process", "--bag", str(bag), "--rig",
                          str(bag / "rig.yaml"), "--out", str(tmp_path / "out"), "--params", str(params)],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        end = time.monotonic() + 60
        # 4 cameras, carving, tracker and the recorder (every command line names tmp_path)
        while len(_graph_pids(str(tmp_path))) < 7 and time.monotonic() < end:
            time.sleep(0.2)
        assert len(_graph_pids(str(tmp_path))) >= 7
        time.sleep(2.0)
        p.send_signal(signal.SIGTERM)
        out, _ = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, out
    assert "Traceback" not in out and "stopped by SIGTERM" in out, out
    assert _gone(str(tmp_path)), f"left running: {_graph_pids(str(tmp_path))}"


class _Node:
    """A node process stand-in: the signals sent to it; it exits 0 once a SIGINT came."""

    def __init__(self) -> None:
        self.signals: list[int] = []
        self.returncode: int | None = None
        self.pid = -1

    def send_signal(self, sig: int) -> None:
        self.signals.append(sig)

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if signal.SIGINT not in self.signals:
            raise subprocess.TimeoutExpired("node", timeout or 0.0)
        self.returncode = 0
        return 0


def test_stop_sends_each_node_one_sigint() -> None:
    """Graph.stop: SIGINT to every node once, escalation only for a node that hangs (a second
    SIGINT landed in a node's cleanup: its closing lines were never written)."""
    from voxpose_tools.supervisor import Graph

    graph = Graph(ROOT / "bags" / "slow" / "rig.yaml")
    nodes = {f"/n{i}": _Node() for i in range(3)}
    graph.procs = dict(nodes)  # type: ignore[arg-type]
    assert graph.stop(timeout=1.0) == {n: 0 for n in nodes}
    assert all(n.signals == [signal.SIGINT] for n in nodes.values()), {k: n.signals for k, n in nodes.items()}
    alone = _Node()
    graph.procs = {"/alone": alone}  # type: ignore[dict-item]
    assert graph.stop_node("/alone", timeout=1.0) == 0 and alone.signals == [signal.SIGINT]
