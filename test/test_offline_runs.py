"""Lossless, honest offline runs (issue 29 item 3, issue 32 item 4): the player paced by the graph,
every frame set a pose or one line naming those without and why, whatever the stages' speed;
counts right for methods without training frames; a corrupt input bag named, what was not played
counted, nothing partial left behind."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from graph_helpers import PAPER_YAML, ROOT, next_domain_id
from voxpose_common.bag_io import BagWriter, open_reader
from voxpose_common.dds import ros_env
from voxpose_common.rig import load_rig
from voxpose_tools import params_file
from voxpose_tools.pacing import FrameSets, Pacer, stall_limit
from voxpose_tools.recording import describe_outcome, drop_summary, frame_set_outcome, ranges

BAG = ROOT / "bags" / "slow"
RIG = load_rig(BAG / "rig.yaml")


# -- pacing --------------------------------------------------------------------------------------
def test_frame_sets_end_when_a_topic_repeats() -> None:
    sets = FrameSets()
    seq = [("a", 10), ("b", 12), ("a", 20), ("b", 21), ("b", 30), ("a", 31), ("a", 40)]
    got = [sets.add(t, s) for t, s in seq]
    assert got == [(0, True), (0, False), (1, True), (1, False), (2, True), (2, False), (3, True)]
    assert sets.stamps == [[10, 12], [20, 21], [30, 31], [40, 40]]


def _sets(n: int) -> FrameSets:
    sets = FrameSets()
    for k in range(n):
        sets.add("a", 100 * k)
    return sets


def test_a_set_waits_for_the_output_of_the_set_window_before() -> None:
    sets = _sets(10)
    pacer = Pacer(window=2, free=3, timeout_s=5.0)
    assert all(pacer.wait_before(k, sets) for k in range(5))  # the free sets and the first window
    released = threading.Event()
    t = threading.Thread(target=lambda: pacer.wait_before(5, sets) and released.set())
    t.start()
    time.sleep(0.3)
    assert not released.is_set()  # set 5 waits for set 3's output
    pacer.output(200)  # set 2's: not enough
    time.sleep(0.3)
    assert not released.is_set()
    pacer.output(300)
    t.join(2.0)
    assert released.is_set() and pacer.timeouts == 0 and pacer.held_s > 0.5


def test_a_stalled_graph_costs_one_timeout_then_sets_go_until_it_outputs_again() -> None:
    sets = _sets(20)
    pacer = Pacer(window=1, timeout_s=0.3)
    pacer.output(0)
    t0 = time.monotonic()
    assert not pacer.wait_before(2, sets)  # no output for set 1: released after the timeout
    assert 0.25 < time.monotonic() - t0 < 1.0 and pacer.timeouts == 1 and pacer.stalled
    t0 = time.monotonic()
    assert not any(pacer.wait_before(k, sets) for k in range(3, 8))  # stalled: no more waiting
    assert time.monotonic() - t0 < 0.1
    pacer.output(900)
    assert not pacer.stalled and pacer.wait_before(10, sets)  # (set 9's output is there)


def test_the_stall_limit_grows_with_a_slow_stage() -> None:
    assert stall_limit(10.0, 0.5) == 10.0 and stall_limit(10.0, 20.0) == 60.0
    clock = [0.0]
    pacer = Pacer(window=1, timeout_s=1.0, clock=lambda: clock[0])
    for k in range(3):
        pacer.output(k)
        clock[0] += 4.0  # an output every 4 s
    assert pacer.longest_gap_s == 4.0 and stall_limit(pacer.timeout_s, pacer.longest_gap_s) == 12.0


class _Spinner:
    def spin_for(self, seconds: float) -> None:
        time.sleep(seconds)


def test_the_drain_waits_while_the_stages_compute_and_stops_when_they_idle(monkeypatch) -> None:
    import voxpose_tools.graph_run as run

    monkeypatch.setattr(run, "BUSY_CAP", 4.0)
    t0 = time.monotonic()
    why = run.drain(_Spinner(), [], 5, stall_s=0.4, cpu=lambda: 0.0)  # idle: stalled after 0.4 s
    assert 0.35 < time.monotonic() - t0 < 1.0 and why is not None and "its stages idle for 0.4 s: it stalled" in why
    t0 = time.monotonic()
    why = run.drain(_Spinner(), [], 5, stall_s=0.4, cpu=lambda: 2.0 * time.monotonic())  # two cores busy
    assert 1.5 < time.monotonic() - t0 < 2.5 and why is not None and "still computing" in why  # the cap: 4 x 0.4 s
    poses = [time.monotonic()]

    def arrive() -> bool:  # a pose every 0.3 s: 0.4 s without one never passes
        if time.monotonic() - poses[-1] > 0.3:
            poses.append(time.monotonic())
        return len(poses) >= 6

    assert run.drain(_Spinner(), poses, 0, stall_s=0.4, done=arrive, cpu=lambda: 0.0) is None and len(poses) == 6


# -- what the parameters file says ---------------------------------------------------------------
@pytest.mark.parametrize(("text", "training"), [
    ("", 20),
    ("/**:\n  ros__parameters:\n    training_frames: 30\n", 30),
    ("/**/segmentation:\n  ros__parameters:\n    method: learned\n", 0),
    ("/**/segmentation:\n  ros__parameters:\n    method: person\n", 0),
    ("/**:\n  ros__parameters:\n    training_frames: 5\n/cam2/segmentation:\n  ros__parameters:\n    training_frames: 9\n", 9),
    ("/**/segmentation:\n  ros__parameters:\n    method: person\n/cam1/segmentation:\n  ros__parameters:\n"
     "    method: horprasert\n", 20),
    ("/*/segmentation:\n  ros__parameters:\n    method: opencv_mog2\n    training_frames: 12\n", 12),
    ("segmentation:\n  ros__parameters:\n    method: person\n", 20),  # /segmentation: no camera's node
])
def test_training_frames_as_the_nodes_read_the_file(tmp_path: Path, text: str, training: int) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    assert params_file.training_frames(path if text else None, RIG) == training


def test_keypoints_topics_are_those_of_the_cameras_with_the_person_model(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("/**/segmentation:\n  ros__parameters:\n    method: person\n"
                    "/cam1/segmentation:\n  ros__parameters:\n    method: learned\n")
    assert params_file.keypoints_topics(path, RIG) == ["/cam0/keypoints", "/cam2/keypoints", "/cam3/keypoints"]
    every = [f"/cam{k}/keypoints" for k in range(4)]
    assert params_file.keypoints_topics(None, RIG) == every  # the default, method auto, gives them too
    path.write_text("/**/segmentation:\n  ros__parameters:\n    method: horprasert\n")
    assert params_file.keypoints_topics(path, RIG) == []


def test_room_bounds_are_carvings(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("/tracker:\n  ros__parameters:\n    room_min: [9, 9, 9]\n"
                    "/carving:\n  ros__parameters:\n    room_min: [-1, -1, 0]\n    room_max: [1, 1, 2]\n")
    assert params_file.room_bounds(path) == ([-1, -1, 0], [1, 1, 2])


# -- the outcome -----------------------------------------------------------------------------------
def test_each_frame_set_without_a_pose_is_named_with_why(tmp_path: Path) -> None:
    sets = [[100 * k, 100 * k + 5] for k in range(12)]
    poses = [100 * k + 5 for k in range(3, 12) if k not in (6, 7)][:-2]  # 3-5, 8, 9 posed; 10, 11 never came
    o = frame_set_outcome(sets, poses, training=3)
    assert (o.poses, o.training, o.dropped, o.unfinished) == (5, [0, 1, 2], [6, 7], [10, 11])
    (tmp_path / "carving.log").write_text("[carving] final: sets 9, dropped input {'stale_stamp': 2}\n")
    (tmp_path / "tracker.log").write_text("[ERROR] [1.0] [tracker]: dropped input (bad_grid, 1 so far): x\n")
    assert drop_summary(tmp_path) == "carving stale_stamp 2, tracker bad_grid 1"
    counts, warning = describe_outcome(o, "it stalled", tmp_path)
    assert counts == "5 poses for 12 frame sets (frame sets 0-2 trained the background model)"
    assert warning == (f"4 of 12 frame sets got no pose: 6-7 (dropped in the graph: carving stale_stamp 2, tracker "
                       f"bad_grid 1); 10-11 (it stalled; --stall-timeout) (logs: {tmp_path})")
    assert describe_outcome(frame_set_outcome(sets, [s[1] for s in sets], 0), "", tmp_path) == (
        "12 poses for 12 frame sets", None)
    assert ranges([1, 3, 4, 5, 9]) == "1, 3-5, 9"


# -- through the graph --------------------------------------------------------------------------
def silhouette_bag(out: Path, first: int, n: int) -> Path:
    """The committed `slow` recording's true silhouettes of frame sets first..first+n-1 as the
    bag's /camK/silhouette (no segmentation, no training frames), with its rig."""
    with open_reader(BAG) as r, BagWriter(out) as w:
        conns = [c for c in r.connections if c.topic.endswith("/silhouette_truth")]
        for c in conns:
            w.add_topic(c.topic.replace("_truth", ""), c.msgtype)
        stamps = sorted({t for c, t, _ in r.messages(connections=conns[:1])})[first:first + n]
        for c, t, raw in r.messages(connections=conns):
            if stamps[0] <= t <= stamps[-1]:
                w.write_raw(c.topic.replace("_truth", ""), t, bytes(raw))
    (out / "rig.yaml").write_text((BAG / "rig.yaml").read_text())
    return out


