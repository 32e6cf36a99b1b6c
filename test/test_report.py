"""The run report (`voxpose process --report`, `voxpose report`): the page's numbers are
`voxpose eval`'s, its skeleton is the recorded poses, its projected joints land on the person in
the true silhouettes, it references nothing outside itself, and headless Chromium (Debian's
package) loads it with no error and draws the fitted skeleton into the 3D view (and does not
when the page holds no fit: the check can fail)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from graph_helpers import ROOT, next_domain_id

BAG = ROOT / "bags" / "slow"
WRAPPER = str(ROOT / "ros2_ws" / "voxpose")


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[Path, Path]:
    """bags/slow through `voxpose process --report`: (its output bag, the report it wrote)."""
    from voxpose_common.dds import ros_env

    out = tmp_path_factory.mktemp("report") / "out"
    r = subprocess.run([WRAPPER, "process", "--bag", str(BAG), "--rig", str(BAG / "rig.yaml"), "--out", str(out),
                        "--rate", "0", "--report"], capture_output=True, text=True, env=ros_env(next_domain_id()),
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    page = out.with_name("out_report.html")
    assert f"report: {page}" in r.stdout
    return out, page


def page_data(page: Path) -> dict:
    text = page.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', text, re.S)
    assert m
    return json.loads(m.group(1).replace("<\\/", "</"))


@pytest.mark.slow
def test_the_page_holds_the_runs_numbers_poses_and_projections(run) -> None:
    from voxpose_common.bag_io import read_topics
    from voxpose_common.body import JOINT_NAMES
    from voxpose_eval.evaluate import evaluate

    out, page = run
    data = page_data(page)
    result = evaluate(out, BAG)
    shown = {n["label"]: n for n in data["numbers"]}
    assert shown["swap-tolerant MPJPE"]["value"] == f"{result['mpjpe_swap_tolerant_mm']:.1f} mm"
    assert shown["swap-tolerant MPJPE"]["verdict"] in ("good", "fair", "poor")
    poses = read_topics(out, lambda t: t == "/voxpose/body_pose")["/voxpose/body_pose"]
    assert data["poses"] == len(poses) == len(data["frames"])
    for f, (_, pose) in zip(data["frames"], sorted(poses.items()), strict=True):
        if f["fit"] is None:
            continue
        got = dict(zip(JOINT_NAMES, f["fit"], strict=True))
        for name, p in zip(pose.joint_names, pose.joint_positions, strict=True):
            np.testing.assert_allclose(got[name], (p.x, p.y, p.z), atol=1e-4)  # (rounded to 0.1 mm)
        assert f["voxels"] and len(f["voxels"]) % 4 == 0
    # the joints projected into the images land on the person: in the true silhouette (dilated by
    # a few pixels, the joints of a thin limb lie near its edge) nearly always
    truth = read_topics(BAG, lambda t: t.endswith("/silhouette_truth"))
    stamps = sorted(poses)
    assert len(data["images"]) == 8
    inside = total = 0
    import cv2

    for img in data["images"]:
        t = stamps[img["frame"]]
        for cam, uv in img["fit"].items():
            assert img["src"][cam].startswith("data:image/jpeg;base64,")
            sil = truth[f"/{cam}/silhouette_truth"][t]
            mask = np.frombuffer(bytes(sil.data), np.uint8).reshape(sil.height, sil.width) > 0
            mask = cv2.dilate(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
            for u, v in uv:
                total += 1
                iu, iv = int(round(u)), int(round(v))
                inside += bool(0 <= iv < mask.shape[0] and 0 <= iu < mask.shape[1] and mask[iv, iu])
    assert total == 8 * 4 * len(JOINT_NAMES) and inside >= 0.95 * total, (inside, total)
    assert data["errors"] is not None and len(data["errors"]["per_frame"]) == len(data["frames"])


@pytest.mark.slow
def test_the_page_needs_no_network(run) -> None:
    text = run[1].read_text(encoding="utf-8")
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']|url\(\s*["']?([^)"']+)""", text)
    assert not [r for pair in refs for r in pair if r and not r.startswith("data:") and not r.startswith("#")]
    assert not re.search(r"\b(fetch|XMLHttpRequest|import)\s*\(", text)


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed (the test command installs it when run as root)")
    return exe


def browse(page: Path, tmp: Path) -> tuple[dict[str, str], np.ndarray]:
    """Headless Chromium on the page: the body's data attributes after the scripts ran, and a
    screenshot (RGB)."""
    import cv2

    exe = chromium()
    args = [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
            f"--user-data-dir={tmp / 'profile'}", "--window-size=1280,1400", "--virtual-time-budget=5000"]
    dom = subprocess.run([*args, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    body = re.search(r"<body([^>]*)>", dom.stdout)
    assert body, dom.stderr[-2000:]
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1)))
    shot = tmp / "shot.png"
    subprocess.run([*args, f"--screenshot={shot}", page.as_uri()], capture_output=True, timeout=120, check=True)
    return attrs, cv2.imread(str(shot))[:, :, ::-1]


def fit_pixels(attrs: dict[str, str], rgb: np.ndarray) -> int:
    """Pixels of the fitted skeleton's colour inside the 3D view."""
    from voxpose_eval.report import FIT_COLOUR

    left, top, width, height = (int(v) for v in attrs["scene"].split(","))
    view = rgb[top:top + height, left:left + width].astype(int)
    want = np.array([int(FIT_COLOUR[k:k + 2], 16) for k in (1, 3, 5)])
    return int((np.abs(view - want).max(axis=2) <= 24).sum())


@pytest.mark.slow
def test_chromium_loads_the_page_and_draws_the_skeleton(run, tmp_path) -> None:
    chromium()
    attrs, rgb = browse(run[1], tmp_path / "with")
    assert attrs.get("ready") == "1" and attrs.get("errors") == "0", attrs
    drawn = fit_pixels(attrs, rgb)
    assert drawn > 300, drawn
    # the same page without the fitted joints: nothing of the fit's colour (the check can fail)
    from voxpose_eval.report_page import page

    data = page_data(run[1])
    for f in data["frames"]:
        f["fit"] = None
    data["images"] = []
    bare = tmp_path / "bare.html"
    bare.write_text(page(data), encoding="utf-8")
    attrs, rgb = browse(bare, tmp_path / "without")
    assert attrs.get("ready") == "1" and attrs.get("errors") == "0", attrs
    assert fit_pixels(attrs, rgb) < 0.05 * drawn


def test_report_of_a_run_without_poses_is_one_line(tmp_path) -> None:
    r = subprocess.run([WRAPPER, "report", str(tmp_path / "r.html"), "--pred", str(BAG)], capture_output=True,
                       text=True, timeout=300)
    said = [ln for ln in r.stderr.splitlines() if not ln.startswith("[voxpose]")]  # (the wrapper's setup line)
    assert r.returncode == 2 and len(said) == 1, r.stderr
    assert "holds no /voxpose/body_pose" in said[0] and not (tmp_path / "r.html").exists()
