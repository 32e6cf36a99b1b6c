"""The graph across hosts (issue 18): network namespaces joined by veth links to a bridge in a
namespace of its own stand for two camera hosts, a carving + tracker host and a robot host that
only subscribes to the pose. Discovery is unicast to static peers (no multicast), over UDP only."""

from __future__ import annotations

import re
import subprocess
import time

import numpy as np
import pytest
import yaml

from graph_helpers import PAPER_YAML, ROOT, next_domain_id, paper_params
from voxpose_bench import hosts
from voxpose_common.dds import ros_env
from voxpose_tools.supervisor import Graph

BAG = ROOT / "bags" / "slow"
PLAYERS_START_S = 8.0  # the camera hosts' players start this long after they are launched, together
pytestmark = [pytest.mark.skipif(hosts.available() is not None, reason=str(hosts.available())), pytest.mark.slow]


def _link_bytes(net: hosts.HostNet, host: str) -> int:
    """Bytes the host received on its link (its eth0)."""
    r = subprocess.run(["ip", "-n", net.ns(host), "-s", "-j", "link", "show", "eth0"], capture_output=True, text=True,
                       check=True)
    return int(yaml.safe_load(r.stdout)[0]["stats64"]["rx"]["bytes"])


def _stages_dead(graph: Graph) -> dict[str, int]:
    """Nodes that exited, the players (which exit when their recording is done) aside."""
    return {n: c for n, c in graph.dead().items() if not n.endswith("bag_player")}


def _wait(cond, timeout: float, graph: Graph) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond() and not _stages_dead(graph):
        time.sleep(0.2)
    return cond()


def _up(graph: Graph, net: hosts.HostNet, layout: hosts.HostLayout, out, player_args: list[str]) -> list:
    """Start the graph's nodes on their hosts and wait until the robot host sees every node and
    every subscription across the hosts; returns the players' specs (not started)."""
    stages, players = hosts.graph_specs(graph, layout, net, BAG, out, player_args)
    graph.start(stages)
    topics = [c.silhouette_topic + "/compressed" for c in graph.rig.cameras] + ["/voxpose/voxels", "/voxpose/body_pose"]
    ready = subprocess.run(hosts.ready_cmd(net, hosts.ROBOT_HOST, [s.name for s in stages], topics),
                           env={**ros_env(graph.domain_id), **net.env(hosts.ROBOT_HOST)}, capture_output=True,
                           text=True, timeout=hosts.READY_S + 30)
    assert ready.returncode == 0, (ready.stdout, ready.stderr, graph.dead())
    return players