SLOW_TRACKER = '''"""The tracker node, sleeping DELAY s before each grid from grid FROM on (a test's slow stage)."""
import sys, time
from voxpose_tracker import node
DELAY, FROM = float(sys.argv.pop(1)), int(sys.argv.pop(1))
seen = [0]
original = node.TrackerNode._on_voxels
def slow(self, msg):
    seen[0] += 1
    if seen[0] > FROM:
        time.sleep(DELAY)
    original(self, msg)
node.TrackerNode._on_voxels = slow
sys.exit(node.main())
'''


def _slow_tracker_graph(monkeypatch, tmp_path: Path, delay: float, start: int = 0) -> None:
    """`process` with the tracker node slowed down (test-only: its command wrapped)."""
    import voxpose_tools.process as proc
    from voxpose_tools.supervisor import Graph

    script = tmp_path / "slow_tracker.py"
    script.write_text(SLOW_TRACKER)

    class SlowGraph(Graph):
        def specs(self):
            out = super().specs()
            for s in out:
                if s.name == "/tracker":
                    s.cmd = [sys.executable, str(script), str(delay), str(start), *s.cmd[1:]]
            return out

    monkeypatch.setattr(proc, "Graph", SlowGraph)


@pytest.mark.slow
def test_a_stage_slower_than_the_stall_timeout_loses_no_frame_set(tmp_path, monkeypatch, capsys) -> None:
    """A tracker taking 1.5 s a frame set (asleep: not even computing), a stall timeout of 1 s (what
    the fixed 10 s drain was for a 20 s stage): the player waits for the graph, the run waits as long
    as poses keep coming, every frame set gets its pose, and the counts say so (no training frames:
    the bag holds silhouettes)."""
    from voxpose_tools.process import run_process

    bag = silhouette_bag(tmp_path / "sil", 24, 8)
    _slow_tracker_graph(monkeypatch, tmp_path, 1.5)
    # (the paper's tracker: its own time a frame is nothing beside the 1.5 s, the fit's acquisition is not)
    counts = run_process(bag, bag / "rig.yaml", tmp_path / "out", params=PAPER_YAML, rate=0.0,
                         log_dir=tmp_path / "logs", domain_id=next_domain_id(), stall_s=1.0)
    assert counts["/voxpose/body_pose"] == 8 and counts["/voxpose/voxels"] == 8
    err = capsys.readouterr().err
    assert "voxpose process: 8 poses for 8 frame sets\n" in err and "warning" not in err, err
    player = (tmp_path / "logs" / "bag_player.log").read_text()
    held = float(player.split("held back ")[1].split(" s")[0])
    assert held > 3.0, player  # unpaced (rate 0) it would have played all 8 sets at once
    assert "released after" in player and "0 times released" in player


