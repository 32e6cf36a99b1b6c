"""Hostile input over DDS to running carving and tracker nodes (issue 32): the issue's 1 MB grid of
200^3 voxels all occupied, a random half-full grid, a checkerboard, 1 m voxels, an origin of 1e30,
300 cameras and the studio's whole volume occupied on voxpose/voxels, NaN, infinite, 1e300 and 2 km translations on cam1/extrinsics,
amid the valid frame sets of `slow`: both nodes stay up and count each, the tracker's memory does
not grow, and the valid frames give the same poses as in a run without them."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from graph_helpers import ROOT, Probe, next_domain_id

BAG = ROOT / "bags" / "slow"


def hostile_grids() -> list:
    from voxpose_common.voxel_conversions import Grid, grid_to_msg
    from voxpose_msgs.msg import VoxelGrid

    rng = np.random.default_rng(0)
    box = np.array([-0.5, -0.5, 0.0])
    grids = [Grid(np.ones((200, 200, 200), bool), np.array([-5.0, -5.0, 0.0]), 0.05),
             Grid(rng.random((20, 20, 36)) < 0.5, box, 0.05),
             Grid(np.indices((20, 20, 36)).sum(axis=0) % 2 == 0, box, 0.05),
             Grid(np.ones((2, 2, 2), bool), box, 1.0),
             Grid(np.ones((8, 8, 8), bool), np.array([1e30, 0.0, 0.0]), 0.05),
             Grid(np.ones((70, 70, 44), bool), np.array([-1.75, -1.75, 0.0]), 0.05)]  # the whole studio
    msgs = [grid_to_msg(g, VoxelGrid()) for g in grids]
    many = grid_to_msg(Grid(np.ones((8, 8, 8), bool), box, 0.05), VoxelGrid())
    many.cameras_used = [f"cam{i}" for i in range(300)]
    msgs.append(many)
    for m in msgs:
        m.header.frame_id = "world"
    assert len(msgs[0].occupancy) == 1_000_000
    return msgs


def hostile_extrinsics() -> list:
    from geometry_msgs.msg import TransformStamped

    out = []
    for value in (math.nan, math.inf, 1e300, 2000.0):
        m = TransformStamped()
        m.transform.rotation.w = 1.0
        m.transform.translation.x = value
        out.append(m)
    return out


def peak_rss_kb(pid: int) -> int:
    text = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmHWM:\s+(\d+) kB", text).group(1))


def run_graph(tmp_path, hostile: bool) -> tuple[dict[int, tuple], str, str, int]:
    """Empty frame sets until the tracker answers (it stays as new), then 8 sets with the person,
    the hostile messages after the third: (poses by stamp, carving's log, tracker's log, the
    tracker's peak resident memory in kB)."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from voxpose_common.bag_io import read_topics
    from voxpose_common.image_conversions import fill_image, image_to_array
    from voxpose_common.stamps import set_stamp, stamp_to_ns
    from voxpose_msgs.msg import BodyPose, VoxelGrid
    from voxpose_tools.supervisor import Graph

    domain = next_domain_id()
    logs = tmp_path / ("hostile" if hostile else "clean")
    graph = Graph(BAG / "rig.yaml", None, logs, domain_id=domain, segmentation=False, lossless=True)
    probe = Probe(domain)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    poses: list = []
    probe.node.create_subscription(BodyPose, "/voxpose/body_pose", poses.append, qos)
    pubs = {k: probe.node.create_publisher(Image, f"/cam{k}/silhouette", qos) for k in range(4)}
    vox = probe.node.create_publisher(VoxelGrid, "/voxpose/voxels", qos)
    ext = probe.node.create_publisher(TransformStamped, "/cam1/extrinsics", 10)
    raw = read_topics(BAG, lambda t: t.endswith("/silhouette_truth"))
    stamps = sorted(raw["/cam0/silhouette_truth"])

    def send_set(t: int) -> None:
        for k in range(4):
            m = fill_image(Image(), image_to_array(raw[f"/cam{k}/silhouette_truth"][t], ("mono8",)), "mono8")
            set_stamp(m.header.stamp, t)
            m.header.frame_id = "world"
            pubs[k].publish(m)

    try:
        graph.start()
        assert probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values())
                                and vox.get_subscription_count() and ext.get_subscription_count(), 60)
        empty = iter(stamps[:20])
        while not poses:  # nobody in view: the tracker answers NO_PERSON and stays as it started
            send_set(next(empty))
            probe.spin_until(lambda: bool(poses), 2.0)
        assert all(p.tracking_state == BodyPose.STATE_NO_PERSON for p in poses)
        poses.clear()
        valid = stamps[22:30]
        for i, t in enumerate(valid):
            send_set(t)
            if hostile and i == 2:
                probe.spin_until(lambda: False, 0.3)
                for m in hostile_grids():
                    set_stamp(m.header.stamp, t + 1)
                    vox.publish(m)
                for m in hostile_extrinsics():
                    ext.publish(m)
            probe.spin_until(lambda: False, 0.1)
        want = set(valid)
        assert probe.spin_until(lambda: want <= {stamp_to_ns(p.header.stamp) for p in poses}, 60), len(poses)
        probe.spin_until(lambda: False, 0.5)
        assert all(p.poll() is None for p in graph.procs.values()), "a node exited"
        rss = peak_rss_kb(graph.procs["/tracker"].pid)
    finally:
        graph.stop()
        probe.close()
    by_stamp = {stamp_to_ns(p.header.stamp): (p.tracking_state, [(q.x, q.y, q.z) for q in p.joint_positions])
                for p in poses if stamp_to_ns(p.header.stamp) in want}
    return by_stamp, (logs / "carving.log").read_text(), (logs / "tracker.log").read_text(), rss


@pytest.mark.slow
def test_hostile_grids_and_extrinsics_change_nothing_the_graph_publishes(tmp_path) -> None:
    clean, _, _, rss_clean = run_graph(tmp_path, hostile=False)
    got, carving, tracker, rss = run_graph(tmp_path, hostile=True)
    assert sum(s == 2 for s, _ in clean.values()) >= 5, clean  # the person is tracked
    assert got == clean  # the same states and joint positions, bit for bit
    assert rss - rss_clean < 100_000, (rss, rss_clean)  # kB; the grid took the tracker to 1.2 GB
    # refused from the header: 200^3 (beyond the studio), 1 m voxels, 1e30, 300 cameras; not one person:
    # random half-full, checkerboard, the whole studio
    assert "'grid_beyond_limits': 4" in tracker and "'implausible_grid': 3" in tracker, tracker[-2000:]
    assert "dropped input (grid_beyond_limits, 1 so far): grid [-5, -5, 0] to [5, 5, 10] m is not inside" in tracker
    assert "not one person: 8000000 voxels" not in tracker  # the 1 MB grid never reached the tracker's core
    assert "'bad_extrinsics': 4" in carving, carving[-2000:]
    assert "dropped input (bad_extrinsics, 1 so far): cam1: translation (nan, 0.0, 0.0) is not finite" in carving
