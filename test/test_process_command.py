"""`voxpose process`: the one-line reasons for inputs it cannot use (the recordings themselves go
through the graph in test_end_to_end.py)."""

from __future__ import annotations

import shutil
import subprocess

import pytest
import yaml

from graph_helpers import ROOT, next_domain_id
from voxpose_common.dds import ros_env
from voxpose_sim.recordings import DEFAULT
from voxpose_tools.process import ProcessError, run_process

BAG = ROOT / "bags" / DEFAULT


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), "process", *args], capture_output=True, text=True,
                          env=ros_env(next_domain_id()), timeout=120)


def test_missing_bag_is_one_line_and_nonzero(tmp_path) -> None:
    r = _cli("--bag", str(tmp_path / "nope"), "--rig", str(BAG / "rig.yaml"), "--out", str(tmp_path / "o"))
    assert r.returncode != 0
    assert "does not exist" in r.stderr.strip().splitlines()[-1]


def test_bad_rig_and_mismatched_topics(tmp_path) -> None:
    bad = tmp_path / "rig.yaml"
    bad.write_text("cameras: [{name: cam0}]\n")
    with pytest.raises(ProcessError, match="two or more cameras"):
        run_process(BAG, bad, tmp_path / "o1")
    rig = yaml.safe_load((BAG / "rig.yaml").read_text())
    rig["cameras"][0]["name"] = "camX"
    other = tmp_path / "rig2.yaml"
    other.write_text(yaml.safe_dump(rig))
    with pytest.raises(ProcessError, match="missing /camX/image_raw"):
        run_process(BAG, other, tmp_path / "o2")


def test_corrupt_bag_is_reported(tmp_path) -> None:
    broken = tmp_path / "broken"
    shutil.copytree(BAG, broken)
    mcap = next(broken.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:5000])
    with pytest.raises(ProcessError, match="cannot read bag"):
        run_process(broken, broken / "rig.yaml", tmp_path / "o")


def test_a_recording_with_foreign_poses_is_refused(tmp_path) -> None:
    """What another graph on the same domain would leave in the recording: stamps the input does
    not have, or more poses than frame sets."""
    from voxpose_common.bag_io import BagWriter, make_msg
    from voxpose_tools.process import check_recording

    def poses(path, stamps):
        with BagWriter(path) as w:
            w.add_topic("/voxpose/body_pose", "voxpose_msgs/msg/BodyPose")
            for t in stamps:
                m = make_msg("voxpose_msgs/msg/BodyPose")
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
                w.write("/voxpose/body_pose", t, m)

    start = 1_700_000_000_000_000_000
    ours = [start + int(round(k * 1e9 / 15)) for k in range(20, 60)]  # the recording's frame stamps
    poses(tmp_path / "good", ours)
    check_recording(BAG, tmp_path / "good")  # the bag's own stamps: accepted
    poses(tmp_path / "foreign", ours[:10] + [start + 4_000_000_000 + 7])
    with pytest.raises(ProcessError, match="on /voxpose/body_pose .* another graph shares this ROS domain"):
        check_recording(BAG, tmp_path / "foreign")


def test_recorder_status_round_trip() -> None:
    """The recorder's DiagnosticArray names its bag: another recorder's status is not taken for it."""
    from diagnostic_msgs.msg import DiagnosticArray

    from voxpose_tools.bag_recorder import recorded_counts, status_message

    arr = DiagnosticArray(status=[status_message("/a", {"/x": 3, "/voxpose/body_pose": 40})])
    assert recorded_counts(arr, "/a") == {"/x": 3, "/voxpose/body_pose": 40}
    assert recorded_counts(arr, "/b") is None


class _FakeWatcher:
    """Plays a recorder whose counts follow `script` (one entry per spin)."""

    def __init__(self, recorded: list, script: list) -> None:
        self.recorded, self.script, self.spins = recorded, list(script), 0

    def spin_for(self, seconds: float) -> None:
        self.spins += 1
        if self.script:
            self.recorded[0] = self.script.pop(0)


def test_process_waits_for_the_recorder_to_write_every_pose(monkeypatch) -> None:
    """The graph is stopped only once the recorder has written every pose seen (the fixed 3 s wait
    it replaces stopped one of two loaded runs with 18 of 40 poses written), and not forever."""
    import voxpose_tools.graph_run as proc

    monkeypatch.setattr(proc, "RECORDER_SETTLE_S", 0.3)
    monkeypatch.setattr(proc, "RECORDER_STALL_S", 1.0)
    rec: list = [None]
    w = _FakeWatcher(rec, [None] * 5 + [{"/voxpose/body_pose": n} for n in range(0, 41, 4)])
    proc.wait_for_recorder(w, rec, 40)
    assert rec[0] == {"/voxpose/body_pose": 40} and not w.script
    rec = [None]
    w = _FakeWatcher(rec, [{"/voxpose/body_pose": 18}])  # stuck: gives up after the stall bound
    proc.wait_for_recorder(w, rec, 40)
    assert rec[0] == {"/voxpose/body_pose": 18} and w.spins >= 5