@pytest.mark.slow
def test_a_stage_that_stops_giving_poses_is_named_in_one_line(tmp_path, monkeypatch, capsys) -> None:
    """The tracker hangs from the 5th frame set on: the run ends once no pose came for the stall
    limit, and one line names the frame sets without a pose and why; the recording is kept."""
    from voxpose_tools.process import run_process

    bag = silhouette_bag(tmp_path / "sil", 24, 8)
    _slow_tracker_graph(monkeypatch, tmp_path, 1000.0, start=4)
    counts = run_process(bag, bag / "rig.yaml", tmp_path / "out", rate=0.0, log_dir=tmp_path / "logs",
                         domain_id=next_domain_id(), stall_s=2.0, quiet=True)
    assert counts["/voxpose/body_pose"] == 4
    warning = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(warning) == 1 and re.fullmatch(
        r"voxpose process: warning: 4 of 8 frame sets got no pose: 4-7 \(no pose came for [\d.]+ s after the graph's "
        r"last one, its stages idle for [\d.]+ s: it stalled; --stall-timeout\) \(logs: .*/logs\)", warning[0]), warning


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), *args], capture_output=True, text=True,
                          env=ros_env(next_domain_id()), timeout=timeout)


@pytest.mark.slow
def test_the_counts_are_right_for_a_method_without_training_frames(tmp_path) -> None:
    """`method: learned` on the committed recording (60 frame sets, 20 of them of the empty room):
    a pose for every set, and the counts say 60 for 60 (not "for 40 after 20 training frames")."""
    params = tmp_path / "learned.yaml"
    params.write_text("/**/segmentation:\n  ros__parameters:\n    method: learned\n")
    r = _cli("process", "--bag", str(BAG), "--rig", str(BAG / "rig.yaml"), "--out", str(tmp_path / "out"),
             "--rate", "2", "--params", str(params))
    assert r.returncode == 0, r.stderr
    assert "voxpose process: 60 poses for 60 frame sets\n" in r.stderr and "warning" not in r.stderr, r.stderr
    r = _cli("process", "--bag", str(BAG), "--rig", str(BAG / "rig.yaml"), "--out", str(tmp_path / "out2"),
             "--rate", "2")
    assert "voxpose process: 40 poses for 60 frame sets (frame sets 0-19 trained the background model)" in r.stderr