def test_four_hosts_give_the_one_host_poses(tmp_path) -> None:
    """Lossless (reliable) graph: the robot host's poses equal `voxpose process` on one host,
    frame by frame; the silhouettes cross as PNG (carving's silhouette_transport: compressed), and
    the core host's link carries a small fraction of what raw silhouettes would be."""
    from voxpose_common.bag_io import read_topics
    from voxpose_tools.process import run_process

    ref_dir = tmp_path / "one_host"
    run_process(BAG, BAG / "rig.yaml", ref_dir, params=PAPER_YAML, log_dir=tmp_path / "ref_logs",
                domain_id=next_domain_id(), quiet=True)
    ref = read_topics(ref_dir, lambda t: t == "/voxpose/body_pose")["/voxpose/body_pose"]
    assert len(ref) == 40

    domain = next_domain_id()
    graph = Graph(BAG / "rig.yaml", PAPER_YAML, tmp_path / "logs", domain_id=domain, lossless=True,
                  silhouette_transport="compressed")
    layout = hosts.HostLayout.split(graph.rig.names)
    assert layout.cameras == {"cam_a": ["cam0", "cam1"], "cam_b": ["cam2", "cam3"]}
    out = tmp_path / "robot.jsonl"
    with hosts.HostNet(layout.hosts) as net:
        try:
            players = _up(graph, net, layout, out, ["-p", "reliable:=true", "-p", "exit_when_done:=true"])
            before = _link_bytes(net, hosts.CORE_HOST)
            graph.start(players)
            assert _wait(lambda: len(hosts.read_robot(out)) >= 40, 120, graph), (len(hosts.read_robot(out)), _stages_dead(graph))
            core_bytes = _link_bytes(net, hosts.CORE_HOST) - before
        finally:
            graph.stop()  # (a node whose DDS teardown hangs is killed; seen once, under load)
        names = list(net.addresses)
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not any(net.ns(h) in left for h in names)  # every namespace removed
    got = {p["stamp"]: p for p in hosts.read_robot(out)}
    assert sorted(got) == sorted(ref)
    for stamp, msg in ref.items():
        want = {n: [p.x, p.y, p.z] for n, p in zip(msg.joint_names, msg.joint_positions, strict=True)}
        assert got[stamp]["state"] == msg.tracking_state and set(got[stamp]["joints"]) == set(want)
        for n, xyz in want.items():
            np.testing.assert_allclose(got[stamp]["joints"][n], xyz, atol=1e-6)
    raw_silhouettes = 60 * 4 * 320 * 240
    print(f"core host received {core_bytes} bytes ({raw_silhouettes} in raw silhouettes)")
    assert 0 < core_bytes < 0.2 * raw_silhouettes, core_bytes  # PNG silhouettes (and DDS's own traffic)


def test_a_camera_host_that_disappears_and_returns(tmp_path) -> None:
    """Live graph (sensor-data QoS), min_cameras 2: camera host B's link is cut, carving goes on
    with cam0 and cam1 and says which cameras it carves without; the link restored, B's cameras
    are carved again."""
    params = paper_params(tmp_path / "params.yaml", {"carving": {"min_cameras": 2}})
    graph = Graph(BAG / "rig.yaml", params, tmp_path / "logs", domain_id=next_domain_id(),
                  silhouette_transport="compressed")
    layout = hosts.HostLayout.split(graph.rig.names)
    out = tmp_path / "robot.jsonl"
    with hosts.HostNet(layout.hosts) as net:
        try:
            # both camera hosts' players start together: stamps a host's late start put behind the
            # carved sets' would be stale (as they are for a camera host whose clock is behind)
            players = _up(graph, net, layout, out, ["-p", "loop:=true", "-p", "restamp_loops:=true", "-p",
                                                    f"start_at:={time.time() + PLAYERS_START_S}"])
            graph.start(players)

            def since(t0: int, cams: int) -> int:
                return sum(1 for p in hosts.read_robot(out)[t0:] if p["cameras"] == cams)

            assert _wait(lambda: since(0, 4) >= 15, 60, graph), hosts.read_robot(out)[-3:]
            net.set_link("cam_b", up=False)
            time.sleep(1.0)  # what was in flight, and carving's camera_timeout (0.5 s)
            cut = len(hosts.read_robot(out))
            assert _wait(lambda: since(cut, 2) >= 15, 30, graph), hosts.read_robot(out)[-3:]
            assert since(cut, 4) == 0
            net.set_link("cam_b", up=True)
            back = len(hosts.read_robot(out))
            assert _wait(lambda: since(back, 4) >= 15, 60, graph), hosts.read_robot(out)[-3:]
        finally:
            graph.stop()
    carving = (tmp_path / "logs" / "carving.log").read_text(errors="replace")
    assert "carving without cam2, cam3 (2 cameras)" in carving
    lost = {c for line in re.findall(r"no silhouette from ([\w, ]+) for 0.5 s", carving) for c in line.split(", ")}
    back = {c for line in re.findall(r"\]: ([\w, ]+) delivering again", carving) for c in line.split(", ")}
    assert {"cam2", "cam3"} <= lost and {"cam2", "cam3"} <= back, (lost, back)
