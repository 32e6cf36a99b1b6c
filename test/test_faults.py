"""Faults, each through real node processes over DDS (own ROS_DOMAIN_ID each): a segmentation node
killed mid-run and restarted, corrupt and wrong messages injected, a recording in which a camera
stops."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
import yaml

from graph_helpers import ROOT, Probe, next_domain_id, paper_params
from voxpose_tools.supervisor import Graph, GraphWatcher, NodeSpec, executable

BAG = ROOT / "bags" / "slow"


def _player(rate: float = 1.0) -> NodeSpec:
    topics = "[" + ",".join(f"'/cam{k}/image_raw'" for k in range(4)) + "]"
    return NodeSpec("/bag_player", [str(executable("voxpose_tools", "bag_player")), "--ros-args", "-p",
                                    f"bag:={BAG}", "-p", f"rate:={rate}", "-p", "loop:=true", "-p",
                                    "restamp_loops:=true", "-p", "wait_for_subscribers:=10.0", "-p",
                                    f"topics:={topics}"])


@pytest.mark.slow
def test_segmentation_node_killed_and_restarted(tmp_path) -> None:
    """min_cameras = 3: with one segmentation node killed the poses keep coming from 3 cameras;
    restarted (loading the background it saved), carving is back to 4 cameras."""
    from voxpose_common.qos import RESULT_QOS
    from voxpose_msgs.msg import BodyPose

    domain = next_domain_id()
    params = {"carving": {"min_cameras": 3}}
    for k in range(4):
        params[f"/cam{k}/segmentation"] = {"save_background_model": str(tmp_path / f"cam{k}.npz")}
    graph = Graph(BAG / "rig.yaml", paper_params(tmp_path / "params.yaml", params), tmp_path / "logs", domain_id=domain)
    watcher = GraphWatcher(domain)
    poses: list[tuple[float, int, int]] = []
    watcher.node.create_subscription(BodyPose, "/voxpose/body_pose",
                                     lambda m: poses.append((time.monotonic(), m.cameras_used, m.tracking_state)),
                                     RESULT_QOS)

    def wait_for(cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not cond():
            watcher.spin_for(0.1)
        return cond()

    try:
        graph.start()
        assert not watcher.wait_for_subscribers([f"/cam{k}/image_raw" for k in range(4)] + ["/voxpose/voxels"], 60, graph)
        graph.start([_player()])
        assert wait_for(lambda: sum(1 for _, c, s in poses if c == 4 and s == 2) >= 10, 40), poses[-5:]
        victim = graph.procs["/cam1/segmentation"]
        victim.send_signal(signal.SIGKILL)  # a crash, not a clean stop
        victim.wait(10)
        t_kill = time.monotonic()

        def after_kill() -> list[tuple[int, int]]:
            return [(c, s) for t, c, s in poses if t > t_kill + 1.0]

        # the pose keeps coming (15 Hz: 15 poses in a second on a quiet machine): wait on that with
        # a generous bound rather than counting over a fixed window (a loaded machine is slower)
        # (and until a frame with the person: the loop's empty stretch, 1.3 s of every 4, may fill
        # the first second after the kill)
        assert wait_for(lambda: len(after_kill()) >= 15 and any(s == 2 for _, s in after_kill()), 30), poses[-5:]
        after = after_kill()
        assert all(c == 3 for c, _ in after)
        # the looped recording has its empty frames (no person) too; with a person: a pose, not lost
        assert sum(s == 3 for _, s in after) <= 0.3 * len(after) and any(s == 2 for _, s in after)
        restart = [s for s in graph.specs() if s.name == "/cam1/segmentation"][0]
        restart.cmd += ["-p", f"background_model:={tmp_path / 'cam1.npz'}"]
        t_restart = time.monotonic()
        graph.start([restart])
        assert wait_for(lambda: sum(1 for t, c, _ in poses if t > t_restart and c == 4) >= 10, 30)
    finally:
        codes = graph.stop()
        watcher.close()
    log = (tmp_path / "logs" / "carving.log").read_text()
    assert "carving without cam1" in log
    assert "background model loaded" in (tmp_path / "logs" / "cam1_segmentation.log").read_text()
    assert all(c in (0, -signal.SIGINT) for n, c in codes.items() if n not in ("/bag_player",)), codes


@pytest.mark.slow
def test_corrupt_and_wrong_messages_are_dropped_and_counted(tmp_path) -> None:
    """Carving and tracker: silhouettes of the wrong encoding or size, a truncated silhouette, a
    voxel grid whose data does not match its size, stamps that go backwards: each dropped with a
    log line and a counter; the good frame sets around them still give poses."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from voxpose_common.bag_io import read_topics
    from voxpose_common.image_conversions import fill_image, image_to_array
    from voxpose_common.stamps import set_stamp, stamp_to_ns
    from voxpose_common.voxel_conversions import Grid, grid_to_msg
    from voxpose_msgs.msg import BodyPose, VoxelGrid

    domain = next_domain_id()
    graph = Graph(BAG / "rig.yaml", None, tmp_path / "logs", domain_id=domain, segmentation=False, lossless=True)
    probe = Probe(domain)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    poses: list = []
    probe.node.create_subscription(BodyPose, "/voxpose/body_pose", poses.append, qos)
    pubs = {k: probe.node.create_publisher(Image, f"/cam{k}/silhouette", qos) for k in range(4)}
    vox = probe.node.create_publisher(VoxelGrid, "/voxpose/voxels", qos)
    raw = read_topics(BAG, lambda t: t.endswith("/silhouette_truth"))
    stamps = sorted(raw["/cam0/silhouette_truth"])[22:50]

    def silhouette(k: int, t: int) -> Image:
        m = Image()
        fill_image(m, image_to_array(raw[f"/cam{k}/silhouette_truth"][t], ("mono8",)), "mono8")
        set_stamp(m.header.stamp, t)
        m.header.frame_id = "world"
        return m

    try:
        graph.start()
        assert probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values())
                                and vox.get_subscription_count(), 60)
        # warm up until carving's output has reached the tracker (discovery is asynchronous)
        while stamps and not poses:
            t = stamps.pop(0)
            for k in range(4):
                pubs[k].publish(silhouette(k, t))
            probe.spin_until(lambda: bool(poses), 2.0)
        assert poses and len(stamps) >= 10
        stamps = stamps[:10]
        poses.clear()
        bad = Image()
        fill_image(bad, np.zeros((240, 320, 3), np.uint8), "rgb8")  # wrong encoding
        pubs[0].publish(bad)
        small = Image()
        fill_image(small, np.zeros((100, 100), np.uint8), "mono8")  # wrong size
        pubs[1].publish(small)
        cut = Image()
        fill_image(cut, np.zeros((240, 320), np.uint8), "mono8")
        cut.data = bytes(cut.data)[:1000]  # truncated
        pubs[2].publish(cut)
        broken = VoxelGrid()
        broken.size_x = broken.size_y = broken.size_z = 10
        broken.voxel_size = 0.05
        broken.occupancy = [1, 2, 3]  # 1000 voxels need 125 bytes
        vox.publish(broken)
        for i, t in enumerate(stamps):
            for k in range(4):
                pubs[k].publish(silhouette(k, t))
            if i == 5:  # a stale set: stamps before the last carved one
                for k in range(4):
                    pubs[k].publish(silhouette(k, stamps[0]))
            probe.spin_until(lambda: False, 0.05)
        # every set's pose is in (poses of warm-up sets may come after those cleared)
        assert probe.spin_until(lambda: {stamp_to_ns(m.header.stamp) for m in poses} >= set(stamps), 30), len(poses)
        late = grid_to_msg(Grid(np.ones((3, 3, 4), bool), np.zeros(3), 0.05), VoxelGrid())
        late.header.frame_id = "world"
        # a valid grid stamped 0.2 s before the tracker's last frame: out of order (stale); further back
        # than the tracker's clock_jump (1 s) it would be a clock reset instead (test_soak)
        late_ns = stamps[-1] - 200_000_000
        set_stamp(late.header.stamp, late_ns)
        before = len(poses)
        vox.publish(late)

        def answer() -> list:  # the late grid's pose (a warm-up set's may still come in between)
            return [m for m in poses[before:] if stamp_to_ns(m.header.stamp) == late_ns]

        assert probe.spin_until(lambda: bool(answer()), 10)
        assert [m.tracking_state for m in answer()] == [BodyPose.STATE_LOST]
        states = [m.tracking_state for m in poses[:before] if stamp_to_ns(m.header.stamp) in stamps]
        assert len(states) == len(stamps) and states.count(BodyPose.STATE_TRACKING) >= len(stamps) - 2
        assert all(p.poll() is None for p in graph.procs.values())
    finally:
        graph.stop()
        probe.close()
    carving = (tmp_path / "logs" / "carving.log").read_text()
    tracker = (tmp_path / "logs" / "tracker.log").read_text()
    for reason in ("bad_silhouette", "wrong_size", "stale_stamp"):
        assert f"dropped input ({reason}" in carving, reason
    assert "dropped input (bad_grid" in tracker and "stale_stamp" in tracker