def corrupt_bag(out: Path) -> Path:
    """The committed recording's camera images rewritten in many chunks, the start of the middle
    chunk's compressed data (its zstd frame header) garbled; its mcap file."""
    from mcap.reader import make_reader

    with open_reader(BAG) as r, BagWriter(out) as w:
        conns = [c for c in r.connections if c.topic.endswith("/image_raw")]
        for c in conns:
            w.add_topic(c.topic, c.msgtype, reliable=False)
        for c, t, raw in r.messages(connections=conns):
            w.write_raw(c.topic, t, bytes(raw))
    (out / "rig.yaml").write_text((BAG / "rig.yaml").read_text())
    mcap = next(out.glob("*.mcap"))
    with open(mcap, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 5, len(chunks)
    bad = chunks[len(chunks) // 2]
    assert bad.compression == "zstd"
    data = bytearray(mcap.read_bytes())
    # the chunk record: opcode and length (9 bytes), start, end, uncompressed size, CRC, the compression's
    # name (length-prefixed) and the records' length (8 bytes); then the compressed records
    begin = bad.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + len(bad.compression) + 8
    data[begin:begin + 64] = np.random.default_rng(0).integers(0, 256, 64, dtype=np.uint8).tobytes()
    mcap.write_bytes(bytes(data))
    return mcap


@pytest.mark.slow
def test_a_corrupt_input_bag_is_named_counted_and_leaves_nothing(tmp_path) -> None:
    mcap = corrupt_bag(tmp_path / "broken")
    out = tmp_path / "out"
    r = _cli("process", "--bag", str(tmp_path / "broken"), "--rig", str(tmp_path / "broken" / "rig.yaml"),
             "--out", str(out), "--rate", "0")
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"voxpose process: error: the input bag {tmp_path / 'broken'} could not be played to its "
                           f"end: cannot read {mcap}: "), last
    m = re.search(r": played (\d+) of (\d+) messages; (\d+) not played", last)
    assert m, last
    played, total = int(m[1]), int(m[2])
    assert total == 240 and 0 < played < 240 and f"; {total - played} not played" in last, last
    assert f"nothing recorded is left in {out} (--keep-partial keeps it)" in last
    assert "recording" not in last.split("could not")[0] and not out.exists()
    assert "playback done" not in r.stderr
    r = _cli("process", "--bag", str(tmp_path / "broken"), "--rig", str(tmp_path / "broken" / "rig.yaml"),
             "--out", str(out), "--rate", "0", "--keep-partial")
    assert r.returncode == 2 and (out / "metadata.yaml").exists(), r.stderr
    assert "nothing recorded is left" not in r.stderr
