"""The capture volume: the cameras' common view above the floor (against a brute-force sample),
the parameters' and the rig file's `volume`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from voxpose_common.camera_models import make_camera
from voxpose_common.rig import RigError, load_rig, parse_rig
from voxpose_common.volume import capture_volume, overlap_volume

RIG = Path(__file__).resolve().parents[3] / "bags" / "slow" / "rig.yaml"


def studio_rig():
    return load_rig(RIG)


def _seen_by_all(cams, pts):
    ok = np.ones(len(pts), bool)
    for c in cams:
        uv, z = c.project(pts)
        ok &= (z > 0) & (uv[:, 0] >= 2) & (uv[:, 0] <= c.width - 3) & (uv[:, 1] >= 2) & (uv[:, 1] <= c.height - 3)
    return ok


def test_overlap_volume_is_the_box_of_what_every_camera_sees() -> None:
    rig = studio_rig()
    cams = [make_camera(c) for c in rig.cameras]
    lo, hi = overlap_volume(cams)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-6, -6, 0], [6, 6, 6], (400_000, 3))
    seen = _seen_by_all(cams, pts)
    inside = pts[seen]
    # every point that all cameras see is in the box (to the sampling step), and the box is tight
    assert np.all(inside >= lo - 0.1) and np.all(inside <= hi + 0.1)
    assert np.all(np.abs(inside.min(axis=0)[:2] - lo[:2]) < 0.15) and np.all(np.abs(inside.max(axis=0) - hi) < 0.15)
    assert lo[2] == 0.0  # above the floor


def test_the_volume_comes_from_parameters_then_the_rig_then_the_overlap() -> None:
    rig = studio_rig()
    cams = [make_camera(c) for c in rig.cameras]
    lo, hi, src = capture_volume(rig, cams, [-1, -1, 0], [1, 1, 2])
    assert src.startswith("parameters") and list(hi) == [1, 1, 2]
    lo, hi, src = capture_volume(rig, cams, [0, 0, 0], [0, 0, 0])
    assert src == "the rig's volume" and list(lo) == [-1.75, -1.75, 0.0]
    rig.volume = None
    lo, hi, src = capture_volume(rig, cams, [0, 0, 0], [0, 0, 0])
    assert src.startswith("computed") and np.allclose((lo, hi), overlap_volume(cams))


def test_rig_volume_round_trip_and_errors() -> None:
    d = studio_rig().to_dict()
    assert d["volume"] == {"min": [-1.75, -1.75, 0.0], "max": [1.75, 1.75, 2.2]}
    assert np.allclose(parse_rig(d).volume[1], [1.75, 1.75, 2.2])
    d["volume"] = {"min": [0, 0, 0], "max": [1, 1, 0]}
    with pytest.raises(RigError, match="volume: max .* must exceed min"):
        parse_rig(d)
    d["volume"] = {"min": [0, 0]}
    with pytest.raises(RigError, match="volume"):
        parse_rig(d)