@pytest.mark.slow
def test_recording_in_which_a_camera_stops(tmp_path) -> None:
    """cam2 stops half-way through the person's frames: with min_cameras = 3 every later frame
    set still gives a pose (from three cameras), and carving reports the missing camera."""
    from voxpose_common.bag_io import BagWriter, open_reader
    from voxpose_eval.evaluate import evaluate
    from voxpose_tools.process import run_process

    cut_bag = tmp_path / "cam2_stops"
    with open_reader(BAG) as r:
        stamps = sorted({t for c, t, _ in r.messages(connections=[c for c in r.connections
                                                                     if c.topic == "/cam2/image_raw"])})
        stop_at = stamps[40]  # 20 empty + 20 person frames, then nothing from cam2
        with BagWriter(cut_bag) as w:
            for c in r.connections:
                w.add_topic(c.topic, c.msgtype, reliable=not c.topic.endswith(("image_raw", "camera_info")))
            for c, t, raw in r.messages():
                if c.topic.startswith("/cam2/") and t >= stop_at:
                    continue
                w.write_raw(c.topic, t, raw)
    (cut_bag / "rig.yaml").write_text((BAG / "rig.yaml").read_text())
    (tmp_path / "params.yaml").write_text(yaml.safe_dump({"carving": {"ros__parameters": {"min_cameras": 3}}}))
    counts = run_process(cut_bag, cut_bag / "rig.yaml", tmp_path / "out", params=tmp_path / "params.yaml", rate=1.0,
                         log_dir=tmp_path / "logs", domain_id=next_domain_id(), quiet=True)
    assert counts["/voxpose/body_pose"] == 40
    r = evaluate(tmp_path / "out", cut_bag)
    assert r["lost_frames"] == 0 and r["head_located_percent"] == 100.0
    assert "carving without cam2" in (tmp_path / "logs" / "carving.log").read_text()