@pytest.mark.slow
def test_two_runs_at_once_do_not_mix(tmp_path) -> None:
    """Two `voxpose process` runs at the same time, neither told a domain: each claims its own, and
    each gives what the graph's stages give on its bag alone (the end-to-end tests show those equal
    a lone run through DDS)."""
    from voxpose_bench.tracker import default_pipeline_stats
    from voxpose_eval.evaluate import evaluate

    env = {k: v for k, v in ros_env().items() if k != "ROS_DOMAIN_ID"}
    env["VOXPOSE_LOCK_DIR"] = str(tmp_path / "locks")
    runs = {}
    for name in ("slow", "arms"):
        bag = ROOT / "bags" / name
        runs[name] = subprocess.Popen([str(ROOT / "ros2_ws" / "voxpose"), "process", "--bag", str(bag), "--rig",
                                       str(bag / "rig.yaml"), "--out", str(tmp_path / name), "--rate", "2"],
                                      env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    domains = set()
    errs = {}
    for name, p in runs.items():
        _, errs[name] = p.communicate(timeout=400)
        assert p.returncode == 0, errs[name][-2000:]
        domains |= {line.rsplit(" ", 1)[1] for line in errs[name].splitlines() if "graph on ROS domain" in line}
    assert len(domains) == 2, domains
    for name in runs:
        bag = ROOT / "bags" / name
        r = evaluate(tmp_path / name, bag)
        assert r["pose_messages"] == 40 and r["frames"] == 40, (name, r["pose_messages"], errs[name][-2000:])
        alone = default_pipeline_stats(bag)
        assert abs(alone["mpjpe_mm"] - r["mpjpe_mm"]) < 0.5, (name, alone["mpjpe_mm"], r["mpjpe_mm"])


def test_relative_paths_are_the_callers(tmp_path) -> None:
    """Called from another directory, `process` reads relative paths from there (issue 15, item 5)."""
    shutil.copytree(BAG, tmp_path / "mybag")
    r = subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), "process", "--bag", "mybag", "--rig", "mybag/rig.yaml",
                        "--out", "o", "--params", "absent.yaml"], capture_output=True, text=True, cwd=tmp_path,
                       env={k: v for k, v in ros_env(next_domain_id()).items() if k != "VOXPOSE_CALLER_CWD"},
                       timeout=120)
    assert r.returncode != 0
    assert r.stderr.strip().splitlines()[-1] == f"voxpose process: error: parameters file {tmp_path / 'absent.yaml'} not found"


def test_run_of_an_unknown_package_is_one_line() -> None:
    r = subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), "run", "voxpose_nope", "x"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "setup" not in ln and "colcon" not in ln.lower()
             and "Summary" not in ln and "packages" not in ln]
    assert lines == ["[voxpose] error: package 'voxpose_nope' not found in the ament index"], r.stderr


@pytest.mark.slow
def test_process_prints_the_volume_and_warns_of_a_cut_off_person(tmp_path) -> None:
    """A rig whose volume stops at 1.2 m: process says which volume it carves and warns, with the
    frame count, that the person's voxels touch its top (issue 17, item 4)."""
    bag = tmp_path / "low"
    shutil.copytree(BAG, bag)
    rig = yaml.safe_load((bag / "rig.yaml").read_text())
    rig["volume"] = {"min": [-1.75, -1.75, 0.0], "max": [1.75, 1.75, 1.2]}
    (bag / "rig.yaml").write_text(yaml.safe_dump(rig))
    r = _cli("--bag", str(bag), "--rig", str(bag / "rig.yaml"), "--out", str(tmp_path / "o"), "--rate", "2")
    assert r.returncode == 0, r.stderr
    assert "voxpose process: volume of interest [-1.75, -1.75, 0.0] to [1.75, 1.75, 1.2] m (the rig's volume)" in r.stderr
    warn = [ln for ln in r.stderr.splitlines() if "touch the volume's faces" in ln]
    assert len(warn) == 1 and "(z+) in 40 of 40 frames" in warn[0], r.stderr
