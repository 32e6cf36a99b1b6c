"""Long runs (issue 19), short enough for CI: the live graph on the looping recording for a
minute with flat memory, and a clock that jumps back without stopping the poses."""

from __future__ import annotations

import re
import time

import pytest

from graph_helpers import PAPER_YAML, ROOT, next_domain_id, paper_params
from voxpose_tools.supervisor import Graph, GraphWatcher, NodeSpec, executable

BAG = ROOT / "bags" / "slow"
STAGES = [f"/cam{k}/segmentation" for k in range(4)] + ["/carving", "/tracker"]
# A steady leak raises RSS at nearly every 5 s sample: the nodes grew 40-60 MB / h (55-80 kB a
# sample). In the first two minutes the nodes still creep by a page (4 kB) now and then, and a leak
# as small as the old timing history (2-3 MB / h, a page a sample) is no different in one minute: the
# 45-minute `voxpose bench soak` measures those; this bound catches the kind of growth.
MAX_STEP_MB_PER_H = 8.0


@pytest.mark.slow
def test_a_minute_of_live_graph_keeps_memory_flat(tmp_path) -> None:
    from voxpose_bench import soak

    # the paper's pipeline at 15 Hz: the default's person model and fit do not keep up live on 2 cores
    res = soak.run_soak(BAG, minutes=1.5, rate_hz=15.0, domain_id=next_domain_id(), log_dir=tmp_path,
                        warmup_s=45.0, sample_s=5.0, params=PAPER_YAML, report=lambda _line: None)
    assert sorted(res.nodes()) == sorted(STAGES)
    steps = {n: res.step_kb_per_hour(n) / 1024 for n in STAGES}
    assert all(v <= MAX_STEP_MB_PER_H for v in steps.values()), (steps, soak.format_result(res))
    poses = sum(iv.poses for iv in res.intervals)
    assert poses >= 0.6 * 15 * 60, soak.format_result(res)  # the graph kept up (loaded CI machines: 60 %)
    assert res.minute_p95(1) < 1000.0


@pytest.mark.slow
def test_clock_jump_back_resets_and_poses_keep_coming(tmp_path) -> None:
    """The player loops the recording without restamping: at every pass the stamps jump back 4 s.
    Carving and tracker reset and log it, and every pass gets its poses (before: only the first)."""
    from voxpose_common.qos import RESULT_QOS
    from voxpose_common.stamps import stamp_to_ns
    from voxpose_msgs.msg import BodyPose

    domain = next_domain_id()
    graph = Graph(BAG / "rig.yaml", PAPER_YAML, tmp_path / "logs", domain_id=domain)  # (live: the paper's pipeline)
    watcher = GraphWatcher(domain)
    poses: list[tuple[int, int]] = []
    watcher.node.create_subscription(BodyPose, "/voxpose/body_pose",
                                     lambda m: poses.append((stamp_to_ns(m.header.stamp), m.tracking_state)),
                                     RESULT_QOS)
    topics = "[" + ",".join(f"'/cam{k}/image_raw'" for k in range(4)) + "]"
    player = NodeSpec("/bag_player", [executable("voxpose_tools", "bag_player"), "--ros-args",
                                      "-p", f"bag:={BAG}", "-p", "loop:=true", "-p", "restamp_loops:=false",
                                      "-p", "wait_for_subscribers:=10.0", "-p", "settle:=2.0", "-p", f"topics:={topics}"])

    def passes() -> list[list[int]]:
        """The poses' states, split where the stamps go back."""
        out: list[list[int]] = [[]]
        for i, (stamp, state) in enumerate(poses):
            if i and stamp < poses[i - 1][0] - 1_000_000_000:
                out.append([])
            out[-1].append(state)
        return out

    try:
        graph.start()
        assert not watcher.wait_for_subscribers([f"/cam{k}/image_raw" for k in range(4)], 60, graph)
        graph.start([player])
        end = time.monotonic() + 60.0
        while len(passes()) < 4 and time.monotonic() < end:
            watcher.spin_for(0.2)
    finally:
        graph.stop()
        watcher.close()
    got = passes()
    assert len(got) >= 4, [len(p) for p in got]
    tracked = [sum(s == 2 for s in p) for p in got[:3]]  # TRACKING in each complete pass
    assert tracked[0] >= 20 and min(tracked[1:]) >= 0.7 * tracked[0], tracked
    carving = (tmp_path / "logs" / "carving.log").read_text(errors="replace")
    assert "stamps jumped back by" in carving and "synchroniser reset" in carving


@pytest.mark.slow
@pytest.mark.parametrize("min_cameras", [3, 4])
def test_a_camera_whose_clock_is_off(tmp_path, min_cameras) -> None:
    """cam3's images come stamped 100 ms late (its host's clock is off; slop is 20 ms). With
    min_cameras 3 carving leaves it out, says why, and the poses go on from three cameras; with
    every camera required no set completes, and carving says how far apart the stamps are."""

    from voxpose_common.qos import RESULT_QOS
    from voxpose_msgs.msg import BodyPose

    domain = next_domain_id()
    params = paper_params(tmp_path / "params.yaml", {"carving": {"min_cameras": min_cameras}})
    graph = Graph(BAG / "rig.yaml", params, tmp_path / "logs", domain_id=domain)
    watcher = GraphWatcher(domain)
    poses: list[int] = []
    watcher.node.create_subscription(BodyPose, "/voxpose/body_pose", lambda m: poses.append(m.cameras_used), RESULT_QOS)

    def player(name: str, cams: list[int], offset: float) -> NodeSpec:
        topics = "[" + ",".join(f"'/cam{k}/image_raw'" for k in cams) + "]"
        return NodeSpec(f"/{name}", [executable("voxpose_tools", "bag_player"), "--ros-args", "-r", f"__node:={name}",
                                     "-p", f"bag:={BAG}", "-p", "loop:=true", "-p", "restamp_loops:=true",
                                     "-p", f"stamp_offset:={offset}", "-p", "wait_for_subscribers:=10.0",
                                     "-p", f"start_at:={start_at}",
                                     "-p", f"topics:={topics}"])

    try:
        graph.start()
        assert not watcher.wait_for_subscribers([f"/cam{k}/image_raw" for k in range(4)], 60, graph)
        start_at = time.time() + 8.0  # the two players start together (their stamps then differ by the offset)
        graph.start([player("player_a", [0, 1, 2], 0.0), player("player_b", [3], 0.1)])
        end = time.monotonic() + 28.0
        while time.monotonic() < end and sum(c == 3 for c in poses) < 20:
            watcher.spin_for(0.2)
    finally:
        graph.stop()
        watcher.close()
    carving = (tmp_path / "logs" / "carving.log").read_text(errors="replace")
    if min_cameras == 3:
        assert sum(c == 3 for c in poses) >= 20, poses[-5:]
        # 100 ms is 1.5 frame periods at 15 Hz: stamps show it modulo a period, as +33 ms (when the
        # two players start apart on a loaded machine, cam3's stamps are seconds apart instead)
        assert re.search(r"cam3: stamps [+-]\d+\.\d{3} s off", carving) and "left out until they agree" in carving
    else:
        assert len(poses) <= 2, poses  # (the players' first images may pair before the offset shows)
        # the offset shows modulo a frame period (+0.033 s as a rule); when the two players start
        # apart on a loaded machine, cam3's stamps are another stretch of the looped recording's
        # (then carving gives the distance of the medians)
        warned = [line for line in carving.splitlines() if "no frame set for" in line]
        assert warned and any(re.search(r"cam3 [+-]\d+\.\d{3} s", line) for line in warned), warned[-3:] or carving[-3000:]
