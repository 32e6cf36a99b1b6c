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
